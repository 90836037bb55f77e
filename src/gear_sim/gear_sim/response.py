"""The time response of the 6-DOF model and the shaft angles it gives the encoders.

:class:`Response` holds the states on a uniform time grid (model.md sections 4.5-4.6) and
derives the TE speed signals from them; :class:`EncoderAngles` is what a synthetic encoder
replays (section 5). Both come from the solvers of :mod:`gear_sim.dynamics`.

SI units: m, s, rad.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gear_sim.equations import TE_MODES, ModelParameters

__all__ = ["EncoderAngles", "Response"]

@dataclass(frozen=True)
class EncoderAngles:
    """Shaft angles as an encoder sees them (model.md section 5), one sample grid.

    phi(t) = omega t + dev(t). ``dev`` is periodic with ``period`` when the response is a
    steady state.

    Attributes:
        t: Sample times [s], uniform from 0.
        dev_p: Pinion angle deviation phi_p - Omega_p t [rad].
        dev_g: Gear angle deviation phi_g - Omega_g t [rad].
        rate_dev_p: d(dev_p)/dt [rad/s].
        rate_dev_g: d(dev_g)/dt [rad/s].
        omega_p: Nominal pinion speed [rad/s].
        omega_g: Nominal gear speed [rad/s].
        period: Pinion revolution period [s].
        mode: ``"mesh"`` or ``"kinematic"``.
    """

    t: np.ndarray
    dev_p: np.ndarray
    dev_g: np.ndarray
    rate_dev_p: np.ndarray
    rate_dev_g: np.ndarray
    omega_p: float
    omega_g: float
    period: float
    mode: str

    @property
    def phi_p(self) -> np.ndarray:
        """Pinion encoder angle [rad]."""
        return self.omega_p * self.t + self.dev_p

    @property
    def phi_g(self) -> np.ndarray:
        """Gear encoder angle [rad]."""
        return self.omega_g * self.t + self.dev_g


def _coordinate(index: int, doc: str) -> property:
    """Read-only property: column ``index`` of ``Response.q``, one coordinate over time."""

    def column(self: Response) -> np.ndarray:
        return self.q[:, index]

    return property(column, doc=doc)


@dataclass(frozen=True)
class Response:
    """Time response of the 6-DOF model on a uniform time grid.

    Angles are deviations from the nominal rotation: theta_p = Omega_p t + u_p.
    For a :func:`gear_sim.dynamics.steady_state` the grid covers one revolution,
    t = i T_rev / n, i.e. nominal pinion angle i * 360/n deg, and the deviations are in the
    zero-momentum gauge I_p u_p/R_p + I_g u_g/R_g = 0. For
    :func:`gear_sim.dynamics.simulate` the grid covers ``revolutions`` revolutions from
    static equilibrium.

    Attributes:
        params: Model parameters.
        t: Time [s], shape (n,).
        q: Deviations [u_p, u_g, y_p, y_g, z_p, z_g] [rad, rad, m, m, m, m], shape (n, 6).
        v: Their time derivatives, shape (n, 6).
        km: K_m at the samples [N/m], shape (n,).
        km_mean: Mean K_m over the revolution [N/m] (used for C_m).
        revolutions: Number of revolutions covered.
        samples_per_rev: Samples per revolution.
    """

    params: ModelParameters
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    km: np.ndarray
    km_mean: float
    revolutions: int
    samples_per_rev: int

    @property
    def theta(self) -> np.ndarray:
        """Nominal pinion angle Omega_p t [rad] (the TSA angle grid, mod 2 pi)."""
        return self.params.omega_p * self.t

    theta_p = _coordinate(0, "Pinion angle deviation u_p [rad].")
    theta_g = _coordinate(1, "Gear angle deviation u_g [rad].")
    y_p = _coordinate(2, "Pinion line-of-action displacement [m].")
    y_g = _coordinate(3, "Gear line-of-action displacement [m].")
    z_p = _coordinate(4, "Pinion axial displacement [m].")
    z_g = _coordinate(5, "Gear axial displacement [m].")

    @property
    def mesh_error(self) -> tuple[np.ndarray, np.ndarray]:
        """e(t) [m] and e'(t) [m/s] at the samples."""
        return self.params.mesh_error(self.t)

    @property
    def relative_rotation(self) -> np.ndarray:
        """Relative mesh coordinate d = R_p u_p - R_g u_g [m] (eq 17 TE minus its nominal part)."""
        p = self.params
        return p.r_p * self.theta_p - p.r_g * self.theta_g

    @property
    def mesh_deflection(self) -> np.ndarray:
        """Delta_y = y_p + R_p theta_p - y_g - R_g theta_g - e [m] (eqs 7, 9, 10)."""
        e, _ = self.mesh_error
        return self.relative_rotation + self.y_p - self.y_g - e

    def _mode(self, mode: str | None) -> str:
        """``mode``, or the rig's te_mode when None; ValueError unless mesh or kinematic."""
        mode = mode or self.params.te_mode
        if mode not in TE_MODES:
            raise ValueError(f"mode = {mode!r} must be 'mesh' or 'kinematic'")
        return mode

    def te_speed(self, mode: str | None = None) -> np.ndarray:
        """Simulated TE speed [m/s] (model.md section 4.5).

        Args:
            mode: ``"kinematic"``: R_p theta_p' - R_g theta_g' (eqs 17-18, what ideal shaft
                encoders see); ``"mesh"``: Delta_y', the mesh-deflection rate of eq 7.
                Default: the rig's te_mode.

        Returns:
            TE speed at the samples [m/s].
        """
        mode = self._mode(mode)
        p = self.params
        kin = p.r_p * self.v[:, 0] - p.r_g * self.v[:, 1]
        if mode == "kinematic":
            return kin
        _, de = self.mesh_error
        return kin + self.v[:, 2] - self.v[:, 3] - de

    def encoder_angles(self, mode: str | None = None) -> EncoderAngles:
        """Shaft angles replayed by synthetic encoders (model.md section 5).

        ``kinematic``: phi_p = theta_p, phi_g = theta_g. ``mesh``: phi_p = theta_p + y_p/R_p,
        phi_g = theta_g + (y_g + e)/R_g, so that R_p phi_p' - R_g phi_g' = Delta_y'.

        Args:
            mode: ``"mesh"`` or ``"kinematic"``; default the rig's te_mode.
        """
        mode = self._mode(mode)
        p = self.params
        dev_p, dev_g = self.q[:, 0].copy(), self.q[:, 1].copy()
        rate_p, rate_g = self.v[:, 0].copy(), self.v[:, 1].copy()
        if mode == "mesh":
            e, de = self.mesh_error
            dev_p += self.q[:, 2] / p.r_p
            rate_p += self.v[:, 2] / p.r_p
            dev_g += (self.q[:, 3] + e) / p.r_g
            rate_g += (self.v[:, 3] + de) / p.r_g
        return EncoderAngles(t=self.t, dev_p=dev_p, dev_g=dev_g, rate_dev_p=rate_p,
                             rate_dev_g=rate_g, omega_p=p.omega_p, omega_g=p.omega_g,
                             period=p.period, mode=mode)

    def per_revolution(self, signal: np.ndarray) -> np.ndarray:
        """Reshape a sampled signal to (revolutions, samples_per_rev)."""
        return np.asarray(signal).reshape(self.revolutions, self.samples_per_rev)
