"""Fixtures shared by the TE-speed tests: the synthetic rig's clean and exact data sets."""
from pathlib import Path
import sys

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from te_synth import Synth, clean_data, exact_data  # noqa: E402

from gear_te_monitor import te as TE  # noqa: E402


@pytest.fixture(scope="session")
def clean() -> tuple[Synth, list, list, dict[int, np.ndarray]]:
    return clean_data()


@pytest.fixture(scope="session")
def exact() -> tuple[Synth, dict[int, np.ndarray], TE.TeResult]:
    return exact_data()
