"""Topic names and QoS profiles of the suite (contract, section "Topics").

This is the single home of every topic name and QoS profile: nodes, tests and tools import
them from here rather than spelling them again.

The suite's own topics are relative names (``gear/encoder/pinion``, ``gear/crack``, ...), so
a node's namespace moves a whole rig at once (``--ros-args -r __ns:=/rig_a`` or a launch
``namespace``): in the root namespace they resolve to the contract's ``/gear/...`` names, in
``/rig_a`` to ``/rig_a/gear/...``. ``/diagnostics`` is absolute, as the ROS convention has
it (one topic for the whole system; each status names its rig, gear_msgs_py.diagnosis).
Recordings store the resolved names (:data:`RECORDED_ENCODER_TOPICS`, :func:`resolved`).
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

ENCODER_IDS = ('pinion', 'gear')
"""Encoder ids: ``pinion`` is the input shaft, ``gear`` the output shaft."""

ENCODER_TOPICS = {'pinion': 'gear/encoder/pinion', 'gear': 'gear/encoder/gear'}
TE_SPEED_TOPIC = 'gear/te_speed'
TSA_TOPIC = 'gear/tsa'
MOVING_AVERAGE_TOPIC = 'gear/moving_average'
CRACK_TOPIC = 'gear/crack'
DIAGNOSIS_TOPIC = 'gear/diagnosis'
DIAGNOSTICS_TOPIC = '/diagnostics'
"""Absolute: every node of every rig reports on the one ``/diagnostics``."""


def resolved(topic: str, namespace: str = '/') -> str:
    """The fully qualified name of ``topic`` in ``namespace`` (ROS 2 name resolution).

    ``resolved('gear/crack')`` is ``/gear/crack``, ``resolved('gear/crack', '/rig_a')`` is
    ``/rig_a/gear/crack``; an absolute name stays as it is. Private (``~``) names are not
    used by the suite's topics and are refused.
    """
    if topic.startswith('/'):
        return topic
    if topic.startswith('~'):
        raise ValueError(f'{topic!r}: a private name needs a node name to resolve')
    ns = '/' + namespace.strip('/') if namespace.strip('/') else ''
    return f'{ns}/{topic}'


RECORDED_ENCODER_TOPICS = {e: resolved(t) for e, t in ENCODER_TOPICS.items()}
"""The encoder topics as a recording made in the root namespace holds them
(``/gear/encoder/pinion``, ``/gear/encoder/gear``): what ``make_bag`` writes and what
``ros2 bag record`` stores for an un-namespaced rig."""

ENCODER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=100,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Encoder batches: reliable, keep last 100 (contract: >= 50) so a busy subscriber loses none."""

TE_SPEED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""One TE-speed revolution per message: reliable, keep last 10."""

LATCHED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=1,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""TSA, moving average and crack estimate: the latest value, delivered to late joiners."""

DIAGNOSIS_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""``/gear/diagnosis`` and ``/diagnostics``: reliable, keep last 10."""

TSA_QOS = MOVING_AVERAGE_QOS = CRACK_QOS = LATCHED_QOS

ENCODER_CONSUMED_TOPIC = 'gear/encoder/consumed'
"""Optional consumer feedback to the replay (not in the contract's topic table): a consumer
of the encoder topics publishes a ``gear_msgs/ConsumerProgress`` with its node name and, per
encoder id, the end pulse index it has taken. ``replay`` at rate 0 then never runs more than
its ``consumer_window`` batches ahead of it (gear_runtime.feedback)."""
ENCODER_CONSUMED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Consumer feedback: reliable, keep last 10."""
