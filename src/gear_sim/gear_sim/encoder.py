"""Synthetic shaft encoders and interval counter (model.md section 5, paper eqs 19-20).

Edge times
----------
Line k of an encoder with L lines sits at shaft angle k * Delta_theta + eps_k,
Delta_theta = 2 pi / L (eq 19), eps_k an optional fixed graduation error (per line,
seeded). The replayed shaft angle is phi(t) = Omega t + dev(t), with the periodic
deviation dev(t) of a noise-free steady state (:meth:`gear_sim.dynamics.Response.
encoder_angles`; mesh mode phi_p = theta_p + y_p/R_p, phi_g = theta_g + (y_g + e)/R_g).
Edge times solve phi(t_k) = k Delta_theta + eps_k; dev is interpolated by a periodic cubic
Hermite interpolant from (dev, dev') on the model grid and the equation is solved by three
vectorised Newton iterations (:func:`solve_edge_times`).

The steady state repeats every pinion revolution T, so the pinion's L edges of one
revolution are tiled with the offset T. The gear advances N1/N2 of a revolution per
pinion revolution (2684.75 of 3600 lines on the Table 1 rig), so its edges do not align
with pinion revolutions: pinion revolution r holds gear edges
k in [ceil(r L N1/N2), ceil((r+1) L N1/N2)), whose local targets
k Delta_theta - r 2 pi N1/N2 repeat only after P = N2/gcd(N1, N2) pinion revolutions
(59 here, = 44 gear revolutions). :class:`EdgeTables` solves the edges of all P
revolutions once (158 400 gear edges) and replays them, exactly.

Counter model
-------------
One free-running counter clock of frequency f_c (1 + delta_ppm 1e-6) with a random phase
phi ~ U(0, 1/f_c) time-stamps both encoders (a shared time base, as on one counter board).
Each edge gets Gaussian jitter n_k ~ N(0, sigma_j^2), fresh every revolution. Counts are
c_k = floor((t_k + phi + n_k) f_c (1 + delta_ppm)) and the emitted intervals are
N_i = c_{k+1} - c_k (uint32); the receiver converts with Delta_t = N / f_c, i.e. it does not
know the clock offset. ``clock_hz=None`` gives ideal timing (no quantisation).

Speed fluctuation (optional)
----------------------------
A slow speed factor s(t) = 1 + a sin(2 pi t / T_d) (e.g. a = 0.02, T_d = 10 s) is applied
by quasi-static time warping: the model time u (in which the constant-speed steady state
is replayed) and rig time t are related by du/dt = s(t). The angle-domain response is
therefore the one at the nominal speed; how the dynamics change with speed is ignored.
This is fine for the broad "paper" preset (zeta = 1) but misses the resonance crossing of
the 745 Hz mode by the 733 Hz mesh frequency in the zeta = 0.07 kinematic preset.

Operating-point changes (crack depth, speed) act at a revolution boundary: the stream
discards every revolution it synthesised ahead of the last emitted edge and continues from
the next revolution with the new steady state (no transient is modelled at the switch).
Per operating point the steady state and edge tables are computed once and cached; each
revolution after that is replay plus fresh noise, never re-integration.

Stamps: ``stamp_s`` is the counter time of edge ``first_pulse_index`` relative to the first
edge the source emitted (either encoder), so stamps and interval sums agree exactly and
both encoders share one time base.

SI units: s, rad, Hz.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.batch import EncoderBatch
from gear_sim.dynamics import EncoderAngles, Response, steady_state

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.stiffness import CrackSpec

__all__ = [
    "ENCODER_IDS",
    "CounterSettings",
    "EdgeTables",
    "EncoderStream",
    "SpeedDrift",
    "solve_edge_times",
]

TWO_PI = 2.0 * math.pi
ENCODER_IDS = ("pinion", "gear")

#: Steady-state model for an operating point: (rig, crack) -> one-revolution Response.
ResponseFunction = Callable[["Rig", "CrackSpec | None"], Response]


@dataclass(frozen=True)
class CounterSettings:
    """Interval counter and encoder imperfections (model.md section 5).

    Attributes:
        clock_hz: Nominal timer clock f_c [Hz]; None for ideal (unquantised) timing.
        clock_ppm: Actual clock offset delta_ppm [ppm], unknown to the receiver.
        jitter_s: rms Gaussian edge jitter sigma_j [s], fresh at every edge.
        graduation_error: rms of the fixed per-line angle error eps_k [rad] (0 = none).
    """

    clock_hz: float | None = 80.0e6
    clock_ppm: float = 37.0
    jitter_s: float = 1.0e-9
    graduation_error: float = 0.0

    @classmethod
    def from_rig(cls, rig: Rig) -> CounterSettings:
        """The counter of ``rig.encoder``."""
        enc = rig.encoder
        return cls(clock_hz=enc.clock_hz, clock_ppm=enc.clock_ppm, jitter_s=enc.jitter_s,
                   graduation_error=enc.graduation_error)

    @classmethod
    def ideal(cls) -> CounterSettings:
        """Noise-free encoders: exact edge times, no quantisation, jitter or errors."""
        return cls(clock_hz=None, clock_ppm=0.0, jitter_s=0.0, graduation_error=0.0)


@dataclass(frozen=True)
class SpeedDrift:
    """Slow speed fluctuation s(t) = 1 + amplitude sin(2 pi t / period_s), by time warping.

    Attributes:
        amplitude: Relative speed amplitude a [-], |a| < 0.5 (e.g. 0.02 for +-2 %).
        period_s: Fluctuation period T_d [s].
    """

    amplitude: float
    period_s: float

    def __post_init__(self) -> None:
        """Validate the parameters."""
        if not abs(self.amplitude) < 0.5 or not self.period_s > 0.0:
            raise ValueError("SpeedDrift needs |amplitude| < 0.5 and period_s > 0")

    def model_time(self, t: np.ndarray) -> np.ndarray:
        """u(t) = t + a T_d/(2 pi) (1 - cos(2 pi t/T_d)): du/dt = s(t) [s]."""
        wd = TWO_PI / self.period_s
        return t + self.amplitude / wd * (1.0 - np.cos(wd * t))

    def rig_time(self, u_start: float, t_start_guess: float, tau: np.ndarray,
                 iterations: int = 4) -> tuple[float, np.ndarray]:
        """Invert u(t) around one revolution, keeping local precision.

        Args:
            u_start: Model time of the revolution start [s].
            t_start_guess: Initial guess of its rig time [s].
            tau: Model-time offsets within the revolution [s].
            iterations: Newton iterations.

        Returns:
            (t_start, x): rig time of the revolution start and rig-time offsets of ``tau``.
        """
        a, wd = self.amplitude, TWO_PI / self.period_s
        t0 = float(t_start_guess)
        for _ in range(8):
            t0 -= (float(self.model_time(np.array(t0))) - u_start) / (1.0 + a * math.sin(wd * t0))
        resid = u_start - float(self.model_time(np.array(t0)))
        c, s = math.cos(wd * t0), math.sin(wd * t0)
        target = np.asarray(tau, dtype=float) + resid
        # Second-order start: u'' = a wd cos(wd t0) locally.
        s0 = 1.0 + a * s
        x = target / s0
        x -= 0.5 * a * wd * c * x * x / s0
        scale = float(np.max(np.abs(target))) if target.size else 0.0
        for _ in range(iterations):
            cx, sx = np.cos(wd * x), np.sin(wd * x)
            g = x + a / wd * (c * (1.0 - cx) + s * sx) - target
            step = g / (1.0 + a * (c * sx + s * cx))
            x -= step
            if float(np.max(np.abs(step))) <= 1e-16 * scale:
                break
        return t0, x


# --------------------------------------------------------------------------------------
# Edge times
# --------------------------------------------------------------------------------------


def solve_edge_times(
    t: np.ndarray, dev: np.ndarray, rate: np.ndarray, omega: float, period: float,
    targets: np.ndarray, iterations: int = 3,
) -> np.ndarray:
    """Times tau with omega tau + dev(tau) = target, dev periodic (model.md section 5).

    dev is the periodic cubic Hermite interpolant of the samples (dev_i, rate_i) on the
    uniform grid t_i = i period/n; Newton iterations start from (target - mean dev)/omega.

    Args:
        t: Uniform sample times i * period / n [s] (only the spacing is used).
        dev: Angle deviation samples [rad].
        rate: Their time derivatives [rad/s].
        omega: Nominal angular speed [rad/s], > 0.
        period: Period of dev [s].
        targets: Angles to reach [rad].
        iterations: Newton iterations (3 reach rounding level).

    Returns:
        Times [s], same shape as ``targets``.
    """
    n = dev.shape[0]
    step = period / n
    if t.shape[0] != n or abs(t[1] - t[0] - step) > 1e-9 * step:
        raise ValueError("samples must lie on the uniform grid i * period / n")
    tau = (np.asarray(targets, dtype=float) - float(np.mean(dev))) / omega
    d_diff = None
    for _ in range(iterations):
        u = tau / step
        i = np.floor(u)
        s = u - i
        i0 = i.astype(np.int64) % n
        i1 = (i0 + 1) % n
        d0, d1 = dev[i0], dev[i1]
        r0, r1 = rate[i0] * step, rate[i1] * step
        s2 = s * s
        s3 = s2 * s
        d_diff = d0 - d1
        val = d0 + (2 * s3 - 3 * s2) * d_diff + (s3 - 2 * s2 + s) * r0 + (s3 - s2) * r1
        der = ((6 * s2 - 6 * s) * d_diff + (3 * s2 - 4 * s + 1) * r0 + (3 * s2 - 2 * s) * r1)
        tau = tau - (omega * tau + val - targets) / (omega + der / step)
    return tau


@dataclass(frozen=True)
class EdgeTables:
    """Noise-free edge times of one steady state, exact over any number of revolutions.

    Attributes:
        period: Pinion revolution period T [s].
        lines: Encoder lines L (both encoders).
        n1: Pinion teeth N1.
        n2: Gear teeth N2.
        pinion: Local times of pinion edges j = 0..L-1 within a revolution [s].
        gear: Local times of the gear edges of the P-revolution super-period [s],
            concatenated by revolution.
        gear_offsets: Start of revolution r' (0..P) in ``gear``.
    """

    period: float
    lines: int
    n1: int
    n2: int
    pinion: np.ndarray
    gear: np.ndarray
    gear_offsets: np.ndarray

    @property
    def super_period(self) -> int:
        """P = N2/gcd(N1, N2): revolutions after which the gear edge pattern repeats."""
        return self.n2 // math.gcd(self.n1, self.n2)

    def gear_first_edge(self, rev: int) -> int:
        """First gear edge of pinion revolution ``rev``: ceil(rev L N1 / N2)."""
        return -((-rev * self.lines * self.n1) // self.n2)

    def gear_local(self, rev: int) -> np.ndarray:
        """Local times of the gear edges of pinion revolution ``rev`` [s]."""
        rp = rev % self.super_period
        return self.gear[self.gear_offsets[rp]:self.gear_offsets[rp + 1]]

    @classmethod
    def build(
        cls, angles: EncoderAngles, lines: int, n1: int, n2: int,
        graduation_p: np.ndarray | None = None, graduation_g: np.ndarray | None = None,
    ) -> EdgeTables:
        """Solve the edge times of a periodic response.

        Args:
            angles: One revolution of encoder angles (steady state).
            lines: Encoder lines L.
            n1: Pinion teeth.
            n2: Gear teeth.
            graduation_p: Fixed pinion line errors eps_k [rad], shape (L,), or None.
            graduation_g: Fixed gear line errors [rad], shape (L,), or None.
        """
        dtheta = TWO_PI / lines
        g = math.gcd(n1, n2)
        a, c = n1 // g, n2 // g
        targets_p = np.arange(lines) * dtheta
        if graduation_p is not None:
            targets_p = targets_p + graduation_p
        tau_p = solve_edge_times(angles.t, angles.dev_p, angles.rate_dev_p, angles.omega_p,
                                 angles.period, targets_p)
        # Super-period of c pinion revolutions holds lines * a gear edges.
        revs = np.arange(c + 1)
        firsts = -((-revs * lines * a) // c)
        k = np.arange(lines * a)
        rev_of_k = (k * c) // (lines * a)
        # target = k dtheta - r' 2 pi a/c = (k c - r' L a) 2 pi / (L c)
        targets_g = (k * c - rev_of_k * lines * a) * (TWO_PI / (lines * c))
        if graduation_g is not None:
            targets_g = targets_g + graduation_g[k % lines]
        tau_g = solve_edge_times(angles.t, angles.dev_g, angles.rate_dev_g, angles.omega_g,
                                 angles.period, targets_g)
        return cls(period=angles.period, lines=lines, n1=n1, n2=n2, pinion=tau_p,
                   gear=tau_g, gear_offsets=firsts.astype(np.int64))

    def edge_times(self, revolutions: int) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free edge times [s] of both encoders over ``revolutions`` revolutions.

        Pinion edges 0..L R - 1 and the gear edges of pinion revolutions 0..R-1 (edge 0
        first), in model time from the start of revolution 0.
        """
        t_p = (np.arange(revolutions)[:, None] * self.period + self.pinion[None, :]).ravel()
        t_g = np.concatenate([r * self.period + self.gear_local(r) for r in range(revolutions)])
        return t_p, t_g


# --------------------------------------------------------------------------------------
# Stream
# --------------------------------------------------------------------------------------


class _Buffer:
    """Measured edge values (counts or times) of one encoder from edge index ``first``."""

    def __init__(self, dtype: type) -> None:
        self.values = np.empty(0, dtype=dtype)
        self.first = 0
        self.next_k = 0          # start edge of the next interval to emit

    @property
    def end(self) -> int:
        return self.first + self.values.shape[0]

    def append(self, first: int, values: np.ndarray) -> None:
        if first != self.end:
            raise RuntimeError("edge buffer out of sequence")
        keep = self.values[self.next_k - self.first:]
        self.values = np.concatenate([keep, values])
        self.first = self.next_k

    def truncate(self, end: int) -> None:
        self.values = self.values[:max(end - self.first, 0)]


class EncoderStream:
    """Endless (or R-revolution) stream of EncoderBatch for both encoders, in time order.

    Each operating point (crack, speed) is solved once (:func:`gear_sim.dynamics.
    steady_state` and :class:`EdgeTables`) and cached; every revolution then replays the
    noise-free edge times with fresh jitter and counts them (module docstring). Batches are
    emitted in the order their last edge occurs; the last batch of a finite stream may be
    shorter than ``batch_size``.

    Example::

        stream = EncoderStream(load_rig(), batch_size=360, seed=1)
        for batch in stream:            # forever
            publish(batch)
            if new_depth: stream.set_operating_point(crack=CrackSpec(15, 0.8))
    """

    def __init__(
        self,
        rig: Rig,
        crack: CrackSpec | None = None,
        *,
        batch_size: int = 360,
        revolutions: int | None = None,
        seed: int | None = 0,
        counter: CounterSettings | None = None,
        te_mode: str | None = None,
        speed_rpm: float | None = None,
        drift: SpeedDrift | None = None,
        response_fn: ResponseFunction | None = None,
        store_every: int = 2,
    ) -> None:
        """Create the stream.

        Args:
            rig: Rig description (model, counter defaults, encoder lines).
            crack: Initial pinion crack (None = healthy).
            batch_size: Intervals per batch (> 0).
            revolutions: Pinion revolutions to emit, None for an endless stream.
            seed: Seed of the numpy Generator (clock phase, jitter, graduation errors).
            counter: Counter settings; default from ``rig.encoder``.
            te_mode: Angle replay mode ``"mesh"``/``"kinematic"``; default the rig's te_mode.
            speed_rpm: Initial pinion speed; default the rig's.
            drift: Optional slow speed fluctuation (time warping).
            response_fn: (rig, crack) -> steady-state Response; default
                ``steady_state(rig, crack, store_every=store_every)``.
            store_every: Model samples used for the Hermite interpolant (2: 0.1 deg grid).
        """
        if batch_size < 1:
            raise ValueError("batch_size must be >= 1")
        if revolutions is not None and revolutions < 1:
            raise ValueError("revolutions must be >= 1 or None")
        self.rig = rig
        self.batch_size = int(batch_size)
        self.revolutions = revolutions
        self.counter = counter if counter is not None else CounterSettings.from_rig(rig)
        self.te_mode = te_mode or rig.model.te_mode
        self.drift = drift
        self.lines = rig.encoder.lines
        self._response_fn = response_fn or (
            lambda r, c: steady_state(r, c, store_every=store_every))
        seq = np.random.SeedSequence(seed)
        s_phase, s_grad, s_noise = seq.spawn(3)
        self._rng = np.random.default_rng(s_noise)
        sigma = self.counter.graduation_error
        grad = np.random.default_rng(s_grad).standard_normal((2, self.lines)) * sigma
        self._grad = (grad[0], grad[1]) if sigma > 0 else (None, None)
        fc = self.counter.clock_hz
        self._quantised = fc is not None
        self._f_true = fc * (1.0 + 1e-6 * self.counter.clock_ppm) if fc else 0.0
        self._phase = float(np.random.default_rng(s_phase).uniform(0.0, 1.0 / fc)) if fc else 0.0
        self._cache: dict = {}
        self._crack = crack
        self._speed = float(speed_rpm if speed_rpm is not None else rig.operation.pinion_speed_rpm)
        dtype = np.int64 if self._quantised else np.float64
        self._buf = {"pinion": _Buffer(dtype), "gear": _Buffer(dtype)}
        # Revolution bookkeeping: next revolution to synthesise, its model/rig start times.
        self._next_rev = 0
        self._rev_start: dict[int, tuple[float, float, tuple]] = {0: (0.0, 0.0, ())}
        self._config_of_rev: dict[int, tuple] = {}
        self._ref: int | float | None = None
        self._current_key = self._key()
        self._tables(self._current_key)   # solve the first operating point eagerly

    # ---- operating points --------------------------------------------------------------

    def _key(self) -> tuple:
        return (repr(self._crack), self._speed)

    def _tables(self, key: tuple) -> EdgeTables:
        if key not in self._cache:
            rig = self.rig
            if self._speed != rig.operation.pinion_speed_rpm:
                rig = rig.with_values({"operation.pinion_speed_rpm": self._speed})
            resp = self._response_fn(rig, self._crack)
            angles = resp.encoder_angles(self.te_mode)
            p = resp.params
            self._cache[key] = EdgeTables.build(angles, self.lines, p.n1, p.n2, *self._grad)
            while len(self._cache) > 8:
                self._cache.pop(next(iter(self._cache)))
        return self._cache[key]

    @property
    def steady_state_cache_size(self) -> int:
        """Number of cached operating points."""
        return len(self._cache)

    def set_operating_point(self, crack: CrackSpec | None | str = "keep",
                            speed_rpm: float | None = None) -> int:
        """Change crack and/or speed from the next revolution boundary on.

        Revolutions synthesised ahead of the last emitted edge are discarded and
        re-synthesised with the new operating point (its steady state is computed now).

        Args:
            crack: New crack (None = healthy); the string ``"keep"`` leaves it unchanged.
            speed_rpm: New pinion speed [rpm]; None leaves it unchanged.

        Returns:
            The first pinion revolution that uses the new operating point.
        """
        if not (isinstance(crack, str) and crack == "keep"):
            self._crack = crack
        if speed_rpm is not None:
            if not speed_rpm > 0:
                raise ValueError("speed_rpm must be > 0")
            self._speed = float(speed_rpm)
        key = self._key()
        self._tables(key)
        last = [self._rev_of_edge(name, b.next_k) for name, b in self._buf.items()
                if b.next_k > 0]
        first_new = max(last) + 1 if last else 0
        first_new = min(first_new, self._next_rev)
        if first_new < self._next_rev:
            self._rollback(first_new)
        self._current_key = key
        return first_new

    def _rev_of_edge(self, name: str, k: int) -> int:
        if name == "pinion":
            return k // self.lines
        g = math.gcd(self.rig.pinion.teeth, self.rig.gear.teeth)
        a, c = self.rig.pinion.teeth // g, self.rig.gear.teeth // g
        return (k * c) // (self.lines * a)

    def _first_edge(self, name: str, rev: int) -> int:
        if name == "pinion":
            return rev * self.lines
        n1, n2 = self.rig.pinion.teeth, self.rig.gear.teeth
        return -((-rev * self.lines * n1) // n2)

    def _rollback(self, rev: int) -> None:
        for name, buf in self._buf.items():
            buf.truncate(self._first_edge(name, rev))
        self._next_rev = rev
        for r in [r for r in self._rev_start if r > rev]:
            del self._rev_start[r]
        if rev == 0:
            self._ref = None

    # ---- synthesis -------------------------------------------------------------------

    def _measure(self, t_start: float, local: np.ndarray) -> np.ndarray:
        """Counts (or ideal times) of edges at rig time t_start + local."""
        sj = self.counter.jitter_s
        if sj > 0:
            local = local + self._rng.standard_normal(local.shape[0]) * sj
        if not self._quantised:
            return t_start + local
        x0 = (t_start + self._phase) * self._f_true
        base = math.floor(x0)
        return base + np.floor((x0 - base) + local * self._f_true).astype(np.int64)

    def _synthesise(self) -> None:
        """Synthesise revolution ``self._next_rev`` for both encoders."""
        rev = self._next_rev
        u0, t0_guess, _ = self._rev_start[rev]
        tables = self._tables(self._current_key)
        local = {"pinion": tables.pinion, "gear": tables.gear_local(rev)}
        out = {}
        t_start = t0_guess
        if self.drift is not None:
            both = np.concatenate([local["pinion"], local["gear"]])
            t_start, x = self.drift.rig_time(u0, t0_guess, both)
            n_p = local["pinion"].shape[0]
            local = {"pinion": x[:n_p], "gear": x[n_p:]}
        for name in ENCODER_IDS:
            out[name] = self._measure(t_start, local[name])
            self._buf[name].append(self._first_edge(name, rev), out[name])
        if self._ref is None:
            self._ref = min(out["pinion"][0], out["gear"][0])
        u1 = u0 + tables.period
        t1_guess = t_start + tables.period
        self._rev_start[rev + 1] = (u1, t1_guess, self._current_key)
        oldest = min(self._rev_of_edge(nm, b.next_k) for nm, b in self._buf.items())
        for r in [r for r in self._rev_start if r < oldest]:
            del self._rev_start[r]
        self._next_rev = rev + 1

    # ---- emission --------------------------------------------------------------------

    def _limit(self, name: str) -> int | None:
        """One past the last interval start edge of a finite stream."""
        if self.revolutions is None:
            return None
        return self._first_edge(name, self.revolutions)

    def _seconds(self, value: float | int) -> float:
        if self._quantised:
            return (value - self._ref) / self.counter.clock_hz
        return float(value - self._ref)

    def _candidate(self, name: str) -> int:
        """Size of the next batch of encoder ``name`` (0 when finished)."""
        buf = self._buf[name]
        limit = self._limit(name)
        n = self.batch_size
        if limit is not None:
            n = min(n, limit - buf.next_k)
        return max(n, 0)

    def __iter__(self) -> Iterator[EncoderBatch]:
        """The stream itself is the iterator."""
        return self

    def __next__(self) -> EncoderBatch:
        """The next batch in time order (by the time of its last edge)."""
        sizes = {name: self._candidate(name) for name in ENCODER_IDS}
        active = [name for name in ENCODER_IDS if sizes[name] > 0]
        if not active:
            raise StopIteration
        for name in active:
            buf = self._buf[name]
            while buf.end <= buf.next_k + sizes[name]:
                self._synthesise()
        ends = {name: self._buf[name].values[self._buf[name].next_k + sizes[name]
                                             - self._buf[name].first] for name in active}
        name = min(active, key=lambda nm: (ends[nm], nm != "pinion"))
        buf = self._buf[name]
        n = sizes[name]
        i0 = buf.next_k - buf.first
        seg = buf.values[i0:i0 + n + 1]
        if self._quantised:
            counts = np.diff(seg).astype(np.uint32)
            intervals = counts / self.counter.clock_hz
        else:
            intervals = np.diff(seg)
        batch = EncoderBatch(encoder_id=name, pulses_per_rev=self.lines,
                              first_pulse_index=buf.next_k, stamp_s=self._seconds(seg[0]),
                              intervals=intervals)
        buf.next_k += n
        return batch

    def take(self, count: int) -> list[EncoderBatch]:
        """The next ``count`` batches (fewer if a finite stream ends)."""
        out = []
        for _ in range(count):
            try:
                out.append(next(self))
            except StopIteration:
                break
        return out

    def collect(self) -> dict[str, np.ndarray]:
        """All remaining intervals of a finite stream, concatenated per encoder [s]."""
        if self.revolutions is None:
            raise ValueError("collect() needs a finite stream (revolutions=R)")
        parts: dict[str, list[np.ndarray]] = {"pinion": [], "gear": []}
        for batch in self:
            parts[batch.encoder_id].append(batch.intervals)
        return {k: np.concatenate(v) if v else np.empty(0) for k, v in parts.items()}
