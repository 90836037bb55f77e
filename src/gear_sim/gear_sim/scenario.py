"""What a simulation run is asked for: crack, speed and load on a rig, validated in one place.

The ``make_bag`` CLI and the ``sim`` node take the same operating settings; both check them
here so a bad value gets the same clear message from either (a CLI exits 2 with it, the node
rejects the parameter with it and keeps running).
"""
from __future__ import annotations

from dataclasses import dataclass
import math

from gear_rig.rig import Rig
from gear_sim.stiffness import CrackSpec

MAX_SPEED_RPM = 20000.0
"""Upper bound accepted for the pinion speed [rpm]: far above any bench, below absurdity."""
MIN_SPEED_RPM = 200.0
"""Lower bound [rpm]: below it the model's RK4 steady state is unstable (Table 1 rig fails at
150 rpm). The one home of the model's speed range: the monitor's curves and calibration
import it."""


@dataclass(frozen=True)
class Scenario:
    """A crack on one pinion tooth, at one speed and load.

    Attributes:
        crack_tooth: 1-based pinion tooth carrying the crack.
        crack_depth: Crack depth ratio rho in [0, 1] (model.md section 2); 0 = healthy.
        speed_rpm: Pinion speed [rpm]; None keeps the rig's.
        power: Transmitted power [W] (the load); None keeps the rig's.
    """

    crack_tooth: int = 15
    crack_depth: float = 0.0
    speed_rpm: float | None = None
    power: float | None = None

    def crack(self) -> CrackSpec | None:
        """The crack for the model, or None when healthy (depth 0)."""
        return CrackSpec(int(self.crack_tooth), float(self.crack_depth)) \
            if self.crack_depth > 0.0 else None


def scenario_problem(rig: Rig, sc: Scenario) -> str | None:
    """Why ``sc`` cannot run on ``rig``, as one line naming the value; None if it can."""
    n1 = rig.pinion.teeth
    if isinstance(sc.crack_tooth, bool) or int(sc.crack_tooth) != sc.crack_tooth \
            or not 1 <= sc.crack_tooth <= n1:
        return f'crack_tooth = {sc.crack_tooth!r} must be a pinion tooth 1..{n1}'
    if not (math.isfinite(sc.crack_depth) and 0.0 <= sc.crack_depth <= 1.0):
        return f'crack_depth = {sc.crack_depth!r} must be a depth ratio in [0, 1]'
    if sc.speed_rpm is not None and not (
            math.isfinite(sc.speed_rpm) and MIN_SPEED_RPM <= sc.speed_rpm <= MAX_SPEED_RPM):
        return (f'speed_rpm = {sc.speed_rpm!r} must be in {MIN_SPEED_RPM:g}..{MAX_SPEED_RPM:g} '
                'rpm (the range the gear model can simulate)')
    if sc.power is not None and not (math.isfinite(sc.power) and sc.power > 0.0):
        return f'power = {sc.power!r} W must be > 0'
    return None


def scenario_rig(rig: Rig, sc: Scenario) -> Rig:
    """``rig`` with the scenario's speed and load applied."""
    values = {}
    if sc.speed_rpm is not None:
        values['operation.pinion_speed_rpm'] = float(sc.speed_rpm)
    if sc.power is not None:
        values['operation.power'] = float(sc.power)
    return rig.with_values(values) if values else rig
