"""The operating point the depth curves are simulated at: pinion speed and load (ROS-free).

The indicators of the TSA depend on the speed (the mesh frequency moves against the
bearing modes) and on the load (the crack's extra deflection scales with the mesh force),
so depth curves are only valid at the operating point they were simulated for
(fidelity-notes 2; issue 9 item 1). Curves simulated at the rig file's 1000 rpm give mean
depth errors of 0.10 on a 600 rpm and 0.11 (up to 0.34) on a 1500 rpm recording.

* :class:`OperatingPoint`: pinion speed [rpm] and transmitted power [W] (rpm only here, at
  the edge; :attr:`OperatingPoint.omega_rad_s` gives SI).
* :func:`speed_bin`, :func:`operating_point_for`: the measured speed rounded to a bin of
  :data:`SPEED_BIN_RPM`, so a recording's jitter of a fraction of an rpm does not make new
  curves, while the rounding costs < 0.01 in depth (measurement below).
* :func:`keeps_curves`: whether curves of one operating point still serve a measured speed
  (the bin plus :data:`SPEED_HYSTERESIS_RPM`, so a speed on a bin edge does not make the
  live monitor swap curves back and forth).
* :func:`rig_at`: a validated copy of the rig at an operating point (its fingerprint then
  keys the curves cache, so each operating point is cached on its own).
* :func:`operating_point_problem`, :func:`power_problem`: why a value cannot be used, one
  line.
* :class:`CurvesFollower`: the live monitor's rule for requesting curves when the measured
  operating point moves (a loader injected, so it is tested without ROS or threads).

**Bin width, by measurement** (``bench/bench_operating_point.py``, section "binning").
Curves were simulated with noise-free encoders (one seed, so only the systematic effect
is left) at n - 2.5 and n + 2.5 rpm; the indicators of the second, inverted on the first,
give the depth error that 5 rpm of speed mismatch costs, for every grid depth 0.3..1
(below 0.3 the curves are too flat to invert at all). Worst error per rpm of mismatch:

=======  ======  ======  ======  ======  ======  ======  ======  ======  ======  ======
n [rpm]  300     600     800     900     950     1000    1050    1200    1500    3000
dq/rpm   0.0004  0.0008  0.0010  0.0018  0.0019  0.0016  0.0013  0.0005  0.0006  0.0008
=======  ======  ======  ======  ======  ======  ======  ======  ======  ======  ======

The sensitivity peaks near the mesh-bearing resonance (the 745 Hz bearing mode meets the
mesh frequency at about 1016 rpm) at 0.0019 per rpm (950 rpm). With 5 rpm bins the measured
speed lies at most 2.5 rpm from its bin's centre, plus :data:`SPEED_HYSTERESIS_RPM` = 1.5
rpm when the live monitor keeps its curves across an edge: at most 4 rpm, i.e. at most
0.0075 in depth at the worst speed, about 0.003 at 600 or 1500 rpm. Bins are multiples of 5
rpm, so the common test speeds 600, 1000 and 1500 rpm are bin centres.

**Range.** The gear model's steady state (RK4 with 7200 steps a revolution,
``gear_sim.dynamics.steady_state``) becomes unstable at low speed: the step grows with the
revolution period until the stiff, heavily damped bearing modes leave RK4's stability
region (Table 1 rig: fails at 150 rpm, fine from 200 rpm). :data:`MIN_SPEED_RPM` is 200 rpm;
the upper bound is the simulator's own (``gear_sim.scenario.MAX_SPEED_RPM``). Power:
:data:`MIN_POWER_W` .. :data:`MAX_POWER_W`, as the ``sim`` node accepts it.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

# The model's speed range [rpm], one home (RK4 stability below 200 rpm, simulator bound above).
from gear_sim.scenario import MAX_SPEED_RPM, MIN_SPEED_RPM

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.pipeline import MonitorPipeline

SPEED_BIN_RPM = 5.0
"""Width of a speed bin [rpm]; bin centres are its multiples (see the module docstring)."""
SPEED_HYSTERESIS_RPM = 1.5
"""Curves are kept while the speed stays within half a bin plus this of their speed [rpm]."""
MIN_POWER_W = 1.0
"""Lowest transmitted power accepted for curves [W] (as the ``sim`` node's ``power``)."""
MAX_POWER_W = 1.0e7
"""Highest transmitted power accepted [W] (10 MW: far beyond any encoder-monitored rig)."""


class OperatingPointError(ValueError):
    """An operating point the curves cannot be simulated at; the message is one line."""


@dataclass(frozen=True)
class OperatingPoint:
    """Pinion speed and load the depth curves are (to be) simulated at, and their average.

    Attributes:
        pinion_speed_rpm: Pinion speed n_p [rpm].
        power_w: Transmitted power P [W]; the pinion torque is T_p = P / Omega_p.
        depth_revolutions: Revolutions each simulated TSA averages (the curves' ``n_avg``);
            0 = the monitor's TSA length (``MonitorSettings.revolutions``). Chosen with the
            depth's TSA by :func:`gear_te_monitor.depth_average.depth_average`.
        graduation_corrected: Curves for the baseline-corrected TSA: those of the model
            alone, without the calibration's baseline or a graduation error
            (:func:`gear_te_monitor.depth_average.graduation_free`).
    """

    pinion_speed_rpm: float
    power_w: float
    depth_revolutions: int = 0
    graduation_corrected: bool = False

    @property
    def omega_rad_s(self) -> float:
        """Pinion angular speed Omega_p [rad/s]."""
        return self.pinion_speed_rpm * 2.0 * math.pi / 60.0

    @property
    def torque_nm(self) -> float:
        """Pinion torque T_p = P / Omega_p [N m]."""
        return self.power_w / self.omega_rad_s

    def label(self) -> str:
        """Short text for messages: ``1500 rpm, 2700 W`` (``, 23-revolution average``)."""
        text = f'{self.pinion_speed_rpm:g} rpm, {self.power_w:g} W'
        if self.depth_revolutions:
            text += f', {self.depth_revolutions}-revolution average'
        return text + (', graduation-corrected' if self.graduation_corrected else '')

    def with_average(self, depth_revolutions: int = 0,
                     graduation_corrected: bool = False) -> OperatingPoint:
        """This speed and load with another average of the curves."""
        return OperatingPoint(self.pinion_speed_rpm, self.power_w, int(depth_revolutions),
                              bool(graduation_corrected))

    @property
    def average(self) -> tuple[int, bool]:
        """``(depth_revolutions, graduation_corrected)``: what the curves average."""
        return int(self.depth_revolutions), bool(self.graduation_corrected)

    def to_json_dict(self) -> dict[str, float]:
        """``{pinion_speed_rpm, power_w}``: the diagnose JSON's ``operating_point``.

        The curves' average is the JSON's ``depth_average``.
        """
        return {'pinion_speed_rpm': float(self.pinion_speed_rpm),
                'power_w': float(self.power_w)}


def nominal_operating_point(rig: Rig) -> OperatingPoint:
    """The rig file's own operating point (``operation.pinion_speed_rpm``, ``power``)."""
    return OperatingPoint(float(rig.operation.pinion_speed_rpm), float(rig.operation.power))


def power_problem(power_w: float) -> str | None:
    """Why ``power_w`` [W] cannot be a load for the curves, one line; None if it can."""
    try:
        p = float(power_w)
    except (TypeError, ValueError):
        return f'power {power_w!r} is not a number'
    if not math.isfinite(p) or not MIN_POWER_W <= p <= MAX_POWER_W:
        return (f'power {power_w!r} W is outside {MIN_POWER_W:g}..{MAX_POWER_W:g} W')
    return None


def speed_problem(speed_rpm: float) -> str | None:
    """Why curves cannot be simulated at ``speed_rpm``, one line; None if they can."""
    try:
        n = float(speed_rpm)
    except (TypeError, ValueError):
        return f'pinion speed {speed_rpm!r} is not a number'
    if not math.isfinite(n) or not MIN_SPEED_RPM <= n <= MAX_SPEED_RPM:
        return (f'pinion speed {n:.1f} rpm is outside the range the gear model can simulate '
                f'curves for ({MIN_SPEED_RPM:g}..{MAX_SPEED_RPM:g} rpm)')
    return None


def operating_point_problem(op: OperatingPoint) -> str | None:
    """Why curves cannot be simulated at ``op``, one line; None if they can."""
    return speed_problem(op.pinion_speed_rpm) or power_problem(op.power_w)


def resolve_power(rig: Rig, power_w: float | None) -> float:
    """The load for the curves: ``power_w`` [W], or the rig's when None, 0 or negative.

    Raises:
        OperatingPointError: ``power_w`` is NaN, infinite or beyond :data:`MAX_POWER_W`.
    """
    if power_w is None:
        return float(rig.operation.power)
    p = float(power_w)
    if math.isfinite(p) and p <= 0.0:
        return float(rig.operation.power)
    problem = power_problem(p)
    if problem:
        raise OperatingPointError(problem)
    return p


def speed_bin(speed_rpm: float, width: float = SPEED_BIN_RPM) -> float:
    """The bin centre of a measured speed: the nearest multiple of ``width`` [rpm].

    NaN for a speed that is not finite or positive (no bin).
    """
    n = float(speed_rpm)
    if not (math.isfinite(n) and n > 0.0):
        return math.nan
    return float(max(round(n / width), 1) * width)


def operating_point_for(speed_rpm: float, power_w: float,
                        width: float = SPEED_BIN_RPM) -> OperatingPoint:
    """The operating point whose curves serve a measured ``speed_rpm`` at load ``power_w``."""
    return OperatingPoint(speed_bin(speed_rpm, width), float(power_w))


def keeps_curves(curves_op: OperatingPoint | None, speed_rpm: float, power_w: float,
                 width: float = SPEED_BIN_RPM,
                 hysteresis: float = SPEED_HYSTERESIS_RPM) -> bool:
    """True when curves simulated at ``curves_op`` still serve ``speed_rpm`` at ``power_w``.

    Same load, and the speed within ``width / 2 + hysteresis`` of the curves' speed (the
    depth cost of that mismatch is bounded in the module docstring).
    """
    if curves_op is None or not math.isfinite(float(speed_rpm)):
        return False
    return (float(power_w) == curves_op.power_w
            and abs(float(speed_rpm) - curves_op.pinion_speed_rpm) <= 0.5 * width + hysteresis)


def choose_operating_point(curves_op: OperatingPoint | None, speed_rpm: float,
                           power_w: float) -> OperatingPoint:
    """The operating point wanted for ``speed_rpm`` at ``power_w``.

    The current curves' one while they serve (:func:`keeps_curves`), else the speed's bin.
    """
    if keeps_curves(curves_op, speed_rpm, power_w):
        return curves_op  # type: ignore[return-value]  # keeps_curves: not None
    return operating_point_for(speed_rpm, power_w)


def rig_at(rig: Rig, op: OperatingPoint) -> Rig:
    """A validated copy of ``rig`` at the operating point ``op``.

    Returns ``rig`` itself when it is already there (same fingerprint, same cache entry).

    Raises:
        OperatingPointError: ``op`` lies outside what the model can simulate (speed outside
            :data:`MIN_SPEED_RPM` .. :data:`MAX_SPEED_RPM`, power outside
            :data:`MIN_POWER_W` .. :data:`MAX_POWER_W`) or the rig refuses the values.
    """
    from gear_rig.rig import RigError

    problem = operating_point_problem(op)
    if problem:
        raise OperatingPointError(problem)
    speed, power = float(op.pinion_speed_rpm), float(op.power_w)
    if rig.operation.pinion_speed_rpm == speed and rig.operation.power == power:
        return rig
    try:
        return rig.with_values({'operation.pinion_speed_rpm': speed, 'operation.power': power})
    except RigError as exc:
        raise OperatingPointError(' '.join(str(exc).split())) from None


class CurvesFollower:
    """Keeps a pipeline's depth curves at its measured operating point (ROS-free policy).

    The live monitor's rule: whenever the operating point the pipeline needs
    (:meth:`gear_te_monitor.pipeline.MonitorPipeline.operating_point`, hysteresis relative
    to the newest request) differs from the newest request, or the load changed, request
    curves for it through ``loader`` (a :class:`gear_te_monitor.curves.CurvesLoader`, or
    anything with its ``request(load, on_ready, on_failed)``); when they arrive they are
    handed to the pipeline with their operating point. Until then the pipeline diagnoses
    without a depth and says which curves it waits for.

    Args:
        loader: Runs ``load()`` in the background and calls ``on_ready(curves, seconds)`` or
            ``on_failed(exc)``.
        load_for: ``load_for(op)`` returns the curves at ``op`` (load or build); run by the
            loader. Not used when ``job_for`` is given.
        log: ``log(level, text)`` with level ``info`` or ``error``; None = silent.
        job_for: ``job_for(op)`` returns the loader's job for ``op`` (a callable returning
            the curves), made at request time: a picklable job (e.g.
            ``functools.partial(curves_of, spec)``) runs in the loader's child process
            (:class:`gear_te_monitor.curves.CurvesLoader` ``processes=True``). An
            :class:`OperatingPointError` it raises is the request's failure.
    """

    def __init__(self, loader: object, load_for: Callable[[OperatingPoint], object] | None,
                 log: Callable[[str, str], None] | None = None,
                 job_for: Callable[[OperatingPoint], Callable[[], object]] | None = None
                 ) -> None:
        if load_for is None and job_for is None:
            raise ValueError('CurvesFollower needs load_for or job_for')
        self.loader = loader
        self.load_for = load_for
        self.job_for = job_for
        self.log = log or (lambda _level, _text: None)
        self.requested: OperatingPoint | None = None
        """The operating point of the newest request (None: none yet)."""

    def request(self, pipeline: MonitorPipeline, op: OperatingPoint) -> None:
        """Request curves at ``op`` for ``pipeline`` (superseding earlier requests)."""
        self.requested = op
        problem = operating_point_problem(op)
        if problem:
            self.log('error', f'no depth curves at {op.label()}: {problem}')
            return
        load_for, log = self.load_for, self.log

        def ready(curves: object, seconds: float) -> None:
            pipeline.set_curves(curves, op)  # type: ignore[arg-type]
            log('info', f'depth curves for {op.label()} ready ({seconds:.1f} s)')

        def failed(exc: Exception) -> None:
            log('error', f'depth curves for {op.label()} could not be built: {exc}')

        if self.job_for is not None:
            try:
                job = self.job_for(op)
            except OperatingPointError as exc:  # fails as the job, as load_for's would
                def job(err: OperatingPointError = exc) -> object:
                    raise err
        else:
            def job() -> object:
                return load_for(op)  # type: ignore[misc]
        log('info', f'depth curves for {op.label()} requested')
        self.loader.request(job, ready, failed)  # type: ignore[attr-defined]

    def follow(self, pipeline: MonitorPipeline, force: bool = False) -> OperatingPoint | None:
        """Request curves if the pipeline now needs another operating point.

        Before any revolution the speed of the newest request (or the rig file's) is kept
        and only the load can change. A speed outside the model's range requests nothing
        (the diagnosis says why it has no depth).

        Returns:
            The operating point requested now, or None when nothing was requested.
        """
        wanted = pipeline.operating_point(self.requested)
        if wanted is None:
            speed = (self.requested or nominal_operating_point(pipeline.rig)).pinion_speed_rpm
            wanted = OperatingPoint(speed, pipeline.power_w)
        if speed_problem(wanted.pinion_speed_rpm):
            return None
        if not force and wanted == self.requested:
            return None
        self.request(pipeline, wanted)
        return wanted
