"""Moving-average crack localiser (paper eqs. 21-23, model.md section 6).

The TSA of the TE speed over one pinion revolution is rectified, smoothed by a centred boxcar
one mesh period wide (eq. 21), and the region where the smoothed signal rises above its
baseline is taken as the crack zone. Its edges are corrected by half a window (eqs. 22-23)
and matched against the pinion tooth contact zones (paper Fig. 10) to name the cracked tooth.

All angles are pinion angles in radians. Degrees appear only in the ``*_deg`` properties
meant for reports and messages. The module imports no ROS code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * math.pi

#: Default detection factor on the robust spread: P >= DETECT_SIGMA * sigma0.
DETECT_SIGMA = 6.0
#: Default detection factor on the baseline: P >= DETECT_REL * mu0.
DETECT_REL = 0.002
#: Default threshold factor on the robust spread: tau >= mu0 + THRESH_SIGMA * sigma0.
THRESH_SIGMA = 3.0
#: Default threshold fraction of the peak: tau >= mu0 + THRESH_REL * P.
THRESH_REL = 0.05
#: Default merge gap as a fraction of the window: gaps < MERGE_GAP_FRAC * w are bridged.
MERGE_GAP_FRAC = 0.25
#: Scale factor turning a median absolute deviation into a Gaussian standard deviation.
MAD_TO_SIGMA = 1.4826
#: Two tooth scores closer than this are a tie, broken by the centre distance (section 6).
TIE_TOLERANCE = 0.02


def mesh_window(n_teeth: int) -> float:
    """Moving-average window width w = 2*pi/N1 in rad (eq. 21, there in degrees).

    Args:
        n_teeth: Number of pinion teeth N1.

    Returns:
        The window width in rad, one mesh period expressed as pinion angle.

    Raises:
        ValueError: If ``n_teeth`` is not a positive integer.
    """
    if int(n_teeth) != n_teeth or n_teeth < 1:
        raise ValueError(f"n_teeth must be a positive integer, got {n_teeth!r}")
    return TWO_PI / int(n_teeth)


def moving_average(x_abs: ArrayLike, n_teeth: int) -> NDArray[np.float64]:
    """Exact centred boxcar average, one mesh period wide, of a periodic signal (eq. 21).

    The window w = 2*pi/N1 spans M/N1 samples, which is not an integer in general (81.8 for
    M = 3600, N1 = 44). The average is therefore taken of the band-limited interpolant of
    the samples: shaft order k is multiplied by the boxcar's transfer function
    H(k) = sinc(k w / 2 pi) = sinc(k / N1), with sinc(u) = sin(pi u)/(pi u). H vanishes at
    every mesh order k = N1 m (m >= 1), so a signal made only of mesh harmonics gives a
    constant equal to its mean.

    The filter is linear; the caller passes |x| as in the paper (section 6). One revolution
    is assumed to span the samples exactly (period 2*pi).

    Args:
        x_abs: Samples of one revolution on a uniform angle grid, normally |TSA|.
        n_teeth: Number of pinion teeth N1.

    Returns:
        The moving average at the same sample angles, same unit as the input.

    Raises:
        ValueError: If the input is not a finite 1-D array of at least two samples.
    """
    x = np.asarray(x_abs, dtype=np.float64)
    if x.ndim != 1 or x.size < 2:
        raise ValueError("moving_average needs a 1-D array of at least two samples")
    if not np.all(np.isfinite(x)):
        raise ValueError("moving_average input contains non-finite values")
    mesh_window(n_teeth)  # validates n_teeth
    return np.fft.irfft(np.fft.rfft(x) * _boxcar_transfer(x.size, int(n_teeth)), n=x.size)


@lru_cache(maxsize=16)
def _boxcar_transfer(n_samples: int, n_teeth: int) -> NDArray[np.float64]:
    """H(k) = sinc(k / N1) for orders 0..M/2 (read-only, one per grid and pinion)."""
    orders = np.arange(n_samples // 2 + 1, dtype=np.float64)
    transfer = np.sinc(orders / float(n_teeth))
    transfer.setflags(write=False)
    return transfer


def correct_zone(alpha1: float, alpha2: float, n_teeth: int) -> tuple[float, float, bool]:
    """Half-window correction of the observed zone edges (eqs. 22-23).

    alpha1c = alpha1 + w/2 and alpha2c = alpha2 - w/2. If the observed zone is narrower than
    one window (alpha2c < alpha1c), both edges are set to the midpoint (alpha1 + alpha2)/2 and
    the zone is flagged narrow (section 6).

    Args:
        alpha1: Observed start of the zone in rad.
        alpha2: Observed end of the zone in rad, alpha2 >= alpha1 (unwrapped across 2*pi).
        n_teeth: Number of pinion teeth N1.

    Returns:
        (alpha1c, alpha2c, narrow), angles in rad.
    """
    half = 0.5 * mesh_window(n_teeth)
    a1c = alpha1 + half
    a2c = alpha2 - half
    if a2c < a1c:
        mid = 0.5 * (alpha1 + alpha2)
        return mid, mid, True
    return a1c, a2c, False


@dataclass(frozen=True)
class CrackZone:
    """Outcome of the zone rule of section 6 on one moving average.

    Attributes:
        detected: True when the peak passes the detection test.
        baseline: mu0 = median(m), unit of the signal.
        spread: sigma0 = 1.4826 * median|m - mu0|, unit of the signal.
        peak: P = m[p] - mu0, peak height above the baseline.
        peak_angle: Angle of the peak sample p in rad, in [0, 2*pi).
        threshold: tau = mu0 + max(thresh_sigma sigma0, thresh_rel P) (NaN when the
            detection test failed).
        alpha1: Angle of the run's first sample in rad, in [0, 2*pi) (NaN when not detected).
        alpha2: Angle of the run's last sample in rad, alpha2 >= alpha1 (may exceed 2*pi when
            the zone wraps through 0) (NaN when not detected).
        start: Corrected start alpha1c in rad (eq. 22), in [0, 2*pi) (NaN when not detected).
        end: Corrected end alpha2c in rad (eq. 23), end >= start (NaN when not detected).
        narrow: True when the observed zone was narrower than one window.
    """

    detected: bool
    baseline: float
    spread: float
    peak: float
    peak_angle: float
    threshold: float = math.nan
    alpha1: float = math.nan
    alpha2: float = math.nan
    start: float = math.nan
    end: float = math.nan
    narrow: bool = False


def _uniform_step(angles: NDArray[np.float64]) -> float:
    """Return the sample spacing of a uniform grid covering one revolution."""
    step = TWO_PI / angles.size
    steps = np.diff(np.unwrap(angles))
    if not np.allclose(steps, step, rtol=1e-6, atol=1e-9):
        raise ValueError("angles must be a uniform grid of one revolution (spacing 2*pi/M)")
    return step


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Circular runs of True as (first index, length), first indices sorted ascending."""
    n = mask.size
    if mask.all():
        return [(0, n)]
    if not mask.any():
        return []
    # Start scanning just after a False sample so no run is cut by the array end.
    origin = int(np.flatnonzero(~mask)[0])
    rolled = np.roll(mask, -origin)
    edges = np.diff(np.concatenate(([0], rolled.astype(np.int8), [0])))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    runs = [((int(s) + origin) % n, int(e - s)) for s, e in zip(starts, stops, strict=True)]
    return sorted(runs)


def find_crack_zone(
    m: ArrayLike,
    angles: ArrayLike,
    n_teeth: int,
    *,
    detect_sigma: float = DETECT_SIGMA,
    detect_rel: float = DETECT_REL,
    thresh_sigma: float = THRESH_SIGMA,
    thresh_rel: float = THRESH_REL,
    merge_gap_frac: float = MERGE_GAP_FRAC,
) -> CrackZone:
    """Apply the zone rule of section 6 to a moving average (eqs. 22-23 for the correction).

    * Baseline mu0 = median(m); spread sigma0 = 1.4826 median|m - mu0|.
    * Peak p = argmax m, P = m[p] - mu0. Detected iff P > 0 and
      P >= max(detect_sigma sigma0, detect_rel mu0).
    * Threshold tau = mu0 + max(thresh_sigma sigma0, thresh_rel P).
    * Zone: the maximal circular run of samples with m > tau that contains p. Neighbouring
      runs are merged while the gap between them is shorter than merge_gap_frac * w; a gap is
      measured as (number of sub-threshold samples) * (sample spacing).
    * alpha1, alpha2: angles of the zone's first and last samples; then the half-window
      correction of :func:`correct_zone`.

    The ``P > 0`` guard only rejects a flat signal (P = sigma0 = mu0 = 0), for which the rule
    as written would report a zone.

    Args:
        m: Moving average of one revolution (see :func:`moving_average`).
        angles: Sample angles in rad, a uniform grid of one revolution (any start).
        n_teeth: Number of pinion teeth N1 (sets w = 2*pi/N1).
        detect_sigma: Detection factor on sigma0 (default 6).
        detect_rel: Detection factor on mu0 (default 0.002).
        thresh_sigma: Threshold factor on sigma0 (default 3).
        thresh_rel: Threshold fraction of P (default 0.05).
        merge_gap_frac: Largest bridged gap as a fraction of w (default 1/4, strict).

    Returns:
        The :class:`CrackZone`; its angle fields are NaN when nothing was detected.

    Raises:
        ValueError: If the arrays do not match or the grid is not uniform.
    """
    return _zone_rule(m, angles, n_teeth, None, detect_sigma, detect_rel, thresh_sigma,
                      thresh_rel, merge_gap_frac)


def _zone_rule(m: ArrayLike, angles: ArrayLike, n_teeth: int, step: float | None,
               detect_sigma: float, detect_rel: float, thresh_sigma: float,
               thresh_rel: float, merge_gap_frac: float) -> CrackZone:
    """:func:`find_crack_zone`; ``step`` given: ``angles`` is known to be that uniform grid."""
    mv = np.asarray(m, dtype=np.float64)
    ang = np.asarray(angles, dtype=np.float64)
    if mv.ndim != 1 or mv.shape != ang.shape or mv.size < 4:
        raise ValueError("m and angles must be 1-D arrays of the same length (>= 4)")
    if not (np.all(np.isfinite(mv)) and np.all(np.isfinite(ang))):
        raise ValueError("m and angles must be finite")
    width = mesh_window(n_teeth)
    if step is None:
        step = _uniform_step(ang)
    n = mv.size

    mu0 = float(np.median(mv))
    sigma0 = MAD_TO_SIGMA * float(np.median(np.abs(mv - mu0)))
    p = int(np.argmax(mv))
    peak = float(mv[p]) - mu0
    peak_angle = float(np.mod(ang[p], TWO_PI))
    if not (peak > 0.0 and peak >= max(detect_sigma * sigma0, detect_rel * mu0)):
        return CrackZone(False, mu0, sigma0, peak, peak_angle)

    tau = mu0 + max(thresh_sigma * sigma0, thresh_rel * peak)
    if not mv[p] > tau:
        # Only reachable with detect_sigma <= thresh_sigma: the peak itself is sub-threshold.
        return CrackZone(False, mu0, sigma0, peak, peak_angle, threshold=tau)
    runs = _runs(mv > tau)
    # The run holding p: runs are sorted by first index; p may sit in a run that wraps.
    idx = next(i for i, (s, ln) in enumerate(runs) if (p - s) % n < ln)
    first, length = runs[idx]
    max_gap = merge_gap_frac * width
    n_runs = len(runs)
    # Merge forward (increasing angle) and backward while gaps are below w/4.
    merged_fwd = 0
    while merged_fwd + 1 < n_runs:
        nxt_first, nxt_len = runs[(idx + merged_fwd + 1) % n_runs]
        gap = (nxt_first - (first + length)) % n
        if gap * step >= max_gap or length + gap + nxt_len > n:
            break
        length += gap + nxt_len
        merged_fwd += 1
    merged_bwd = 0
    while merged_fwd + merged_bwd + 1 < n_runs:
        prv_first, prv_len = runs[(idx - merged_bwd - 1) % n_runs]
        gap = (first - (prv_first + prv_len)) % n
        if gap * step >= max_gap or length + gap + prv_len > n:
            break
        length += gap + prv_len
        first = prv_first
        merged_bwd += 1

    alpha1 = float(np.mod(ang[first], TWO_PI))
    alpha2 = alpha1 + (length - 1) * step
    a1c, a2c, narrow = correct_zone(alpha1, alpha2, n_teeth)
    shift = math.floor(a1c / TWO_PI) * TWO_PI
    return CrackZone(
        detected=True,
        baseline=mu0,
        spread=sigma0,
        peak=peak,
        peak_angle=peak_angle,
        threshold=tau,
        alpha1=alpha1,
        alpha2=alpha2,
        start=a1c - shift,
        end=a2c - shift,
        narrow=narrow,
    )


def _overlap(a0: float, a1: float, b0: float | np.ndarray,
             b1: float | np.ndarray) -> float | np.ndarray:
    """Length of the intersection of circular intervals [a0, a1] and [b0, b1] in rad.

    Each interval is given by a start and an end >= start; its length must not exceed 2*pi.
    ``b0`` and ``b1`` may be arrays (one interval per element, e.g. every tooth's zone).
    """
    a_shift = math.floor(a0 / TWO_PI) * TWO_PI
    a0, a1 = a0 - a_shift, a1 - a_shift
    b0 = np.asarray(b0, dtype=np.float64)
    b_shift = np.floor(b0 / TWO_PI) * TWO_PI
    b0, b1 = b0 - b_shift, np.asarray(b1, dtype=np.float64) - b_shift
    # Both starts now lie in [0, 2 pi); shifts of B by -1, 0, +1 turns cover every overlap.
    total = np.zeros_like(b0)
    for turn in (-1, 0, 1):
        total += np.maximum(0.0, np.minimum(a1, b1 + turn * TWO_PI)
                            - np.maximum(a0, b0 + turn * TWO_PI))
    return total


def _contains(b0: float, b1: float, point: float) -> bool:
    """True when ``point`` lies in the circular interval [b0, b1] (end >= start)."""
    return (point - b0) % TWO_PI <= (b1 - b0) + 1e-12


def circular_distance(a: float, b: float) -> float:
    """Smallest angular distance between two angles in rad, in [0, pi]."""
    d = (a - b) % TWO_PI
    return min(d, TWO_PI - d)


@dataclass(frozen=True)
class ToothMatch:
    """Result of matching a corrected zone against the tooth contact zones (section 6).

    Attributes:
        tooth: Winning pinion tooth, 1-based; 0 when no tooth scores above zero.
        score: Coverage |Z_k ∩ C|/|C| of the winner (1 or 0 for a point zone).
        runner_up: Second-best tooth, 1-based; 0 when there is none.
        runner_up_score: Its score.
        scores: Score of every tooth, index k-1 for tooth k.
    """

    tooth: int
    score: float
    runner_up: int
    runner_up_score: float
    scores: NDArray[np.float64] = field(repr=False, compare=False)


def _contact_zones_array(contact_zones: ArrayLike) -> NDArray[np.float64]:
    zones = np.asarray(contact_zones, dtype=np.float64)
    if zones.ndim != 2 or zones.shape[1] != 2 or zones.shape[0] < 1:
        raise ValueError("contact_zones must be an (N1, 2) array of [start, end] in rad")
    spans = zones[:, 1] - zones[:, 0]
    if not (np.all(np.isfinite(zones)) and np.all(spans > 0) and np.all(spans <= TWO_PI)):
        raise ValueError("each contact zone needs 0 < end - start <= 2*pi")
    return zones


def identify_tooth(zone: tuple[float, float], contact_zones: ArrayLike) -> ToothMatch:
    """Name the tooth whose contact zone best covers the corrected crack zone (section 6).

    The score of tooth k is the coverage |Z_k ∩ C|/|C| of C = [start, end] (circular
    intervals). For a point zone (end == start, e.g. a narrow zone) the score is 1 if the
    point lies in Z_k and 0 otherwise. Scores within 0.02 of the best are a tie, broken by
    the smallest circular distance between the centre of Z_k and the centre of C. The
    runner-up is chosen the same way among the remaining teeth.

    Args:
        zone: (start, end) of the corrected zone in rad, end >= start, end - start <= 2*pi.
        contact_zones: (N1, 2) array; row k-1 is [theta_s,k, theta_e,k] of tooth k in rad
            (theta_s,k = (k-1) w + theta_off, theta_e,k = theta_s,k + eps_gamma w).

    Returns:
        The :class:`ToothMatch`.

    Raises:
        ValueError: On malformed inputs.
    """
    zones = _contact_zones_array(contact_zones)
    c0, c1 = float(zone[0]), float(zone[1])
    if not (math.isfinite(c0) and math.isfinite(c1)) or c1 < c0 or c1 - c0 > TWO_PI:
        raise ValueError("zone must be finite with start <= end <= start + 2*pi")
    width = c1 - c0
    if width > 0.0:
        scores = _overlap(c0, c1, zones[:, 0], zones[:, 1]) / width
    else:
        scores = np.array([1.0 if _contains(z0, z1, c0) else 0.0 for z0, z1 in zones])
    centre = 0.5 * (c0 + c1)
    d = np.mod(0.5 * (zones[:, 0] + zones[:, 1]) - centre, TWO_PI)  # circular_distance
    dist = np.minimum(d, TWO_PI - d)

    def pick(candidates: NDArray[np.intp]) -> int:
        best = float(np.max(scores[candidates]))
        tied = candidates[scores[candidates] >= best - TIE_TOLERANCE]
        return int(tied[np.argmin(dist[tied])])

    everyone = np.arange(zones.shape[0])
    if float(np.max(scores)) <= 0.0:
        return ToothMatch(0, 0.0, 0, 0.0, scores)
    win = pick(everyone)
    rest = everyone[everyone != win]
    rest = rest[scores[rest] > 0.0]
    if rest.size == 0:
        return ToothMatch(win + 1, float(scores[win]), 0, 0.0, scores)
    second = pick(rest)
    return ToothMatch(win + 1, float(scores[win]), second + 1, float(scores[second]), scores)


@dataclass(frozen=True)
class LocaliserResult:
    """Everything the localiser found in one TSA (section 6).

    Attributes:
        detected: True when a localised fault was found.
        moving_average: The moving average of |TSA| (eq. 21), one value per sample.
        alpha1: Observed zone start in rad (NaN when not detected).
        alpha2: Observed zone end in rad, >= alpha1 (NaN when not detected).
        zone: Corrected zone [alpha1c, alpha2c] in rad (eqs. 22-23), start in [0, 2*pi),
            end >= start; NaNs when not detected.
        narrow: True when the observed zone was narrower than one window.
        tooth_id: Cracked pinion tooth, 1-based; 0 when none.
        score: The tooth's coverage score (0 when none).
        runner_up: Second-best tooth, 0 when none.
        runner_up_score: Its score.
        peak: Peak height P above the baseline.
        peak_angle: Angle of the peak in rad.
        baseline: mu0 = median of the moving average.
        spread: sigma0, the MAD-based spread of the moving average.
    """

    detected: bool
    moving_average: NDArray[np.float64] = field(repr=False, compare=False)
    alpha1: float
    alpha2: float
    zone: NDArray[np.float64] = field(compare=False)
    narrow: bool
    tooth_id: int
    score: float
    runner_up: int
    runner_up_score: float
    peak: float
    peak_angle: float
    baseline: float
    spread: float

    @property
    def zone_start_deg(self) -> float:
        """Corrected zone start in degrees (NaN when not detected)."""
        return math.degrees(float(self.zone[0]))

    @property
    def zone_end_deg(self) -> float:
        """Corrected zone end in degrees, >= start (NaN when not detected)."""
        return math.degrees(float(self.zone[1]))


def localise(
    tsa: ArrayLike,
    n_teeth: int,
    contact_zones: ArrayLike,
    *,
    angle_start: float = 0.0,
    detect_sigma: float = DETECT_SIGMA,
    detect_rel: float = DETECT_REL,
    thresh_sigma: float = THRESH_SIGMA,
    thresh_rel: float = THRESH_REL,
    merge_gap_frac: float = MERGE_GAP_FRAC,
) -> LocaliserResult:
    """Locate the cracked tooth from the TSA of the TE speed (eqs. 21-23, section 6).

    Computes the moving average of |tsa| (:func:`moving_average`), applies the zone rule
    (:func:`find_crack_zone`) and, when a zone is found, matches it against the contact
    zones (:func:`identify_tooth`).

    Args:
        tsa: TSA of one revolution, M samples at angles angle_start + i 2 pi / M.
        n_teeth: Number of pinion teeth N1.
        contact_zones: (N1, 2) array of tooth contact zones [start, end] in rad.
        angle_start: Angle of sample 0 in rad.
        detect_sigma: See :func:`find_crack_zone`.
        detect_rel: See :func:`find_crack_zone`.
        thresh_sigma: See :func:`find_crack_zone`.
        thresh_rel: See :func:`find_crack_zone`.
        merge_gap_frac: See :func:`find_crack_zone`.

    Returns:
        The :class:`LocaliserResult`.
    """
    x = np.asarray(tsa, dtype=np.float64)
    zones = _contact_zones_array(contact_zones)
    if zones.shape[0] != n_teeth:
        raise ValueError(f"contact_zones has {zones.shape[0]} rows, expected N1 = {n_teeth}")
    mv = moving_average(np.abs(x), n_teeth)
    angles = angle_start + np.arange(x.size) * (TWO_PI / x.size)
    # The grid is uniform by construction: the zone rule skips find_crack_zone's check of it
    # (the step it would find is TWO_PI / M).
    cz = _zone_rule(mv, angles, n_teeth, TWO_PI / angles.size, detect_sigma, detect_rel,
                    thresh_sigma, thresh_rel, merge_gap_frac)
    if not cz.detected:
        return LocaliserResult(
            detected=False,
            moving_average=mv,
            alpha1=math.nan,
            alpha2=math.nan,
            zone=np.array([math.nan, math.nan]),
            narrow=False,
            tooth_id=0,
            score=0.0,
            runner_up=0,
            runner_up_score=0.0,
            peak=cz.peak,
            peak_angle=cz.peak_angle,
            baseline=cz.baseline,
            spread=cz.spread,
        )
    match = identify_tooth((cz.start, cz.end), zones)
    return LocaliserResult(
        detected=True,
        moving_average=mv,
        alpha1=cz.alpha1,
        alpha2=cz.alpha2,
        zone=np.array([cz.start, cz.end]),
        narrow=cz.narrow,
        tooth_id=match.tooth,
        score=match.score,
        runner_up=match.runner_up,
        runner_up_score=match.runner_up_score,
        peak=cz.peak,
        peak_angle=cz.peak_angle,
        baseline=cz.baseline,
        spread=cz.spread,
    )
