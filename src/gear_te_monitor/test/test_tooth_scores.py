"""Tests of gear_te_monitor.tooth_scores: the matched per-tooth scores and the decision.

Synthetic signals on the 3600-sample grid of the Table 1 rig (N1 = 44, pitch 8.18 deg): a
signature shaped like a cracked tooth's (a decaying oscillation starting at the tooth's
contact), rotated to a tooth, plus white noise and mesh harmonics.
"""
import math

import numpy as np
import pytest

from gear_te_monitor.tooth_scores import (
    AMBIGUOUS,
    DECIDED,
    MAX_RATIO,
    UNDECIDED,
    SignatureTemplate,
    decide_tooth,
    order_noise_power,
    signature_shift,
    tooth_scores,
)

M, N1, ORDER = 3600, 44, 176
W = 2 * math.pi / N1
THETA = (np.arange(M) + 0.5) * 2 * math.pi / M


def signature(shift: float = 0.0) -> np.ndarray:
    """A smooth tooth-1 crack signature: a dip at contact, then ringing for a few pitches.

    Gaussian envelopes keep it band-limited far inside order 176, so a rotation by any
    angle (81.8 samples per pitch is not an integer) is exact to rounding.
    """
    u = np.angle(np.exp(1j * (THETA - shift)))  # wrapped to (-pi, pi]
    ring = np.exp(-(((u - 2 * W) / (1.5 * W)) ** 2)) * np.cos(2 * math.pi * u / (1.3 * W))
    return -np.exp(-((u / (0.4 * W)) ** 2)) + 0.6 * ring


@pytest.fixture(scope='module')
def template():
    return SignatureTemplate.from_signal(signature(), N1, ORDER)


def noisy(x: np.ndarray, sigma: float, rng: np.random.Generator, revs: int = 10):
    """(TSA, revolutions): ``revs`` revolutions of x + white noise of std ``sigma``."""
    r = x[None, :] + sigma * rng.standard_normal((revs, M))
    return r.mean(axis=0), r


@pytest.mark.parametrize('tooth', [1, 15, 44])
def test_the_rotated_signature_scores_one_at_its_tooth(template, tooth):
    """Noise-free: the signature on tooth k scores exactly 1 there, less elsewhere.

    A cosine of 1, whatever mesh harmonics and DC ride on it.
    """
    x = signature((tooth - 1) * W) + 0.3 + 2.0 * np.cos(N1 * THETA) + np.sin(2 * N1 * THETA)
    s = tooth_scores(x, template, np.zeros(ORDER + 1))
    assert s.best == tooth
    assert s.best_score == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.abs(s.scores) <= 1.0 + 1e-12)
    assert s.runner_up != tooth
    assert s.confidence == pytest.approx(1.0 - s.runner_up_score, abs=1e-9)


def test_score_noise_is_the_spread_of_scores_under_noise_alone(template):
    """The reported noise is the std of a score when the TSA holds noise only.

    From the revolutions' spread; 10 % covers the sampling error of 400 trials x 44 teeth.
    """
    rng = np.random.default_rng(1)
    scores, noises = [], []
    for _ in range(400):
        x, revs = noisy(np.zeros(M), 1.0, rng)
        s = tooth_scores(x, template, order_noise_power(revs, N1, ORDER))
        scores.append(s.scores)
        noises.append(s.noise)
    assert np.std(scores) == pytest.approx(np.mean(noises), rel=0.1)


def test_noise_estimated_from_the_tsa_alone_is_of_the_right_size(template):
    """Without revolutions, the white floor of the TSA's own orders gives the same noise.

    Within 25 % on noise alone (the median of 176 exponential powers scatters ~10 %);
    flagged as estimated.
    """
    rng = np.random.default_rng(2)
    x, revs = noisy(np.zeros(M), 1.0, rng)
    given = tooth_scores(x, template, order_noise_power(revs, N1, ORDER))
    guessed = tooth_scores(x, template)
    assert guessed.noise_estimated and not given.noise_estimated
    assert guessed.noise == pytest.approx(given.noise, rel=0.25)


def test_noise_alone_is_undecided(template):
    """A TSA of noise only never names a tooth: over 200 trials every decision is undecided."""
    rng = np.random.default_rng(3)
    for _ in range(200):
        x, revs = noisy(np.zeros(M), 1.0, rng)
        d = decide_tooth(tooth_scores(x, template, order_noise_power(revs, N1, ORDER)))
        assert d.status == UNDECIDED and d.tooth == 0, d
        assert 'no tooth signature above the noise' in d.reason


def test_a_clear_signature_in_noise_is_decided_with_its_margin(template):
    """Signature on tooth 15 at 10 score-noise sigmas: decided, tooth 15, margin >= 0.2."""
    rng = np.random.default_rng(4)
    x, revs = noisy(0.5 * signature(14 * W), 1.0, rng)
    s = tooth_scores(x, template, order_noise_power(revs, N1, ORDER))
    d = decide_tooth(s)
    assert s.z > 10
    assert (d.status, d.tooth, d.teeth_text) == (DECIDED, 15, 'tooth 15')
    assert d.confidence >= 1 - MAX_RATIO
    assert d.runner_up == s.runner_up and d.runner_up != 15


def test_fit_is_one_for_the_signature_in_noise_and_small_for_another_shape(template):
    """Fit = score / sqrt(1 - noise share): about 1 when the signature explains the rest.

    Here 1 +- 0.1 with noise holding a fair share of the TSA's energy. A signature half a
    pitch off every tooth, with little noise, fits none: undecided, 'fits no tooth'.
    """
    rng = np.random.default_rng(5)
    x, revs = noisy(1.0 * signature(14 * W), 1.0, rng)
    s = tooth_scores(x, template, order_noise_power(revs, N1, ORDER))
    assert 0.2 < s.noise_fraction < 0.8
    assert s.fit == pytest.approx(1.0, abs=0.1)
    x, revs = noisy(0.3 * signature(14.5 * W) - 0.3 * signature(13.5 * W), 0.1, rng)
    s = tooth_scores(x, template, order_noise_power(revs, N1, ORDER))
    d = decide_tooth(s)
    assert s.z > 5 and s.fit < 0.3
    assert d.status == UNDECIDED and 'fits no tooth' in d.reason


def test_a_signature_on_two_neighbours_is_ambiguous(template):
    """Signatures on teeth 14 and 15 alike: the two scores are equal, no single tooth."""
    x = signature(13 * W) + signature(14 * W)
    s = tooth_scores(x, template, np.full(ORDER + 1, 1e-9))
    d = decide_tooth(s)
    assert {s.best, s.runner_up} == {14, 15}
    assert d.status == AMBIGUOUS
    assert d.teeth_text == 'tooth 14 or 15'
    assert d.confidence < 1 - MAX_RATIO
    assert 'margin too small' in d.reason


def test_signature_shift_measures_a_misplaced_index(template):
    """A signature 3.7 deg past tooth 15's place is measured as +3.7 deg (grid 0.05 deg)."""
    x = signature(14 * W + math.radians(3.7))
    assert math.degrees(signature_shift(x, template, 15)) == pytest.approx(3.7, abs=0.05)
    assert tooth_scores(x, template).best == 15  # 3.7 deg < half a pitch (4.09 deg)


def test_bad_inputs_are_refused(template):
    with pytest.raises(ValueError, match='template 3600 samples'):
        tooth_scores(np.zeros(100), template)
    with pytest.raises(ValueError, match='finite'):
        tooth_scores(np.full(M, np.nan), template)
    with pytest.raises(ValueError, match='no energy'):
        SignatureTemplate.from_signal(np.cos(N1 * THETA), N1, ORDER)
    with pytest.raises(ValueError, match='J >= 2'):
        order_noise_power(np.zeros((1, M)), N1, ORDER)


def test_a_flat_tsa_is_undecided(template):
    s = tooth_scores(np.zeros(M), template, np.zeros(ORDER + 1))
    assert decide_tooth(s).status == UNDECIDED


def test_spectral_noise_power_equals_the_noise_of_the_revolutions() -> None:
    """From the revolutions' spectra (the long average's) it is the same number, bit for bit."""
    from gear_te_monitor.tooth_scores import spectral_noise_power

    rng = np.random.default_rng(8)
    revs = signature(0.3)[None, :] + rng.normal(0.0, 1e-3, (10, M))
    revs[3, 100:140] = np.nan  # a few lost samples, filled before either transform
    expected = order_noise_power(revs, N1, ORDER)
    from gear_te_monitor.tsa import fill_missing

    filled = np.array([fill_missing(r) if np.isnan(r).any() else r for r in revs])
    spectra = np.array([np.fft.rfft(r) for r in filled])  # one revolution at a time
    np.testing.assert_array_equal(spectral_noise_power(spectra, N1, ORDER), expected)
    with pytest.raises(ValueError):
        spectral_noise_power(spectra[:1], N1, ORDER)
