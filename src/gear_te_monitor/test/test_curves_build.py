"""A seed's window of revolutions in the curve build (curves_build.simulated_tsa, chain-3).

Since chain-3 a seed's stream starts at its window (``EncoderStream(first_revolution=skip)``)
instead of replaying the ``skip`` revolutions before it. The reference here is the former
chain: one stream from revolution 0 over ``n_avg + 1 + skip`` revolutions, TSA of its last
``n_avg``.
"""
import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_sim.encoder import CounterSettings, EncoderStream
from gear_sim.stiffness import CrackSpec
from gear_te_monitor.curves_build import SEED_SKIP, simulated_tsa
from gear_te_monitor.indicators import INDICATOR_KEYS, indicators
from gear_te_monitor.pipeline import MonitorSettings
from gear_te_monitor.te import te_speed_revolutions
from gear_te_monitor.tsa import band_limit, tsa

DEPTH, TOOTH = 0.6, 15


@pytest.fixture(scope='module')
def rig():
    return load_rig()


def tsa_from_revolution_zero(rig, depth, n_avg, seed, skip, counter=None, first=0):
    """The former chain: replay revolutions 0 .. n_avg + skip, TSA of the last n_avg.

    One revolution per batch; ``first`` > 0 starts the stream there instead (and replays
    n_avg + 1 + skip - first revolutions).
    """
    stream = EncoderStream(rig, CrackSpec(TOOTH, depth), batch_size=rig.encoder.lines,
                           revolutions=n_avg + 1 + skip - first, seed=seed, counter=counter,
                           first_revolution=first)
    parts = {'pinion': [], 'gear': []}
    for b in stream:
        parts[b.encoder_id].append(b)
    g = rig.geometry
    res = te_speed_revolutions(parts['pinion'], parts['gear'], g.rb1, g.rb2,
                               lines_pinion=rig.encoder.lines, lines_gear=rig.encoder.lines)
    return tsa(res.te_speed[-n_avg:])


def test_window_is_the_former_one_and_only_it_is_simulated(rig):
    """Noise-free encoders: the same TSA as the former chain's, to rounding of model time.

    Rounding: edge times of a few revolutions (0.06 s each) carry 1e-17 s, intervals of
    17 us then 1e-12 relative, far below the 1e-9 of the TSA's peak allowed here. Only the
    window's revolutions (and the one after, read ahead) have gear edges solved.
    """
    n_avg, skip, ideal = 3, 4, CounterSettings.ideal()
    cache: dict = {}
    new = simulated_tsa(rig, DEPTH, n_avg, 1, TOOTH, counter=ideal, response_cache=cache,
                        skip=skip)
    old = tsa_from_revolution_zero(rig, DEPTH, n_avg, 1, skip, counter=ideal)
    np.testing.assert_allclose(new, old, rtol=0, atol=1e-9 * np.max(np.abs(old)))
    (tables,) = cache[('edge_tables', rig.fingerprint())].values()
    assert sorted(tables._gear_revs) == list(range(skip, skip + n_avg + 2))


def test_noisy_indicators_agree_with_the_former_chain_within_their_spread(rig):
    """With the rig's counter the two chains draw other noise of the same statistics.

    Twelve seeds each (their windows SEED_SKIP apart, as in a build), indicators of the
    band-limited TSA: the means differ by less than 4 standard errors of their difference
    (a false alarm 6e-5 per indicator) and the seed spreads by less than the F(11, 11)
    distribution's 99.9 % range (sd ratio 0.33 .. 3.0).
    """
    n_avg, order = 4, MonitorSettings().max_order(rig.pinion.teeth)
    seeds = range(1, 13)

    def values(chain):
        out = []
        for j, seed in enumerate(seeds):
            ind = indicators(band_limit(chain(seed, SEED_SKIP * j), order))
            out.append([ind[k] for k in INDICATOR_KEYS])
        return np.array(out)

    cache: dict = {}
    new = values(lambda seed, skip: simulated_tsa(rig, DEPTH, n_avg, seed, TOOTH,
                                                  response_cache=cache, skip=skip))
    old = values(lambda seed, skip: tsa_from_revolution_zero(rig, DEPTH, n_avg, seed, skip))
    n = len(seeds)
    se = np.sqrt((new.var(axis=0, ddof=1) + old.var(axis=0, ddof=1)) / n)
    z = (new.mean(axis=0) - old.mean(axis=0)) / se
    assert np.all(np.abs(z) < 4.0), dict(zip(INDICATOR_KEYS, z))
    ratio = new.std(axis=0, ddof=1) / old.std(axis=0, ddof=1)
    assert np.all((ratio > 0.33) & (ratio < 3.0)), dict(zip(INDICATOR_KEYS, ratio))


@pytest.mark.parametrize('counter', [
    None,
    CounterSettings.ideal(),
    CounterSettings(graduation_error=2e-5, graduation_seed=3),
    CounterSettings(clock_hz=None, clock_ppm=0.0, jitter_s=1e-9),
], ids=['rig', 'ideal', 'graduation', 'unquantised'])
def test_whole_recording_gives_the_streams_tsa_bit_identical(rig, counter):
    """gear_sim.encoder.record + te_speed_from_intervals = the batch stream, bit for bit.

    The reference is the live chain: an EncoderStream starting at the seed's window, one
    revolution per batch, fed batch by batch to te_speed_revolutions. Same noise draws in
    the same order, same counts, same stamps, same TE speed: the TSA is bit-identical, for
    the rig's counter, ideal encoders, graduation errors and an unquantised counter.
    """
    cache: dict = {}
    for seed, skip in ((5, 0), (6, 6)):
        new = simulated_tsa(rig, DEPTH, 5, seed, TOOTH, counter=counter, skip=skip,
                            response_cache=cache)
        np.testing.assert_array_equal(
            new, tsa_from_revolution_zero(rig, DEPTH, 5, seed, skip, counter=counter,
                                          first=skip))
