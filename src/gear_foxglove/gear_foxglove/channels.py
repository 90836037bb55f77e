"""What the Foxglove bridge serves: the suite's topics, their types and ros2msg schemas.

Topic names and QoS come from :mod:`gear_msgs_py.topics` (their one home); the message
definitions from the rosbags typestore of :mod:`gear_msgs_py.typestore` (the ``.msg`` files of
``gear_msgs`` plus the Jazzy standard types), so a Foxglove client decodes the CDR payloads
with the very definitions the publishers use. A schema is the ``ros2msg`` text Foxglove and
MCAP expect: the type's own definition, then each type it uses after a line of 80 ``=`` and
``MSG: pkg/Type`` (what ``ros2 bag record`` stores and rosbags' ``generate_msgdef`` gives).

No rclpy here apart from the QoS profiles: the node (:mod:`gear_foxglove.foxglove_node`)
subscribes, this module only names what to subscribe to.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cache
import importlib
import ipaddress
from typing import Any

from gear_msgs_py.topics import (
    CRACK_QOS,
    CRACK_TOPIC,
    DIAGNOSIS_QOS,
    DIAGNOSIS_TOPIC,
    DIAGNOSTICS_TOPIC,
    ENCODER_QOS,
    ENCODER_TOPICS,
    MOVING_AVERAGE_QOS,
    MOVING_AVERAGE_TOPIC,
    TE_SPEED_QOS,
    TE_SPEED_TOPIC,
    TSA_QOS,
    TSA_TOPIC,
)
from gear_msgs_py.typestore import (
    ANGLE_SIGNAL,
    CRACK_ESTIMATE,
    ENCODER_INTERVALS,
    gear_typestore,
)

DIAGNOSTIC_ARRAY = 'diagnostic_msgs/msg/DiagnosticArray'
MESSAGE_ENCODING = 'cdr'
"""Payload encoding on every channel: the CDR bytes as DDS carries them (with the 4-byte
encapsulation header), forwarded untouched."""
SCHEMA_ENCODING = 'ros2msg'


class FoxgloveConfigError(ValueError):
    """Bad bridge configuration (host, port): one line, exit 2."""


@dataclass(frozen=True)
class BridgedTopic:
    """One ROS topic the bridge serves as a Foxglove channel.

    Attributes:
        topic: The name as :mod:`gear_msgs_py.topics` gives it (relative names resolve in the
            bridge's namespace, ``/diagnostics`` is absolute).
        typename: The ROS 2 type, ``pkg/msg/Type``.
        qos: The publishers' QoS profile, so latched topics reach a late subscriber.
    """

    topic: str
    typename: str
    qos: Any

    @property
    def latched(self) -> bool:
        """Whether the publisher keeps its last message for late joiners (transient local)."""
        from rclpy.qos import DurabilityPolicy

        return self.qos.durability == DurabilityPolicy.TRANSIENT_LOCAL


BRIDGED_TOPICS: tuple[BridgedTopic, ...] = (
    BridgedTopic(CRACK_TOPIC, CRACK_ESTIMATE, CRACK_QOS),
    BridgedTopic(TSA_TOPIC, ANGLE_SIGNAL, TSA_QOS),
    BridgedTopic(MOVING_AVERAGE_TOPIC, ANGLE_SIGNAL, MOVING_AVERAGE_QOS),
    BridgedTopic(TE_SPEED_TOPIC, ANGLE_SIGNAL, TE_SPEED_QOS),
    BridgedTopic(DIAGNOSIS_TOPIC, DIAGNOSTIC_ARRAY, DIAGNOSIS_QOS),
    BridgedTopic(DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY, DIAGNOSIS_QOS),
    *(BridgedTopic(topic, ENCODER_INTERVALS, ENCODER_QOS) for topic in ENCODER_TOPICS.values()),
)
"""Every topic of the contract's table: the monitor's outputs, ``/diagnostics`` and the two
encoder topics (subscribed only while a Foxglove client subscribes to them)."""


@cache
def ros2msg_schema(typename: str) -> str:
    """The ``ros2msg`` schema text of ``typename`` (module docstring), from the typestore."""
    text, _ = gear_typestore().generate_msgdef(typename, ros_version=2)
    return text


def message_class(typename: str) -> type:
    """The rclpy message class of ``pkg/msg/Type`` (for a raw subscription's type support)."""
    pkg, kind, name = typename.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), name)


def check_host(host: str) -> bool:
    """Validate the ``host`` parameter; whether it is a loopback address.

    ``localhost`` and IP literals are accepted (``0.0.0.0`` / ``::`` listen on every
    interface); anything else is refused, so a typo never opens the bridge to a network.

    Raises:
        FoxgloveConfigError: ``host`` is neither ``localhost`` nor an IP address.
    """
    if host == 'localhost':
        return True
    try:
        address = ipaddress.ip_address(host)
    except ValueError:
        raise FoxgloveConfigError(
            f'host {host[:60]!r} is not an IP address (or localhost)') from None
    return address.is_loopback
