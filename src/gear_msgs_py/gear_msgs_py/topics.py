"""Topic names and QoS profiles of the suite (contract, section "Topics").

This is the single home of every topic name and QoS profile: nodes, tests and tools import
them from here rather than spelling them again.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

ENCODER_IDS = ('pinion', 'gear')
"""Encoder ids: ``pinion`` is the input shaft, ``gear`` the output shaft."""

ENCODER_TOPICS = {'pinion': '/gear/encoder/pinion', 'gear': '/gear/encoder/gear'}
TE_SPEED_TOPIC = '/gear/te_speed'
TSA_TOPIC = '/gear/tsa'
MOVING_AVERAGE_TOPIC = '/gear/moving_average'
CRACK_TOPIC = '/gear/crack'
DIAGNOSIS_TOPIC = '/gear/diagnosis'
DIAGNOSTICS_TOPIC = '/diagnostics'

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

ENCODER_CONSUMED_TOPIC = '/gear/encoder/consumed'
"""Optional consumer feedback to the replay (not in the contract's topic table): a consumer
of the encoder topics publishes a ``gear_msgs/ConsumerProgress`` with its node name and, per
encoder id, the end pulse index it has taken. ``replay`` at rate 0 then never runs more than
its ``consumer_window`` batches ahead of it (gear_runtime.feedback)."""
ENCODER_CONSUMED_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST, depth=10,
    reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE)
"""Consumer feedback: reliable, keep last 10."""
