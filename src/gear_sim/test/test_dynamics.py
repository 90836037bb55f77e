"""Tests of gear_sim.dynamics: the corrected 6-DOF model and its periodic steady state.

Tolerances:
* Periodic solution vs plain RK4 time stepping: both are the same discrete RK4 map, so
  after the transients decay (factor exp(-zeta 2 pi f T_rev) per revolution, 0.0075 at
  zeta = 0.07 and 185.6 Hz) they agree to rounding; 1e-6 relative is check 12's figure.
* Against closed forms (static equilibrium, harmonic response at constant K_m): RK4
  error at h = T_rev/7200 is O((omega h)^4) ~ 1e-6 for the 733 Hz forcing.
* [ref] table of model.md 4.5: rms to its printed digits (0.1 mm/s for kinematic, 0.01 for
  mesh), crest factors within 0.5 % (the spec allows about 2 %).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from gear_rig.geometry import Geometry
from gear_rig.rig import load_rig
from gear_sim import dynamics as dyn
from gear_sim.equations import system_matrices
from gear_sim.stiffness import CrackSpec, mesh_stiffness

KM_MEAN_REF = 1.2556e8


@pytest.fixture(scope="module")
def rig():
    return load_rig()


def with_zeta(rig, zeta):
    return rig.with_values({"model.mesh_damping_ratio": zeta,
                            "model.bearing_damping_ratio": zeta})


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def rel_max(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


# --------------------------------------------------------------------------------------
# Model assembly
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("coupling", ["normal", "paper"])
def test_matrices_reproduce_section_4_3_forces(rig, coupling):
    """Matrix form == the force formulas of model.md 4.3 at a random state (full model)."""
    p = dyn.ModelParameters.from_rig(rig.with_values({"model.coupling": coupling}))
    km, km_mean = 1.31e8, 1.2556e8
    mx = system_matrices(p, km_mean, reduced=False)
    rng = np.random.default_rng(5)
    q = rng.normal(size=6) * [1e-4, 1e-4, 1e-5, 1e-5, 1e-5, 1e-5]
    v = rng.normal(size=6) * [1e-2, 1e-2, 1e-3, 1e-3, 1e-3, 1e-3]
    e, de = 3e-6, 0.02
    lhs_force = (mx.f0 - mx.k_bearing @ q - mx.damping @ v - km * mx.g_mesh @ q
                 + (km * e + mx.c_m * de) * mx.v_e)
    th_p, th_g, y_p, y_g, z_p, z_g = q
    dth_p, dth_g, dy_p, dy_g, dz_p, dz_g = v
    c_m = p.mesh_damping(km_mean)
    dy = y_p + p.r_p * th_p - y_g - p.r_g * th_g - e
    ddy = dy_p + p.r_p * dth_p - dy_g - p.r_g * dth_g - de
    dz, ddz = z_p - z_g, dz_p - dz_g
    b = p.beta
    if coupling == "normal":
        fn = km * (dy * math.cos(b) + dz * math.sin(b)) + c_m * (ddy * math.cos(b)
                                                                + ddz * math.sin(b))
        fy, fz = fn * math.cos(b), fn * math.sin(b)
    else:
        fy = math.cos(b) ** 2 * (km * dy + c_m * ddy)
        fz = math.sin(b) ** 2 * (km * (dz + math.tan(b) * dy) + c_m * (ddz + math.tan(b) * ddy))
    zb = p.zeta_b
    c = [2 * zb * math.sqrt(k * m) for k, m in
         ((p.k_py, p.m_p), (p.k_gy, p.m_g), (p.k_pz, p.m_p), (p.k_gz, p.m_g))]
    expected = np.array([
        p.torque_p - p.r_p * fy,
        -p.torque_g + p.r_g * fy,
        -fy - c[0] * dy_p - p.k_py * y_p,
        fy - c[1] * dy_g - p.k_gy * y_g,
        -fz - c[2] * dz_p - p.k_pz * z_p,
        fz - c[3] * dz_g - p.k_gz * z_g,
    ])
    np.testing.assert_allclose(lhs_force, expected, rtol=1e-10, atol=1e-12 * np.abs(expected).max())


def test_damping_coefficients_section_4_4(rig):
    """m_e = 0.2801 kg, C_m = 830 N s/m at zeta 0.07 and 11 860 at zeta 1 (model.md 4.4)."""
    p = dyn.ModelParameters.from_rig(rig)
    assert p.m_e == pytest.approx(0.2801, rel=5e-4)
    assert p.mesh_damping(KM_MEAN_REF) == pytest.approx(11860.0, rel=1e-3)
    p07 = dyn.ModelParameters.from_rig(with_zeta(rig, 0.07))
    assert p07.mesh_damping(KM_MEAN_REF) == pytest.approx(830.0, rel=1e-3)
    assert p.torque_g == pytest.approx(34.573, rel=1e-4)


def test_check_11_modes(rig):
    """Check 11: slowest flexible mode 185.6 Hz +-1 %, a 745 Hz mode; all [ref] modes."""
    f = dyn.modes(rig)
    assert abs(f[0]) < 1e-3                     # rigid-body rotation
    assert f[1] == pytest.approx(185.6, rel=0.01)
    np.testing.assert_allclose(f[1:], [185.6, 203.2, 745.0, 962.9, 4263.2], rtol=2e-3)
    # Independent of the stiffness module: the [ref] mean K_m gives the same modes.
    np.testing.assert_allclose(dyn.modes(rig, km_mean=KM_MEAN_REF)[1:], f[1:], rtol=1e-3)


def test_static_equilibrium_closed_form(rig):
    """Reduced static solve == the closed form of model.md 4.6 (normal coupling)."""
    p = dyn.ModelParameters.from_rig(rig)
    k = KM_MEAN_REF
    d, y_p, y_g, z_p, z_g = dyn.static_equilibrium(p, k)
    fy0 = p.torque_p / p.r_p
    tb = math.tan(p.beta)
    assert y_p == pytest.approx(-fy0 / p.k_py, rel=1e-12)
    assert y_g == pytest.approx(fy0 / p.k_gy, rel=1e-12)
    assert z_p == pytest.approx(-fy0 * tb / p.k_pz, rel=1e-12)
    assert z_g == pytest.approx(fy0 * tb / p.k_gz, rel=1e-12)
    dn0 = fy0 / (k * math.cos(p.beta))
    dy0 = (dn0 - (z_p - z_g) * math.sin(p.beta)) / math.cos(p.beta)
    e0 = p.e0 * math.sin(p.phi_e)
    assert d == pytest.approx(dy0 - y_p + y_g + e0, rel=1e-10)


# --------------------------------------------------------------------------------------
# Steady state: known answers
# --------------------------------------------------------------------------------------


def test_constant_stiffness_no_error_is_static(rig):
    """K_m constant and e0 = 0: the periodic solution is the static equilibrium, at rest."""
    r = rig.with_values({"model.mesh_error_amplitude": 0.0})
    ss = dyn.steady_state(r, stiffness=lambda th: np.full_like(th, KM_MEAN_REF))
    p = ss.params
    stat = dyn.static_equilibrium(p, KM_MEAN_REF)
    np.testing.assert_allclose(ss.relative_rotation, stat[0], rtol=1e-9)
    np.testing.assert_allclose(ss.q[:, 2:], np.tile(stat[1:], (ss.t.size, 1)), rtol=1e-9)
    assert np.max(np.abs(ss.v)) < 1e-9 * p.omega_p * np.max(np.abs(stat))
    assert np.max(np.abs(ss.te_speed("mesh"))) < 1e-12


@pytest.mark.parametrize("zeta", [0.07, 1.0])
@pytest.mark.parametrize("coupling", ["normal", "paper"])
def test_constant_stiffness_harmonic_response(rig, zeta, coupling):
    """K_m constant: the response to e(t) is the closed-form harmonic solution at omega_m.

    X = (K - omega^2 M + i omega C)^-1 (K_m + i omega C_m) e0 e^{i phi} v_e in the reduced
    coordinates [d, y_p, y_g, z_p, z_g]; RK4 error O((omega_m h)^4) ~ 1e-6 relative.
    """
    r = with_zeta(rig, zeta).with_values({"model.coupling": coupling,
                                          "model.mesh_error_phase_deg": 30.0})
    ss = dyn.steady_state(r, stiffness=lambda th: np.full_like(th, KM_MEAN_REF))
    p = ss.params
    mx = system_matrices(p, KM_MEAN_REF, reduced=True)
    w = p.omega_m
    dyn_k = mx.k_bearing + KM_MEAN_REF * mx.g_mesh - w**2 * mx.mass + 1j * w * mx.damping
    amp = np.linalg.solve(dyn_k, (KM_MEAN_REF + 1j * w * mx.c_m) * p.e0
                          * np.exp(1j * p.phi_e) * mx.v_e)
    stat = dyn.static_equilibrium(dataclasses.replace(p, e0=0.0), KM_MEAN_REF)
    expected = stat[None, :] + np.imag(amp[None, :] * np.exp(1j * w * ss.t[:, None]))
    got = np.column_stack([ss.relative_rotation, ss.q[:, 2:]])
    dyn_part = got - stat[None, :]
    np.testing.assert_allclose(dyn_part, expected - stat[None, :],
                               atol=2e-6 * np.max(np.abs(expected - stat[None, :])))
    # Velocities too (te_speed kinematic = d'). The RK4 error is dominated by the fast,
    # heavily damped modes (lambda h up to 0.45 at zeta = 1); it must fall ~h^4.
    dexp = np.imag(1j * w * amp[0] * np.exp(1j * w * ss.t))
    err = rel_max(ss.te_speed("kinematic"), dexp)
    assert err < 2e-5
    fine = dyn.steady_state(r, stiffness=lambda th: np.full_like(th, KM_MEAN_REF),
                            steps_per_rev=14400, store_every=4)
    assert rel_max(fine.te_speed("kinematic"), dexp) < err / 8 + 1e-9


def test_rk4_step_convergence(rig):
    """Step h = T_rev/7200 is converged for the indicators.

    Against h/4 the cracked TE speed differs by < 1e-3 rms (mesh; the K_m kinks limit RK4 to
    about 2nd order here) and < 3e-5 (kinematic), the crest factor by < 5e-4 relative.
    """
    crack = CrackSpec(15, 0.8)
    coarse = dyn.steady_state(rig, crack)
    fine = dyn.steady_state(rig, crack, steps_per_rev=28800, store_every=8)
    for mode, tol in (("mesh", 1e-3), ("kinematic", 3e-5)):
        a, b = coarse.te_speed(mode), fine.te_speed(mode)
        assert rms(a - b) < tol * rms(b)
        cf_a, cf_b = np.max(np.abs(a)) / rms(a), np.max(np.abs(b)) / rms(b)
        assert cf_a == pytest.approx(cf_b, rel=5e-4)


# --------------------------------------------------------------------------------------
# Steady state vs plain time stepping (section 4.6) and check 12
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("zeta,coupling,revs", [(0.07, "normal", 7), (1.0, "normal", 3),
                                                (0.07, "paper", 7)])
def test_periodic_solution_equals_time_stepping(rig, zeta, coupling, revs):
    """The periodic shortcut is the limit of plain RK4 stepping from static equilibrium.

    simulate() integrates the full 12-state model (rigid mode kept, no reduction, no affine
    maps); after the transients its last revolution agrees to 1e-7 relative.
    """
    r = with_zeta(rig, zeta).with_values({"model.coupling": coupling})
    crack = CrackSpec(15, 0.8)
    km = dyn.km_grid(lambda th: mesh_stiffness(r, th, crack))
    ss = dyn.steady_state(r, km=km)
    sim = dyn.simulate(r, revs, km=km)
    last = slice((revs - 1) * ss.samples_per_rev, revs * ss.samples_per_rev)
    for mode in ("mesh", "kinematic"):
        assert rel_max(sim.te_speed(mode)[last], ss.te_speed(mode)) < 1e-7
    for col in range(2, 6):                       # y_p, y_g, z_p, z_g and their rates
        assert rel_max(sim.q[last, col], ss.q[:, col]) < 1e-7
        assert rel_max(sim.v[last, col], ss.v[:, col]) < 1e-7
    assert rel_max(sim.relative_rotation[last], ss.relative_rotation) < 1e-7
    assert rel_max(sim.mesh_deflection[last], ss.mesh_deflection) < 1e-7
    # The first revolution is not yet periodic: the comparison can fail.
    assert rel_max(sim.te_speed("mesh")[: ss.samples_per_rev], ss.te_speed("mesh")) > 1e-3


def test_time_stepping_conserves_momentum(rig):
    """T_g = T_p R_g/R_p: I_p theta_p'/R_p + I_g theta_g'/R_g stays at its initial value."""
    r = with_zeta(rig, 0.07)
    sim = dyn.simulate(r, 2, CrackSpec(15, 0.8))
    p = sim.params
    mom = p.i_p * sim.v[:, 0] / p.r_p + p.i_g * sim.v[:, 1] / p.r_g
    # Rounding level of the torque impulse (T_p/R_p) t through the mesh; a torque
    # imbalance of even 1e-9 T_p would exceed it by 1e4.
    impulse = p.torque_p / p.r_p * sim.t[-1]
    assert np.max(np.abs(mom)) < 1e-13 * impulse
    # ... hence the rigid-body angle combination does not drift either
    ang = p.i_p * sim.theta_p / p.r_p + p.i_g * sim.theta_g / p.r_g
    assert np.max(np.abs(ang - ang[0])) < 1e-13 * impulse * sim.t[-1]


def test_check_12_disjoint_revolution_tsa(rig):
    """Check 12: TSAs of two disjoint sets of revolutions after N_disc agree within 1e-6."""
    r = with_zeta(rig, 0.07)
    n_disc = dyn.discard_revolutions(0.07)
    assert n_disc == 3
    n_avg = 2
    sim = dyn.simulate(r, n_disc + 2 * n_avg, CrackSpec(15, 0.8))
    for mode in ("mesh", "kinematic"):
        revs = sim.per_revolution(sim.te_speed(mode))
        a = revs[n_disc:n_disc + n_avg].mean(axis=0)
        b = revs[n_disc + n_avg:].mean(axis=0)
        assert rel_max(a, b) < 1e-6
    assert dyn.discard_revolutions(0.01) == 12


# --------------------------------------------------------------------------------------
# Reference table of model.md 4.5
# --------------------------------------------------------------------------------------

REF_4_5 = {
    ("kinematic", 0.07): (125.9, 0.1, (1.423, 1.433, 1.442)),
    ("kinematic", 1.0): (35.1, 0.1, (1.421, 1.432, 1.446)),
    ("mesh", 0.07): (2.10, 0.01, (2.609, 2.711, 2.927)),
    ("mesh", 1.0): (1.51, 0.01, (1.529, 2.045, 2.510)),
}


@pytest.mark.parametrize("mode,zeta", list(REF_4_5))
def test_reference_tsa_rms_and_crest_factor(rig, mode, zeta):
    """model.md 4.5 [ref]: TSA rms (healthy) and crest factor at q = 0, 0.8, 1.0."""
    ref_rms, digits, ref_cf = REF_4_5[(mode, zeta)]
    r = with_zeta(rig, zeta)
    cfs = []
    for i, q in enumerate((0.0, 0.8, 1.0)):
        x = dyn.steady_state(r, CrackSpec(15, q) if q else None).te_speed(mode)
        if i == 0:
            assert rms(x) * 1e3 == pytest.approx(ref_rms, abs=0.5 * digits + 1e-9)
        cfs.append(np.max(np.abs(x)) / rms(x))
    np.testing.assert_allclose(cfs, ref_cf, rtol=5e-3)
    assert cfs[0] < cfs[1] < cfs[2]


# --------------------------------------------------------------------------------------
# Response views and other operating points
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["mesh", "kinematic"])
def test_encoder_angle_rates_give_te_speed(rig, mode):
    """R_p phi_p' - R_g phi_g' == te_speed(mode) (model.md 5 replay definition)."""
    ss = dyn.steady_state(rig, CrackSpec(15, 0.8))
    ang = ss.encoder_angles(mode)
    p = ss.params
    te = p.r_p * (ang.omega_p + ang.rate_dev_p) - p.r_g * (ang.omega_g + ang.rate_dev_g)
    np.testing.assert_allclose(te, ss.te_speed(mode), atol=1e-12 * p.r_p * p.omega_p)
    assert ang.period == pytest.approx(0.06, rel=1e-12)
    # and the angles themselves: phi_p = Omega_p t + theta_p (+ y_p/R_p)
    extra = ss.y_p / p.r_p if mode == "mesh" else 0.0
    np.testing.assert_allclose(ang.phi_p, p.omega_p * ss.t + ss.theta_p + extra, rtol=1e-15)


def test_angle_grid_and_samples(rig):
    """3600 samples at theta = i * 0.1 deg over one 60 ms revolution."""
    ss = dyn.steady_state(rig)
    assert ss.t.shape == (3600,) and ss.samples_per_rev == 3600 and ss.revolutions == 1
    np.testing.assert_allclose(np.degrees(ss.theta[:3]), [0.0, 0.1, 0.2], atol=1e-12)
    assert ss.t[-1] + ss.t[1] == pytest.approx(0.06, rel=1e-12)
    np.testing.assert_allclose(ss.km, mesh_stiffness(rig, ss.theta), rtol=1e-12)


def test_other_operating_point_speed_and_load(rig):
    """Another operating point by rig.with_values: 1500 rpm, 5.4 kW.

    Period, mesh frequency and the mean mesh load follow; with constant K_m the response
    is a pure tone at the new mesh frequency.
    """
    r = rig.with_values({"operation.pinion_speed_rpm": 1500.0, "operation.power": 5400.0})
    g = Geometry.from_rig(r)
    ss = dyn.steady_state(r, stiffness=lambda th: np.full_like(th, KM_MEAN_REF))
    p = ss.params
    assert p.period == pytest.approx(0.04, rel=1e-12)
    assert p.omega_m == pytest.approx(g.omega_m, rel=1e-12)
    assert p.torque_p == pytest.approx(5400.0 / (1500.0 * math.pi / 30.0), rel=1e-12)
    # Mean line-of-action mesh force = T_p / R_p: m_e d'' = T_p/R_p - F_y has zero mean.
    b = p.beta
    dn = ss.mesh_deflection * math.cos(b) + (ss.z_p - ss.z_g) * math.sin(b)
    _, de = ss.mesh_error
    ddy = ss.te_speed("mesh")
    ddn = ddy * math.cos(b) + (ss.v[:, 4] - ss.v[:, 5]) * math.sin(b)
    f_y = math.cos(b) * (KM_MEAN_REF * dn + p.mesh_damping(KM_MEAN_REF) * ddn)
    assert np.mean(f_y) == pytest.approx(p.torque_p / p.r_p, rel=1e-9)
    # Twice the power at 1.5 times the speed: F_y = 403.24 N * 2 / 1.5 = 537.65 N.
    assert g.F_y == pytest.approx(403.24 * 2.0 / 1.5, rel=1e-4)
    # TE speed is a pure omega_m tone: spectrum energy outside order 44 is negligible.
    spec = np.abs(np.fft.rfft(ss.te_speed("mesh")))
    assert np.argmax(spec) == p.n1
    assert np.sum(np.delete(spec, p.n1) ** 2) < 1e-10 * spec[p.n1] ** 2


def test_invalid_arguments(rig):
    with pytest.raises(ValueError):
        dyn.steady_state(rig, steps_per_rev=7201)
    with pytest.raises(ValueError):
        dyn.steady_state(rig, stiffness=lambda th: -np.ones_like(th))
    with pytest.raises(ValueError):
        dyn.steady_state(rig).te_speed("acoustic")
    with pytest.raises(ValueError):
        dyn.discard_revolutions(0.0)
