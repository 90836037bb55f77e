"""crack_call: how the detection, the tooth decision and the zone combine into one answer.

The rules a user relies on: no crack without a significant signature once the long average
decides; a pattern that is not a crack signature is never a crack; the tooth is the tooth
decision's (with its runner-up and margin), "tooth 14 or 15" when ambiguous, and no tooth is
named when no score can name one; without a detection the zone's peak rule decides.
"""
from dataclasses import replace
import math

import numpy as np

from gear_te_monitor.crack_call import UNDECIDED_TEETH, call_crack
from gear_te_monitor.detection import Detection
from gear_te_monitor.localiser import LocaliserResult
from gear_te_monitor.tooth_scores import AMBIGUOUS, DECIDED, UNDECIDED, ToothDecision

LOC_FOUND = LocaliserResult(True, np.zeros(8), 2.0, 2.1, np.array([2.0, 2.1]), False, 16, 1.0,
                            15, 1.0, 1.0, 2.05, 0.1, 0.01)
LOC_NONE = replace(LOC_FOUND, detected=False, tooth_id=0)
DETECTED = Detection(True, 'signature', 12.0, 5.5, 60, best_tooth=15, energy=150.0,
                     energy_threshold=300.0)
QUIET = replace(DETECTED, detected=False, statistic=1.2)
PATTERN = replace(DETECTED, detected=False, statistic=4.0, energy=4000.0, pattern=True)
DECIDED_15 = ToothDecision(DECIDED, 15, 14, 0.6)
AMBIG = ToothDecision(AMBIGUOUS, 15, 14, 0.05, 'tooth margin too small')
LOW = ToothDecision(UNDECIDED, 0, 0, math.nan, 'no tooth signature above the noise')
MISFIT = ToothDecision(UNDECIDED, 0, 0, 0.3, 'fits no tooth: check encoder.index_offset_deg',
                       misfit=True)


def test_a_detected_crack_takes_the_tooth_decisions_tooth_not_the_zones():
    call = call_crack(DETECTED, LOC_FOUND, DECIDED_15)
    assert call.crack and call.tooth == 15 and call.runner_up == 14
    assert call.confidence == 0.6 and call.teeth == 'tooth 15'


def test_an_ambiguous_margin_names_both_teeth():
    call = call_crack(DETECTED, LOC_FOUND, AMBIG)
    assert call.crack and call.teeth == 'tooth 14 or 15' and 'margin' in call.note


def test_a_detected_crack_whose_tooth_no_score_names_has_no_tooth():
    call = call_crack(DETECTED, LOC_FOUND, LOW)
    assert call.crack and call.tooth == 0 and call.teeth == UNDECIDED_TEETH
    assert 'z 12.0' in call.note and 'no tooth signature' in call.note


def test_below_the_detection_threshold_a_zone_is_no_crack():
    call = call_crack(QUIET, LOC_FOUND, DECIDED_15)
    assert not call.crack and call.tooth == 0
    assert call.note.startswith('healthy: no crack signature over 60 revolutions')


def test_a_pattern_is_never_a_crack_and_a_misfit_says_why():
    plain = call_crack(PATTERN, LOC_FOUND, DECIDED_15)
    assert not plain.crack and 'graduation error or run-out suspected' in plain.note
    assert 'index_offset' not in plain.note
    misfit = call_crack(PATTERN, LOC_FOUND, MISFIT)
    assert not misfit.crack and 'check encoder.index_offset_deg' in misfit.note


def test_without_a_detection_the_zone_decides_and_the_scores_name_the_tooth():
    assert call_crack(None, LOC_FOUND, DECIDED_15).tooth == 15     # the zone said 16
    assert call_crack(None, LOC_FOUND, None).tooth == 16           # no scores: the zone's
    assert not call_crack(None, LOC_NONE, DECIDED_15).crack
    unknown = call_crack(None, LOC_FOUND, LOW)
    assert not unknown.crack and unknown.note.startswith('healthy or unknown: a localised peak')


def test_a_detected_crack_is_named_from_the_detections_whitened_z():
    z = np.zeros(44)
    z[26], z[25] = 7.0, 1.5           # tooth 27 at 7 sigma, tooth 26 at 1.5
    call = call_crack(replace(DETECTED, tooth_z=z), LOC_FOUND, LOW)
    assert call.crack and call.tooth == 27 and call.runner_up == 26
    assert call.confidence == 1.0 - 1.5 / 7.0 and call.teeth == 'tooth 27'
    z[25] = 6.0                       # 1/sqrt(2) sigma apart: ambiguous, both named
    close = call_crack(replace(DETECTED, tooth_z=z), LOC_FOUND, DECIDED_15)
    assert close.crack and close.teeth == 'tooth 26 or 27' and 'margin' in close.note
    misfit = call_crack(replace(DETECTED, tooth_z=z), LOC_FOUND, MISFIT)
    assert misfit.tooth == 0 and misfit.teeth == UNDECIDED_TEETH
