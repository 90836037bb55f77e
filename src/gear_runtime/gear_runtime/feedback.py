"""Consumer feedback for the replay's flow control (rclpy; for nodes that take batches).

A subscriber of the encoder topics that wants a fast replay (``rate`` 0) to never overrun it
reports what it has taken::

    from gear_runtime.feedback import ConsumerFeedback

    self.feedback = ConsumerFeedback(self)            # in the node's __init__
    ...
    def on_batch(self, msg):                          # the EncoderIntervals callback
        ...                                           # use the batch
        self.feedback.taken(msg.encoder_id, msg.first_pulse_index + len(msg.intervals))

It publishes a ``diagnostic_msgs/DiagnosticStatus`` on ``/gear/encoder/consumed``
(``gear_msgs_py.topics.ENCODER_CONSUMED_TOPIC``): name = the node's fully qualified name, one
``KeyValue`` per encoder (key encoder id, value the end pulse index taken), every ``every``
batches. The replay keeps at most ``consumer_window`` batches per encoder in flight towards
the slowest reporting consumer, so its keep-last history (depth >= 50) cannot overflow
whatever its processing speed. Costs the consumer one small message per ``every`` batches.
"""
from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from gear_msgs_py.topics import ENCODER_CONSUMED_QOS, ENCODER_CONSUMED_TOPIC


class ConsumerFeedback:
    """Reports the end pulse index a consumer has taken, per encoder (module docstring).

    Args:
        node: The consuming node (publishes on its behalf).
        every: Batches between two reports; keep it well below the replay's window (50).
    """

    def __init__(self, node, every: int = 5):
        if every < 1:
            raise ValueError(f'every {every} must be >= 1')
        self.every = int(every)
        self._pub = node.create_publisher(DiagnosticStatus, ENCODER_CONSUMED_TOPIC,
                                          ENCODER_CONSUMED_QOS)
        self._name = node.get_fully_qualified_name()
        self._taken: dict[str, int] = {}
        self._count = 0

    def taken(self, encoder_id: str, end_pulse_index: int) -> None:
        """Note a batch taken (up to, not including, ``end_pulse_index``)."""
        self._taken[encoder_id] = max(int(end_pulse_index), self._taken.get(encoder_id, 0))
        self._count += 1
        if self._count % self.every == 0:
            self.flush()

    def flush(self) -> None:
        """Publish the current progress now."""
        status = DiagnosticStatus(name=self._name, message='taken')
        status.level = bytes([0])
        status.values = [KeyValue(key=e, value=str(i)) for e, i in self._taken.items()]
        self._pub.publish(status)


def parse_feedback(status) -> tuple[str, dict[str, int]]:
    """``(consumer name, {encoder_id: end index})`` of a feedback status.

    Raises:
        ValueError: If a value is not an integer.
    """
    taken = {}
    for kv in status.values:
        try:
            taken[kv.key] = int(kv.value)
        except ValueError:
            raise ValueError(f'feedback from {status.name!r}: {kv.key}={kv.value!r} is not '
                             'an integer') from None
    return status.name, taken
