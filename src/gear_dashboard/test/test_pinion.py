"""The pinion picture: every tooth where it meshes, the cracked and runner-up marked."""
from __future__ import annotations

import math

import numpy as np
import pytest

from gear_dashboard.pinion import pinion_outline, tooth_marks
from gear_rig.geometry import contact_zones
from gear_rig.rig import load_rig


def test_every_tooth_is_drawn_at_the_centre_of_its_contact_zone() -> None:
    rig = load_rig()
    zones = contact_zones(rig.geometry)
    out = pinion_outline(zones)
    assert out.teeth == rig.pinion.teeth == 44
    np.testing.assert_allclose(out.centre_deg, np.degrees(zones.mean(axis=1)) % 360.0)
    for k in range(out.teeth):
        x, y = np.array(out.xs[k]), np.array(out.ys[k])
        centre = math.atan2(y.mean(), x.mean())
        assert math.isclose(math.degrees(centre) % 360.0, out.centre_deg[k], abs_tol=1e-9)
        assert np.all(np.hypot(x, y) <= 1.0 + 1e-12)
    # Neighbouring teeth do not overlap: the outline is less than one pitch wide.
    ang = np.degrees(np.arctan2(out.ys[0], out.xs[0]))
    assert np.ptp(ang) < 360.0 / out.teeth


def test_marks() -> None:
    assert tooth_marks(5, 2, 4) == ['', 'cracked', '', 'runner-up', '']
    assert tooth_marks(5, 3, 3) == ['', '', 'cracked', '', '']
    assert tooth_marks(5, 0, 0) == [''] * 5
    with pytest.raises(ValueError):
        pinion_outline(np.zeros((2, 2)))
