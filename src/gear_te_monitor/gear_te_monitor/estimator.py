"""Crack depth estimation by inverting indicator-vs-depth curves (model.md section 7).

The five indicators of eqs. 24-28, measured on the TSA of the TE speed, are located on curves
of the same indicators simulated for crack depth ratios q = 0 ... 1 (paper Fig. 11, Table 2).
Each indicator gives its own depth; the combined estimate is the mean of the in-range crest,
impulse and clearance factor estimates (the text of the paper), and the mean of all five
in-range estimates (what the paper's Table 2 average 0.821 actually is) is reported beside it.

Building, storing and caching the curves needs the dynamic model (gear_sim) and the file
system and is :mod:`gear_te_monitor.curves`'s job; this module holds only the curves' data
type and the inversion: no file I/O, no ROS code.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
import json
import math
import os
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.interpolate import PchipInterpolator

from gear_te_monitor.indicators import INDICATOR_KEYS

#: Indicators averaged into the combined depth estimate (section 7, inversion step 4).
RATIO_KEYS: tuple[str, ...] = ("crest_factor", "impulse_factor", "clearance_factor")

#: Outcome of one inversion. "ok": inside the curve's final monotonic run; "low" / "high":
#: the measured value lies below / above the run's value range and the depth is clipped to
#: the run's end holding that extreme value; "flat": the curve's last segment is flat, so it
#: has no monotonic run; "invalid": the measured value is missing or not finite.
Flag = Literal["ok", "low", "high", "flat", "invalid"]


def _float_vector(values: ArrayLike, name: str) -> NDArray[np.float64]:
    """``values`` as a read-only 1-D float64 copy of at least two finite points."""
    arr = np.array(values, dtype=np.float64, copy=True)
    if arr.ndim != 1 or arr.size < 2:
        raise ValueError(f"{name} must be a 1-D array of at least two points")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains non-finite values")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class IndicatorCurves:
    """Indicator values against crack depth ratio for one rig and processing chain.

    Attributes:
        depths: Crack depth ratios q (dimensionless, strictly increasing, normally 0 ... 1).
        values: One array per indicator of :data:`INDICATOR_KEYS`, same length as depths.
        metadata: JSON-serialisable description of what the curves were built from (rig
            fingerprint, preset, te_mode, encoder chain, n_avg, seeds, code version ...).
            Normalised through :func:`canonical_json` as stored on disk (tuples become
            lists).
    """

    depths: NDArray[np.float64]
    values: Mapping[str, NDArray[np.float64]]
    metadata: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Validate and freeze the arrays."""
        depths = _float_vector(self.depths, "depths")
        if not np.all(np.diff(depths) > 0):
            raise ValueError("depths must be strictly increasing")
        if set(self.values) != set(INDICATOR_KEYS):
            raise ValueError(f"values needs exactly the keys {INDICATOR_KEYS}")
        values = {}
        for key in INDICATOR_KEYS:
            arr = _float_vector(self.values[key], f"values[{key!r}]")
            if arr.shape != depths.shape:
                raise ValueError(f"values[{key!r}] has {arr.size} points, depths {depths.size}")
            values[key] = arr
        metadata = json.loads(canonical_json(dict(self.metadata)))
        object.__setattr__(self, "depths", depths)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "metadata", metadata)


def final_monotonic_run(values: ArrayLike) -> tuple[int, int]:
    """Locate the final strictly monotonic run of a curve (section 7, inversion step 1).

    Args:
        values: Indicator values on the depth grid, the last point being q = 1.

    Returns:
        (start, direction): the run is values[start:]; direction is +1 (increasing),
        -1 (decreasing) or 0 when the last segment is flat (then start = len - 1).
    """
    v = _float_vector(values, "values")
    steps = np.sign(np.diff(v))
    direction = int(steps[-1])
    if direction == 0:
        return v.size - 1, 0
    start = steps.size - 1
    while start > 0 and steps[start - 1] == direction:
        start -= 1
    return start, direction


@lru_cache(maxsize=64)
def _inverse_interpolant(v_bytes: bytes, q_bytes: bytes) -> PchipInterpolator:
    """PCHIP of q against indicator value, built once per curve run.

    The live monitor inverts the same five curves at every update.
    """
    return PchipInterpolator(np.frombuffer(v_bytes), np.frombuffer(q_bytes))


def invert_curve(depths: ArrayLike, values: ArrayLike, measured: float) -> tuple[float, Flag]:
    """Depth ratio whose indicator value equals the measured one (section 7, steps 1-3).

    Only the final strictly monotonic run of the curve (the one ending at q = 1) is used.
    Inside its value range, q_hat is the PCHIP interpolant (scipy PchipInterpolator) of q
    against indicator value through the run's points. Outside, q_hat is the depth of the run
    end with the nearest extreme value and the flag says on which side the value fell.

    Args:
        depths: Depth grid q, strictly increasing.
        values: Indicator values on that grid.
        measured: The measured indicator value.

    Returns:
        (q_hat, flag); q_hat is NaN for the flags "flat" and "invalid".
    """
    q = _float_vector(depths, "depths")
    v = _float_vector(values, "values")
    if q.shape != v.shape:
        raise ValueError("depths and values must have the same length")
    if not math.isfinite(measured):
        return math.nan, "invalid"
    start, direction = final_monotonic_run(v)
    if direction == 0:
        return math.nan, "flat"
    q_run, v_run = q[start:], v[start:]
    if direction < 0:
        q_run, v_run = q_run[::-1], v_run[::-1]
    # Now v_run is strictly increasing.
    if measured < v_run[0]:
        return float(q_run[0]), "low"
    if measured > v_run[-1]:
        return float(q_run[-1]), "high"
    q_hat = float(_inverse_interpolant(v_run.tobytes(), q_run.tobytes())(measured))
    lo, hi = min(q_run[0], q_run[-1]), max(q_run[0], q_run[-1])
    return min(max(q_hat, lo), hi), "ok"


def mean_depth(
    depth: Mapping[str, float],
    flags: Mapping[str, Flag] | None = None,
    keys: tuple[str, ...] = RATIO_KEYS,
) -> float:
    """Mean of the per-indicator depth estimates (section 7, inversion step 4; check 18).

    Args:
        depth: Depth estimate per indicator key.
        flags: Flag per key; when given, only keys flagged "ok" are averaged.
        keys: Indicators to average: :data:`RATIO_KEYS` (CF, IF, CLF) by default, or
            :data:`~gear_te_monitor.indicators.INDICATOR_KEYS` for the five-indicator mean.

    Returns:
        The mean of the finite, in-range estimates among ``keys``; NaN if there is none.
    """
    used = [
        float(depth[k])
        for k in keys
        if k in depth and math.isfinite(float(depth[k])) and (flags is None or flags.get(k) == "ok")
    ]
    return float(np.mean(used)) if used else math.nan


@dataclass(frozen=True)
class DepthEstimate:
    """Crack depth ratio estimates from one set of measured indicators (section 7).

    Attributes:
        depth: Estimate per indicator key (clipped value when out of range, NaN when none).
        flags: Inversion flag per indicator key (see :data:`Flag`).
        depth_ratio: Mean of the in-range CF, IF and CLF estimates (NaN if none in range).
        depth_ratio_all5: Mean of all in-range estimates of the five indicators.
    """

    depth: dict[str, float]
    flags: dict[str, Flag]
    depth_ratio: float
    depth_ratio_all5: float

    def to_json_dict(self, extended: bool = False) -> dict[str, object]:
        """JSON object of the ``estimate_depth`` CLI contract (NaN written as null).

        Args:
            extended: Also include ``depth_flags`` and ``depth_ratio_all5``.

        Returns:
            {"depth": {key: value}, "depth_ratio": value} (+ the extended keys).
        """

        def num(x: float) -> float | None:
            return x if math.isfinite(x) else None

        out: dict[str, object] = {
            "depth": {k: num(self.depth[k]) for k in INDICATOR_KEYS},
            "depth_ratio": num(self.depth_ratio),
        }
        if extended:
            out["depth_flags"] = {k: self.flags[k] for k in INDICATOR_KEYS}
            out["depth_ratio_all5"] = num(self.depth_ratio_all5)
        return out


def estimate_depth(curves: IndicatorCurves, measured: Mapping[str, float]) -> DepthEstimate:
    """Invert every indicator curve and combine the estimates (section 7, steps 1-4).

    Args:
        curves: Indicator-vs-depth curves built with the same chain as the measurement.
        measured: Measured indicator values by key; a missing key counts as "invalid".

    Returns:
        The :class:`DepthEstimate`.
    """
    depth: dict[str, float] = {}
    flags: dict[str, Flag] = {}
    for key in INDICATOR_KEYS:
        value = float(measured.get(key, math.nan))
        depth[key], flags[key] = invert_curve(curves.depths, curves.values[key], value)
    return DepthEstimate(
        depth=depth,
        flags=flags,
        depth_ratio=mean_depth(depth, flags, RATIO_KEYS),
        depth_ratio_all5=mean_depth(depth, flags, INDICATOR_KEYS),
    )


# --------------------------------------------------------------------------- metadata JSON


def _json_default(obj: object) -> object:
    """JSON form of the numpy and path values :func:`canonical_json` accepts."""
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"{type(obj).__name__} is not JSON-serialisable")


def canonical_json(obj: object) -> str:
    """Canonical JSON text: sorted keys, no whitespace, ASCII, shortest round-trip floats.

    numpy scalars and arrays become plain numbers and lists, paths become strings. NaN and
    infinities are rejected, as they have no JSON form.

    Args:
        obj: A JSON-serialisable object.

    Returns:
        The canonical JSON text.
    """
    return json.dumps(
        obj,
        sort_keys=True,
        separators=(",", ":"),
        ensure_ascii=True,
        allow_nan=False,
        default=_json_default,
    )
