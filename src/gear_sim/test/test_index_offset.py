"""The encoder's index offset in the model: tooth 1 at ``encoder.index_offset_deg``.

The sim's pinion angle 0 is the encoder's index mark. With tooth 1 at theta_off from it,
everything that belongs to the teeth (mesh stiffness, the crack, the mesh error e(t)) is
the offset-free rig's rotated by theta_off: f_offset(theta) = f_0(theta - theta_off).
"""
import math

import numpy as np
import pytest

from gear_rig.rig import load_rig
from gear_sim.equations import ModelParameters
from gear_sim.stiffness import CrackSpec, mesh_stiffness

OFFSET_DEG = 3.7


@pytest.fixture(scope='module')
def rigs():
    rig = load_rig()
    return rig, rig.with_values({'encoder.index_offset_deg': OFFSET_DEG})


def test_cracked_mesh_stiffness_rotates_with_the_offset(rigs):
    rig, shifted = rigs
    off = math.radians(OFFSET_DEG)
    theta = np.linspace(0.0, 2 * math.pi, 2001)
    crack = CrackSpec(15, 0.6)
    np.testing.assert_allclose(mesh_stiffness(shifted, theta, crack),
                               mesh_stiffness(rig, theta - off, crack), rtol=1e-9)
    # ... and it is not the same function: the crack really moved.
    assert np.max(np.abs(mesh_stiffness(shifted, theta, crack)
                         - mesh_stiffness(rig, theta, crack))) > 1e6


def test_mesh_error_follows_the_teeth(rigs):
    """e(t) at pinion angle theta = Omega t is e_0 at theta - theta_off."""
    rig, shifted = rigs
    p0, p1 = ModelParameters.from_rig(rig), ModelParameters.from_rig(shifted)
    t = np.linspace(0.0, 0.06, 501)
    lag = math.radians(OFFSET_DEG) / p0.omega_p
    np.testing.assert_allclose(p1.mesh_error(t)[0], p0.mesh_error(t - lag)[0],
                               atol=1e-12 * p0.e0 + 1e-18)
