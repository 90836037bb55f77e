"""The monitor's signal chain from encoder batches to a diagnosis, ROS-free.

``encoder batches -> TE speed (eq. 20, te) -> TSA over the last N revolutions (tsa) ->
moving average, crack zone (eqs. 21-23, localiser) and tooth (matched model signature,
tooth_scores) -> indicators (eqs. 24-28) -> depth by inversion of the curves (estimator)``.

:class:`MonitorPipeline` is the two stages of the chain composed: the TSA stage
(:class:`gear_te_monitor.te_tsa_stage.TeTsaStage`: batches, restarts, input faults, the TSA
and its statistics, one :class:`~gear_msgs_py.tsa_snapshot.TsaSnapshot` per update) and the
diagnoser stage (:class:`gear_te_monitor.diagnoser_stage.DiagnoserStage`: curves, template,
detection decision, :func:`gear_te_monitor.analysis.analyse`). The offline ``diagnose`` CLI
uses it; the ``te_tsa`` and ``diagnoser`` nodes run one stage each, and the composed
``monitor`` both, so all give the same diagnosis of the same data.
It restarts the average rather than diagnose mixed data (implausible batches, stamps that
disagree with the summed intervals, a speed step: :mod:`gear_te_monitor.restarts`).
When the live monitor diagnoses and publishes (rate limit, heartbeat, stale input, one
encoder silent, internal errors) is :mod:`gear_te_monitor.update_policy`'s.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from gear_te_monitor.analysis import (  # re-exported: the chain's one-TSA step
    FLAG_CODES,
    POOR_CALIBRATION_FLAG,
    Analysis,
    MonitorSettings,
    analyse,
    calibration_code,
    depth_note,
    fill_depth,
    with_calibration,
)
from gear_te_monitor.diagnoser_stage import DiagnoserStage
from gear_te_monitor.te_tsa_stage import (  # re-exported: the input half's names
    LOSS_WINDOW_BATCHES,
    RESTART_REVOLUTIONS,
    InputHealth,
    TeTsaStage,
)

if TYPE_CHECKING:
    from gear_msgs_py.tsa_snapshot import TsaSnapshot
    from gear_rig.rig import Rig
    from gear_te_monitor.depth_average import DepthAverage
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.operating_point import OperatingPoint
    from gear_te_monitor.tooth_scores import SignatureTemplate

__all__ = ['FLAG_CODES', 'LOSS_WINDOW_BATCHES', 'POOR_CALIBRATION_FLAG', 'RESTART_REVOLUTIONS',
           'Analysis', 'DiagnoserStage', 'InputHealth', 'MonitorPipeline', 'MonitorSettings',
           'TeTsaStage', 'analyse', 'calibration_code', 'depth_note', 'fill_depth',
           'with_calibration']


class MonitorPipeline(TeTsaStage):
    """Streaming chain from EncoderIntervals batches to diagnoses: both stages composed.

    The input half is :class:`~gear_te_monitor.te_tsa_stage.TeTsaStage`'s (inherited:
    :meth:`feed`, :meth:`fault_reason`, :meth:`counters`, :meth:`snapshot`, ...); the
    curves, the template and the analysis are :attr:`diagnoser`'s
    (:class:`~gear_te_monitor.diagnoser_stage.DiagnoserStage`), asked at the TSA's current
    speed. :meth:`evaluate` is ``diagnoser.diagnose(snapshot())``.

    Args:
        rig: Rig description (gear_rig.rig.Rig): teeth, base radii, encoder lines, zones.
        settings: Chain settings (both stages share them).
        curves: Indicator curves for the depth estimate (may be set later).
        curves_op: The operating point ``curves`` were simulated at; None = the rig file's
            speed at the settings' load (curves built for ``rig`` as given).
    """

    def __init__(self, rig: Rig, settings: MonitorSettings = MonitorSettings(),  # noqa: B008 (frozen)
                 curves: IndicatorCurves | None = None,
                 curves_op: OperatingPoint | None = None) -> None:
        self.diagnoser = DiagnoserStage(rig, settings, curves, curves_op)
        super().__init__(rig, settings)
        self.zones = self.diagnoser.zones
        self.last_snapshot: TsaSnapshot | None = None
        """The TSA stage's update behind the last :meth:`evaluate` (what gear/tsa carries)."""

    @property
    def settings(self) -> MonitorSettings:
        """The chain settings (setting them sets both stages')."""
        return self._settings

    @settings.setter
    def settings(self, value: MonitorSettings) -> None:
        self._settings = value
        self.diagnoser.settings = value

    def reset(self) -> None:
        """Restart the averaging and forget the input history (e.g. after a gear change)."""
        super().reset()
        if hasattr(self, 'diagnoser'):
            self.diagnoser.reset()

    # -- the diagnoser stage, at the TSA's current speed ----------------------------------

    def operating_point(self, reference: OperatingPoint | None = None
                        ) -> OperatingPoint | None:
        """The operating point whose curves the current TSA needs; None before any revolution.

        :meth:`DiagnoserStage.operating_point` at :attr:`speed_rpm`.
        """
        return self.diagnoser.operating_point(reference, self.speed_rpm, self.held_revolutions)

    @property
    def curves(self) -> IndicatorCurves | None:
        """The depth curves in use (None: none yet)."""
        return self.diagnoser.curves

    @property
    def curves_op(self) -> OperatingPoint | None:
        """The operating point :attr:`curves` were simulated at."""
        return self.diagnoser.curves_op

    def set_curves(self, curves: IndicatorCurves | None, op: OperatingPoint | None) -> None:
        """Use ``curves``, simulated at ``op``, from the next diagnosis on (thread-safe)."""
        self.diagnoser.set_curves(curves, op)

    def depth_curves(self) -> tuple[IndicatorCurves | None, OperatingPoint | None, str]:
        """The curves to invert now and their operating point, or None, None and why not.

        :meth:`DiagnoserStage.depth_curves` at :attr:`speed_rpm`.
        """
        return self.diagnoser.depth_curves(self.speed_rpm, self.held_revolutions)

    def depth_average(self) -> DepthAverage:
        """Which TSA the depth inverts now, and its curves' average (``depth_average``)."""
        return self.diagnoser.depth_average(self.speed_rpm, self.held_revolutions)

    def tooth_template(self) -> SignatureTemplate | None:
        """The model's crack signature at the measured operating point (model.md 6.1)."""
        return self.diagnoser.tooth_template(self.speed_rpm)

    # -- diagnosis ------------------------------------------------------------------------

    def evaluate(self, stamp_s: float = 0.0, final: bool = True) -> Analysis:
        """The diagnosis now: FAULT, COLLECTING, or the analysis of the current TSA.

        :meth:`snapshot` through the diagnoser stage; the estimate carries the rig's
        calibration state (:func:`with_calibration`). ``final``: as :meth:`snapshot`'s
        (the data end here, as in ``diagnose``; the live monitor passes False).
        """
        self.last_snapshot = self.snapshot(stamp_s, final)
        return self.diagnoser.diagnose(self.last_snapshot, stamp_s)

    def fault_analysis(self, reason: str, stamp_s: float = 0.0,
                       prefix: str = 'input fault') -> Analysis:
        """A FAULT diagnosis with its one-line ``reason`` ("input fault: <reason>").

        Used for faults the node learns otherwise (one encoder silent, an internal error);
        it never raises on a broken pipeline state (speed and revolutions are then NaN and 0).
        """
        snap = self.fault_snapshot(reason, stamp_s, prefix)
        return self.diagnoser.fault_analysis(snap.reason, stamp_s, snap.revolutions,
                                             snap.speed_rpm)
