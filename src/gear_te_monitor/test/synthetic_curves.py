"""Indicator curves with known inverses, shared by the estimator and curves-cache tests."""
import numpy as np

from gear_te_monitor.curves import DEFAULT_DEPTHS
from gear_te_monitor.estimator import IndicatorCurves

Q = DEFAULT_DEPTHS


def synthetic_curves(metadata: dict[str, object] | None = None) -> IndicatorCurves:
    """Curves with known inverses: three linear rising, S_r with a dip, S_alpha falling."""
    values = {
        "crest_factor": 1.5 + 1.0 * Q,
        "impulse_factor": 1.7 + 1.2 * Q,
        "clearance_factor": 1.9 + 1.3 * Q,
        "s_r": np.where(Q <= 0.2, 0.15 - 0.1 * Q, 0.13 + 0.05 * (Q - 0.2)),
        "s_alpha": 1.9 - 0.1 * Q,
    }
    return IndicatorCurves(Q, values, metadata or {"source": "synthetic"})
