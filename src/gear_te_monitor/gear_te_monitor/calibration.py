"""Calibration of the rig model from a healthy recording (issue 9; ROS-free).

A rig engineer starts every endurance test with a healthy gear. Its TSA is the rig's own
healthy signal: everything the model file gets wrong (damping, the mesh error e(t), masses,
the load) and everything the model lacks (encoder graduation error, run-out, the counter's
noise floor) is in it. This module

1. takes the healthy recording's TSA and operating point through the monitor's own chain
   (:mod:`gear_te_monitor.calibration_baseline`: :func:`healthy_baseline`, which refuses
   recordings that are cracked, too short, at a speed outside the accepted range or faulty
   with one line, :class:`CalibrationError`);
2. fits the model's unknowns (:mod:`gear_te_monitor.calibration_model`: the unknowns and the
   fast model of the chain) to that TSA (:func:`fit_rig`): the mesh and bearing damping
   ratios zeta_m, zeta_b, the mesh error amplitude e0 and phase phi_e, the pinion mass, the
   gear inertia and the load (power), for each TE signal model (``te_mode`` mesh/kinematic x
   ``coupling`` normal/paper), keeping the one with the smallest residual;
3. hands the result to :mod:`gear_te_monitor.calibration_file`, which writes it as a
   calibrated rig file with a ``calibration:`` section (read back by :mod:`gear_rig.rig` as
   ``Rig.calibration``) and the baseline beside it.

The fitted signal
-----------------
The measured TSA is compared in the shaft-order domain, orders 1..``max_order`` (the
monitor's band limit, default 4 N1), with the fast form of the chain
(:mod:`gear_te_monitor.calibration_model`: :func:`~gear_te_monitor.calibration_model.
model_tsa`, within 0.1 % of the full encoder simulation). What remains is removed by defect
correction: after the fit, the exact noise-free chain (:func:`gear_te_monitor.curves.
simulated_tsa` with ideal encoders) is run once at the optimum, its difference to the fast
form is added as a fixed term, and the fit is repeated from there.

Residual and status
-------------------
``residual`` = ||X_fit - X_meas|| / ||X_meas|| over orders 1..max_order (the relative rms
misfit of the band-limited TSA, Parseval). A perfect model still leaves the counter noise of
an n-revolution TSA; that ``noise_floor`` is estimated by simulating the rig's counter at the
fitted model over the same number of revolutions (two seeds, rms). The fit is ``ok`` when
``residual <= max(POOR_FACTOR * noise_floor, POOR_MIN)``; above it
the healthy signal holds something the model family cannot explain (a graduation error, a
profile error, a different structure) and the status is ``poor``. POOR_FACTOR = 2: with a
right model the residual is the noise floor itself (measured 0.65-1.05 x on the seven
perturbed rigs of issue 9), so twice the floor leaves room for its seed-to-seed spread while
a misfit as large as the noise is already flagged.

Noise weights
-------------
The counter's noise in the TSA is not white over the orders: a quantised interval is the
difference of two quantised edge times, so the noise rises with the order, and the upper
mesh harmonics, where the masses, the inertia and the load show, are up to 1.7 x noisier
than the rms over all orders. Each order's residual is therefore divided by its own noise,
the rms of the non-mesh orders within +-N1/2 of it (:func:`order_noise`), times the overall
rms (so the weighted residual keeps the scale of the unweighted one): a weighted least
squares whose Gauss-Newton covariance below holds at the orders that carry the information.
``residual`` stays the unweighted misfit.

Priors
------
Seven unknowns against the few mesh harmonics of a healthy TSA are not all identifiable
(e.g. a lighter pinion and a higher load can give nearly the same healthy response). Each
positive unknown therefore has a weak prior around the base rig file's value (log-normal:
one sigma a factor e for the damping ratios and e0, a factor 1.35 for masses, inertia and
load), weighted by the measured noise of one residual component (from the orders that are
not mesh harmonics). Where the data decide, the prior is negligible; along a direction the
data cannot see, the fit stays near the rig file instead of wandering to a far, equally
good, wrong rig, and the reported uncertainty is the prior's width.

Uncertainty
-----------
Gauss-Newton at the optimum: cov = s^2 (J^T J)^-1 with J the Jacobian of the residual vector
in the fitted coordinates (log of the positive parameters, phi_e in rad; the prior rows
included) and s^2 = ||r||^2 / (m - n) the variance of the data residual; a pseudo-inverse
keeps any direction neither data nor prior constrain finite. That covariance assumes white
noise of the measured level at every order; the counter's noise is not quite that (its
quantisation pattern drifts slowly from revolution to revolution, docs/model.md 5), so the
counter noise is also simulated as the measurement holds it (the rig's counter on the
fitted model over the same revolutions, :data:`COVARIANCE_SEEDS`, each over another window)
and propagated through the fit's linear response (:func:`_simulated_spread`); the stated
sigma is the larger of the two (the Gauss-Newton one keeps what the recording holds beyond
the counter, e.g. a graduation error's share of the residual). It adds 1-7 % to the sigmas.

What the coverage shows (``bench/bench_calibration_coverage.py``, gear inertia -20 % rig,
20-revolution healthy recordings): over 24 seeds (209-232) 20-22 of 24 fitted values per
parameter lie within 1.645 stated sigmas of the truth (90 % nominal; one binomial sd is 1.5
of 24), the values scatter 0.87-1.41 times their stated sigma per half (12 seeds: that
ratio is itself good to about 20 %): honest within what 24 seeds can tell. The heavy tail
(single seeds 2-3 sigma off along the fit's weakest direction, where bearing damping, load,
pinion mass and e(t)'s phase move together; seed 220: bearing damping 0.49 for 1.0, load
3164 W for 2700) was examined per seed with ``bench/bench_calibration_tail.py``: it is not a
local minimum (the sum of squares at the true values lies above the optimum's for every
seed, by 2.2-13.4 residual variances, mean 7.5 for 7 unknowns, as chi^2 with 7 degrees of
freedom), nor the fit's non-linearity (one Gauss-Newton step from the truth predicts each
seed's error along the weak direction to 0.90-1.24 of it; the profile likelihood along that
direction, :func:`weak_profile`, reaches the 90 % level at 1.29-1.83 Gauss-Newton sigmas
against 1.645). It is the data: along the weak direction the errors over 12 seeds have rms
1.07 stated sigmas, two of them at 2.0 and 2.1 (0.6 expected beyond 1.96, Poisson
p = 0.12), and one such event shows in every parameter that direction moves at once, so
the four are not four confirmations. Rescaling the sigmas by the profile
(``fit_rig(profile_steps=3)``) changed the coverage by at most one seed of 24, either way,
so ``calibrate`` leaves it off. Narrower intervals need more data: the sigma falls as
1/sqrt(revolutions) of the healthy recording.

Uncertainties are converted to the rig file's units (sigma_value = value * sigma_log for
log coordinates).

SI units inside; degrees and rpm only in the rig file's keys.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gear_te_monitor.blas_threads import one_blas_thread
from gear_te_monitor.calibration_baseline import (
    SPEED_RANGE_RPM,
    CalibrationError,
    HealthyBaseline,
    healthy_baseline,
)
from gear_te_monitor.calibration_model import (
    FIT_PARAMETERS,
    FIT_STEPS,
    FitParameter,
    apply_values,
    base_values,
    chain_tsa,
    model_tsa,
    orders,
    rig_values,
    to_real,
)

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.equations import ModelParameters

__all__ = [
    'CANDIDATE_MODELS',
    'FIT_PARAMETERS',
    'POOR_FACTOR',
    'POOR_MIN',
    'SPEED_RANGE_RPM',
    'CalibrationError',
    'CalibrationResult',
    'FitParameter',
    'HealthyBaseline',
    'chain_tsa',
    'fit_rig',
    'healthy_baseline',
    'model_tsa',
]

POOR_FACTOR = 2.0
"""Status ``poor`` when the residual exceeds this multiple of the healthy noise floor."""
POOR_MIN = 1e-4
"""The residual is never called poor below this (a misfit of 1e-4 of the signal is far
below any indicator's resolution). Not more: a lightly damped kinematic rig's TSA is so
large that its counter noise floor is 2e-4, and a 0.6 % misfit there already ruins depths."""
CANDIDATE_MODELS: tuple[tuple[str, str], ...] = (
    ('mesh', 'normal'), ('mesh', 'paper'), ('kinematic', 'normal'), ('kinematic', 'paper'))
"""(te_mode, coupling) pairs tried; the smallest residual wins."""
NOISE_SEEDS = (7_001, 7_002)
"""Counter-noise seeds of the noise-floor simulation (never those of recordings or curves)."""


# --------------------------------------------------------------------------- the fit


@dataclass
class CalibrationResult:
    """What :func:`fit_rig` found.

    Attributes:
        rig: The calibrated rig (fitted values, chosen te_mode/coupling, measured speed), no
            calibration section yet.
        values: Fitted values by rig key, in the rig file's units (phase in deg).
        uncertainties: One-sigma uncertainties, same keys and units.
        residual: Relative rms misfit of the band-limited TSA [-].
        noise_floor: Relative rms the counter noise alone leaves [-].
        threshold: Residual above which the status is ``poor``.
        status: ``ok`` or ``poor``.
        te_mode: Chosen TE signal model.
        coupling: Chosen coupling.
        candidates: Residual of every (te_mode, coupling) tried.
        warning: Why the fit is poor ('' when ok).
        evaluations: Model evaluations of the fit.
        profile: The profile likelihood along the weak direction behind the sigmas (None
            when not run).
    """

    rig: Rig
    values: dict[str, float]
    uncertainties: dict[str, float]
    residual: float
    noise_floor: float
    threshold: float
    status: str
    te_mode: str
    coupling: str
    candidates: dict[str, float]
    warning: str = ''
    evaluations: int = 0
    profile: WeakProfile | None = None


def _linear_error_start(meas: NDArray[np.complex128], p: ModelParameters,
                        km: NDArray[np.float64], max_order: int, te_mode: str,
                        lines: int, corr: NDArray[np.complex128]
                        ) -> tuple[float, float, float]:
    """e0 and phi_e [m, rad] that fit best with the other parameters held (linear LSQ).

    The steady state is linear in the forcing and e(t) = e0 sin(w t + phi) = a sin(w t) +
    b cos(w t), so the TSA is X0 + a Xs + b Xc: three solves, one linear fit. It starts the
    nonlinear fit in the right basin of the periodic phase.

    Returns:
        (e0, phi_e, the misfit norm left), the misfit inf when the model is unstable.
    """
    try:
        x0 = model_tsa(replace(p, e0=0.0), km, max_order, te_mode, lines)
        xs = model_tsa(replace(p, e0=1e-5, phi_e=0.0), km, max_order, te_mode, lines) - x0
        xc = model_tsa(replace(p, e0=1e-5, phi_e=0.5 * math.pi), km, max_order, te_mode,
                       lines) - x0
    except FloatingPointError:
        return p.e0, p.phi_e, math.inf
    a_mat = np.column_stack([to_real(xs), to_real(xc)])
    rhs = to_real(meas - x0 - corr)
    (a, b), *_ = np.linalg.lstsq(a_mat, rhs, rcond=None)
    e0 = 1e-5 * math.hypot(a, b)
    misfit = float(np.linalg.norm(rhs - a_mat @ np.array([a, b])))
    return max(e0, 1e-9), math.atan2(b, a), misfit


SCREEN_NFEV = 12
"""Function evaluations of a candidate's screening fit."""
SCREEN_RATIO = 2.0
"""Candidates whose screening residual is within this factor of the best are fitted fully."""
DAMPING_STARTS = (0.05, 0.2, 1.0)
"""Damping ratios tried (both ratios, every pair, besides the start) before the nonlinear fit:
a lightly damped rig (zeta 0.07) and the paper's zeta = 1 lie in different basins."""


def _fit_one(meas: NDArray[np.complex128], p0: ModelParameters, km: NDArray[np.float64],
             max_order: int, te_mode: str, lines: int, params: Sequence[FitParameter],
             base: dict[str, float], start: dict[str, float],
             correction: NDArray[np.complex128] | None, max_nfev: int = 100
             ) -> tuple[dict[str, float], NDArray[np.float64], NDArray[np.float64],
                        NDArray[np.float64], int, _Problem]:
    """Weighted least squares of one model (module docstring, "Noise weights").

    ``correction`` None starts from the damping grid (first fit of a candidate); an array
    (zeros included) is the defect-correction term and the fit starts at ``start``.

    Returns:
        (values, data residual relative to ||X_meas|| (unweighted), the same weighted by
        the orders' noise, Jacobian of the weighted residual with the prior rows,
        evaluations, the least-squares problem at its optimum).
    """
    from scipy.optimize import least_squares

    scale = float(np.linalg.norm(meas))
    corr = np.zeros_like(meas) if correction is None else correction
    failed = np.full(2 * meas.size, 10.0 / math.sqrt(2 * meas.size))

    def to_values(u: NDArray[np.float64]) -> dict[str, float]:
        return {fp.key: (base[fp.key] * math.exp(ui) if fp.log and not fp.absolute
                         else math.exp(ui) if fp.log else float(ui))
                for fp, ui in zip(params, u)}

    def to_u(values: dict[str, float]) -> NDArray[np.float64]:
        return np.array([math.log(values[fp.key] / base[fp.key])
                         if fp.log and not fp.absolute else
                         math.log(values[fp.key]) if fp.log else values[fp.key]
                         for fp in params])

    # The prior (module docstring, "Priors"): rows sigma_c (u - u_base) / prior, sigma_c the
    # noise of one residual component, measured at the orders that are not mesh harmonics;
    # each order's residual weighted by sigma_c / its own noise ("Noise weights").
    k = np.arange(1, max_order + 1)
    noise = to_real(meas[k % p0.n1 != 0]) / scale
    sigma_c = float(np.sqrt(np.mean(noise ** 2))) if noise.size else 0.0
    sigma_k = order_noise(meas, p0.n1) / scale
    w_data = np.ones(2 * meas.size)
    if sigma_c > 0 and np.all(sigma_k > 0):
        w_data = np.tile(sigma_c / sigma_k, 2)
    u_base = to_u(base)
    w_prior = np.array([sigma_c / fp.prior if fp.prior else 0.0 for fp in params])
    failed = np.concatenate([failed, np.zeros(len(params))])

    def resid(u: NDArray[np.float64]) -> NDArray[np.float64]:
        try:
            z = model_tsa(apply_values(p0, to_values(u)), km, max_order, te_mode, lines) + corr
        except FloatingPointError:
            return failed
        return np.concatenate([w_data * to_real(z - meas) / scale, w_prior * (u - u_base)])

    start = dict(start)
    keys = {fp.key for fp in params}
    if correction is None and {'model.mesh_error_amplitude',
                               'model.mesh_error_phase_deg'} <= keys:
        # Coarse start: the damping pairs of DAMPING_STARTS (with e(t) solved linearly at
        # each), the best misfit wins.
        damping = [k for k in ('model.mesh_damping_ratio', 'model.bearing_damping_ratio')
                   if k in keys]
        trials = [dict(start)]
        for zm in DAMPING_STARTS:
            for zb in DAMPING_STARTS:
                t = dict(start)
                t.update(dict(zip(damping, (zm, zb))))
                if t not in trials:
                    trials.append(t)
        best = math.inf
        for t in trials:
            e0, phi, misfit = _linear_error_start(meas, apply_values(p0, t), km, max_order,
                                                  te_mode, lines, corr)
            if misfit < best:
                best = misfit
                start = dict(t, **{'model.mesh_error_amplitude': e0,
                                   'model.mesh_error_phase_deg': phi})
    lo = np.array([math.log(fp.lower) if fp.log else fp.lower for fp in params])
    hi = np.array([math.log(fp.upper) if fp.log else fp.upper for fp in params])
    u0 = np.clip(to_u(start), lo + 1e-9, hi - 1e-9)
    sol = least_squares(resid, u0, bounds=(lo, hi), diff_step=1e-4, xtol=1e-6,
                        ftol=1e-8, max_nfev=max_nfev)
    evals = int(sol.nfev) + int(sol.njev or 0) * len(params)
    r_w = sol.fun[:-len(params)]
    return (to_values(sol.x), r_w / w_data, r_w, sol.jac, evals,
            _Problem(resid, sol.x, to_values, lo, hi))


@dataclass(frozen=True)
class _Problem:
    """The weighted least-squares problem of one fit at its optimum (for the profile).

    Attributes:
        resid: Weighted residual (data and prior rows) of fit coordinates u.
        u: The optimum.
        to_values: Fit coordinates to values (fit units).
        lower: Lower bounds of u.
        upper: Upper bounds of u.
    """

    resid: Callable[[NDArray[np.float64]], NDArray[np.float64]]
    u: NDArray[np.float64]
    to_values: Callable[[NDArray[np.float64]], dict[str, float]]
    lower: NDArray[np.float64]
    upper: NDArray[np.float64]


Z90 = 1.6448536269514722
"""Standard normal quantile of the two-sided 90 % interval (Delta chi^2 = Z90^2 = 2.706)."""
PROFILE_STEPS = 3
"""Profile fits per side of the weak direction (secant steps to Delta chi^2 = Z90^2)."""
PROFILE_NFEV = 15
"""Function evaluations of one profile fit (it starts next to its optimum)."""


@dataclass(frozen=True)
class WeakProfile:
    """The profile likelihood along the fit's weakest direction (module doc, "Uncertainty").

    Attributes:
        direction: Unit vector v of the largest variance of the Gauss-Newton covariance, in
            fit coordinates.
        sigma: Its Gauss-Newton standard deviation [fit units].
        t: Profile points t (in ``sigma``) tried, both sides.
        chi2: Their profiled Delta chi^2 (in units of the residual variance s^2); a
            quadratic likelihood gives t^2.
        ends: (u at -t90, u at +t90): the profiled path where Delta chi^2 = Z90^2 (or the
            last point tried).
        widening: Per fit coordinate, the profile's 90 % half width (the path's excursion)
            with the other directions' Gauss-Newton variance, over the Gauss-Newton sigma.
    """

    direction: NDArray[np.float64]
    sigma: float
    t: tuple[float, ...]
    chi2: tuple[float, ...]
    ends: tuple[NDArray[np.float64], NDArray[np.float64]]
    widening: NDArray[np.float64]


def weak_profile(problem: _Problem, jac: NDArray[np.float64], s2: float,
                 steps: int = PROFILE_STEPS) -> WeakProfile:
    """Profile likelihood of the weighted fit along its weakest direction.

    The Gauss-Newton covariance cov = s^2 (J^T J)^+ describes the fit by a quadratic bowl;
    along its weakest direction v the fit is not quadratic (the valley of equally good fits
    curves: a straight slice along v leaves it within 0.1 sigma). The profile follows the
    valley: at u_opt + t sigma_v v the other coordinates are refitted (in the complement of
    v), and Delta chi^2(t) = (||r||^2 - ||r_opt||^2) / s^2. Its 90 % points, where
    Delta chi^2 = Z90^2, are found per side by secant steps on sqrt(Delta chi^2) (linear
    in t for a quadratic likelihood), starting at t = Z90. The widening per coordinate i is
    sqrt(var_i - lambda_v v_i^2 + (h_i / Z90)^2) / sqrt(var_i), h_i the mean excursion of
    the path's ends from the optimum: the Gaussian part along v replaced by the profile's.

    Args:
        problem: The fit's least-squares problem at its optimum.
        jac: Its Jacobian at the optimum (prior rows included).
        s2: Residual variance of the data rows (the covariance's s^2).
        steps: Profile fits per side.
    """
    from scipy.optimize import least_squares

    cov = s2 * np.linalg.pinv(jac.T @ jac, rcond=1e-12)
    lam, vec = np.linalg.eigh(cov)
    v, lam_v = vec[:, -1], float(max(lam[-1], 0.0))
    sv = math.sqrt(lam_v)
    n = v.size
    basis = np.linalg.qr(np.column_stack([v, np.eye(n)]))[0][:, 1:n]
    r0 = problem.resid(problem.u)
    chi0 = float(r0 @ r0)
    ts: list[float] = []
    chis: list[float] = []
    ends = []
    for sign in (-1.0, 1.0):
        w = np.zeros(n - 1)
        # Largest step inside the bounds along v.
        room = np.where(sign * v > 0, (problem.upper - problem.u) / np.maximum(sign * v, 1e-300),
                        np.where(sign * v < 0, (problem.lower - problem.u)
                                 / np.minimum(sign * v, -1e-300), np.inf))
        t_max = 0.999 * float(np.min(room)) / sv if sv > 0 else 0.0
        pts = [(0.0, 0.0)]
        t = min(Z90, t_max)
        u_end = problem.u
        for _ in range(steps):
            if not t > 0:
                break

            def along(wc: NDArray[np.float64], st: float = sign * t) -> NDArray[np.float64]:
                return problem.resid(problem.u + st * sv * v + basis @ wc)

            sol = least_squares(along, w, diff_step=1e-4, xtol=1e-5, ftol=1e-7,
                                max_nfev=PROFILE_NFEV)
            w = sol.x
            d = max((float(sol.fun @ sol.fun) - chi0) / s2, 0.0)
            ts.append(sign * t)
            chis.append(d)
            u_end = problem.u + sign * t * sv * v + basis @ w
            pts.append((t, math.sqrt(d)))
            if abs(math.sqrt(d) - Z90) < 0.02 * Z90:
                break
            (ta, qa), (tb, qb) = pts[-2], pts[-1]
            slope = (qb - qa) / (tb - ta) if tb != ta else 0.0
            t_next = tb + (Z90 - qb) / slope if slope > 0 else 2.0 * tb
            t = float(min(max(t_next, 0.25 * tb), 4.0 * tb, t_max))
        ends.append(u_end)
    var = np.diag(cov)
    h = 0.5 * (np.abs(ends[0] - problem.u) + np.abs(ends[1] - problem.u))
    new_var = np.maximum(var - lam_v * v ** 2, 0.0) + (h / Z90) ** 2
    widening = np.sqrt(new_var / np.where(var > 0, var, np.inf))
    widening = np.where(var > 0, widening, 1.0)
    return WeakProfile(v, sv, tuple(ts), tuple(chis), (ends[0], ends[1]), widening)


NOISE_HALF_WIDTH = 0.5
"""Half width of the window of orders whose rms is an order's noise, in mesh orders N1."""


def order_noise(meas: NDArray[np.complex128], n1: int,
                half_width: float = NOISE_HALF_WIDTH) -> NDArray[np.float64]:
    """Noise of one real component of each measured order 1..K (module docstring).

    The rms of the real and imaginary parts of the orders that are not mesh harmonics within
    +-``half_width`` N1 of the order (the window shifted inward at the ends): the counter's
    noise rises with the order (a quantised interval is a difference of two quantised
    times), so one rms over all orders understates it at the upper mesh harmonics, where the
    fit's information lies, by up to 1.7 x.

    Args:
        meas: Orders 1..K of the measured TSA (:func:`orders`).
        n1: Pinion teeth (mesh harmonics are the multiples of n1).
        half_width: Window half width in mesh orders.

    Returns:
        (K,) noise per real component, in the units of ``meas``.
    """
    n = meas.size
    k = np.arange(1, n + 1)
    off = k % n1 != 0
    power = np.where(off, 0.5 * np.abs(meas) ** 2, 0.0)
    c_pow = np.concatenate([[0.0], np.cumsum(power)])
    c_cnt = np.concatenate([[0], np.cumsum(off)])
    half = max(int(round(half_width * n1)), 1)
    width = min(2 * half + 1, n)
    lo = np.clip(np.arange(n) - half, 0, n - width)
    hi = lo + width
    count = c_cnt[hi] - c_cnt[lo]
    return np.sqrt((c_pow[hi] - c_pow[lo]) / np.maximum(count, 1))


def _covariance(r: NDArray[np.float64], jac: NDArray[np.float64]) -> NDArray[np.float64]:
    """Gauss-Newton covariance s^2 (J^T J)^+ with s^2 = ||r||^2 / (m - n).

    ``r`` is the data part of the residual (m components); ``jac`` has the prior rows too.
    """
    m, n = r.size, jac.shape[1]
    s2 = float(r @ r) / max(m - n, 1)
    return s2 * np.linalg.pinv(jac.T @ jac, rcond=1e-12)


COVARIANCE_SEEDS = tuple(range(7_101, 7_117))
"""Counter-noise seeds of the simulated noise behind the uncertainties (module docstring,
"Uncertainty"): 16 draws, so the spread is good to about 18 % (1 / sqrt(2 x 16))."""


def _simulated_spread(noises: Sequence[NDArray[np.complex128]], meas: NDArray[np.complex128],
                      n1: int, jac: NDArray[np.float64]) -> NDArray[np.float64]:
    """Spread of the fitted coordinates under simulated counter noise (linear response).

    For each noise draw n (orders 1..K of a simulated TSA minus the noise-free one, as the
    measurement holds it) the fit moves by du = -(J^T J)^+ J_d^T w n / ||X_meas||, J the
    Jacobian of the weighted residual (prior rows included), J_d its data rows and w the
    orders' noise weights of the fit (:func:`order_noise`). The rms of du over the draws is
    the fit's noise with the counter noise's real structure across orders and revolutions,
    not the white noise the Gauss-Newton covariance assumes.
    """
    scale = float(np.linalg.norm(meas))
    k = np.arange(1, meas.size + 1)
    sigma_c = float(np.sqrt(np.mean(to_real(meas[k % n1 != 0] / scale) ** 2)))
    sigma_k = order_noise(meas, n1) / scale
    w = np.tile(sigma_c / sigma_k, 2) if sigma_c > 0 and np.all(sigma_k > 0) \
        else np.ones(2 * meas.size)
    m = 2 * meas.size
    gain = np.linalg.pinv(jac.T @ jac, rcond=1e-12) @ jac[:m].T
    du = np.array([gain @ (w * to_real(n) / scale) for n in noises])
    return np.sqrt(np.mean(du ** 2, axis=0))


@one_blas_thread()
def fit_rig(baseline: HealthyBaseline, rig: Rig, max_order: int | None = None,
            params: Sequence[FitParameter] = FIT_PARAMETERS,
            models: Sequence[tuple[str, str]] = CANDIDATE_MODELS,
            progress: Callable[[str], None] | None = None,
            noise_draws: int | None = None,
            profile_steps: int = 0) -> CalibrationResult:
    """Fit the model's unknowns to a healthy TSA (see the module docstring).

    Args:
        baseline: The healthy recording's TSA and speed (:func:`healthy_baseline`).
        rig: The base rig (start values; geometry, material, stiffnesses kept).
        max_order: Highest shaft order fitted; None = 4 N1 (the monitor's band limit).
        params: Unknowns fitted.
        models: (te_mode, coupling) candidates.
        progress: Called with a short text after each stage.
        noise_draws: Simulated counter-noise draws behind the uncertainties (module
            docstring, "Uncertainty"); None = all of :data:`COVARIANCE_SEEDS`, 0 = the
            Gauss-Newton covariance alone.
        profile_steps: Profile fits per side of the weak direction (:func:`weak_profile`,
            e.g. :data:`PROFILE_STEPS`), whose widening then rescales the sigmas; 0 (the
            default, ``calibrate``'s) = none: over 24 seeds it changed no coverage for the
            better (module docstring, "What the coverage shows") and costs 3-10 s.

    Returns:
        The :class:`CalibrationResult`.
    """
    draws = COVARIANCE_SEEDS[:len(COVARIANCE_SEEDS) if noise_draws is None
                             else max(int(noise_draws), 0)]
    from gear_sim.encoder import CounterSettings
    from gear_sim.equations import ModelParameters, km_grid, stiffness_function
    from gear_te_monitor.curves import simulated_tsa

    n1 = rig.pinion.teeth
    order = 4 * n1 if max_order is None else int(max_order)
    at_speed = rig.with_values({'operation.pinion_speed_rpm': baseline.pinion_speed_rpm})
    meas = orders(baseline.tsa, order)
    km = km_grid(stiffness_function(at_speed, None, None), FIT_STEPS)
    lines = rig.encoder.lines
    base = base_values(at_speed)
    evals = 0
    fits: dict[tuple[str, str], tuple[dict[str, float], float]] = {}
    # Screening: every candidate from its damping grid, a short fit; then the full fit of
    # those within SCREEN_RATIO of the best (a wrong TE model stays far off: 0.11 vs 0.016).
    for te_mode, coupling in models:
        p0 = replace(ModelParameters.from_rig(at_speed), coupling=coupling)
        values, r, _, _, n, _ = _fit_one(meas, p0, km, order, te_mode, lines, params,
                                         base, base, None, max_nfev=SCREEN_NFEV)
        evals += n
        fits[(te_mode, coupling)] = (values, float(np.linalg.norm(r)))
    best = min(res for _, res in fits.values())
    for (te_mode, coupling), (values, res) in list(fits.items()):
        if res <= SCREEN_RATIO * best:
            p0 = replace(ModelParameters.from_rig(at_speed), coupling=coupling)
            values, r, _, _, n, _ = _fit_one(meas, p0, km, order, te_mode, lines, params,
                                             base, values, np.zeros_like(meas))
            evals += n
            fits[(te_mode, coupling)] = (values, float(np.linalg.norm(r)))
        if progress:
            progress(f'{te_mode}/{coupling}: residual {fits[(te_mode, coupling)][1]:.4f}')
    (te_mode, coupling), (values, _) = min(fits.items(), key=lambda kv: kv[1][1])
    p0 = replace(ModelParameters.from_rig(at_speed), coupling=coupling)
    fitted = at_speed
    r = r_w = jac = None
    # Defect correction with the exact noise-free chain (module docstring): one pass, the
    # fast chain is within 0.1 % of it.
    corr = np.zeros_like(meas)
    for _ in range(1):
        fitted = at_speed.with_values({**rig_values(values), 'model.te_mode': te_mode,
                                       'model.coupling': coupling})
        exact = orders(simulated_tsa(fitted, 0.0, 1, 0, counter=CounterSettings.ideal()),
                       order)
        corr = exact - model_tsa(apply_values(p0, values), km, order, te_mode, lines)
        values, r, r_w, jac, n, problem = _fit_one(meas, p0, km, order, te_mode, lines,
                                                   params, base, values, corr)
        evals += n
    assert r is not None and r_w is not None and jac is not None
    fitted = at_speed.with_values({**rig_values(values), 'model.te_mode': te_mode,
                                   'model.coupling': coupling})
    residual = float(np.linalg.norm(r))
    cov = _covariance(r_w, jac)
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    # Noise floor: the rig's counter on the fitted model over the same revolutions.
    # The counter alone: a graduation error in the base rig is not noise, so it is left out.
    counter_only = fitted.with_values({'encoder.graduation_error': 0.0})
    cache: dict = {}
    exact = simulated_tsa(counter_only, 0.0, 1, 0, counter=CounterSettings.ideal())
    floors = []
    # The simulated stream can start between index pulses and lose a revolution: simulate
    # two fewer and scale the rms as 1/sqrt(revolutions) (averaging white counter noise).
    n_sim = max(baseline.revolutions - 2, 1)
    shrink = math.sqrt(n_sim / baseline.revolutions)
    for seed in NOISE_SEEDS:
        noisy = simulated_tsa(counter_only, 0.0, n_sim, seed, response_cache=cache)
        floors.append(np.linalg.norm(orders(noisy - exact, order)) / np.linalg.norm(meas)
                      * shrink)
    noise = float(np.sqrt(np.mean(np.square(floors))))
    if draws:  # the fit's noise under the counter's real noise (module doc, "Uncertainty")
        noises = [shrink * orders(simulated_tsa(counter_only, 0.0, n_sim, seed,
                                                response_cache=cache, skip=j) - exact, order)
                  for j, seed in enumerate(draws)]
        sig = np.maximum(sig, _simulated_spread(noises, meas, n1, jac))
    profile = None
    if profile_steps > 0:  # the non-Gaussian weak direction (module doc, "Uncertainty")
        m, n_par = r_w.size, jac.shape[1]
        profile = weak_profile(problem, jac, float(r_w @ r_w) / max(m - n_par, 1),
                               profile_steps)
        sig = sig * profile.widening
    shown = rig_values(values)
    unc: dict[str, float] = {}
    for fp, s in zip(params, sig):
        unc[fp.key] = float(values[fp.key] * s) if fp.log else float(math.degrees(s))
    threshold = max(POOR_FACTOR * noise, POOR_MIN)
    status = 'ok' if residual <= threshold else 'poor'
    warning = ''
    if status == 'poor':
        warning = _what_did_not_fit(r, meas, n1, order, residual, noise)
    if progress:
        progress(f'chosen {te_mode}/{coupling}: residual {residual:.4f}, noise floor '
                 f'{noise:.4f}')
    return CalibrationResult(
        rig=fitted, values={k: float(v) for k, v in shown.items()}, uncertainties=unc,
        residual=residual, noise_floor=noise, threshold=threshold, status=status,
        te_mode=te_mode, coupling=coupling,
        candidates={f'{m}/{c}': res for (m, c), (_, res) in fits.items()},
        warning=warning, evaluations=evals, profile=profile)


def _what_did_not_fit(r: NDArray[np.float64], meas: NDArray[np.complex128], n1: int,
                      order: int, residual: float, noise: float) -> str:
    """One line: where the misfit lies (mesh harmonics or pinion-synchronous orders)."""
    half = r.size // 2
    z = r[:half] + 1j * r[half:]
    k = np.arange(1, order + 1)
    mesh = float(np.linalg.norm(z[k % n1 == 0]))
    other = float(np.linalg.norm(z[k % n1 != 0]))
    where = ('at the mesh harmonics (the model\'s mesh response: te_mode, coupling, '
             'damping, e(t) or the structure)' if mesh >= other else
             'at orders that are not mesh harmonics (pinion-synchronous content the model '
             'lacks: encoder graduation error, run-out, a tooth-to-tooth profile error)')
    return (f'calibration poor: residual {residual:.3f} > {POOR_FACTOR:g} x noise floor '
            f'{noise:.3f}; the misfit lies {where}')
