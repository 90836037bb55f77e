"""Consumer feedback for the replay's flow control (rclpy; for nodes that take batches).

A subscriber of the encoder topics that wants a fast replay (``rate`` 0) to never overrun it
reports what it has taken::

    from gear_runtime.feedback import ConsumerFeedback

    self.feedback = ConsumerFeedback(self)            # in the node's __init__
    ...
    def on_batch(self, msg):                          # the EncoderIntervals callback
        ...                                           # use the batch
        self.feedback.taken(msg.encoder_id, msg.first_pulse_index + len(msg.intervals))

It publishes a ``gear_msgs/ConsumerProgress`` on ``/gear/encoder/consumed``
(``gear_msgs_py.topics.ENCODER_CONSUMED_TOPIC``): ``consumer`` = the node's fully qualified
name, and per encoder (``encoder_ids[i]``) the end pulse index taken
(``end_pulse_indices[i]``: every pulse below it has been taken), every ``every`` batches.
The replay keeps at most ``consumer_window`` batches per encoder in flight towards the
slowest reporting consumer, so its keep-last history (depth >= 50) cannot overflow whatever
its processing speed. Costs the consumer one small message per ``every`` batches.
"""
from __future__ import annotations

from gear_msgs.msg import ConsumerProgress
from rclpy.node import Node

from gear_msgs_py.topics import ENCODER_CONSUMED_QOS, ENCODER_CONSUMED_TOPIC


class ConsumerFeedback:
    """Reports the end pulse index a consumer has taken, per encoder (module docstring).

    Args:
        node: The consuming node (publishes on its behalf).
        every: Batches between two reports; keep it well below the replay's window (50).
    """

    def __init__(self, node: Node, every: int = 5) -> None:
        if every < 1:
            raise ValueError(f'every {every} must be >= 1')
        self.every = int(every)
        self._node = node
        self._pub = node.create_publisher(ConsumerProgress, ENCODER_CONSUMED_TOPIC,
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
        msg = ConsumerProgress(consumer=self._name, encoder_ids=list(self._taken),
                               end_pulse_indices=list(self._taken.values()))
        msg.header.stamp = self._node.get_clock().now().to_msg()
        self._pub.publish(msg)


def parse_feedback(msg: ConsumerProgress) -> tuple[str, dict[str, int]]:
    """``(consumer name, {encoder_id: end pulse index})`` of a progress report.

    Raises:
        ValueError: If ``encoder_ids`` and ``end_pulse_indices`` differ in length.
    """
    ids, ends = list(msg.encoder_ids), list(msg.end_pulse_indices)
    if len(ids) != len(ends):
        raise ValueError(f'feedback from {msg.consumer!r}: {len(ids)} encoder_ids but '
                         f'{len(ends)} end_pulse_indices')
    return msg.consumer, {e: int(i) for e, i in zip(ids, ends)}
