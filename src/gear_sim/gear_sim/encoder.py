"""Synthetic shaft encoders and interval counter (model.md section 5, paper eqs 19-20).

The noise-free edge times of a steady state (eq 19: line k at k Delta_theta + eps_k,
solved on the periodic shaft angle and replayed exactly over the gear's super-period) come
from :mod:`gear_sim.edges`; this module counts them with a real counter and streams them
as batches. ``EdgeTables`` and ``solve_edge_times`` are re-exported here.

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
from gear_sim.dynamics import steady_state
from gear_sim.edges import EdgeTables, solve_edge_times
from gear_sim.response import Response

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.crack_growth import CrackGrowth
    from gear_sim.stiffness import CrackSpec

__all__ = [
    "ENCODER_IDS",
    "CounterSettings",
    "EdgeTables",
    "EncoderStream",
    "Recording",
    "SpeedDrift",
    "counter_counts",
    "graduation_errors",
    "record",
    "response_tables",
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
        graduation_seed: Which pair of encoders: the line errors are drawn from this seed,
            not from the run's noise seed, so every recording made with the same encoders
            (a healthy calibration run and a later one) carries the same pattern.
    """

    clock_hz: float | None = 80.0e6
    clock_ppm: float = 37.0
    jitter_s: float = 1.0e-9
    graduation_error: float = 0.0
    graduation_seed: int = 0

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
# Counter, noise and edge tables (shared by the stream and by whole recordings)
# --------------------------------------------------------------------------------------


def counter_counts(x: np.ndarray, t_start: np.ndarray | float, phase: float,
                   f_true: float) -> np.ndarray:
    """Counts c_k = floor((t_start + x_k + phi) f_c (1 + delta_ppm)) of the module docstring.

    Evaluated as base + floor((x0 - base) + x_k f), x0 = (t_start + phi) f, base = floor(x0),
    so that a count late in a long recording keeps the precision of a local time: x holds
    the edges' times within their revolution plus their jitter, t_start the revolution's
    rig time. The same IEEE operations whatever the shape, so a revolution counted alone or
    with others gives the same counts.

    Args:
        x: Local edge times plus jitter [s]; overwritten (it is the work buffer).
        t_start: Rig time of each edge's revolution start [s], broadcastable to ``x``.
        phase: Counter phase phi [s].
        f_true: Actual counter frequency f_c (1 + delta_ppm 1e-6) [Hz].

    Returns:
        int64 counts, shape of ``x``.
    """
    x0 = (np.asarray(t_start, dtype=np.float64) + phase) * f_true
    base = np.floor(x0)
    x *= f_true
    x += x0 - base
    np.floor(x, out=x)
    counts = x.astype(np.int64)
    counts += base.astype(np.int64)
    return counts


def noise_source(seed: int | None, counter: CounterSettings) -> tuple[np.random.Generator, float]:
    """The jitter Generator and the counter phase phi [s] of noise seed ``seed``.

    The seed's SeedSequence spawns three children: the first draws phi ~ U(0, 1/f_c), the
    third the jitter (one standard normal per edge, revolution by revolution, pinion edges
    before gear edges); the second is unused.
    """
    s_phase, _, s_noise = np.random.SeedSequence(seed).spawn(3)
    fc = counter.clock_hz
    phase = float(np.random.default_rng(s_phase).uniform(0.0, 1.0 / fc)) if fc else 0.0
    return np.random.default_rng(s_noise), phase


def graduation_errors(counter: CounterSettings, lines: int
                      ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """The fixed line errors eps_k [rad] of the pinion and gear encoders (None without).

    Drawn from ``counter.graduation_seed``, not from a run's noise seed (the encoders' own).
    """
    sigma = counter.graduation_error
    if not sigma > 0:
        return None, None
    s_grad = np.random.SeedSequence([int(counter.graduation_seed), 0x67726164])
    grad = np.random.default_rng(s_grad).standard_normal((2, lines)) * sigma
    return grad[0], grad[1]


def response_tables(response: Response, te_mode: str, lines: int,
                    counter: CounterSettings) -> EdgeTables:
    """Noise-free edge tables of a steady state, with the counter's graduation errors."""
    p = response.params
    return EdgeTables.build(response.encoder_angles(te_mode), lines, p.n1, p.n2,
                            *graduation_errors(counter, lines))


@dataclass(frozen=True)
class Recording:
    """A finite recording of both encoders as whole interval arrays (:func:`record`).

    What a finite :class:`EncoderStream` emits, each encoder's batches joined end to end.

    Attributes:
        pinion_intervals: Consecutive pinion intervals [s] (counts / f_c).
        gear_intervals: Consecutive gear intervals [s].
        pinion_first_index: Pulse index of the first pinion edge.
        gear_first_index: Pulse index of the first gear edge.
        pinion_stamp_s: Time of the first pinion edge from the first edge emitted [s].
        gear_stamp_s: Time of the first gear edge, on the same base [s].
    """

    pinion_intervals: np.ndarray
    gear_intervals: np.ndarray
    pinion_first_index: int
    gear_first_index: int
    pinion_stamp_s: float
    gear_stamp_s: float


def record(tables: EdgeTables, revolutions: int, seed: int | None,
           counter: CounterSettings, first_revolution: int = 0) -> Recording:
    """The whole of a finite stream at one operating point, computed revolution-vectorised.

    Bit-identical to joining the batches of ``EncoderStream(rig, crack, revolutions=
    revolutions, seed=seed, counter=counter, first_revolution=first_revolution)`` whose
    steady state gave ``tables`` (:func:`response_tables`): the same noise draws in the same
    order (:func:`noise_source`), the same revolution start times (summed revolution by
    revolution), the same counts (:func:`counter_counts`) and stamps. Only the pinion's and
    the gear's first edge of the revolution after the window are counted (they close the
    last intervals), where the stream synthesises that revolution whole. No speed drift,
    crack growth or operating-point change (the stream's job).

    Args:
        tables: Noise-free edge tables of the steady state.
        revolutions: Pinion revolutions R (>= 1), first_revolution .. first_revolution + R - 1.
        seed: Noise seed (clock phase, jitter).
        counter: Counter settings (``tables`` carry its graduation errors).
        first_revolution: Pinion revolution the recording starts at (>= 0).
    """
    if revolutions < 1 or first_revolution < 0:
        raise ValueError("record needs revolutions >= 1 and first_revolution >= 0")
    lines, first = tables.lines, int(first_revolution)
    revs = range(first, first + revolutions + 1)  # + the revolution that closes the last
    starts, u = [], first * tables.period
    for _ in revs:  # the stream's u1 = u0 + T, revolution by revolution
        starts.append(u)
        u = u + tables.period
    gear_local = [tables.gear_local(r) for r in revs[:-1]] + [tables.gear_local(revs[-1])[:1]]
    sizes = np.array([g.shape[0] for g in gear_local])
    x_p = np.empty((revolutions + 1, lines))
    x_g = np.empty(int(sizes.sum()))
    rng, phase = noise_source(seed, counter)
    sj = counter.jitter_s
    if sj > 0:  # one draw per edge, pinion before gear, revolution by revolution
        ends = np.cumsum(sizes)
        for i in range(revolutions + 1):
            rng.standard_normal(out=x_p[i])
            rng.standard_normal(out=x_g[ends[i] - sizes[i]:ends[i]])
        x_p *= sj
        x_g *= sj
    else:
        x_p[:] = 0.0
        x_g[:] = 0.0
    x_p += tables.pinion
    x_g += np.concatenate(gear_local)
    t_p = np.array(starts)
    t_g = np.repeat(t_p, sizes)
    fc = counter.clock_hz
    if fc is not None:
        f_true = fc * (1.0 + 1e-6 * counter.clock_ppm)
        v_p = counter_counts(x_p, t_p[:, None], phase, f_true).ravel()[:revolutions * lines + 1]
        v_g = counter_counts(x_g, t_g, phase, f_true)
        ref = min(v_p[0], v_g[0])
        d_p, d_g = (np.diff(v).astype(np.uint32) / fc for v in (v_p, v_g))
        s_p, s_g = (v_p[0] - ref) / fc, (v_g[0] - ref) / fc
    else:
        x_p += t_p[:, None]
        x_g += t_g
        v_p, v_g = x_p.ravel()[:revolutions * lines + 1], x_g
        ref = min(v_p[0], v_g[0])
        d_p, d_g = np.diff(v_p), np.diff(v_g)
        s_p, s_g = float(v_p[0] - ref), float(v_g[0] - ref)
    return Recording(d_p, d_g, first * lines, tables.gear_first_edge(first), float(s_p),
                     float(s_g))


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
        tables_cache: dict | None = None,
        growth: CrackGrowth | None = None,
        first_revolution: int = 0,
    ) -> None:
        """Create the stream.

        Args:
            rig: Rig description (model, counter defaults, encoder lines).
            crack: Initial pinion crack (None = healthy).
            batch_size: Intervals per batch (> 0).
            revolutions: Pinion revolutions to emit, None for an endless stream.
            seed: Seed of the numpy Generator (clock phase, jitter); the graduation errors
                are the encoders' own (``counter.graduation_seed``).
            counter: Counter settings; default from ``rig.encoder``.
            te_mode: Angle replay mode ``"mesh"``/``"kinematic"``; default the rig's te_mode.
            speed_rpm: Initial pinion speed; default the rig's.
            drift: Optional slow speed fluctuation (time warping).
            response_fn: (rig, crack) -> steady-state Response; default
                ``steady_state(rig, crack, store_every=store_every)``.
            store_every: Model samples used for the Hermite interpolant (2: 0.1 deg grid).
            tables_cache: A dict shared by streams of the same rig, te_mode, response_fn
                and store_every (e.g. the noise seeds of one curve point): their noise-free
                edge tables depend on neither the seed nor the counter, so they are solved
                once. Not used with graduation errors.
            growth: A growing crack (:class:`gear_sim.crack_growth.CrackGrowth`): each
                revolution is synthesised with the crack scheduled at its start (model)
                time, replacing ``crack``; None keeps the crack fixed.
            first_revolution: Pinion revolution the stream starts at, model time
                first_revolution * T (its edges keep their indices): a finite stream emits
                revolutions first_revolution .. first_revolution + revolutions - 1, the
                window a longer stream from revolution 0 would end with, without
                synthesising the ones before it.
        """
        if batch_size < 1:
            raise ValueError("batch_size must be >= 1")
        if revolutions is not None and revolutions < 1:
            raise ValueError("revolutions must be >= 1 or None")
        if first_revolution < 0:
            raise ValueError("first_revolution must be >= 0")
        self.rig = rig
        self.batch_size = int(batch_size)
        self.revolutions = revolutions
        self.counter = counter if counter is not None else CounterSettings.from_rig(rig)
        self.te_mode = te_mode or rig.model.te_mode
        self.drift = drift
        self.lines = rig.encoder.lines

        def default_response(r: Rig, c: CrackSpec | None) -> Response:
            return steady_state(r, c, store_every=store_every)

        self._response_fn = response_fn or default_response
        self._rng, self._phase = noise_source(seed, self.counter)
        self._grad = graduation_errors(self.counter, self.lines)
        fc = self.counter.clock_hz
        self._quantised = fc is not None
        self._f_true = fc * (1.0 + 1e-6 * self.counter.clock_ppm) if fc else 0.0
        self._cache: dict = {}
        self._shared_tables = tables_cache if self._grad[0] is None else None
        self.growth = growth
        self._crack = growth.crack_at(0.0) if growth is not None else crack
        self._speed = float(speed_rpm if speed_rpm is not None else rig.operation.pinion_speed_rpm)
        dtype = np.int64 if self._quantised else np.float64
        self._first_rev = int(first_revolution)
        self._buf = {"pinion": _Buffer(dtype), "gear": _Buffer(dtype)}
        for name, buf in self._buf.items():
            buf.first = buf.next_k = self._first_edge(name, self._first_rev)
        self._config_of_rev: dict[int, tuple] = {}
        self._ref: int | float | None = None
        self._current_key = self._key()
        tables = self._tables(self._current_key)   # solve the first operating point eagerly
        # Revolution bookkeeping: next revolution to synthesise, its model/rig start times.
        self._next_rev = self._first_rev
        u_first = self._first_rev * tables.period
        self._rev_start: dict[int, tuple[float, float, tuple]] = {
            self._first_rev: (u_first, u_first, ())}

    # ---- operating points --------------------------------------------------------------

    def _key(self) -> tuple:
        return (repr(self._crack), self._speed)

    def _tables(self, key: tuple) -> EdgeTables:
        shared = self._shared_tables
        if key not in self._cache and shared is not None and key in shared:
            self._cache[key] = shared[key]
        if key not in self._cache:
            rig = self.rig
            if self._speed != rig.operation.pinion_speed_rpm:
                rig = rig.with_values({"operation.pinion_speed_rpm": self._speed})
            resp = self._response_fn(rig, self._crack)
            self._cache[key] = response_tables(resp, self.te_mode, self.lines, self.counter)
            if shared is not None:
                shared[key] = self._cache[key]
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
                if b.next_k > self._first_edge(name, self._first_rev)]
        first_new = max(last) + 1 if last else self._first_rev
        first_new = min(first_new, self._next_rev)
        if first_new < self._next_rev:
            self._rollback(first_new)
        self._current_key = key
        return first_new

    def set_growth(self, make: Callable[[float], CrackGrowth | None]) -> int:
        """Grow the crack from the next revolution boundary on (``gear_sim.crack_growth``).

        Revolutions synthesised ahead of the last emitted edge are discarded, as in
        :meth:`set_operating_point`.

        Args:
            make: ``make(t0) -> growth``: the schedule, given the model time t0 [s] of the
                first revolution it applies to (None: stop growing, keep the current crack).

        Returns:
            The first pinion revolution that uses the new schedule.
        """
        first_new = self.set_operating_point()
        self.growth = make(self._rev_start[first_new][0])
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
        if rev == self._first_rev:
            self._ref = None

    # ---- synthesis -------------------------------------------------------------------

    def _measure(self, t_start: float, local: np.ndarray) -> np.ndarray:
        """Counts (or ideal times) of edges at rig time t_start + local.

        Jitter added in place, then :func:`counter_counts` (the same IEEE operations as
        :func:`record`, so the same counts).
        """
        sj = self.counter.jitter_s
        if sj > 0:
            x = self._rng.standard_normal(local.shape[0])
            x *= sj
            x += local
        else:
            x = np.array(local, dtype=np.float64)
        if not self._quantised:
            x += t_start
            return x
        return counter_counts(x, t_start, self._phase, self._f_true)

    def _synthesise(self) -> None:
        """Synthesise revolution ``self._next_rev`` for both encoders."""
        rev = self._next_rev
        u0, t0_guess, _ = self._rev_start[rev]
        if self.growth is not None:  # the crack steps at the revolution boundary
            crack = self.growth.crack_at(u0)
            if repr(crack) != repr(self._crack):
                self._crack = crack
                self._current_key = self._key()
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
        return self._first_edge(name, self._first_rev + self.revolutions)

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
