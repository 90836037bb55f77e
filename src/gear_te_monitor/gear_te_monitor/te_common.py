"""Vocabulary shared by the TE-speed modules: per-sample status codes and chunk joining.

The TE speed of paper eq. 20 is computed per pinion interval; every such sample carries a
status code through the pipeline (edge tracking in :mod:`gear_te_monitor.te_edges`, gear
interpolation in :mod:`gear_te_monitor.te_gear`, the eq.-20 core in
:mod:`gear_te_monitor.te_core`, revolution assembly in :mod:`gear_te_monitor.te_revolutions`).
The codes are plain ints (stored as int8 arrays) in increasing priority: when two reasons
apply to one sample, the higher code wins.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import DTypeLike, NDArray

# Per-sample codes, in increasing priority.
OK = 0
# GAP and BAD samples are missing (NaN); a NO_GEAR sample drops its revolution.
NO_GEAR = 1  # no gear data around the sample's time (gear not started yet, or stalled)
GAP = 2  # pinion interval lost, or gear pulses lost between the two gear knots around it
BAD = 3  # a non-finite, zero or negative interval (pinion sample or gear knot)


def concat(parts: list[NDArray], dtype: DTypeLike) -> NDArray:
    """Join buffered chunks into one array (no copy for a single chunk).

    Args:
        parts: Chunks in order.
        dtype: dtype of the empty result when there is no chunk.

    Returns:
        The chunks end to end; ``parts[0]`` itself when there is exactly one.
    """
    if not parts:
        return np.empty(0, dtype=dtype)
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


__all__ = ["BAD", "GAP", "NO_GEAR", "OK", "concat"]
