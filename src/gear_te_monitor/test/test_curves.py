"""Indicator-vs-depth curves simulated through the encoder chain (model.md 7, checks 15-16)."""
import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_sim.encoder import CounterSettings
from gear_te_monitor.curves import build_curves, curves_key, simulated_tsa
from gear_te_monitor.estimator import estimate_depth
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators

# model.md 7 [ref], "paper" preset, point samples of the model's TE speed.
REF_Q = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
REF = {'crest_factor': (1.529, 1.547, 1.609, 1.761, 2.045, 2.510),
       'impulse_factor': (1.726, 1.745, 1.816, 1.989, 2.312, 2.847),
       'clearance_factor': (1.918, 1.940, 2.018, 2.211, 2.571, 3.171),
       's_r': (0.1312, 0.1310, 0.1314, 0.1338, 0.1418, 0.1645),
       's_alpha': (1.7606, 1.7606, 1.7619, 1.7668, 1.7814, 1.8243)}


@pytest.fixture(scope='module')
def rig():
    return load_rig()


@pytest.fixture(scope='module')
def noise_free_curves(rig):
    """Raw-TSA curves through noise-free encoders on a 0.1 grid (deterministic: one seed)."""
    return build_curves(rig, 0, depths=np.linspace(0, 1, 11), n_avg=2, seeds=(1,),
                        counter=CounterSettings.ideal())


def test_check15_shapes(noise_free_curves):
    c = noise_free_curves
    q = c.depths
    for key in ('crest_factor', 'impulse_factor', 'clearance_factor'):
        v = c.values[key][q >= 0.2 - 1e-9]
        assert np.all(np.diff(v) > 0), key  # strictly increasing on 0.2 .. 1.0
    for key in ('s_r', 's_alpha'):
        v = c.values[key][q >= 0.4 - 1e-9]
        assert np.all(np.diff(v) >= -1e-12), key  # non-decreasing on 0.4 .. 1.0
    for key in INDICATOR_KEYS:  # nearly flat for q <= 0.2: within 2 % of the healthy value
        v = c.values[key]
        assert abs(v[2] / v[0] - 1) < 0.02, key


def test_curves_through_the_encoders_follow_the_reference_values(noise_free_curves):
    """Within 2 % of model.md's point-sample [ref] curves (S_r: 10 %).

    An encoder measures the mean speed over each 0.1 deg interval and the gear speed is
    interpolated to the pinion's interval times; this smooths the peaks a little (CF 0.5 to
    1.4 % lower) and the skewness S_r more (about 9 %), which is why the estimator's curves
    are built through the encoders and not from point samples (model.md 7).
    """
    c = noise_free_curves
    idx = [int(round(q * 10)) for q in REF_Q]
    for key, ref in REF.items():
        tol = 0.10 if key == 's_r' else 0.02
        np.testing.assert_allclose(c.values[key][idx], ref, rtol=tol, err_msg=key)


def test_model_point_samples_match_the_reference_exactly(rig):
    """Without encoders the model's TE speed gives the [ref] values (the chain is the cause)."""
    from gear_sim.dynamics import steady_state
    from gear_sim.stiffness import CrackSpec

    for i in (0, 4, 5):
        q = REF_Q[i]
        r = steady_state(rig, CrackSpec(15, q) if q else None)
        ind = indicators(r.te_speed('mesh'))
        for key, ref in REF.items():
            assert ind[key] == pytest.approx(ref[i], rel=3e-3), (key, q)


@pytest.mark.parametrize('q', [0.65, 0.75, 0.85, 0.95])
def test_check16_closed_loop_noise_free(rig, noise_free_curves, q):
    """Off-grid depths through the same noise-free chain are recovered within 0.03."""
    x = simulated_tsa(rig, q, 2, 1, counter=CounterSettings.ideal())
    est = estimate_depth(noise_free_curves, indicators(x))
    assert abs(est.depth_ratio - q) <= 0.03, est


def test_cache_key_covers_what_the_curves_depend_on(rig):
    base = curves_key(rig, [0, 0.5, 1], 10, (1, 2), 15, 176)
    assert curves_key(rig, [0, 0.5, 1], 10, (1, 2), 15, 176) == base
    changed = [curves_key(rig.with_values({'encoder.clock_hz': 10e6}), [0, 0.5, 1], 10, (1, 2),
                          15, 176),
               curves_key(rig, [0, 0.5, 1], 20, (1, 2), 15, 176),
               curves_key(rig, [0, 0.5, 1], 10, (1, 3), 15, 176),
               curves_key(rig, [0, 0.5, 1], 10, (1, 2), 15, 0),
               curves_key(rig, [0, 0.25, 1], 10, (1, 2), 15, 176)]
    assert all(k != base for k in changed)
