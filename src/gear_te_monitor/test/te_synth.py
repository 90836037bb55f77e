"""Synthetic rig shared by the TE-speed tests (test_te*.py): edges with known TE speed.

Edge times are generated inline: edge k of an encoder is the time t_k at which its shaft
angle phi(t) reaches k * 2*pi/lines (Newton iterations on an analytic phi). Tolerances are
derived in each test from the alignment error bound of gear_te_monitor.te_core (interval
mean: h^2/24, linear interpolation: h^2/8, times max|d^3 phi/dt^3|) or from float64 rounding.
The data sets behind the ``clean`` and ``exact`` fixtures are computed once per session.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
import functools
import heapq
import math

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_te_monitor import te as TE

L = 3600
N1, N2 = 44, 59
RHO = N1 / N2
R_P = 63.9396e-3
R_G = R_P * N2 / N1  # exact base-radius ratio: rigid transmission gives R_p w_p = R_g w_g
OMEGA = 1000.0 * 2.0 * math.pi / 60.0
DTH = 2.0 * math.pi / L
EPS = np.finfo(float).eps
W_MESH = N1 * OMEGA

Phi = Callable[[np.ndarray], np.ndarray]


def edge_times(phi: Phi, dphi: Phi, k: np.ndarray, speed: float) -> np.ndarray:
    """Times t_k with phi(t_k) = k * DTH (Newton from the constant-speed guess)."""
    t = k * DTH / speed
    for _ in range(8):
        t = t - (phi(t) - k * DTH) / dphi(t)
    return t


@dataclass
class Synth:
    """Synthetic rig: edge indices and times of both encoders and the analytic speeds."""

    kp: np.ndarray
    tp: np.ndarray
    kg: np.ndarray
    tg: np.ndarray
    dphi_p: Phi
    dphi_g: Phi
    d3_g: float  # max |d^3 phi_g / dt^3| [rad/s^3]
    d3_p: float
    d2_g: float  # max |d^2 phi_g / dt^2| [rad/s^2]

    def te_at(self, t: np.ndarray) -> np.ndarray:
        """Analytic TE speed R_p dphi_p/dt - R_g dphi_g/dt at times t [m/s] (eq. 18)."""
        return R_P * self.dphi_p(t) - R_G * self.dphi_g(t)

    def pinion_midpoints(self) -> np.ndarray:
        return 0.5 * (self.tp[:-1] + self.tp[1:])


def make_synth(
    n_rev: int = 10,
    k_first: int = 1234,
    gear_mod: float = 0.0,
    pinion_mod: float = 0.0,
    ramp: bool = False,
) -> Synth:
    """Pinion edges k_first .. n_rev*L; gear edges covering them with 1 ms to spare.

    gear_mod: amplitude A [rad] of a mesh-frequency angle modulation of the gear.
    pinion_mod: amplitude B [rad] of a 2x mesh-frequency angle modulation of the pinion.
    ramp: pinion speed ramps linearly from 0.95 to 1.05 of nominal over 10 revolutions.
    """
    t_ramp = 20.0 * math.pi / OMEGA  # phi_p(t_ramp) = 10 revolutions
    acc = 0.1 * OMEGA / t_ramp if ramp else 0.0
    w0 = 0.95 * OMEGA if ramp else OMEGA
    wb = 2.0 * W_MESH

    def rigid(t: np.ndarray) -> np.ndarray:
        return w0 * t + 0.5 * acc * t * t

    def drigid(t: np.ndarray) -> np.ndarray:
        return w0 + acc * t

    def phi_p(t: np.ndarray) -> np.ndarray:
        return rigid(t) + pinion_mod * np.sin(wb * t + 0.4)

    def dphi_p(t: np.ndarray) -> np.ndarray:
        return drigid(t) + pinion_mod * wb * np.cos(wb * t + 0.4)

    def phi_g(t: np.ndarray) -> np.ndarray:
        return RHO * rigid(t) + gear_mod * np.sin(W_MESH * t + 0.3)

    def dphi_g(t: np.ndarray) -> np.ndarray:
        return RHO * drigid(t) + gear_mod * W_MESH * np.cos(W_MESH * t + 0.3)

    kp = np.arange(k_first, n_rev * L + 1, dtype=np.int64)
    tp = edge_times(phi_p, dphi_p, kp.astype(float), OMEGA)
    t_lo, t_hi = tp[0] - 1e-3, tp[-1] + 1e-3
    kg_lo = int(math.floor(phi_g(np.array([t_lo]))[0] / DTH)) + 1
    kg_hi = int(math.ceil(phi_g(np.array([t_hi]))[0] / DTH))
    kg = np.arange(max(kg_lo, 0), kg_hi + 1, dtype=np.int64)
    tg = edge_times(phi_g, dphi_g, kg.astype(float), RHO * OMEGA)
    return Synth(
        kp,
        tp,
        kg,
        tg,
        dphi_p,
        dphi_g,
        d3_g=gear_mod * W_MESH**3,
        d3_p=pinion_mod * wb**3,
        d2_g=RHO * acc + gear_mod * W_MESH**2,
    )


def mk(k0: int, stamp: float, intervals: np.ndarray) -> EncoderBatch:
    """A contract batch (gear_msgs_py.batch.EncoderBatch) of this rig's encoder lines."""
    return EncoderBatch("", L, int(k0), float(stamp), np.asarray(intervals, dtype=float))


def batches(k: np.ndarray, t: np.ndarray, size: int = 3600) -> list[EncoderBatch]:
    """Cut edges into EncoderIntervals-like batches of `size` intervals (stamp = first edge)."""
    out = []
    for s in range(0, k.size - 1, size):
        e = min(s + size, k.size - 1)
        out.append(mk(k[s], t[s], np.diff(t[s : e + 1])))
    return out


def arrival_order(
    pb: list[EncoderBatch], gb: list[EncoderBatch]
) -> list[tuple[str, EncoderBatch]]:
    """Interleave the two streams as they would arrive, each batch after its last edge.

    A merge: each stream keeps its own order (so a test can reorder one stream's batches).
    """

    def end(b: EncoderBatch) -> float:
        x = np.asarray(b.intervals)
        return b.stamp_s + float(np.sum(x[np.isfinite(x) & (x > 0)]))

    merged = heapq.merge(
        [(end(b), "pinion", b) for b in pb], [(end(b), "gear", b) for b in gb], key=lambda x: x[0]
    )
    return [(eid, b) for _, eid, b in merged]


def run_stream(
    feed: list[tuple[str, EncoderBatch]], **kwargs: float
) -> tuple[list[TE.TeRevolution], TE.TeCounters]:
    stream = TE.TeSpeedStream(R_P, R_G, L, L, **kwargs)
    out: list[TE.TeRevolution] = []
    for eid, b in feed:
        out.extend(stream.feed(eid, b.first_pulse_index, b.stamp_s, b.intervals, L))
    out.extend(stream.finish())
    return out, stream.counters


def as_arrays(revs: list[TE.TeRevolution]) -> tuple[np.ndarray, np.ndarray]:
    return np.array([r.revolution for r in revs]), np.array([r.te_speed for r in revs])


def rounding_bound(s: Synth) -> float:
    """TE error from float64 rounding of synthetic edge times (2 ulp each, Newton-limited).

    Intervals are differences of times up to t_max: relative error <= 4 ulp(t_max)/h; both
    speeds are ~R_p*omega_max, so |dTE| <= R_p omega_max 4 ulp(t_max) (1/h_p + 1/h_g).
    """
    t_max = max(abs(s.tp[-1]), abs(s.tg[-1]))
    ulp = math.ulp(t_max)
    h_p, h_g = np.diff(s.tp).min(), np.diff(s.tg).min()
    w_max = np.max(s.dphi_p(s.tp))
    return float(R_P * w_max * 4.0 * ulp * (1.0 / h_p + 1.0 / h_g))


def alignment_bound(s: Synth) -> float:
    """Bound of the eq.-20 alignment error (module docstring), plus rounding.

    Gear: interval mean h_g^2/24 + linear interpolation h_g^2/8 = h_g^2/6 times
    max|phi_g'''|; pinion: interval mean h_p^2/24 times max|phi_p'''|. Neglected terms are
    O((omega_mesh h)^2) ~ 1 % relative, allowed for by the factor 1.02.
    """
    h_g = np.diff(s.tg).max()
    h_p = np.diff(s.tp).max()
    interp = R_G * s.d3_g * h_g**2 / 6.0 + R_P * s.d3_p * h_p**2 / 24.0
    return 1.02 * interp + rounding_bound(s)


def by_rev(revs: list[TE.TeRevolution]) -> dict[int, np.ndarray]:
    return {r.revolution: r.te_speed for r in revs}


def reanchor_bound(s: Synth) -> float:
    """After a gap, edge times come from the stamp instead of the interval cumsum.

    The two differ by the cumsum rounding, at most n_edges * ulp(t_max); a time shift dt
    changes TE by at most R_g max|phi_g''| dt (the pinion speeds use the same intervals).
    """
    n = s.kp.size + s.kg.size
    return R_G * s.d2_g * n * math.ulp(float(s.tp[-1])) + rounding_bound(s)


@functools.cache
def clean_data() -> tuple[Synth, list, list, dict[int, np.ndarray]]:
    """12 revolutions (11 complete), their batches and clean streamed TE speed (computed once)."""
    s = make_synth(n_rev=12, gear_mod=2.5e-5, pinion_mod=4e-6)
    pb, gb = batches(s.kp, s.tp), batches(s.kg, s.tg)
    revs, c = run_stream(arrival_order(pb, gb))
    assert c.revolutions_dropped == 0 and c.revolutions_partial == 1
    return s, pb, gb, {r.revolution: r.te_speed for r in revs}


Q = 2.0**-40  # time quantum [s] (0.9 ps): a counter clock of 2^40 Hz


def quantised(s: Synth) -> Synth:
    """The rig with edge times rounded to multiples of Q.

    Then every time the module forms is exact in float64 (multiples of Q/2 below 2 s need
    42 bits): interval sums equal the stamps, so re-anchoring after a gap gives the very
    edge times of the contiguous stream, and the finite samples of a lossy run can be
    compared bit for bit with the clean run.
    """
    return replace(s, tp=np.round(s.tp / Q) * Q, tg=np.round(s.tg / Q) * Q)


def lossy_batches(
    k: np.ndarray, t: np.ndarray, lost: np.ndarray, size: int = 3600
) -> list[EncoderBatch]:
    """Batches of ``size`` intervals without the intervals where ``lost`` is True.

    Like gear_io.bag_writer.drop_pulses: a batch with lost intervals becomes pieces that
    keep their true first_pulse_index and stamp (a gap in the index = lost pulses).
    """
    dt = np.diff(t)
    out = []
    for s0 in range(0, dt.size, size):
        keep = np.flatnonzero(~lost[s0 : s0 + size]) + s0
        if keep.size:
            for run in np.split(keep, np.flatnonzero(np.diff(keep) > 1) + 1):
                out.append(mk(k[run[0]], t[run[0]], dt[run]))
    return out


def expected_missing(s: Synth, lost_p: np.ndarray, lost_g: np.ndarray, rev: int) -> np.ndarray:
    """Samples of revolution ``rev`` that must be NaN (bool mask of L).

    Those whose own pinion interval was lost, or whose gear interpolation bracket
    [tau_j, tau_j+1) (clean knots) has a lost end knot j or j+1, i.e. lost gear pulses
    between the surviving knots around the sample.
    """
    ip = rev * L - s.kp[0] + np.arange(L)
    tau = 0.5 * (s.tg[:-1] + s.tg[1:])
    j = np.searchsorted(tau, 0.5 * (s.tp[ip] + s.tp[ip + 1]), side="right") - 1
    return lost_p[ip] | lost_g[j] | lost_g[j + 1]


@functools.cache
def exact_data() -> tuple[Synth, dict[int, np.ndarray], TE.TeResult]:
    """20 revolutions (19 complete) on the exact time grid, and their clean TE speed (once)."""
    s = quantised(make_synth(n_rev=20, gear_mod=2.5e-5, pinion_mod=4e-6))
    res = TE.te_speed_revolutions(batches(s.kp, s.tp), batches(s.kg, s.tg), R_P, R_G)
    assert res.revolution.tolist() == list(range(1, 20)) and not np.isnan(res.te_speed).any()
    return s, dict(zip(res.revolution.tolist(), res.te_speed, strict=True)), res


def random_loss(s: Synth, p: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.random(s.kp.size - 1) < p, rng.random(s.kg.size - 1) < p


def lose_in_revolution(s: Synth, rev: int, n: int) -> np.ndarray:
    """Pinion loss mask with n isolated intervals lost, spread over revolution rev."""
    lost = np.zeros(s.kp.size - 1, dtype=bool)
    lost[rev * L - s.kp[0] + np.linspace(10, L - 10, n).astype(int)] = True
    return lost


def edge_time_interp_bound() -> float:
    """Error of edge times interpolated linearly across a pinion gap, on this rig [s].

    phi_p = Omega t + B sin(w_b t + c) gives t(phi) = phi / Omega + g(phi) with
    |g| <= B / Omega (B = 4e-6 rad). The linear part is interpolated exactly, so the error is
    at most 2 B / Omega, plus Q for the quantised end points and the reference.
    """
    return 2.0 * 4e-6 / OMEGA + Q


def stream_arrays(feed: list[tuple[str, EncoderBatch]]) -> tuple:
    """The streaming path's revolutions as TeResult fields."""
    revs, c = run_stream(feed)
    return (
        np.array([r.te_speed for r in revs]),
        np.array([r.revolution for r in revs]),
        np.array([r.start_time_s for r in revs]),
        np.array([r.mean_speed_rad_s for r in revs]),
        c,
        np.array([r.n_missing for r in revs]),
    )
