"""Tests of the depth estimator (model.md section 7, check 18): curves and inversion.

The curves' file and cache are :mod:`gear_te_monitor.curves`'s (test_curves_cache.py).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from synthetic_curves import synthetic_curves  # noqa: E402  (test dir on sys.path: conftest)

from gear_te_monitor.curves import DEFAULT_DEPTHS
from gear_te_monitor.estimator import (
    RATIO_KEYS,
    DepthEstimate,
    IndicatorCurves,
    canonical_json,
    estimate_depth,
    mean_depth,
)
from gear_te_monitor.indicators import INDICATOR_KEYS
from gear_te_monitor.monotone import invert_curve

Q = DEFAULT_DEPTHS


# --------------------------------------------------------------------------- averaging


def test_table_2_averages_check_18() -> None:
    """Paper Table 2: five-indicator mean 0.8210, CF/IF/CLF mean 0.8237."""
    table2 = dict(zip(INDICATOR_KEYS, (0.839, 0.824, 0.808, 0.909, 0.725), strict=True))
    assert mean_depth(table2, keys=INDICATOR_KEYS) == pytest.approx(0.8210, abs=5e-5)
    assert mean_depth(table2) == pytest.approx(0.8237, abs=5e-5)
    assert mean_depth(table2, keys=RATIO_KEYS) == mean_depth(table2)


def test_mean_depth_skips_out_of_range_and_nan() -> None:
    depth = {"crest_factor": 0.5, "impulse_factor": 1.0, "clearance_factor": math.nan}
    flags = {"crest_factor": "ok", "impulse_factor": "high", "clearance_factor": "invalid"}
    assert mean_depth(depth, flags) == 0.5
    assert mean_depth(depth) == pytest.approx(0.75, abs=1e-15)
    flags["crest_factor"] = "low"
    assert math.isnan(mean_depth(depth, flags))


# --------------------------------------------------------------------------- inversion


def test_default_depth_grid() -> None:
    assert DEFAULT_DEPTHS.size == 21
    np.testing.assert_allclose(DEFAULT_DEPTHS, 0.05 * np.arange(21), atol=1e-15)


def test_linear_curve_inverted_exactly() -> None:
    """PCHIP reproduces linear data, so value = 1.5 + 2 q inverts exactly everywhere."""
    v = 1.5 + 2.0 * Q
    for q in (0.0, 0.013, 0.37, 0.5, 0.999, 1.0):
        q_hat, flag = invert_curve(Q, v, 1.5 + 2.0 * q)
        assert flag == "ok"
        assert q_hat == pytest.approx(q, abs=1e-12)


def test_cubic_curve_exact_at_nodes_and_converges() -> None:
    """Curve 1.5 + q^3: exact at the nodes, bounded and convergent between them.

    Between nodes PCHIP is monotone, so the error is below one grid step h; away from the
    cube-root singularity of the inverse at q = 0 it falls at least as h^2 when the grid is
    refined.
    """
    v = 1.5 + Q**3
    for q in Q:
        q_hat, flag = invert_curve(Q, v, 1.5 + q**3)
        assert flag == "ok" and q_hat == pytest.approx(q, abs=1e-12)

    def max_error(n: int, q_test: np.ndarray) -> float:
        grid = np.linspace(0.0, 1.0, n)
        vals = 1.5 + grid**3
        return max(abs(invert_curve(grid, vals, 1.5 + q**3)[0] - q) for q in q_test)

    everywhere = np.linspace(0.0, 1.0, 401)
    assert max_error(21, everywhere) <= 0.05
    interior = np.linspace(0.3, 1.0, 141)
    e21, e41 = max_error(21, interior), max_error(41, interior)
    assert e21 < 1e-3
    assert e41 <= e21 / 4.0


def test_decreasing_curve_inverts() -> None:
    """A falling curve 3 - 2 q: the direction comes from the whole curve."""
    v = 3.0 - 2.0 * Q
    q_hat, flag = invert_curve(Q, v, 2.0)
    assert flag == "ok" and q_hat == pytest.approx(0.5, abs=1e-12)
    # Beyond the deep end (below the value at q = 1): "high", the end as a bound.
    assert invert_curve(Q, v, 0.9) == (1.0, "high")


def test_run_boundaries_count_as_in_range() -> None:
    v = 1.5 + Q**2
    assert invert_curve(Q, v, 1.5) == (0.0, "ok")
    assert invert_curve(Q, v, 2.5) == (pytest.approx(1.0, abs=1e-12), "ok")


def test_flat_curve_and_invalid_value() -> None:
    q_hat, flag = invert_curve(Q, np.full(Q.size, 1.5), 1.5)
    assert flag == "flat" and math.isnan(q_hat)
    q_hat, flag = invert_curve(Q, 1.0 + Q, math.nan)
    assert flag == "invalid" and math.isnan(q_hat)


def test_flat_end_is_pooled_not_a_flat_curve() -> None:
    """Equal values at the end form one block: the curve below them inverts as before."""
    v = np.concatenate((np.linspace(1.0, 2.0, 19), [2.0, 2.0]))
    q_hat, flag = invert_curve(Q, v, 1.5)
    assert flag == "ok" and q_hat == pytest.approx(0.45, abs=1e-3)
    assert invert_curve(Q, v, 2.01) == (1.0, "high")
# --------------------------------------------------------------------------- estimate_depth


def test_estimate_depth_combines_in_range_ratio_indicators() -> None:
    curves = synthetic_curves()
    measured = {
        "crest_factor": 1.5 + 0.6,  # q = 0.6
        "impulse_factor": 1.7 + 1.2 * 0.7,  # q = 0.7
        "clearance_factor": 1.9 + 1.3 * 0.8,  # q = 0.8
        "s_r": 0.13 + 0.05 * 0.7,  # q = 0.9 on the final run
        "s_alpha": 1.9 - 0.1 * 2.0,  # beyond the falling curve's deep end (q = 1)
    }
    est = estimate_depth(curves, measured)
    assert isinstance(est, DepthEstimate)
    expected = {"crest_factor": 0.6, "impulse_factor": 0.7, "clearance_factor": 0.8}
    for key, q in expected.items():
        assert est.depth[key] == pytest.approx(q, abs=1e-12)
        assert est.flags[key] == "ok"
    # S_r dips to q = 0.2, then rises: the fit pools the dip, the rising part is unchanged.
    assert est.depth["s_r"] == pytest.approx(0.9, abs=1e-9) and est.flags["s_r"] == "ok"
    # Beyond the deep end: flagged "high", the end of the curve as a lower bound.
    assert (est.depth["s_alpha"], est.flags["s_alpha"]) == (1.0, "high")
    # No spread on these curves: no interval.
    assert math.isnan(est.depth_low) and math.isnan(est.depth_high)
    assert est.depth_ratio == pytest.approx(0.7, abs=1e-12)
    assert est.depth_ratio_all5 == pytest.approx((0.6 + 0.7 + 0.8 + 0.9) / 4, abs=1e-12)


def test_estimate_depth_none_in_range_gives_nan_and_null_json() -> None:
    curves = synthetic_curves()
    measured = {key: 100.0 for key in INDICATOR_KEYS}
    measured["s_alpha"] = -100.0  # S_alpha falls with depth: beyond its deep end
    est = estimate_depth(curves, measured)
    assert all(flag == "high" for flag in est.flags.values())
    assert math.isnan(est.depth_ratio) and math.isnan(est.depth_ratio_all5)
    out = est.to_json_dict()
    assert set(out) == {"depth", "depth_ratio"}
    assert list(out["depth"]) == list(INDICATOR_KEYS)  # type: ignore[arg-type]
    assert out["depth_ratio"] is None
    text = json.dumps(out, allow_nan=False)  # strict JSON: no NaN literal
    assert json.loads(text)["depth"]["crest_factor"] == 1.0
    ext = est.to_json_dict(extended=True)
    assert ext["depth_flags"] == {key: "high" for key in INDICATOR_KEYS}


def test_estimate_depth_missing_indicator_is_invalid() -> None:
    est = estimate_depth(synthetic_curves(), {"crest_factor": 2.0})
    assert est.flags["crest_factor"] == "ok"
    assert est.flags["impulse_factor"] == "invalid" and math.isnan(est.depth["s_r"])
    assert est.depth_ratio == pytest.approx(0.5, abs=1e-12)


# --------------------------------------------------------------------------- curves container


def test_curves_validate_inputs() -> None:
    good = synthetic_curves()
    with pytest.raises(ValueError):
        IndicatorCurves(Q[::-1], good.values)
    with pytest.raises(ValueError):
        IndicatorCurves(Q, {k: v for k, v in good.values.items() if k != "s_r"})
    with pytest.raises(ValueError):
        IndicatorCurves(Q[:-1], good.values)
    with pytest.raises(ValueError):
        IndicatorCurves(Q, good.values, {"bad": math.nan})


def test_canonical_json_is_stable() -> None:
    assert canonical_json({"b": 1, "a": [np.float64(0.1), np.int32(2)]}) == '{"a":[0.1,2],"b":1}'
    with pytest.raises(ValueError):
        canonical_json({"a": math.inf})
