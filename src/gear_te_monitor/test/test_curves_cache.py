"""Tests of the curves' file and on-disk cache (moved from test_estimator.py with the code)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from synthetic_curves import synthetic_curves  # noqa: E402  (test dir on sys.path: conftest)

from gear_te_monitor import curves as curves_module
from gear_te_monitor.curves import (
    DEFAULT_DEPTHS,
    DEFAULT_SEEDS,
    CurvesSpec,
    DamagedCacheFile,
    cached_curves,
    curves_cache_path,
    default_curves_key,
    load_cached_curves,
    load_curves,
    load_or_build_curves,
    save_cached_curves,
    save_curves,
)
from gear_te_monitor.estimator import IndicatorCurves
from gear_te_monitor.indicators import INDICATOR_KEYS

Q = DEFAULT_DEPTHS


# --------------------------------------------------------------------------- one file


def assert_same_curves(a: IndicatorCurves, b: IndicatorCurves) -> None:
    assert a.depths.dtype == b.depths.dtype == np.float64
    assert np.array_equal(a.depths, b.depths)
    for key in INDICATOR_KEYS:
        assert b.values[key].dtype == np.float64
        assert np.array_equal(a.values[key], b.values[key])
    assert a.metadata == b.metadata


def test_save_load_round_trip_is_exact(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    values = {key: rng.standard_normal(Q.size) for key in INDICATOR_KEYS}
    meta = {"rig": "paper", "seeds": [1, 2, 3], "f_c": 80e6, "ppm": 37.0, "dt": 1 / 7200}
    curves = IndicatorCurves(Q, values, meta)
    path = save_curves(curves, tmp_path / "curves.npz")
    assert path == tmp_path / "curves.npz"
    assert_same_curves(curves, load_curves(path))
    assert [p.name for p in tmp_path.iterdir()] == ["curves.npz"]  # no temporary file left


def test_load_rejects_foreign_npz(tmp_path: Path) -> None:
    path = tmp_path / "other.npz"
    np.savez(path, depths=Q)
    with pytest.raises(ValueError):
        load_curves(path)


# --------------------------------------------------------------------------- cache


def cache_key(**changes: object) -> dict[str, object]:
    key: dict[str, object] = {
        "rig_fingerprint": "sha256:0123abcd",
        "preset": "paper",
        "te_mode": "mesh",
        "encoder": {"f_c": 80e6, "ppm": 37.0, "jitter_s": 1e-9},
        "n_avg": 10,
        "seeds": [0, 1, 2],
        "depths": DEFAULT_DEPTHS,
    }
    key.update(changes)
    return key


def test_cache_path_depends_on_every_key_entry(tmp_path: Path) -> None:
    base = curves_cache_path(tmp_path, cache_key())
    assert base.parent == tmp_path
    assert base.name.startswith("indicator_curves_") and base.suffix == ".npz"
    assert len(base.stem.rsplit("_", 1)[1]) == 64
    # Key order and numpy vs plain types do not matter.
    reordered = dict(reversed(list(cache_key(depths=DEFAULT_DEPTHS.tolist()).items())))
    assert curves_cache_path(tmp_path, reordered) == base
    changed = [
        cache_key(rig_fingerprint="sha256:0123abce"),
        cache_key(preset="physical"),
        cache_key(te_mode="kinematic"),
        cache_key(encoder={"f_c": 10e6, "ppm": 37.0, "jitter_s": 1e-9}),
        cache_key(n_avg=np.int64(11)),
        cache_key(seeds=[0, 1, 3]),
        cache_key(depths=np.linspace(0.0, 1.0, 11)),
    ]
    paths = {curves_cache_path(tmp_path, key) for key in changed}
    assert len(paths) == len(changed) and base not in paths


def test_cache_path_depends_on_code_version(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = curves_cache_path(tmp_path, cache_key())
    version = curves_module.CURVES_CODE_VERSION
    monkeypatch.setattr(curves_module, "CURVES_CODE_VERSION", version + "x")
    assert curves_cache_path(tmp_path, cache_key()) != before


def test_cache_save_load_round_trip(tmp_path: Path) -> None:
    cache_dir = tmp_path / "cache"
    assert load_cached_curves(cache_dir, cache_key()) is None
    curves = synthetic_curves({"built_from": "test"})
    path = save_cached_curves(curves, cache_dir, cache_key())
    assert path == curves_cache_path(cache_dir, cache_key())
    loaded = load_cached_curves(cache_dir, cache_key())
    assert loaded is not None
    assert np.array_equal(loaded.depths, curves.depths)
    for key in INDICATOR_KEYS:
        assert np.array_equal(loaded.values[key], curves.values[key])
    assert loaded.metadata["built_from"] == "test"
    assert loaded.metadata["cache_key"]["key"]["te_mode"] == "mesh"  # type: ignore[index]
    assert load_cached_curves(cache_dir, cache_key(n_avg=20)) is None


def test_cache_ignores_file_recording_another_key(tmp_path: Path) -> None:
    """A file under the right name but holding another key's curves is not trusted."""
    other = save_cached_curves(synthetic_curves(), tmp_path, cache_key(n_avg=99))
    other.replace(curves_cache_path(tmp_path, cache_key()))
    assert load_cached_curves(tmp_path, cache_key()) is None


def test_cached_curves_builds_once(tmp_path: Path) -> None:
    calls: list[int] = []

    def build() -> IndicatorCurves:
        calls.append(1)
        return synthetic_curves()

    first = cached_curves(tmp_path, cache_key(), build)
    second = cached_curves(tmp_path, cache_key(), build)
    assert len(calls) == 1
    assert_same_curves(first, second)
    cached_curves(tmp_path, cache_key(preset="physical"), build)
    assert len(calls) == 2
    assert not [p for p in tmp_path.iterdir() if p.suffix != ".npz"]


# --------------------------------------------------------------------------- one cache entry


@pytest.fixture
def rig():
    from gear_rig.rig import load_rig

    return load_rig()


@pytest.fixture
def fake_build(monkeypatch: pytest.MonkeyPatch) -> list[tuple]:
    """Replace the simulation by synthetic curves; returns the calls' arguments."""
    calls: list[tuple] = []

    def build(rig, max_order, depths, n_avg, seeds, tooth, progress):
        calls.append((max_order, tuple(depths), n_avg, tuple(seeds), tooth))
        return synthetic_curves({"n_avg": n_avg})

    monkeypatch.setattr(curves_module, "build_curves", build)
    return calls


def test_spec_key_and_path_are_the_default_ones(rig, tmp_path: Path) -> None:
    spec = CurvesSpec(rig, 176, tmp_path, n_avg=10)
    assert spec.key == default_curves_key(rig, 176, 10)
    assert spec.path == curves_cache_path(tmp_path, default_curves_key(rig, 176, 10))
    assert spec.simulations == 21 * len(DEFAULT_SEEDS) == 21 * 10
    assert CurvesSpec(rig, 176, None).directory == curves_module.default_cache_dir()


def test_spec_get_builds_once_then_hits_and_force_rebuilds(rig, tmp_path: Path,
                                                           fake_build: list) -> None:
    spec = CurvesSpec(rig, 176, tmp_path, n_avg=10)
    first = spec.get()
    assert first.built and first.path == spec.path and spec.path.is_file()
    assert fake_build == [(176, tuple(DEFAULT_DEPTHS.tolist()), 10, tuple(DEFAULT_SEEDS), 15)]
    second = spec.get()
    assert not second.built and len(fake_build) == 1
    assert_same_curves(first.curves, second.curves)
    assert second.curves.metadata["cache_key"]["key"] == spec.key  # type: ignore[index]
    assert spec.get(force=True).built and len(fake_build) == 2
    # The short form and the generic cache find the same file.
    assert_same_curves(load_or_build_curves(rig, 176, tmp_path, n_avg=10), second.curves)
    assert len(fake_build) == 2
    assert_same_curves(cached_curves(tmp_path, spec.key, lambda: 1 / 0), second.curves)


def test_spec_damaged_file_is_reported_with_its_path(rig, tmp_path: Path,
                                                     fake_build: list) -> None:
    spec = CurvesSpec(rig, 176, tmp_path)
    spec.path.write_bytes(b"not an npz")
    with pytest.raises(DamagedCacheFile) as info:
        spec.get()
    assert info.value.path == spec.path
    assert str(info.value) == str(info.value.__cause__) and str(info.value)
    assert not fake_build
    assert spec.get(force=True).built  # a forced rebuild replaces the damaged file
    assert not spec.get().built


def test_spread_and_correlation_round_trip_and_old_files_still_load(tmp_path: Path) -> None:
    """Spread, residual correlation and seed count survive save/load bit-identical.

    A file without them (written before they were stored) loads with spread None.
    """
    base = synthetic_curves()
    spread = {k: 0.01 + 0.001 * np.arange(base.depths.size) for k in INDICATOR_KEYS}
    corr = np.full((5, 5), 0.25) + 0.75 * np.eye(5)
    curves = IndicatorCurves(base.depths, base.values, {"seeds": [1, 2, 3]}, spread, corr)
    assert curves.n_seeds == 3  # from the metadata's seeds
    back = load_curves(save_curves(curves, tmp_path / "c.npz"))
    assert back.n_seeds == 3
    np.testing.assert_array_equal(back.correlation, corr)
    for k in INDICATOR_KEYS:
        np.testing.assert_array_equal(back.spread[k], spread[k])
    old = load_curves(save_curves(base, tmp_path / "old.npz"))
    assert old.spread is None and old.correlation is None and old.n_seeds == 0
