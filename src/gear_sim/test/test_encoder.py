"""Tests of gear_sim.encoder: edge times, counter model, batch stream (model.md section 5).

The receiver-side TE speed used here is a minimal inline version of eq 20 (gear speed
interpolated linearly to the pinion interval midpoints, section 5 "Alignment"); the
production implementation lives in gear_te_monitor and is not duplicated in the library.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from gear_msgs_py.batch import EncoderBatch
from gear_rig.rig import load_rig
from gear_sim import dynamics as dyn
from gear_sim.encoder import (
    CounterSettings,
    EdgeTables,
    EncoderStream,
    SpeedDrift,
    solve_edge_times,
)
from gear_sim.stiffness import CrackSpec

LINES = 3600
DTHETA = 2 * math.pi / LINES


@pytest.fixture(scope="module")
def rig():
    return load_rig()


@pytest.fixture(scope="module")
def cracked(rig):
    """Paper-preset steady state with a q = 0.8 crack on tooth 15 (0.1 deg grid)."""
    return dyn.steady_state(rig, CrackSpec(15, 0.8))


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def receiver_te_speed(batches, r_p, r_g, lines=LINES, interp="linear"):
    """Eq 20 with alignment: TE_i = R_p dtheta/dt1_i - R_g omega_g(t1_i) [m/s].

    omega_g is interpolated to the pinion interval midpoints linearly or by PCHIP
    (model.md 5, "Alignment", step 2). Returns (te, first_pinion_index); te[i] belongs to
    pinion angle (k_i + 1/2) dtheta.
    """
    dth = 2 * math.pi / lines
    series = {}
    for name in ("pinion", "gear"):
        bs = [b for b in batches if b.encoder_id == name]
        iv = np.concatenate([b.intervals for b in bs])
        edges = bs[0].stamp_s + np.concatenate([[0.0], np.cumsum(iv)])
        series[name] = (iv, 0.5 * (edges[:-1] + edges[1:]), bs[0].first_pulse_index)
    ivp, tp, k0 = series["pinion"]
    ivg, tg, _ = series["gear"]
    inside = (tp >= tg[0]) & (tp <= tg[-1])
    te = np.full(ivp.shape, np.nan)
    if interp == "linear":
        wg = np.interp(tp[inside], tg, dth / ivg)
    else:
        wg = PchipInterpolator(tg, dth / ivg)(tp[inside])
    te[inside] = r_p * dth / ivp[inside] - r_g * wg
    return te, k0


def stream_for(rig, response, **kw):
    kw.setdefault("batch_size", 360)
    return EncoderStream(rig, response_fn=lambda r, c: response, **kw)


# --------------------------------------------------------------------------------------
# Edge-time solver
# --------------------------------------------------------------------------------------


def test_hermite_newton_edge_times_analytic():
    """dev(t) = A sin(2 pi m t/T): edges from (dev, dev') samples vs a brute-force solve.

    Cubic Hermite error for 16 samples per oscillation period is ~(2 pi/16)^4/384 * A, far
    below the tolerance; Newton converges to rounding in three iterations.
    """
    period, n, omega, amp, m = 0.06, 3600, 104.72, 2e-5, 225
    t = np.arange(n) * period / n
    w = 2 * math.pi * m / period
    dev, rate = amp * np.sin(w * t), amp * w * np.cos(w * t)
    targets = np.arange(-3, 3605) * DTHETA
    tau = solve_edge_times(t, dev, rate, omega, period, targets)
    # exact root by bisection-free fixed point on the analytic function (contraction)
    exact = targets / omega
    for _ in range(60):
        exact = (targets - amp * np.sin(w * exact)) / omega
    assert np.max(np.abs(tau - exact)) < 1e-6 * amp / omega
    assert np.all(np.diff(tau) > 0)


def test_edges_converge_with_model_grid(rig):
    """The 0.1 deg model grid suffices for the edge replay.

    Replay from 3600 vs 7200 samples per revolution: the interval differences, in TE speed
    units R_p Omega_p d(dt)/dt, stay below 1 % of the 0.04 mm/s [ref] replay accuracy (rms)
    even for the deepest crack.
    """
    crack = CrackSpec(15, 1.0)
    fine = dyn.steady_state(rig, crack, store_every=1)
    coarse = dyn.steady_state(rig, crack, store_every=2)
    p = fine.params
    for mode in ("mesh", "kinematic"):
        tf = EdgeTables.build(fine.encoder_angles(mode), LINES, 44, 59)
        tc = EdgeTables.build(coarse.encoder_angles(mode), LINES, 44, 59)
        for a, b, dt in ((tf.pinion, tc.pinion, p.period / LINES),
                         (tf.gear, tc.gear, p.period / LINES * 59 / 44)):
            speed_err = p.r_p * p.omega_p * np.diff(a - b) / dt
            assert rms(speed_err) < 0.01 * 0.04e-3
            assert np.max(np.abs(speed_err)) < 0.1 * 0.04e-3


def test_edges_at_model_samples_are_exact(cracked):
    """Targets at the model's own sample angles return the sample times, to rounding.

    The Hermite interpolant passes through (t_i, dev_i) for both shafts.
    """
    ang = cracked.encoder_angles("mesh")
    for omega, dev, rate in ((ang.omega_p, ang.dev_p, ang.rate_dev_p),
                             (ang.omega_g, ang.dev_g, ang.rate_dev_g)):
        targets = omega * ang.t + dev
        tau = solve_edge_times(ang.t, dev, rate, omega, ang.period, targets)
        np.testing.assert_allclose(tau, ang.t, rtol=0, atol=1e-15)
        # and half-way between samples the residual of the cubic is O(h^4) small
        mid = ang.t[:-1] + 0.5 * ang.t[1]
        tau = solve_edge_times(ang.t, dev, rate, omega, ang.period,
                               omega * mid + 0.5 * (dev[:-1] + dev[1:]))
        assert np.max(np.abs(tau - mid)) < 0.05 * ang.t[1]


def test_gear_edges_solved_on_demand_equal_one_solve(rig, cracked):
    """A revolution's gear edges solved alone equal the whole super-period's, bit for bit.

    The tables solve a revolution's gear edges when a stream first reaches it; Newton acts
    on each edge alone, so a stream of a few revolutions replays exactly the edges a
    table of all 59 would hold (graduation errors included).
    """
    ang = cracked.encoder_angles("mesh")
    grad = np.random.default_rng(3).standard_normal((2, LINES)) * 2e-5
    tab = EdgeTables.build(ang, LINES, 44, 59, grad[0], grad[1])
    k = np.arange(LINES * 44)
    rev_of_k = (k * 59) // (LINES * 44)
    targets = (k * 59 - rev_of_k * LINES * 44) * (2 * math.pi / (LINES * 59)) + grad[1][k % LINES]
    whole = solve_edge_times(ang.t, ang.dev_g, ang.rate_dev_g, ang.omega_g, ang.period, targets)
    for rev in (61, 0, 7, 58):      # out of order, one past the super-period first
        np.testing.assert_array_equal(
            tab.gear_local(rev), whole[tab.gear_offsets[rev % 59]:tab.gear_offsets[rev % 59 + 1]])
    assert len(tab._gear_revs) == 4
    np.testing.assert_array_equal(tab.gear, whole)


def test_gear_revolutions_solved_in_chunks_equal_one_by_one(cracked):
    """solve_gear_revolutions: revolutions solved in chunks, the same bits as one by one.

    Revolutions already solved are kept, those past the super-period fold onto it, and the
    rest are solved together (more than one chunk of SOLVE_CHUNK here); each equals its
    revolution solved alone (graduation errors included).
    """
    ang = cracked.encoder_angles("mesh")
    grad = np.random.default_rng(4).standard_normal((2, LINES)) * 2e-5
    alone = EdgeTables.build(ang, LINES, 44, 59, grad[0], grad[1])
    together = EdgeTables.build(ang, LINES, 44, 59, grad[0], grad[1])
    kept = together.gear_local(3)
    revs = [*range(12), 62, 20]
    together.solve_gear_revolutions(revs)
    assert sorted(together._gear_revs) == [*range(12), 20]
    assert together.gear_local(3) is kept
    for rev in revs:
        np.testing.assert_array_equal(together.gear_local(rev), alone.gear_local(rev))


def test_gear_edges_over_super_period(rig, cracked):
    """Tabulated gear edges equal a direct multi-revolution solve over 61 revolutions.

    Gear edges do not align with pinion revolutions (2684.75 per revolution); the pattern
    repeats after 59 revolutions.
    """
    ang = cracked.encoder_angles("mesh")
    tab = EdgeTables.build(ang, LINES, 44, 59)
    assert tab.super_period == 59
    assert tab.gear.size == LINES * 44
    revs = 61
    t_p, t_g = tab.edge_times(revs)
    assert t_p.size == LINES * revs
    assert t_g.size == -((-revs * LINES * 44) // 59)          # ceil(61 * 2684.75)
    direct = solve_edge_times(ang.t, ang.dev_g, ang.rate_dev_g, ang.omega_g, ang.period,
                              np.arange(t_g.size) * DTHETA)
    np.testing.assert_allclose(t_g, direct, rtol=0, atol=1e-13 * revs)
    # No lost or doubled edge at any revolution boundary: the shaft speeds fluctuate by
    # < 1 % (gear: e'/R_g = 0.54 rad/s of 78 rad/s), a lost edge would double an interval.
    iv = np.diff(t_g)
    nominal = 2 * math.pi / ang.omega_g / LINES
    assert np.all(np.abs(iv / nominal - 1) < 0.01)
    assert np.all(np.abs(np.diff(t_p) * ang.omega_p / DTHETA - 1) < 0.01)


# --------------------------------------------------------------------------------------
# Stream: contract of the batches
# --------------------------------------------------------------------------------------


def test_batches_contract_and_time_order(rig, cracked):
    """Batch sizes, continuous indices, stamps == counter time, uint32 counts, time order."""
    fc = 80e6
    counter = CounterSettings(clock_hz=fc, clock_ppm=37.0, jitter_s=1e-9)
    stream = stream_for(rig, cracked, batch_size=500, revolutions=5, counter=counter)
    batches = list(stream)
    assert all(isinstance(b, EncoderBatch) for b in batches)
    ends = []
    for name, n_total in (("pinion", 5 * LINES), ("gear", -((-5 * LINES * 44) // 59))):
        bs = [b for b in batches if b.encoder_id == name]
        assert [b.first_pulse_index for b in bs] == list(range(0, n_total, 500))
        assert all(b.intervals.size == 500 for b in bs[:-1])
        assert sum(b.intervals.size for b in bs) == n_total
        assert all(b.pulses_per_rev == LINES for b in bs)
        for a, b in zip(bs, bs[1:], strict=False):
            assert b.stamp_s == pytest.approx(a.stamp_s + a.intervals.sum(), abs=1e-12)
        counts = np.concatenate([b.intervals for b in bs]) * fc
        np.testing.assert_allclose(counts, np.rint(counts), atol=1e-6)
        assert counts.min() > 1000 and counts.max() < 2**32
        ends += [(b.stamp_s + b.intervals.sum(), b.encoder_id) for b in bs]
    assert min(b.stamp_s for b in batches) == 0.0
    emitted = [b.stamp_s + b.intervals.sum() for b in batches]
    assert np.all(np.diff(emitted) >= -1e-12)             # emitted in time order
    assert sorted(e for e, _ in ends) == pytest.approx(emitted)


def test_stream_is_deterministic_per_seed(rig, cracked):
    counter = CounterSettings(clock_hz=10e6, clock_ppm=37.0, jitter_s=1e-9)
    a = stream_for(rig, cracked, revolutions=2, seed=4, counter=counter).collect()
    b = stream_for(rig, cracked, revolutions=2, seed=4, counter=counter).collect()
    c = stream_for(rig, cracked, revolutions=2, seed=5, counter=counter).collect()
    np.testing.assert_array_equal(a["pinion"], b["pinion"])
    np.testing.assert_array_equal(a["gear"], b["gear"])
    assert not np.array_equal(a["pinion"], c["pinion"])


def test_endless_stream(rig, cracked):
    stream = stream_for(rig, cracked, batch_size=1000)
    got = stream.take(40)
    assert len(got) == 40
    nxt = next(stream)
    assert nxt.first_pulse_index > 0


# --------------------------------------------------------------------------------------
# Stream: physics
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("depth", [0.0, 0.8])
def test_noise_free_encoders_reproduce_direct_te_speed(rig, depth):
    """[ref] model.md 5: noise-free encoders reproduce the direct TE speed to 0.04 mm/s rms.

    The residual is the receiver's linear interpolation of the gear speed (which carries
    e'(t), 46 mm/s at 733 Hz) plus interval averaging: about 0.13 (omega_m dt2)^2 * 32.6 mm/s
    = 0.045 mm/s. The [ref] figure has one digit, so 0.035..0.045 is accepted.
    """
    crack = CrackSpec(15, depth) if depth else None
    fine = dyn.steady_state(rig, crack, store_every=1)        # 0.05 deg: interval midpoints
    coarse = dyn.steady_state(rig, crack)
    p = coarse.params
    stream = stream_for(rig, coarse, revolutions=3, counter=CounterSettings.ideal())
    te, k0 = receiver_te_speed(list(stream), p.r_p, p.r_g)
    direct = np.tile(fine.te_speed("mesh")[1::2], 3)
    err = (te - direct)[LINES:2 * LINES]
    assert k0 == 0
    assert 0.035e-3 <= rms(err) <= 0.045e-3
    # the signal itself is ~40x larger
    assert rms(direct) > 35 * rms(err)


def quantisation_formula(p, fc):
    """model.md 5: R_p Omega_p/(sqrt(6) f_c) sqrt(dt1^-2 + dt2^-2) [m/s]."""
    dt1 = p.period / LINES
    dt2 = dt1 * p.n2 / p.n1
    return p.r_p * p.omega_p / (math.sqrt(6) * fc) * math.sqrt(dt1**-2 + dt2**-2)


@pytest.fixture(scope="module")
def healthy(rig):
    return dyn.steady_state(rig)


@pytest.fixture(scope="module")
def ideal_te(rig, healthy):
    p = healthy.params
    te, _ = receiver_te_speed(list(stream_for(rig, healthy, revolutions=17,
                                              counter=CounterSettings.ideal())), p.r_p, p.r_g)
    return te


def noise_per_revolution(rig, healthy, ideal_te, counter, seed=3, revs=17, interp="linear"):
    """Receiver TE speed minus its noise-free counterpart, shape (revs - 1, LINES - 2)."""
    p = healthy.params
    if interp != "linear":
        ideal_te, _ = receiver_te_speed(
            list(stream_for(rig, healthy, revolutions=revs, counter=CounterSettings.ideal())),
            p.r_p, p.r_g, interp=interp)
    stream = stream_for(rig, healthy, revolutions=revs, counter=counter, seed=seed)
    te, _ = receiver_te_speed(list(stream), p.r_p, p.r_g, interp=interp)
    noise = (te - ideal_te[:te.size])[LINES:].reshape(-1, LINES)   # skip revolution 0
    return noise[:, 1:-1]                                          # interpolation ends


@pytest.mark.parametrize("fc,formula_mm_s", [(10e6, 20.4), (80e6, 2.56)])
def test_check_17_per_sample_noise(rig, healthy, ideal_te, fc, formula_mm_s):
    """Check 17: per-sample TE-speed noise within 20 % of the section 5 formula (37 ppm).

    Expected below the formula: interpolating the gear speed halves its quantisation
    variance (18.5 vs 20.4 mm/s at 10 MHz); 1 ns jitter adds 4 % at 80 MHz.
    """
    p = healthy.params
    assert quantisation_formula(p, fc) * 1e3 == pytest.approx(formula_mm_s, rel=5e-3)
    counter = CounterSettings(clock_hz=fc, clock_ppm=37.0, jitter_s=1e-9)
    noise = noise_per_revolution(rig, healthy, ideal_te, counter)
    assert rms(noise) == pytest.approx(quantisation_formula(p, fc), rel=0.2)


def test_check_17_tsa_noise_falls_with_averaging(rig, healthy, ideal_te):
    """Check 17: with the 37 ppm offset the TSA noise falls with N_avg (1, 4, 16)."""
    counter = CounterSettings(clock_hz=10e6, clock_ppm=37.0, jitter_s=1e-9)
    noise = noise_per_revolution(rig, healthy, ideal_te, counter, revs=17)
    tsa = [rms(noise[:n].mean(axis=0)) for n in (1, 4, 16)]
    assert tsa[0] > 1.5 * tsa[1] > 1.5 * 1.5 * tsa[2]
    # incoherent averaging would give 1/sqrt(N); the drifting clock phase does better
    assert tsa[2] < tsa[0] / 4


@pytest.mark.parametrize("fc,ppm,ref_mm_s,interp", [
    (10e6, 0.0, 15.9, "linear"), (10e6, 37.0, 3.8, "linear"),
    (80e6, 0.0, 2.1, "linear"), (80e6, 37.0, 0.54, "pchip")])
def test_clock_commensurability_reference(rig, healthy, ideal_te, fc, ppm, ref_mm_s, interp):
    """[ref] model.md 5: 10-revolution TSA noise at exactly 1000 rpm, within 5 %.

    At 0 ppm a 10 or 80 MHz clock fits whole counts into a revolution and the quantisation
    repeats; at 37 ppm it drifts and averages out. Findings: the [ref] figures correspond
    to sigma_j = 0 (with the default 1 ns jitter the 80 MHz / 0 ppm figure is 1.65 mm/s,
    next test). At 80 MHz / 37 ppm the pinion part averages like a 5x finer quantiser
    (T f_c (1 + 37e-6) = 4 800 177.6 counts: phase steps of 0.6), so the gear part decides
    and depends on the receiver's interpolation: PCHIP gives the [ref] 0.54, linear 0.50.
    Seed-to-seed spread is about 2 %.
    """
    counter = CounterSettings(clock_hz=fc, clock_ppm=ppm, jitter_s=0.0)
    noise = noise_per_revolution(rig, healthy, ideal_te, counter, revs=11, interp=interp)
    assert rms(noise.mean(axis=0)) * 1e3 == pytest.approx(ref_mm_s, rel=0.05)
    if interp == "pchip":
        lin = noise_per_revolution(rig, healthy, ideal_te, counter, revs=11)
        assert 0.45e-3 < rms(lin.mean(axis=0)) < 0.52e-3


def test_jitter_dithers_commensurate_quantisation(rig, healthy, ideal_te):
    """The default 1 ns jitter (0.08 counts at 80 MHz) dithers the 0 ppm residual.

    It falls below the sigma_j = 0 [ref] value of 2.1 mm/s, to about 1.65 mm/s.
    """
    noisy = noise_per_revolution(rig, healthy, ideal_te,
                                 CounterSettings(clock_hz=80e6, clock_ppm=0.0, jitter_s=1e-9),
                                 revs=11)
    clean = noise_per_revolution(rig, healthy, ideal_te,
                                 CounterSettings(clock_hz=80e6, clock_ppm=0.0, jitter_s=0.0),
                                 revs=11)
    assert rms(noisy.mean(axis=0)) < 0.85 * rms(clean.mean(axis=0))


def test_graduation_error_is_fixed_and_survives_tsa(rig, healthy):
    """A fixed pinion line error repeats every revolution (ideal clock): the TSA keeps it."""
    sigma = 2e-6                                              # rad
    counter = CounterSettings(clock_hz=None, clock_ppm=0.0, jitter_s=0.0,
                              graduation_error=sigma)
    a = stream_for(rig, healthy, revolutions=3, counter=counter, seed=9).collect()
    ideal = stream_for(rig, healthy, revolutions=3, counter=CounterSettings.ideal()).collect()
    dev = (a["pinion"] - ideal["pinion"]).reshape(3, LINES)
    np.testing.assert_allclose(dev[1], dev[0], atol=1e-15)
    np.testing.assert_allclose(dev[2], dev[0], atol=1e-15)
    # interval error = (eps_{k+1} - eps_k)/Omega: rms sqrt(2) sigma / Omega
    p = healthy.params
    assert rms(dev) == pytest.approx(math.sqrt(2) * sigma / p.omega_p, rel=0.1)


def test_graduation_pattern_belongs_to_the_encoders_not_to_the_run(rig, healthy):
    """Same encoders (graduation_seed), other run seed: the same line errors; other encoders differ.

    A healthy calibration recording and a later one of the same rig must carry one pattern,
    or no baseline could remove it (issue 10 item 3).
    """
    def dev(seed, encoders):
        counter = CounterSettings(clock_hz=None, clock_ppm=0.0, jitter_s=0.0,
                                  graduation_error=2e-6, graduation_seed=encoders)
        a = stream_for(rig, healthy, revolutions=1, counter=counter, seed=seed).collect()
        ideal = stream_for(rig, healthy, revolutions=1, counter=CounterSettings.ideal()).collect()
        return a["pinion"] - ideal["pinion"], a["gear"] - ideal["gear"]

    p1, g1 = dev(seed=1, encoders=7)
    p2, g2 = dev(seed=2, encoders=7)
    p3, _ = dev(seed=1, encoders=8)
    np.testing.assert_allclose(p2, p1, atol=1e-15)
    np.testing.assert_allclose(g2, g1, atol=1e-15)
    assert abs(np.corrcoef(p1, p3)[0, 1]) < 0.1


def test_fresh_jitter_each_revolution(rig, healthy):
    counter = CounterSettings(clock_hz=None, clock_ppm=0.0, jitter_s=1e-9)
    a = stream_for(rig, healthy, revolutions=2, counter=counter).collect()
    ideal = stream_for(rig, healthy, revolutions=2, counter=CounterSettings.ideal()).collect()
    dev = (a["pinion"] - ideal["pinion"]).reshape(2, LINES)
    assert rms(dev[0]) == pytest.approx(math.sqrt(2) * 1e-9, rel=0.1)
    assert abs(np.corrcoef(dev[0], dev[1])[0, 1]) < 0.1


# --------------------------------------------------------------------------------------
# Operating-point changes and speed drift
# --------------------------------------------------------------------------------------


def test_speed_change_at_revolution_boundary(rig):
    """A speed change takes effect at the next revolution boundary, without lost pulses."""
    stream = EncoderStream(rig, batch_size=500, counter=CounterSettings.ideal())
    first = stream.take(10)
    rev = stream.set_operating_point(speed_rpm=900.0)
    # the revolution after the one holding the last committed (emitted) edge of either shaft
    last_p = max(b.first_pulse_index + b.intervals.size for b in first
                 if b.encoder_id == "pinion")
    last_g = max(b.first_pulse_index + b.intervals.size for b in first
                 if b.encoder_id == "gear")
    assert rev == max(last_p // LINES, last_g * 59 // (LINES * 44)) + 1
    rest = stream.take(60)
    pin = [b for b in first + rest if b.encoder_id == "pinion"]
    assert [b.first_pulse_index for b in pin] == list(range(0, 500 * len(pin), 500))
    iv = np.concatenate([b.intervals for b in pin])
    boundary = rev * LINES
    before, after = iv[boundary - LINES:boundary], iv[boundary:boundary + LINES]
    assert np.mean(before) * LINES == pytest.approx(0.06, rel=1e-4)
    assert np.mean(after) * LINES == pytest.approx(60.0 / 900.0, rel=1e-4)
    gear = [b for b in first + rest if b.encoder_id == "gear"]
    assert [b.first_pulse_index for b in gear] == list(range(0, 500 * len(gear), 500))
    giv = np.concatenate([b.intervals for b in gear])
    assert np.all((giv > 0.99 * 0.06 / LINES * 59 / 44) & (giv < 1.01 * 60 / 900 / LINES * 59 / 44))


def test_crack_change_uses_new_steady_state(rig):
    """Crack 0 -> 0.8: the revolutions after the switch carry the cracked TE signature."""
    stream = EncoderStream(rig, batch_size=3600, counter=CounterSettings.ideal())
    before = stream.take(4)
    rev = stream.set_operating_point(crack=CrackSpec(15, 0.8))
    after = stream.take(12)
    pin = {b.first_pulse_index // LINES: b.intervals for b in before + after
           if b.encoder_id == "pinion"}
    cracked_ss = dyn.steady_state(rig, CrackSpec(15, 0.8))
    healthy_ss = dyn.steady_state(rig)
    tab_c = EdgeTables.build(cracked_ss.encoder_angles("mesh"), LINES, 44, 59)
    tab_h = EdgeTables.build(healthy_ss.encoder_angles("mesh"), LINES, 44, 59)
    r_new = rev + 1                      # a full revolution after the switch
    exp_c = np.diff(np.append(tab_c.pinion, tab_c.pinion[0] + 0.06))
    exp_h = np.diff(np.append(tab_h.pinion, tab_h.pinion[0] + 0.06))
    np.testing.assert_allclose(pin[r_new], exp_c, rtol=0, atol=1e-14)
    np.testing.assert_allclose(pin[0], exp_h, rtol=0, atol=1e-14)
    assert np.max(np.abs(exp_c - exp_h)) > 1e-10
    assert stream.steady_state_cache_size == 2


def test_speed_drift_time_warp(rig, healthy):
    """s(t) = 1 + 0.02 sin(2 pi t / 1 s) by quasi-static time warping.

    Each interval is the undrifted one divided by s(t) at its midpoint, up to the change of
    s within an interval (a 2 pi/T_d dt1 ~ 2e-6); the edge indices are unchanged.
    """
    drift = SpeedDrift(0.02, 1.0)
    got = stream_for(rig, healthy, revolutions=20, drift=drift,
                     counter=CounterSettings.ideal()).collect()
    ref = stream_for(rig, healthy, revolutions=20, counter=CounterSettings.ideal()).collect()
    for name in ("pinion", "gear"):
        iv, iv0 = got[name], ref[name]
        assert iv.size == iv0.size
        t_mid = np.cumsum(iv) - 0.5 * iv
        ratio = iv * (1 + 0.02 * np.sin(2 * math.pi * t_mid)) / iv0
        assert np.max(np.abs(ratio - 1)) < 5e-6
    # 20 revolutions of model time (1.2 s) take rig time t with u(t) = 1.2 s
    t_end = np.sum(got["pinion"])
    assert drift.model_time(np.array(t_end)) == pytest.approx(1.2, abs=1e-6)
    assert t_end < 1.2                       # the speed was above nominal on average


def test_invalid_arguments(rig, healthy):
    with pytest.raises(ValueError):
        stream_for(rig, healthy, batch_size=0)
    with pytest.raises(ValueError):
        SpeedDrift(0.7, 1.0)
    with pytest.raises(ValueError):
        stream_for(rig, healthy).set_operating_point(speed_rpm=-5.0)
    with pytest.raises(ValueError):
        stream_for(rig, healthy).collect()


def test_stream_from_a_later_revolution_is_the_tail_of_a_longer_stream(rig, cracked):
    """``first_revolution=s`` emits the edges revolutions s.. of a stream from 0 emits.

    Ideal encoders (no noise): same edge indices, intervals equal to rounding of the model
    time (1e-15 s on 20 revolutions of 0.06 s); and the stream really starts there (its
    first batches carry the window's first indices, and it solves only its own revolutions'
    gear edges).
    """
    s, revs = 7, 5
    full = stream_for(rig, cracked, revolutions=s + revs, counter=CounterSettings.ideal(),
                      batch_size=900).collect()
    tail = stream_for(rig, cracked, revolutions=revs, counter=CounterSettings.ideal(),
                      batch_size=900, first_revolution=s)
    firsts = {}
    parts = {"pinion": [], "gear": []}
    for b in tail:
        firsts.setdefault(b.encoder_id, b.first_pulse_index)
        parts[b.encoder_id].append(b.intervals)
    k_g = -((-s * LINES * 44) // 59)
    assert firsts == {"pinion": s * LINES, "gear": k_g}
    np.testing.assert_allclose(np.concatenate(parts["pinion"]), full["pinion"][s * LINES:],
                               rtol=0, atol=1e-15)
    np.testing.assert_allclose(np.concatenate(parts["gear"]), full["gear"][k_g:],
                               rtol=0, atol=1e-15)
    assert sorted(tail._tables(tail._key())._gear_revs) == list(range(s, s + revs + 1))
    with pytest.raises(ValueError):
        stream_for(rig, cracked, revolutions=2, first_revolution=-1)
