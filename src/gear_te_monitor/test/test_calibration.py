"""calibrate: fit a perturbed rig from a healthy recording, then diagnose with it (issue 9).

Recordings are made with gear_sim's stream and ``write_bag`` (20 revolutions, the default
noisy 80 MHz chain). Calibration recordings use seed 11, test recordings seeds 31-32:
never the same. Tolerances: the issue's |error| <= 0.07 on the depth; the issue measured
the nominal rig file off by 0.14-0.26 on these rigs.
"""
import json
import math
from pathlib import Path
import shutil

import numpy as np
import pytest

from gear_rig.rig import RigError, load_rig

CAL_SEED = 11
PERTURBED = {
    'bearing_damping_x2': {'model.bearing_damping_ratio': 2.0},
    'pinion_mass_-20': {'pinion.mass': 0.677 * 0.8},
}


def _bag(out: Path, rig, depth: float, seed: int, revolutions: int = 20) -> Path:
    from gear_io.bag_writer import write_bag
    from gear_sim.encoder import EncoderStream
    from gear_sim.stiffness import CrackSpec

    crack = CrackSpec(15, depth) if depth > 0 else None
    write_bag(out, EncoderStream(rig, crack, batch_size=1800, revolutions=revolutions,
                                 seed=seed))
    return out


@pytest.fixture(scope='module')
def work(tmp_path_factory):
    return tmp_path_factory.mktemp('calibration')


@pytest.fixture(scope='module', params=sorted(PERTURBED))
def calibrated(request, work, cli):
    """(name, true rig, calibrated rig file, report) for one perturbed rig."""
    name = request.param
    true = load_rig().with_values(PERTURBED[name])
    d = work / name
    d.mkdir()
    healthy = _bag(d / 'healthy', true, 0.0, CAL_SEED)
    out, report = d / 'cal.yaml', d / 'report.json'
    res = cli('calibrate_cli', healthy, '--out', out, '--json', report)
    assert res.returncode == 0, res.stderr
    return name, true, out, json.loads(report.read_text())


def test_report_and_rig_file(calibrated):
    _, _, out, report = calibrated
    assert report['status'] == 'ok'
    for key in ('residual', 'parameters', 'operating_point', 'recording', 'baseline',
                'te_mode', 'coupling', 'noise_floor', 'threshold'):
        assert key in report
    assert report['residual'] <= report['threshold']
    for key in ('model.mesh_damping_ratio', 'model.bearing_damping_ratio',
                'model.mesh_error_amplitude', 'model.mesh_error_phase_deg'):
        p = report['parameters'][key]
        assert math.isfinite(p['value']) and p['uncertainty'] >= 0
    assert len(report['recording']['sha256']) == 64
    rig = load_rig(out)
    cal = rig.calibration
    assert cal is not None and cal.status == 'ok'
    assert (out.parent / report['baseline']['file']).is_file()
    assert cal.baseline_tsa.shape == (rig.encoder.lines,)
    # The rig file's speed is the measured one (20 revolutions at 1000 rpm nominal).
    assert rig.operation.pinion_speed_rpm == pytest.approx(1000.0, rel=1e-3)
    # Calibrated curves get their own cache key.
    import dataclasses

    assert rig.fingerprint() != dataclasses.replace(rig, calibration=None).fingerprint()


@pytest.mark.parametrize('depth', [0.4, 0.8])
def test_calibrated_depth(calibrated, depth, work, cli, curves_cache):
    name, true, out, _ = calibrated
    bag = _bag(work / name / f'crack_{depth}', true, depth, seed=31)
    js = work / name / f'diag_{depth}.json'
    res = cli('diagnose', bag, '--json', js, '--rig', out, '--curves-cache', curves_cache,
              '--no-progress')
    assert res.returncode == 0, res.stderr
    d = json.loads(js.read_text())
    assert d['state'] == 'crack' and d['tooth_id'] == 15
    assert abs(d['depth_ratio'] - depth) <= 0.07, d['depth_ratio']
    assert d['calibration']['status'] == 'ok'
    assert d['calibration']['residual'] is not None


def test_parameter_uncertainty_widens_the_curves_spread(calibrated):
    """The fit's uncertainty enters the calibrated curves' spread, zero at the healthy end.

    At q = 0 the measured baseline is depth 0 whatever the parameters (x = x_healthy), so
    the propagated spread must vanish there; with a crack the fitted damping, mass and mesh
    error change the simulated crack response, so it must not vanish everywhere; and with
    every uncertainty set to zero it must be exactly zero.
    """
    import dataclasses

    import numpy as np

    from gear_te_monitor.curves import DEFAULT_DEPTHS, parameter_spread
    from gear_te_monitor.pipeline import MonitorSettings

    _, _, out, _ = calibrated
    rig = load_rig(out)
    cal = rig.calibration
    order = MonitorSettings().max_order(rig.pinion.teeth)
    sigma = parameter_spread(rig, cal.baseline_tsa, DEFAULT_DEPTHS, order)
    cf = sigma['crest_factor']
    assert cf[0] == 0.0 and np.all(cf >= 0.0) and cf.max() > 0.0
    exact = dataclasses.replace(cal, parameters=tuple(
        dataclasses.replace(fp, uncertainty=0.0) for fp in cal.parameters))
    none = parameter_spread(dataclasses.replace(rig, calibration=exact), cal.baseline_tsa,
                            DEFAULT_DEPTHS, order)
    assert all(np.all(v == 0.0) for v in none.values())


def test_graduation_error_is_poor(work, cli):
    """A 1e-5 rad graduation error gives status poor, its residual and one warning line.

    Real 3600-line encoders have 1e-5..1e-4 rad: pinion-synchronous content that no model
    parameter explains.
    """
    rig = load_rig().with_values({'encoder.graduation_error': 1e-5})
    d = work / 'graduation'
    d.mkdir()
    healthy = _bag(d / 'healthy', rig, 0.0, CAL_SEED)
    out, report = d / 'cal.yaml', d / 'report.json'
    res = cli('calibrate_cli', healthy, '--out', out, '--json', report)
    assert res.returncode == 0, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and 'warning' in lines[0] and 'not mesh harmonics' in lines[0]
    rep = json.loads(report.read_text())
    assert rep['status'] == 'poor' and rep['residual'] > rep['threshold']
    cal = load_rig(out).calibration
    assert cal.status == 'poor' and not cal.ok


def test_poor_calibration_flags_the_message(work):
    from gear_msgs_py.estimate import CALIBRATION_NONE, CALIBRATION_POOR, CRACK, CrackEstimate
    from gear_te_monitor.pipeline import POOR_CALIBRATION_FLAG, Analysis, with_calibration

    poor = load_rig(work / 'graduation' / 'cal.yaml')
    a = with_calibration(Analysis(CrackEstimate(state=CRACK, tooth_id=15), 'crack'), poor)
    assert a.estimate.calibration == CALIBRATION_POOR and POOR_CALIBRATION_FLAG in a.message
    b = with_calibration(Analysis(CrackEstimate(state=CRACK), 'crack'), load_rig())
    assert b.estimate.calibration == CALIBRATION_NONE and b.message == 'crack'


@pytest.fixture(scope='module')
def nominal_healthy(work):
    return _bag(work / 'nominal_healthy', load_rig(), 0.0, CAL_SEED)


def test_bad_input(work, cli, error_line, nominal_healthy):
    rig = load_rig()
    d = work / 'bad'
    d.mkdir()
    cracked = _bag(d / 'cracked', rig, 0.6, 41, revolutions=12)
    line = error_line(cli('calibrate_cli', cracked, '--out', d / 'a.yaml'))
    assert 'not a healthy recording: crack zone at' in line and 'deg' in line
    short = _bag(d / 'short', rig, 0.0, 42, revolutions=6)
    assert 'too short' in error_line(cli('calibrate_cli', short, '--out', d / 'b.yaml'))
    other = d / 'lines.yaml'
    other.write_text(rig.with_values({'encoder.lines': 1800}).to_yaml())
    assert 'lines' in error_line(cli('calibrate_cli', nominal_healthy, '--out', d / 'e.yaml',
                                     '--rig', other))
    assert 'no such file' in error_line(cli('calibrate_cli', d / 'nothing', '--out',
                                            d / 'f.yaml'))
    for p in (d / 'a.yaml', d / 'b.yaml', d / 'e.yaml'):
        assert not p.exists()


def test_existing_out_needs_force(work, cli, error_line, nominal_healthy):
    out = work / 'exists.yaml'
    out.write_text('keep me\n')
    assert 'use --force' in error_line(cli('calibrate_cli', nominal_healthy, '--out', out))
    assert out.read_text() == 'keep me\n'


def test_mismatched_baseline_is_refused(calibrated, work, cli, error_line, curves_cache):
    name, _, out, _ = calibrated
    d = work / f'{name}_broken'
    d.mkdir()
    for f in out.parent.glob('cal*'):
        shutil.copy(f, d / f.name)
    cal = d / 'cal.yaml'
    baseline = d / 'cal.baseline.npz'
    with np.load(baseline) as data:
        items = {k: data[k] for k in data.files}
    items['pinion_speed_rpm'] = np.array(1500.0)
    np.savez(baseline, **items)
    with pytest.raises(RigError, match='cal.baseline.npz.*pinion_speed_rpm'):
        load_rig(cal)
    line = error_line(cli('diagnose', work / name / 'healthy', '--json', d / 'x.json',
                          '--rig', cal, '--curves-cache', curves_cache))
    assert 'cal.baseline.npz' in line
    baseline.unlink()
    with pytest.raises(RigError, match='cal.baseline.npz: missing'):
        load_rig(cal)


def test_speed_outside_the_range(monkeypatch):
    """The measured speed is checked against SPEED_RANGE_RPM.

    Below 200 rpm the model's steady state is unstable, so no recording of this model exists
    to test the lower bound directly.
    """
    from gear_sim.encoder import EncoderStream
    from gear_te_monitor import calibration_baseline

    rig = load_rig()
    batches = list(EncoderStream(rig, None, batch_size=1800, revolutions=11, seed=44))
    monkeypatch.setattr(calibration_baseline, 'SPEED_RANGE_RPM', (1500.0, 20000.0))
    with pytest.raises(calibration_baseline.CalibrationError,
                       match='pinion speed 1000.0 rpm is outside the calibration range'):
        calibration_baseline.healthy_baseline(batches, rig)
    assert not calibration_baseline.model_runs(rig, 150.0)


def test_order_noise_follows_a_noise_that_rises_with_the_order():
    """order_noise tracks a noise whose amplitude rises with the order (the counter's).

    Noise of sd 1e-6 k at order k: at the mesh harmonics 2, 3 and 4 N1 the local estimate
    is within 20 % of the truth (about 88 real components each: 8 % standard error),
    where one rms over all orders is 1.15 / 1.7 x off at 2 / 4 N1.
    """
    from gear_te_monitor.calibration import order_noise

    n1, k = 44, np.arange(1, 177)
    rng = np.random.default_rng(5)
    sd = 1e-6 * k
    meas = sd * (rng.standard_normal(k.size) + 1j * rng.standard_normal(k.size))
    got = order_noise(meas, n1)
    for m in (2, 3, 4):
        assert got[m * n1 - 1] == pytest.approx(sd[m * n1 - 1], rel=0.2)
    flat = math.sqrt(np.mean(np.abs(meas[k % n1 != 0]) ** 2) / 2)
    assert flat < 0.65 * sd[-1]


def test_fitted_mass_inertia_and_load_lie_within_3_sigma_of_the_truth():
    """The fit's uncertainty is honest where the healthy TSA decides the value.

    A healthy recording of the nominal rig (seed 13, not a calibration seed of the other
    tests): the fitted pinion mass, gear inertia and load each lie within 3 of their
    reported sigmas of the truth. Weighting the orders by one noise for all left the
    inertia 3.9 and the load 3.4 sigmas off on this recording: the counter's noise rises
    with the order, and the upper mesh harmonics, which carry these parameters, are noisier
    than the overall rms said.
    """
    from gear_sim.encoder import EncoderStream
    from gear_te_monitor.calibration import fit_rig, healthy_baseline

    rig = load_rig()
    batches = list(EncoderStream(rig, None, batch_size=1800, revolutions=20, seed=13))
    res = fit_rig(healthy_baseline(batches, rig), rig)
    assert res.status == 'ok'
    for key, truth in (('pinion.mass', rig.pinion.mass), ('gear.inertia', rig.gear.inertia),
                       ('operation.power', rig.operation.power)):
        pull = (res.values[key] - truth) / res.uncertainties[key]
        assert abs(pull) <= 3.0, (key, res.values[key], truth, res.uncertainties[key])


def test_simulated_spread_is_the_least_squares_response_to_the_noise():
    """_simulated_spread: the rms of du = (J^T J)^+ J_d^T w n / ||X|| over the draws.

    A measurement whose non-mesh orders all have one magnitude has weights 1; a Jacobian
    with prior rows; correlated noise draws. The spread must be that of the explicit
    least-squares responses (what a linear fit does to each draw).
    """
    from gear_te_monitor.calibration import _simulated_spread
    from gear_te_monitor.calibration_model import to_real

    rng = np.random.default_rng(5)
    n1, k, n = 4, 16, 3
    meas = np.exp(1j * rng.uniform(0, 2 * np.pi, k))  # |X_k| = 1: every weight 1
    scale = float(np.linalg.norm(meas))
    jac = np.vstack([rng.normal(size=(2 * k, n)), 0.3 * np.eye(n)])
    mix = rng.normal(size=(k, k))  # correlated across orders
    draws = [mix @ (rng.normal(size=k) + 1j * rng.normal(size=k)) for _ in range(40)]
    want = []
    for d in draws:
        rhs = np.concatenate([to_real(d) / scale, np.zeros(n)])
        want.append(np.linalg.lstsq(jac, rhs, rcond=None)[0])
    got = _simulated_spread(draws, meas, n1, jac)
    np.testing.assert_allclose(got, np.sqrt(np.mean(np.square(want), axis=0)), rtol=1e-9)



@pytest.mark.parametrize('alpha', [0.0, -0.04, 0.1])
def test_weak_profile_finds_the_90_percent_points_of_a_known_likelihood(alpha):
    """weak_profile on a two-parameter problem whose profile is known in closed form.

    r(u) = [g(u0) - y, u1 / 0.1] with g(u) = u + alpha u^3 and y = 0: u0 is the weak
    direction (sigma 1 against 0.1), u1 refits to 0 at every u0, so Delta chi^2(u0) =
    g(u0)^2 and the 90 % points solve g(u0) = +-Z90. alpha = 0 is a quadratic likelihood
    (widening 1); alpha < 0 flattens the tail (wider), alpha > 0 steepens it (narrower).
    The secant stops within 2 % of Z90 on sqrt(Delta chi^2), so the ends agree to 3 %.
    """
    from scipy.optimize import brentq

    from gear_te_monitor.calibration import Z90, _Problem, weak_profile

    def resid(u):
        return np.array([u[0] + alpha * u[0] ** 3, u[1] / 0.1])

    u_opt = np.zeros(2)
    jac = np.array([[1.0, 0.0], [0.0, 10.0]])
    problem = _Problem(resid, u_opt, lambda u: {}, np.full(2, -10.0), np.full(2, 10.0))
    prof = weak_profile(problem, jac, 1.0)
    assert abs(prof.direction[0]) == pytest.approx(1.0)
    assert prof.sigma == pytest.approx(1.0)
    end = brentq(lambda x: x + alpha * x ** 3 - Z90, 0.0, 2.8)
    assert abs(prof.ends[0][0]) == pytest.approx(end, rel=0.03)
    assert abs(prof.ends[1][0]) == pytest.approx(end, rel=0.03)
    assert prof.widening[0] == pytest.approx(end / Z90, rel=0.03)
    assert prof.widening[1] == pytest.approx(1.0, abs=1e-6)
