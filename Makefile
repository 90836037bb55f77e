# One-command set-up, build, test and demo of the gear test-rig monitor.
# `make test` and `make demo` install whatever is missing first; a no-op run is quick.
SHELL := /bin/bash
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
SRC_FILES := $(shell find src -type f -not -path '*/__pycache__/*' -not -name '*.pyc' 2>/dev/null)
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export PYTHONDONTWRITEBYTECODE := 1

.PHONY: all env build test lint demo bench clean
all: build

env: $(VENV)/.installed
$(VENV)/.installed: requirements.txt constraints.txt scripts/bootstrap scripts/fix_ros_cmake.py
	@command -v make >/dev/null
	@scripts/bootstrap
	@touch $@

build: install/.built
install/.built: $(VENV)/.installed $(SRC_FILES)
	@scripts/colcon_build
	@touch $@

lint: env
	@$(PY) -m ruff check src tests bench scripts

test: build lint
	@source scripts/env.sh && $(PY) -m pytest $(PYTEST_ARGS)

demo: build
	@source scripts/env.sh && $(if $(DASHBOARD),DASHBOARD=$(DASHBOARD)) scripts/demo $(if $(BAG),--bag $(BAG)) $(if $(CAL),--cal $(CAL)) \
	  $(if $(SIM_RIG),--sim-rig $(SIM_RIG))

bench: build
	@source scripts/env.sh && for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf build install log
