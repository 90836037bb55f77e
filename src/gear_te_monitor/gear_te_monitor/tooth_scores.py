"""Which tooth: the measured TSA matched against the model's crack signature (model.md 6.1).

A crack on pinion tooth k changes the TE speed the same way whichever tooth carries it, up
to a rotation by the tooth pitch w = 2 pi/N1: if s(theta) is the signature of a crack on
tooth 1 (the model's TSA with the crack minus the healthy TSA), a crack on tooth k gives
s(theta - (k-1) w). The score of tooth k is the normalised correlation (a cosine, in
[-1, 1]) of the measured TSA with the signature rotated to tooth k, both with the DC and the
mesh harmonics (orders m N1, which every tooth shares) removed and limited to the chain's
band (orders <= max_order). The signature includes whatever the crack makes the gear pair
do after the cracked tooth has left contact (the ringing of a lightly damped rig), so the
tooth is found where the whole response fits, not where the moving average is widest.

The score noise is that of one score under noise alone: with the TSA's noise power P_n per
shaft order (from the spread of the averaged revolutions, :func:`order_noise_power`), a
score's standard deviation is sqrt(sum_n |S_n|^2 P_n / 2) / (|X| |S|) (X: the TSA's
spectrum, S: the signature's). Everything here is a pure function of arrays; the
signature is simulated by :mod:`gear_te_monitor.tooth_template`. Angles in rad, signals in
m/s (any unit: the scores are dimensionless). Imports no ROS code.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * math.pi

MIN_Z = 5.0
"""The winner's score must exceed this many score-noise sigmas for any tooth decision: the
largest of N1 = 44 scores of noise alone passes 5 sigma with probability about 1e-5."""
MAX_RATIO = 0.8
"""A decision needs the runner-up's score at most this fraction of the winner's (issue 10's
"usable margin"): ``tooth_confidence = 1 - runner_up/winner >= 1 - MAX_RATIO``."""
MIN_FIT = 0.3
"""... and the winner's score at least this fraction of what a perfect fit would score with
the TSA's noise (:attr:`ToothScores.fit`): below it the model's signature fits no tooth (a
wrong ``encoder.index_offset_deg``, a model that does not describe the rig)."""
MIN_GAP_Z = 3.0
"""... and the winner ahead of the runner-up by this many standard deviations of the
difference of two scores (sqrt(2) score-noise sigmas), so noise cannot swap them."""

DECIDED = 'decided'
AMBIGUOUS = 'ambiguous'
UNDECIDED = 'undecided'


def prepared_spectrum(x: ArrayLike, n_teeth: int, max_order: int) -> NDArray[np.complex128]:
    """Orders 0..max_order of one revolution's rfft with DC and mesh harmonics set to 0.

    Args:
        x: One revolution, M samples on the uniform pinion-angle grid.
        n_teeth: Pinion teeth N1 (orders m N1 are removed).
        max_order: Highest shaft order kept, 1 <= max_order < M/2.

    Raises:
        ValueError: If ``x`` is not a finite 1-D array or ``max_order`` does not fit.
    """
    arr = np.asarray(x, dtype=np.float64)
    if arr.ndim != 1 or not np.all(np.isfinite(arr)):
        raise ValueError('a revolution must be a finite 1-D array')
    if not 1 <= int(max_order) < arr.size // 2:
        raise ValueError(f'max_order = {max_order} must be in 1..{arr.size // 2 - 1}')
    spec = np.fft.rfft(arr)[: int(max_order) + 1]
    spec[::int(n_teeth)] = 0.0
    return spec


@dataclass(frozen=True)
class SignatureTemplate:
    """The crack signature of tooth 1, in the order domain, rotated to every tooth.

    Attributes:
        n_teeth: Pinion teeth N1.
        n_samples: Samples per revolution M of the signals it matches.
        max_order: Highest shaft order used.
        spectrum: Prepared spectrum S_n of the tooth-1 signature (:func:`prepared_spectrum`).
        rotated: (N1, max_order + 1) conj(S_n exp(-i n (k-1) w)): row k-1 is tooth k, ready
            for one matrix-vector product per TSA.
        norm: |S| = sqrt(sum |S_n|^2).
        info: What it was made from (rig fingerprint, depth, speed), for reports.
    """

    n_teeth: int
    n_samples: int
    max_order: int
    spectrum: NDArray[np.complex128] = field(repr=False)
    rotated: NDArray[np.complex128] = field(repr=False)
    norm: float
    info: dict = field(default_factory=dict, compare=False)

    @classmethod
    def from_signal(cls, signature: ArrayLike, n_teeth: int, max_order: int,
                    info: dict | None = None) -> SignatureTemplate:
        """The template of a tooth-1 signature s(theta) (e.g. TSA(crack) - TSA(healthy)).

        Raises:
            ValueError: If the signature has no energy outside DC and the mesh harmonics.
        """
        sig = np.asarray(signature, dtype=np.float64)
        spec = prepared_spectrum(sig, n_teeth, max_order)
        norm = float(np.linalg.norm(spec))
        if not norm > 1e-9 * float(np.linalg.norm(np.fft.rfft(sig))):  # rounding only
            raise ValueError('the crack signature has no energy outside the mesh harmonics')
        orders = np.arange(spec.size)
        shifts = np.arange(int(n_teeth)) * (TWO_PI / int(n_teeth))
        rotated = np.conj(spec[None, :] * np.exp(-1j * np.outer(shifts, orders)))
        return cls(int(n_teeth), sig.size, int(max_order), spec, rotated, norm, dict(info or {}))


def order_noise_power(revolutions: ArrayLike, n_teeth: int,
                      max_order: int) -> NDArray[np.float64]:
    """Noise power P_n of the TSA's prepared spectrum per order, from its revolutions.

    P_n = sum_j |R_jn - mean_j R_jn|^2 / ((J - 1) J): the spread of the J averaged
    revolutions' spectra R_jn about their mean, divided by J (the TSA is their mean). What
    is synchronous with the pinion (the crack, the mesh) cancels in the spread; counter
    noise, jitter and what the gear's turning adds remain. Missing samples (NaN) are filled
    by :func:`gear_te_monitor.tsa.fill_missing` first.

    Args:
        revolutions: (J, M) revolutions behind the TSA, J >= 2.
        n_teeth: Pinion teeth N1.
        max_order: Highest shaft order used.

    Returns:
        P_n for orders 0..max_order, (max_order + 1,), unit of the spectrum squared (0 at DC
        and the mesh harmonics).
    """
    from gear_te_monitor.tsa import fill_missing

    revs = np.asarray(revolutions, dtype=np.float64)
    if revs.ndim != 2 or revs.shape[0] < 2:
        raise ValueError('order_noise_power needs (J, M) revolutions with J >= 2')
    if not np.all(np.isfinite(revs)):
        revs = np.array([fill_missing(r) if np.isnan(r).any() else r for r in revs])
    return spectral_noise_power(np.fft.rfft(revs, axis=1), n_teeth, max_order)


def spectral_noise_power(spectra: NDArray[np.complex128], n_teeth: int,
                         max_order: int) -> NDArray[np.float64]:
    """:func:`order_noise_power` from the revolutions' rfft coefficients, oldest first.

    Args:
        spectra: (J, >= max_order + 1) rfft coefficients of orders 0, 1, ... of the J >= 2
            revolutions behind the TSA (NaN samples filled before the transform), e.g. the
            long detection average's (``detection.OrderAccumulator.newest``), so a
            diagnosis transforms no revolution twice.
        n_teeth: Pinion teeth N1.
        max_order: Highest shaft order used.

    Returns:
        P_n for orders 0..max_order (0 at DC and the mesh harmonics).
    """
    spec = np.array(spectra[:, : int(max_order) + 1], dtype=np.complex128)
    if spec.ndim != 2 or spec.shape[0] < 2 or spec.shape[1] != int(max_order) + 1:
        raise ValueError('spectral_noise_power needs (J, max_order + 1) spectra with J >= 2')
    spec[:, ::int(n_teeth)] = 0.0
    dev = spec - spec.mean(axis=0)
    j = spec.shape[0]
    return np.sum(dev.real ** 2 + dev.imag ** 2, axis=0) / ((j - 1) * j)


@dataclass(frozen=True)
class ToothScores:
    """The score of every candidate tooth for one TSA (module docstring).

    Attributes:
        scores: (N1,) normalised correlations, index k-1 for tooth k, in [-1, 1].
        noise: Standard deviation of one score under noise alone (same unit); NaN when
            unknown.
        best: Best tooth, 1-based.
        runner_up: Second-best tooth, 1-based.
        noise_estimated: True when ``noise`` came from the TSA itself (no revolutions
            given: white noise of mean power median_n |X_n|^2 / ln 2, an upper bound with
            a crack present).
        noise_fraction: Share of the TSA's energy |X|^2 (in the scored orders) that its
            noise accounts for, sum_n P_n / |X|^2, in [0, 1] (NaN when unknown).
        template: The template scored against (for figures: :meth:`fitted`).
        spectrum: The TSA's prepared spectrum X_n that was scored.
    """

    scores: NDArray[np.float64] = field(repr=False)
    noise: float
    best: int
    runner_up: int
    noise_estimated: bool = False
    noise_fraction: float = math.nan
    template: SignatureTemplate | None = field(default=None, repr=False, compare=False)
    spectrum: NDArray[np.complex128] | None = field(default=None, repr=False, compare=False)

    def fitted(self, tooth: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(measured, fitted) on the TSA's grid, in the TSA's unit.

        The scored TSA residual, and the least-squares multiple of the signature rotated
        to ``tooth``.
        """
        if self.template is None or self.spectrum is None:
            raise ValueError('these scores carry no template')
        t = self.template
        n = t.n_samples // 2 + 1
        meas = np.zeros(n, dtype=np.complex128)
        meas[: self.spectrum.size] = self.spectrum
        rot = np.zeros(n, dtype=np.complex128)
        rot[: t.spectrum.size] = np.conj(t.rotated[tooth - 1])
        gain = float(np.real(np.vdot(rot, meas))) / (t.norm ** 2)
        return np.fft.irfft(meas, t.n_samples), gain * np.fft.irfft(rot, t.n_samples)

    @property
    def best_score(self) -> float:
        """The winner's score."""
        return float(self.scores[self.best - 1])

    @property
    def runner_up_score(self) -> float:
        """The runner-up's score."""
        return float(self.scores[self.runner_up - 1])

    @property
    def z(self) -> float:
        """The winner's score in score-noise sigmas (NaN when the noise is unknown)."""
        return self.best_score / self.noise if self.noise > 0 else math.nan

    @property
    def fit(self) -> float:
        """The winner's score over the score of a perfect fit in this noise, sqrt(1 - f).

        A TSA made of the signature at tooth k plus noise that holds a share f of its energy
        scores about sqrt(1 - f) at tooth k; ``fit`` near 1 means the model's signature
        explains the TSA's non-noise part, near 0 that it explains none of it. NaN when the
        noise is unknown or accounts for everything.
        """
        room = 1.0 - self.noise_fraction
        return self.best_score / math.sqrt(room) if room > 0 else math.nan

    @property
    def confidence(self) -> float:
        """``tooth_confidence`` = 1 - runner-up / winner, in [0, 1] (NaN: winner <= 0).

        0 is a tie; 1 means the signature matches no other tooth at all. Issue 10's
        usable margin (runner-up <= 80 % of the winner) is confidence >= 0.2.
        """
        return margin_confidence(self.best_score, self.runner_up_score)


def margin_confidence(best: float, runner_up: float) -> float:
    """``tooth_confidence`` of two scores: 1 - runner-up / winner in [0, 1] (NaN: winner <= 0)."""
    if not best > 0.0:
        return math.nan
    return float(min(1.0, max(0.0, 1.0 - runner_up / best)))


def margin_problem(best: float, runner_up: float, noise: float, max_ratio: float = MAX_RATIO,
                   min_gap_z: float = MIN_GAP_Z) -> str:
    """Why the winner cannot be told from the runner-up, '' when it can (docs/model.md 6.1).

    The one margin rule of every tooth decision: the runner-up at most ``max_ratio`` of the
    winner and ``min_gap_z`` sqrt(2) ``noise`` below it (the difference of two scores of
    noise ``noise`` has noise sqrt(2) ``noise``). ``noise`` is 1 for z-scores.
    """
    conf = margin_confidence(best, runner_up)
    gap = (best - runner_up) / (math.sqrt(2.0) * noise)
    if conf >= 1.0 - max_ratio and gap >= min_gap_z:
        return ''
    return f'tooth margin too small (confidence {conf:.2f}, {gap:.1f} sigma apart)'


def tooth_scores(tsa_x: ArrayLike, template: SignatureTemplate,
                 noise_power: ArrayLike | None = None,
                 baseline: ArrayLike | None = None) -> ToothScores:
    """Score every tooth: the TSA against the signature rotated to it (module docstring).

    Args:
        tsa_x: TSA of one revolution, M = ``template.n_samples`` samples [m/s].
        template: The model's signature (:class:`SignatureTemplate`).
        noise_power: P_n of :func:`order_noise_power` for this TSA; None estimates a white
            noise floor from the TSA (:attr:`ToothScores.noise_estimated`).
        baseline: A healthy TSA of the same rig and encoders to subtract first (e.g. the
            calibration's baseline); None uses the TSA as it is.

    Returns:
        The :class:`ToothScores`.

    Raises:
        ValueError: On a TSA of the wrong length or a non-finite one.
    """
    x = np.asarray(tsa_x, dtype=np.float64)
    if x.shape != (template.n_samples,):
        raise ValueError(f'TSA has shape {x.shape}, the template {template.n_samples} samples')
    if baseline is not None:
        x = x - np.asarray(baseline, dtype=np.float64)
    spec = prepared_spectrum(x, template.n_teeth, template.max_order)
    energy = float(np.linalg.norm(spec))
    estimated = noise_power is None
    if estimated:
        inside = np.abs(spec[1:]) ** 2
        inside = inside[np.arange(1, spec.size) % template.n_teeth != 0]
        # |X_n|^2 of complex Gaussian noise is exponential: its median is ln 2 times its mean.
        floor = float(np.median(inside)) / math.log(2.0) if inside.size else 0.0
        power = np.full(spec.size, floor)
    else:
        power = np.asarray(noise_power, dtype=np.float64)
        if power.shape != spec.shape:
            raise ValueError(f'noise_power has shape {power.shape}, expected {spec.shape}')
    if not energy > 0.0:
        scores = np.zeros(template.n_teeth)
        noise = fraction = math.nan
    else:
        # einsum, not a BLAS matrix product: OpenBLAS may thread a product this size,
        # and its threads wait for free cores on a loaded machine (ms, not us).
        scores = np.einsum('kn,n->k', template.rotated, spec).real / (energy * template.norm)
        var = float(np.sum(np.abs(template.spectrum) ** 2 * power)) / 2.0
        noise = math.sqrt(var) / (energy * template.norm)
        fraction = min(1.0, float(np.sum(power[1:])) / energy ** 2)
    order = np.argsort(-scores, kind='stable')
    return ToothScores(scores, noise, int(order[0]) + 1, int(order[1]) + 1, estimated,
                       fraction, template, spec)


@dataclass(frozen=True)
class ToothDecision:
    """What the scores allow one to say (module docstring; thresholds in the constants).

    Attributes:
        status: ``decided`` (one tooth), ``ambiguous`` (the winner or the runner-up: too
            small a margin) or ``undecided`` (no tooth signature above the noise).
        tooth: The winner (best guess when ambiguous), 0 when undecided.
        runner_up: The runner-up, 0 when undecided.
        confidence: ``tooth_confidence``, see :attr:`ToothScores.confidence`.
        reason: One line saying why it is not decided ('' when decided).
        misfit: Undecided because a signature is there but fits no tooth (wrong
            ``encoder.index_offset_deg``, model mismatch), not for want of signal.
    """

    status: str
    tooth: int
    runner_up: int
    confidence: float
    reason: str = ''
    misfit: bool = False

    @property
    def teeth_text(self) -> str:
        """``tooth 15``, ``tooth 14 or 15`` (ambiguous, ascending) or '' (undecided)."""
        if self.status == DECIDED:
            return f'tooth {self.tooth}'
        if self.status == AMBIGUOUS:
            a, b = sorted((self.tooth, self.runner_up))
            return f'tooth {a} or {b}'
        return ''


def decide_tooth(scores: ToothScores, min_z: float = MIN_Z, max_ratio: float = MAX_RATIO,
                 min_gap_z: float = MIN_GAP_Z, min_fit: float = MIN_FIT) -> ToothDecision:
    """Decide the tooth from the scores, or say that the margin or the signal is too small.

    * undecided: the winner's score is below ``min_z`` score-noise sigmas (or the noise
      is unknown): nothing in the TSA looks like a cracked tooth; or its :attr:`fit` is
      below ``min_fit``: something is there, but the model's signature fits no tooth;
    * ambiguous: runner-up / winner > ``max_ratio`` or winner - runner-up below
      ``min_gap_z`` sqrt(2) sigmas;
    * decided otherwise.
    """
    conf = scores.confidence
    z = scores.z
    if not (math.isfinite(z) and z >= min_z):
        zt = f'{z:.1f}' if math.isfinite(z) else 'unknown'
        return ToothDecision(UNDECIDED, 0, 0, conf,
                             f'no tooth signature above the noise (best tooth {scores.best} '
                             f'at {zt} sigma, needs {min_z:g})')
    if scores.fit < min_fit:
        return ToothDecision(UNDECIDED, 0, 0, conf,
                             f"the model's crack signature fits no tooth (fit {scores.fit:.2f}, "
                             f'needs {min_fit:g}): check encoder.index_offset_deg and the rig '
                             'model', misfit=True)
    problem = margin_problem(scores.best_score, scores.runner_up_score, scores.noise,
                             max_ratio, min_gap_z)
    if problem:
        return ToothDecision(AMBIGUOUS, scores.best, scores.runner_up, conf, problem)
    return ToothDecision(DECIDED, scores.best, scores.runner_up, conf)


def tooth_decision(tsa_x: ArrayLike, template: SignatureTemplate | None,
                   noise_power: ArrayLike | None = None, degenerate: bool = False
                   ) -> tuple[ToothScores | None, ToothDecision | None]:
    """The scores of every tooth and the decision they allow (the pipeline's one call).

    (None, None) without a template; a degenerate TSA (all zero) is undecided.
    """
    if template is None:
        return None, None
    scores = tooth_scores(tsa_x, template, noise_power)
    if degenerate:
        return scores, ToothDecision(UNDECIDED, 0, 0, math.nan, 'the TSA is flat')
    return scores, decide_tooth(scores)


def signature_shift(tsa_x: ArrayLike, template: SignatureTemplate, tooth: int,
                    resolution: float = math.radians(0.05)) -> float:
    """Rotation [rad] of the tooth-``tooth`` signature that fits the TSA best, in (-w/2, w/2].

    The correlation is evaluated on a fine grid of rotations around tooth ``tooth``'s
    position; a rig whose ``encoder.index_offset_deg`` is wrong by d shows d here (the
    crack's signature sits d further on than the rig file says).
    """
    spec = prepared_spectrum(np.asarray(tsa_x, dtype=np.float64), template.n_teeth,
                             template.max_order)
    w = TWO_PI / template.n_teeth
    shifts = (tooth - 1) * w + np.arange(-0.5 * w + resolution, 0.5 * w + resolution / 2,
                                         resolution)
    orders = np.arange(spec.size)
    corr = (np.conj(template.spectrum[None, :] * np.exp(-1j * np.outer(shifts, orders)))
            @ spec).real
    return float(shifts[int(np.argmax(corr))] - (tooth - 1) * w)
