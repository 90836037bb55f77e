"""``diagnose`` of a recording of ``gear/tsa`` alone: the diagnoser stage offline.

A bag recorded from the two-node pipeline (``te_tsa`` -> ``diagnoser``) holds, in each
``gear/tsa``'s context, everything the diagnosis needs
(:class:`gear_msgs_py.tsa_snapshot.TsaSnapshot`); :func:`diagnose_tsa_recording` runs the
last TSA (or, for ``--timeline``, each) through
:class:`gear_te_monitor.diagnoser_stage.DiagnoserStage` with the curves of its operating
point, so the answer is the live diagnoser's. TSAs without context (recorded before the
context existed) cannot be diagnosed: one line, exit 2.
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from gear_msgs_py.tsa_snapshot import STATUS_STALE, TsaSnapshot, tsa_snapshot_from_msg

if TYPE_CHECKING:
    from gear_io.tsa_reader import TsaRecording
    from gear_rig.rig import Rig
    from gear_te_monitor.analysis import Analysis, MonitorSettings
    from gear_te_monitor.estimator import IndicatorCurves
    from gear_te_monitor.operating_point import OperatingPoint


class NoContext(ValueError):
    """The recording's TSAs carry no context (an earlier release's recording)."""


@dataclass
class SnapshotCounters:
    """What ``diagnose``'s JSON asks of a pipeline (its counters), from a snapshot."""

    snapshot: TsaSnapshot

    def counters(self) -> dict:
        """The te_tsa's input counters carried in the snapshot."""
        return dict(self.snapshot.counters)


def snapshots(rec: TsaRecording) -> list[TsaSnapshot]:
    """The snapshots of a TSA recording (messages without context skipped).

    Raises:
        NoContext: None of its messages has a context.
    """
    from gear_msgs_py.typestore import deserialize_angle_signal

    out = [s for s in (tsa_snapshot_from_msg(deserialize_angle_signal(raw))
                       for raw in rec.raw) if s is not None]
    if not out:
        raise NoContext(f'{rec.path}: {len(rec.raw)} {rec.topic} messages without the TSA '
                        'context (recorded before te_tsa existed?): record gear/tsa from a '
                        'te_tsa or monitor of this release, or diagnose the encoder bag')
    return out


def diagnose_snapshot(snap: TsaSnapshot, rig: Rig, settings: MonitorSettings,
                      curves_at: Callable[[OperatingPoint], tuple[IndicatorCurves, object]]
                      | None) -> tuple[Analysis, OperatingPoint | None, object]:
    """One snapshot through a fresh diagnoser stage with the curves of its operating point.

    Returns ``(analysis, operating point of the curves used, curves file)``.
    """
    from gear_te_monitor.diagnoser_stage import DiagnoserStage
    from gear_te_monitor.operating_point import speed_problem

    stage = DiagnoserStage(rig, settings)
    op = stage.operating_point(speed_rpm=snap.speed_rpm, held=snap.held_revolutions)
    path = None
    if curves_at is not None and op is not None and speed_problem(op.pinion_speed_rpm) is None:
        curves, path = curves_at(op)
        stage.set_curves(curves, op)
    a = stage.diagnose(snap)
    used, used_op, _ = stage.depth_curves(snap.speed_rpm, snap.held_revolutions)
    return a, used_op, path if used is not None else None


def last_usable(snaps: list[TsaSnapshot]) -> TsaSnapshot:
    """The last snapshot that is not STALE (silence after the data: its TSA is older)."""
    live = [s for s in snaps if s.status != STATUS_STALE]
    return live[-1] if live else snaps[-1]


def tsa_timeline(snaps: list[TsaSnapshot], rig: Rig, settings: MonitorSettings,
                 curves_at: Callable[[OperatingPoint], tuple[IndicatorCurves, object]] | None,
                 step: object) -> tuple[list, Analysis | None, TsaSnapshot | None,
                                        OperatingPoint | None]:
    """``diagnose --timeline`` of a TSA recording: a diagnosis every ``step`` of its TSAs.

    One diagnoser stage for the whole recording (its curves follow the TSAs' operating
    point, loaded once per operating point). A TSA is diagnosed when its newest revolution
    lies at least ``step`` (a :class:`~gear_te_monitor.timeline.TimelineStep`) after the
    last row's; STALE TSAs and repeats of the same revolution (heartbeats) are skipped.

    Returns:
        ``(rows, last analysis, its snapshot, operating point of the curves it used)``
        (rows: :class:`~gear_te_monitor.timeline.TimelineRow`).
    """
    import math

    from gear_te_monitor.diagnoser_stage import DiagnoserStage
    from gear_te_monitor.operating_point import speed_problem
    from gear_te_monitor.timeline import TimelineRow

    stage = DiagnoserStage(rig, settings)
    loaded: dict = {}
    rows: list = []
    last_a = last_s = None
    seen = None
    for snap in snaps:
        if snap.status == STATUS_STALE or snap.last_revolution == seen:
            continue
        seen = snap.last_revolution
        if rows and math.isfinite(snap.speed_rpm):
            if step.unit == 's':
                if snap.last_revolution_end_s - rows[-1].time_s < step.value * (1 - 1e-9):
                    continue
            elif snap.last_revolution - rows[-1].revolution < step.value:
                continue
        op = stage.operating_point(speed_rpm=snap.speed_rpm, held=snap.held_revolutions)
        if curves_at is not None and op is not None and op != stage.curves_op \
                and speed_problem(op.pinion_speed_rpm) is None:
            if op not in loaded:
                loaded[op] = curves_at(op)[0]
            stage.set_curves(loaded[op], op)
        a = stage.diagnose(snap)
        last_a, last_s = a, snap
        if a.estimate.state_name != 'collecting' and math.isfinite(snap.last_revolution_end_s):
            rows.append(TimelineRow.from_analysis(a, snap.last_revolution_end_s,
                                                  snap.last_revolution,
                                                  snap.recent_pulse_loss))
    used_op = (stage.depth_curves(last_s.speed_rpm, last_s.held_revolutions)[1]
               if last_s is not None else None)
    return rows, last_a, last_s, used_op
