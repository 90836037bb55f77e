"""The ROS-free form of one ``gear_msgs/EncoderIntervals`` message, and its edge times."""
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray


def edge_times(intervals: ArrayLike, t0: float = 0.0) -> NDArray[np.float64]:
    """Edge times of consecutive intervals: ``t[0] = t0``, ``t[i+1] = t[i] + intervals[i]`` [s].

    The one place where intervals become edge times (paper eq. 19: an encoder reports the
    time between pulses, so the edges are their running sum). The sum runs in order from
    ``t0`` with one rounding per edge, so two callers that start from the same ``t0`` get
    bit-identical times.

    Args:
        intervals: Pulse intervals [s], in edge order.
        t0: Time of the first edge [s].

    Returns:
        float64 array of ``len(intervals) + 1`` edge times [s].
    """
    dt = intervals
    if not (type(dt) is np.ndarray and dt.dtype == np.float64 and dt.ndim == 1):
        dt = np.asarray(dt, dtype=np.float64).ravel()  # the fast path above is the common one
    t = np.empty(dt.size + 1)
    t[0] = t0
    t[1:] = dt
    return t.cumsum()


@dataclass(frozen=True)
class EncoderBatch:
    """A batch of consecutive pulse intervals of one shaft encoder (contract, EncoderIntervals).

    Attributes:
        encoder_id: ``"pinion"`` (input shaft) or ``"gear"`` (output shaft).
        pulses_per_rev: Encoder lines per shaft revolution.
        first_pulse_index: Index of the batch's first edge, counted from the source's start;
            edge ``k`` sits at shaft angle ``(k mod pulses_per_rev) * 2 pi / pulses_per_rev``.
        stamp_s: Rig time of edge ``first_pulse_index`` [s].
        intervals: ``intervals[i] = t(edge first+i+1) - t(edge first+i)`` [s], float64.
        frame_id: Encoder frame id carried in the header.
    """

    encoder_id: str
    pulses_per_rev: int
    first_pulse_index: int
    stamp_s: float
    intervals: np.ndarray
    frame_id: str = ''

    def edge_times(self) -> NDArray[np.float64]:
        """Rig times of the batch's ``len(intervals) + 1`` edges, from ``stamp_s`` [s]."""
        return edge_times(self.intervals, self.stamp_s)

    @property
    def end_pulse_index(self) -> int:
        """Index of the edge that closes the batch's last interval."""
        return self.first_pulse_index + len(self.intervals)
