"""The pinion picture: one outline per tooth at the angle where it meshes (ROS-free).

Tooth k is drawn at the centre of its contact zone Z_k (gear_rig.geometry.contact_zones,
model.md section 1, paper Fig. 10), i.e. in the pinion-angle frame of the TSA and moving
average plots: the tooth marked on the picture is the one whose zone the plots shade. Angles
grow counter-clockwise from the +x axis; the outline is schematic (a trapezoid between the
root and tip circles, one base pitch wide at the root), sized for a unit picture.
"""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np

ROOT_RADIUS = 0.82
TIP_RADIUS = 1.0
LABEL_RADIUS = 1.12
MARK_CRACKED, MARK_RUNNER_UP, MARK_NONE = 'cracked', 'runner-up', ''


@dataclass(frozen=True)
class PinionOutline:
    """Polygons and labels of every tooth (index k-1 = tooth k).

    Attributes:
        xs, ys: Per tooth, the polygon's vertices (unit picture).
        label_x, label_y: Where each tooth number is written.
        centre_deg: Each tooth's centre angle [deg], in [0, 360).
    """

    xs: list
    ys: list
    label_x: np.ndarray
    label_y: np.ndarray
    centre_deg: np.ndarray

    @property
    def teeth(self) -> int:
        """Number of pinion teeth N1."""
        return len(self.xs)


def pinion_outline(contact_zones: np.ndarray) -> PinionOutline:
    """The picture of a pinion with one tooth per row of ``contact_zones`` [rad].

    Args:
        contact_zones: (N1, 2) contact zones of teeth 1..N1 [rad] (unwrapped).
    """
    zones = np.asarray(contact_zones, dtype=np.float64)
    if zones.ndim != 2 or zones.shape[1] != 2 or zones.shape[0] < 3:
        raise ValueError('contact_zones: expected an (N1, 2) array with N1 >= 3')
    n = zones.shape[0]
    pitch = 2.0 * math.pi / n
    centres = np.mod(zones.mean(axis=1), 2.0 * math.pi)
    xs, ys = [], []
    for c in centres:
        root = np.array([c - 0.42 * pitch, c + 0.42 * pitch])
        tip = np.array([c + 0.22 * pitch, c - 0.22 * pitch])
        ang = np.concatenate([root, tip])
        rad = np.array([ROOT_RADIUS, ROOT_RADIUS, TIP_RADIUS, TIP_RADIUS])
        xs.append((rad * np.cos(ang)).tolist())
        ys.append((rad * np.sin(ang)).tolist())
    return PinionOutline(xs, ys, LABEL_RADIUS * np.cos(centres), LABEL_RADIUS * np.sin(centres),
                         np.degrees(centres))


def tooth_marks(teeth: int, cracked: int, runner_up: int) -> list[str]:
    """Per tooth (1..teeth): ``cracked``, ``runner-up`` or ``''`` (0 = none)."""
    marks = [MARK_NONE] * teeth
    if 1 <= runner_up <= teeth:
        marks[runner_up - 1] = MARK_RUNNER_UP
    if 1 <= cracked <= teeth:
        marks[cracked - 1] = MARK_CRACKED
    return marks
