"""``monitor`` node: live crack location and depth from the two shaft encoders.

Subscribes ``/gear/encoder/pinion`` and ``/gear/encoder/gear``; publishes
``/gear/te_speed`` (one per revolution), ``/gear/tsa``, ``/gear/moving_average``,
``/gear/crack`` and the ``DiagnosticArray`` on ``/gear/diagnosis`` (every KeyValue, each
update and at least once a second) and on ``/diagnostics`` (the same status with the
essential KeyValues, once a second: diagnostic_updater's rate). The topic names are
relative (gear_msgs_py.topics), so ``-r __ns:=/rig_a`` moves the whole monitor; its status
name then ends in ``(/rig_a)``.

Composed (issue 14): the monitor is the two nodes of the two-process layout in one process
and one executor: a ``te_tsa`` node named ``monitor`` (encoders in, ``/gear/te_speed`` and
``/gear/tsa`` out: :mod:`gear_te_monitor.te_tsa_node`) that hands each update's TSA snapshot
(what the ``gear/tsa`` message carries, without encoding and decoding it) to a ``diagnoser``
node named ``monitor_diagnoser`` (:mod:`gear_te_monitor.diagnoser_node`) in the same
callback, so the output is the two-process pipeline's. ``/gear/te_speed``, ``/gear/tsa`` and
``/gear/moving_average`` are built and published only while someone subscribes (each
revolution / update then; parameter ``publish_unsubscribed``: always), as nobody reads them
otherwise and they are a fair part of a revolution's cost (issue 10). ``monitor`` declares
today's whole parameter table (``-p``, ``--params-file`` with a ``monitor:`` or ``/**``
section) and routes each diagnoser parameter to ``monitor_diagnoser``, at start and when
set at run time (``ros2 param set /monitor detect_sigma 8``); ``/monitor/reset`` restarts the
averaging. The table and its owners: :mod:`gear_te_monitor.node_parameters`.

Operating point: the depth curves are simulated at the measured pinion speed (its bin,
:mod:`gear_te_monitor.operating_point`) and at the load ``power_w`` (<= 0: the rig's
``operation.power``). At start the rig file's speed is requested; whenever the measured
speed leaves the bin of the curves requested last (or ``power_w`` changes), curves for the
new operating point are requested in the background, and until they are ready the diagnosis
has no depth and says so ("depth: curves for 1500 rpm not ready yet"). Curves of another
operating point are never inverted.

States: COLLECTING ("collecting k/N revolutions", level OK) until the TSA is full; HEALTHY
or CRACK; FAULT with a reason for broken input, also when one encoder is silent for
``stale_timeout_s`` while the other runs ("gear encoder silent"); STALE when both are
silent for ``stale_timeout_s``. The node keeps running in every case; bad messages are
counted and reported, and an exception in the update path is logged once and published as
FAULT "internal error: <reason>".

History (issue 13 item 4): every diagnosis goes to
:class:`gear_te_monitor.history.HistoryRecorder` (an SQLite file, parameter ``history_db``;
'' = off), which puts the onset time and the growth rate of the timeline's rules (model.md
7.1) on ``/gear/crack``; a restarted monitor reloads them. A file it cannot use (another
writer, another rig, corrupt) is one log line and history off, never the node's end.
"""
from __future__ import annotations

from rcl_interfaces.msg import SetParametersResult
from rclpy.parameter import Parameter

from gear_rig.rig import RigError
from gear_runtime.node_main import run_node
from gear_te_monitor.diagnoser_node import DiagnoserNode
from gear_te_monitor.node_parameters import (  # re-exported: the monitor's table
    DIAGNOSER_PARAMETERS,
    DIAGNOSTICS_PERIOD_S,
    MM_PER_M,
    monitor_parameters,
)
from gear_te_monitor.te_tsa_node import TeTsaNode

__all__ = ['DIAGNOSTICS_PERIOD_S', 'MM_PER_M', 'MonitorNode', 'main', 'monitor_parameters']
DIAGNOSER_SUFFIX = '_diagnoser'
DIAGNOSER_NAME = 'monitor' + DIAGNOSER_SUFFIX
"""The composed monitor's diagnoser node (``ros2 param`` on it works too); a monitor renamed
``x`` (``-r __node:=x``) has ``x_diagnoser``."""
ROUTED = tuple(n for n in DIAGNOSER_PARAMETERS if n != 'rig')
"""The parameters ``monitor`` hands to its diagnoser (``rig`` is read by both at start)."""


class MonitorNode(TeTsaNode):
    """The composed monitor: this te_tsa node (``monitor``) and its diagnoser in one process.

    ``companions`` (the diagnoser) are spun by the same executor (:func:`run_node`).
    :attr:`pipeline` is the TSA stage; :attr:`diagnoser` the diagnoser node.
    """

    def __init__(self, **node_kwargs: object) -> None:
        """Declare the whole table, build both nodes (``node_kwargs`` to ``rclpy``'s Node)."""
        super().__init__('monitor', parameters=monitor_parameters(), diagnostics=False,
                         **node_kwargs)
        extra = {k: v for k, v in node_kwargs.items() if k == 'context'}
        # Named after this node as it was finally named: a global ``-r __node:=x`` renames
        # every node of the process, so the diagnoser's own local rule (which rcl applies
        # first) keeps it apart as ``x_diagnoser`` (topic and namespace rules still apply).
        name = self.get_name() + DIAGNOSER_SUFFIX  # DIAGNOSER_NAME unless renamed
        self.diagnoser = DiagnoserNode(
            name, subscribe=False, cli_args=['--ros-args', '-r', f'__node:={name}'],
            parameter_overrides=[Parameter(n, value=self.get_parameter(n).value)
                                 for n in DIAGNOSER_PARAMETERS], **extra)
        self.companions = (self.diagnoser,)
        self.sink = self.diagnoser.on_snapshot
        self.add_on_set_parameters_callback(self._check_routed)
        self.add_post_set_parameters_callback(self._route)

    def _check_routed(self, params: list[Parameter]) -> SetParametersResult:
        """Reject a diagnoser parameter its diagnoser would reject."""
        mine = [p for p in params if p.name in ROUTED]
        return self.diagnoser._check_parameters(mine) if mine else SetParametersResult(
            successful=True)

    def _route(self, params: list[Parameter]) -> None:
        """Set the diagnoser's copy of each diagnoser parameter set here."""
        mine = [Parameter(p.name, value=self.get_parameter(p.name).value) for p in params
                if p.name in ROUTED]
        if mine:
            self.diagnoser.set_parameters(mine)

    @property
    def pipeline(self):  # noqa: ANN201 - the TSA stage (a test may replace it)
        """The TSA stage (:class:`gear_te_monitor.te_tsa_stage.TeTsaStage`)."""
        return self.stage

    @pipeline.setter
    def pipeline(self, value: object) -> None:
        self.stage = value

    @property
    def _analysis(self):  # noqa: ANN202
        return self.diagnoser._analysis

    @property
    def _message(self) -> str:
        return self.diagnoser._message

    @property
    def history(self):  # noqa: ANN201
        """The diagnoser's history recorder."""
        return self.diagnoser.history

    def stop(self) -> None:
        """Close the diagnoser's history (run_node's shutdown)."""
        self.diagnoser.stop()

    def destroy_node(self) -> None:
        """Destroy the diagnoser too."""
        self.diagnoser.destroy_node()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    """Run the monitor until Ctrl-C (Jazzy idiom, :mod:`gear_runtime.node_main`)."""
    return run_node(MonitorNode, 'monitor', (RigError, OSError), args, events=True,
                    parameters=monitor_parameters, summary=__doc__.split('\n\n')[0])
