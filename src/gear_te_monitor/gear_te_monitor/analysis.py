"""One TSA to one diagnosis: the zone, the detection, the tooth and the depth, ROS-free.

:func:`analyse` runs steps 9-12 of the chain (ARCHITECTURE.md) on one TSA of TE speed: the
moving-average zone (eqs. 21-23, :mod:`gear_te_monitor.localiser`), the crack call
(:mod:`gear_te_monitor.crack_call`: the long average's detection and the matched tooth
decision), the indicators (eqs. 24-28) and the depth by inversion of the curves
(:mod:`gear_te_monitor.estimator`). :class:`MonitorSettings` holds the chain's settings;
:func:`with_calibration` adds the rig's calibration state. :mod:`gear_te_monitor.pipeline`
feeds it from a stream of batches.
"""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_msgs_py.estimate import (
    CALIBRATION_NONE,
    CALIBRATION_OK,
    CALIBRATION_POOR,
    CRACK,
    FLAG_NAMES,
    HEALTHY,
    CrackEstimate,
)
from gear_te_monitor.crack_call import call_crack
from gear_te_monitor.detection import (
    DETECT_FALSE_ALARM,
    DETECT_REVOLUTIONS,
    Detection,
    detection_noise_power,
)
from gear_te_monitor.estimator import RATIO_KEYS, DepthEstimate, IndicatorCurves, estimate_depth
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.localiser import (
    DETECT_REL,
    DETECT_SIGMA,
    THRESH_REL,
    THRESH_SIGMA,
    LocaliserResult,
    localise,
)
from gear_te_monitor.tooth_scores import tooth_decision
from gear_te_monitor.tsa import band_limit, condition_metrics

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_te_monitor.depth_average import DepthAverage
    from gear_te_monitor.tooth_scores import SignatureTemplate, ToothDecision, ToothScores

FLAG_CODES = {name: code for code, name in FLAG_NAMES.items()}
"""Depth flag name (estimator) to CrackEstimate ``FLAG_*`` code."""


@dataclass(frozen=True)
class MonitorSettings:
    """Tunable settings of the chain (the ``monitor`` node's parameters).

    Attributes:
        revolutions: Revolutions averaged in the TSA (the paper: 10).
        update_every: Revolutions between diagnoses.
        indicator_max_order: Shaft orders kept for the indicators and the moving average
            (:func:`gear_te_monitor.tsa.band_limit`); 0 = the raw TSA; None = 4 N1.
        detect_sigma: Detection threshold in MAD spreads (model.md 6).
        detect_rel: Detection threshold relative to the baseline.
        thresh_sigma: Zone threshold in MAD spreads.
        thresh_rel: Zone threshold relative to the peak.
        max_pulse_loss: Pulse-loss fraction above which the input is a FAULT.
        speed_ratio_tolerance: Allowed relative deviation of the pinion/gear speed ratio
            from N2/N1 before the input is a FAULT.
        metrics_every: Diagnoses between two computations of the gear condition metrics
            (FM0, FM4, NA4, M6A, M8A, kurtosis, RMS; reported, not used for the estimate).
        power_w: Transmitted power [W] the depth curves are simulated at; <= 0 = the rig's
            ``operation.power`` (:func:`gear_te_monitor.operating_point.resolve_power`).
        detect_revolutions: Revolutions of the long detection average (0 = the localiser's
            peak rule decides, as before; :mod:`gear_te_monitor.detection`).
        detect_false_alarm: Stated false-alarm probability of one detection window.
    """

    revolutions: int = 10
    update_every: int = 1
    indicator_max_order: int | None = None
    detect_sigma: float = DETECT_SIGMA
    detect_rel: float = DETECT_REL
    thresh_sigma: float = THRESH_SIGMA
    thresh_rel: float = THRESH_REL
    max_pulse_loss: float = 0.01
    speed_ratio_tolerance: float = 0.01
    metrics_every: int = 10
    power_w: float = 0.0
    detect_revolutions: int = DETECT_REVOLUTIONS
    detect_false_alarm: float = DETECT_FALSE_ALARM

    def max_order(self, n_teeth: int) -> int:
        """The band limit in shaft orders for a pinion of ``n_teeth``."""
        return 4 * n_teeth if self.indicator_max_order is None else int(self.indicator_max_order)




@dataclass
class Analysis:
    """One diagnosis: the typed estimate plus the signals and details behind it."""

    estimate: CrackEstimate
    message: str
    tsa: np.ndarray | None = None
    analysed: np.ndarray | None = None
    localiser: LocaliserResult | None = None
    indicators: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    depth: DepthEstimate | None = None
    tooth_scores: ToothScores | None = None
    tooth: ToothDecision | None = None
    detection: Detection | None = None
    depth_average: DepthAverage | None = None


def analyse(tsa_x: np.ndarray, n_teeth: int, contact_zones: np.ndarray,
            settings: MonitorSettings, curves: IndicatorCurves | None, revolutions: int,
            speed_rpm: float, stamp_s: float = 0.0, metrics: dict | None = None,
            missing_depth: str = 'curves not ready yet',
            power_w: float = math.nan, template: SignatureTemplate | None = None,
            noise_power: np.ndarray | None = None, detection: Detection | None = None,
            locate_x: np.ndarray | None = None, depth_x: np.ndarray | None = None) -> Analysis:
    """Diagnose one TSA of TE speed [m/s] (sample i at pinion angle (i + 1/2) 2 pi / M).

    Args:
        tsa_x: TSA of the TE speed over ``revolutions`` revolutions [m/s].
        n_teeth: Pinion teeth N1.
        contact_zones: (N1, 2) tooth contact zones [rad] (gear_rig.geometry.contact_zones).
        settings: Chain settings.
        curves: Indicator curves for the depth; None = no depth estimate.
        revolutions: Revolutions behind the TSA (reported).
        speed_rpm: Mean pinion speed over them (reported).
        stamp_s: Time of the diagnosis.
        metrics: Gear condition metrics to report instead of computing them (they are
            reported beside the paper's indicators, never used for the estimate, so the
            live monitor refreshes them less often); None computes them.
        missing_depth: Why there is no depth when ``curves`` is None (the message says
            ``depth: <note>``).
        power_w: Load of the curves' operating point [W] (``CrackEstimate.power_w``).
        template: The model's crack signature at this operating point
            (:mod:`gear_te_monitor.tooth_template`): the tooth is then decided by the
            matched scores (``tooth_scores.tooth_decision``); None = by the zone's
            coverage of the contact zones (the paper's Fig. 10 rule).
        noise_power: The TSA's noise power per order for the score noise
            (:func:`gear_te_monitor.tooth_scores.order_noise_power`); None = estimated.
        detection: The long average's decision (:func:`gear_te_monitor.detection.detect`).
        locate_x: The long average's TSA, for the zone and the tooth (scored against the
            detection's noise); None = ``tsa_x``.
        depth_x: The TSA the indicators and the depth are taken from when the depth
            averages otherwise than ``tsa_x`` (:mod:`gear_te_monitor.depth_average`: more
            revolutions at a higher speed, or the baseline-corrected long TSA); ``curves``
            must be simulated for it. None = ``tsa_x``.
    """
    x = band_limit(tsa_x, settings.max_order(n_teeth))
    step = 2.0 * math.pi / x.size
    x_loc = x if locate_x is None else band_limit(locate_x, settings.max_order(n_teeth))
    loc = localise(x_loc, n_teeth, contact_zones, angle_start=0.5 * step,
                   detect_sigma=settings.detect_sigma, detect_rel=settings.detect_rel,
                   thresh_sigma=settings.thresh_sigma, thresh_rel=settings.thresh_rel)
    try:
        ind = indicators(x if depth_x is None else band_limit(depth_x,
                                                              settings.max_order(n_teeth)))
        metrics = condition_metrics(tsa_x, n_teeth) if metrics is None else metrics
        degenerate = False
    except ValueError:  # a degenerate TSA (all zero: a perfectly rigid, error-free pair)
        ind = {k: math.nan for k in INDICATOR_KEYS}
        metrics, degenerate = {}, True
    est = CrackEstimate(revolutions=int(revolutions), pinion_speed_rpm=float(speed_rpm),
                        stamp_s=stamp_s, power_w=float(power_w),
                        **{k: float(ind[k]) for k in INDICATOR_KEYS})
    depth = estimate_depth(curves, ind) if curves is not None and not degenerate else None
    x_tooth, noise = tsa_x, noise_power
    if locate_x is not None and detection is not None and detection.noise is not None \
            and template is not None:
        x_tooth, noise = locate_x, detection_noise_power(detection, template)
    scores, decision = tooth_decision(x_tooth, template, noise, degenerate)
    call = call_crack(detection, loc, decision)
    if call.crack:
        est.state = CRACK
        est.tooth_id = call.tooth
        est.runner_up_tooth = call.runner_up
        est.tooth_confidence = call.confidence
        est.zone_start_deg = math.degrees(float(loc.zone[0]))
        est.zone_end_deg = math.degrees(float(loc.zone[1]))
        extra = '' if depth is not None else f'depth: {missing_depth}'
        if depth is not None:
            fill_depth(est, depth)
            extra = depth_note(depth)
        extra = '; '.join(e for e in (extra, call.note) if e)
        from gear_msgs_py.diagnosis import summary_line

        message = summary_line(est, extra, call.teeth)
    else:
        est.state = HEALTHY
        message = call.note or f'healthy: no localised fault over {revolutions} revolutions'
    return Analysis(est, message, tsa_x, x, loc, ind, metrics, depth, scores, decision,
                    detection)


def fill_depth(est: CrackEstimate, depth: DepthEstimate) -> None:
    """Copy a depth estimate into the CrackEstimate's depth fields (contract names).

    ``depth_ratio`` and the 90 % interval ``depth_low`` / ``depth_high`` (below the
    resolution: NaN and [0, resolution]; beyond the curves: NaN and [end, NaN]), the
    per-indicator depths and ``FLAG_*`` codes, and the five-indicator mean.
    """
    est.depth_ratio = float(depth.depth_ratio)
    est.depth_low = float(depth.depth_low)
    est.depth_high = float(depth.depth_high)
    est.depth_mean_all = float(depth.depth_mean_all)
    for k in INDICATOR_KEYS:
        setattr(est, 'depth_' + k, float(depth.depth[k]))
        setattr(est, 'depth_flag_' + k, FLAG_CODES[depth.flags[k]])


def depth_note(depth: DepthEstimate) -> str:
    """What the message adds to the depth's number and interval ('' if nothing).

    The CF/IF/CLF family at the deep end of the curves (the depth is then a lower bound),
    or no usable indicator.
    """
    if depth.status == 'none':
        return 'depth: no usable indicator'
    if depth.status == 'estimate' and all(depth.flags[k] == 'high' for k in RATIO_KEYS):
        return 'CF/IF/CLF at the deep end of the model curves (depth a lower bound)'
    return ''


POOR_CALIBRATION_FLAG = 'calibration poor: depth uncertain'
"""Added to the message of a crack diagnosed with a poorly calibrated rig."""


def calibration_code(rig: Rig) -> int:
    """CALIBRATION_NONE / OK / POOR of a rig (``rig.calibration.status``)."""
    cal = getattr(rig, 'calibration', None)
    if cal is None:
        return CALIBRATION_NONE
    return CALIBRATION_OK if cal.status == 'ok' else CALIBRATION_POOR


def with_calibration(a: Analysis, rig: Rig) -> Analysis:
    """``a`` with ``estimate.calibration`` set from the rig.

    A poor calibration flags the message of a crack (:data:`POOR_CALIBRATION_FLAG`), so it
    never passes for ok.
    """
    a.estimate.calibration = calibration_code(rig)
    if a.estimate.calibration == CALIBRATION_POOR and a.estimate.state == CRACK \
            and POOR_CALIBRATION_FLAG not in a.message:
        a.message = f'{a.message}; {POOR_CALIBRATION_FLAG}'
    return a
