"""Crack or not, and which tooth: the detection, the tooth decision and the zone as one call.

Three pieces answer parts of the question (model.md 6 and 6.1):

* the long-average **detection** (:mod:`gear_te_monitor.detection`) says whether the TSA
  holds a crack signature at a stated false-alarm probability, or a pinion-synchronous
  pattern that is not one (graduation error, run-out);
* the **tooth decision** (:mod:`gear_te_monitor.tooth_scores`) scores every tooth against the
  model's signature and says which tooth, with the runner-up and a margin, or that the
  margin is too small ("tooth 14 or 15"), or that no tooth fits. Once the detection has
  found a crack, the tooth is named from the detection's own per-tooth z (the same
  correlation, whitened by the noise of each order, so the orders the counter leaves quiet
  weigh more) by the same margin rule; the tooth scores then still say whether the
  signature fits a tooth at all (a wrong ``encoder.index_offset_deg`` fits none);
* the paper's **moving-average zone** (eqs. 21-23, :mod:`gear_te_monitor.localiser`) is the
  display of where the crack acts and, without a detection (too few revolutions, no model at
  the operating point), its peak rule decides whether there is a crack at all.

:func:`call_crack` combines them so that no crack is reported without a significant
signature, and no tooth is named that the scores cannot tell from its neighbour. Imports no
ROS code.
"""
from __future__ import annotations

from dataclasses import dataclass
import math
from typing import TYPE_CHECKING

import numpy as np

from gear_te_monitor.tooth_scores import UNDECIDED, margin_confidence, margin_problem

if TYPE_CHECKING:
    from gear_te_monitor.detection import Detection
    from gear_te_monitor.localiser import LocaliserResult
    from gear_te_monitor.tooth_scores import ToothDecision

UNDECIDED_TEETH = '(tooth undecided)'
"""What the message says in place of ``tooth N`` for a crack whose tooth no score can name."""


@dataclass(frozen=True)
class CrackCall:
    """The combined answer.

    Attributes:
        crack: A crack is reported (state CRACK).
        tooth: The cracked tooth (1-based); 0 when none can be named.
        runner_up: The runner-up tooth, 0 when there is none.
        confidence: ``tooth_confidence`` (1 - runner-up score / winner score), NaN without
            scores.
        teeth: The message's tooth text (``tooth 15``, ``tooth 14 or 15``,
            :data:`UNDECIDED_TEETH`); '' = ``tooth <tooth>``.
        note: One line appended to the message ('' when there is nothing to add); for a
            healthy call, the healthy message itself when not ''.
    """

    crack: bool
    tooth: int = 0
    runner_up: int = 0
    confidence: float = math.nan
    teeth: str = ''
    note: str = ''


def _tooth_call(decision: ToothDecision, note: str = '') -> CrackCall:
    """A crack with the tooth decision's tooth (decided or ambiguous)."""
    reason = '; '.join(n for n in (note, decision.reason) if n)
    return CrackCall(True, int(decision.tooth), int(decision.runner_up),
                     float(decision.confidence), decision.teeth_text, reason)


def _z_call(detection: Detection, decision: ToothDecision | None) -> CrackCall:
    """A detected crack's tooth from the detection's whitened per-tooth z (module docstring).

    The tooth decision's margin rule (:func:`gear_te_monitor.tooth_scores.margin_problem`)
    on the whitened scores (noise 1): decided, else ambiguous ("tooth 14 or 15").
    """
    z = np.asarray(detection.tooth_z, dtype=np.float64)
    order = np.argsort(-z, kind='stable')
    best, second = int(order[0]) + 1, int(order[1]) + 1
    z1, z2 = float(z[order[0]]), float(z[order[1]])
    conf, problem = margin_confidence(z1, z2), margin_problem(z1, z2, 1.0)
    if not problem:
        return CrackCall(True, best, second, conf, f'tooth {best}')
    a, b = sorted((best, second))
    return CrackCall(True, best, second, conf, f'tooth {a} or {b}', problem)


def call_crack(detection: Detection | None, loc: LocaliserResult,
               decision: ToothDecision | None) -> CrackCall:
    """Combine the detection, the zone and the tooth decision (module docstring).

    Args:
        detection: The long average's decision, None when there is none (too few
            revolutions, no model at the operating point).
        loc: The moving-average localiser's result on the TSA the tooth was decided on.
        decision: The tooth decision on that TSA, None without a model signature.

    Returns:
        The :class:`CrackCall`.
    """
    if detection is not None and detection.method == 'signature':
        if detection.pattern:
            misfit = decision.reason if decision is not None and decision.misfit else ''
            return CrackCall(False, note='; '.join(n for n in (
                f'no crack signature over {detection.revolutions} revolutions: a '
                f'pinion-synchronous pattern that is not a crack (energy {detection.energy:.3g} '
                f'> {detection.energy_threshold:.3g}; graduation error or run-out suspected: '
                'calibrate)', misfit) if n))
        if not detection.detected:
            return CrackCall(False, note=(
                f'healthy: no crack signature over {detection.revolutions} revolutions '
                f'(z {detection.statistic:.2f} < {detection.threshold:.2f})'))
        if decision is not None and decision.misfit:
            return CrackCall(True, 0, 0, math.nan, UNDECIDED_TEETH,
                             f'crack signature at z {detection.statistic:.1f} '
                             f'(> {detection.threshold:.1f}) but {decision.reason}')
        if detection.tooth_z is not None and np.size(detection.tooth_z) >= 2:
            return _z_call(detection, decision)
        if decision is not None and decision.status != UNDECIDED:
            return _tooth_call(decision)
        why = decision.reason if decision is not None else 'no tooth scores'
        return CrackCall(True, 0, 0, math.nan, UNDECIDED_TEETH,
                         f'crack signature at z {detection.statistic:.1f} '
                         f'(> {detection.threshold:.1f}) but {why}')
    found = bool(loc.detected and loc.tooth_id > 0)
    if decision is None:
        return CrackCall(found, int(loc.tooth_id) if found else 0)
    if found and decision.status != UNDECIDED:
        return _tooth_call(decision)
    if found:
        return CrackCall(False, note=(
            f'healthy or unknown: a localised peak at {math.degrees(loc.peak_angle):.1f} deg '
            f'but {decision.reason}'))
    return CrackCall(False)
