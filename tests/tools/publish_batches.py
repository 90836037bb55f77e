"""Publish a known sequence of EncoderIntervals batches once a subscriber is matched.

Usage: publish_batches.py N_BATCHES BATCH_SIZE. Batch i holds intervals
``1e-5 * (1 + 0.001 * (first + j))`` for its pulse indices ``first + j``, so a receiver can
check every value. Used by the cross-process tests.
"""
import sys
import time

from gear_msgs.msg import EncoderIntervals
import numpy as np
import rclpy

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.codecs import encoder_intervals_msg
from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS


def expected_intervals(first: int, n: int) -> np.ndarray:
    """The intervals of the batch starting at pulse ``first``."""
    return 1e-5 * (1.0 + 1e-3 * np.arange(first, first + n, dtype=np.float64))


def main() -> int:
    n_batches, size = int(sys.argv[1]), int(sys.argv[2])
    rclpy.init()
    node = rclpy.create_node('publish_batches')
    pub = node.create_publisher(EncoderIntervals, ENCODER_TOPICS['pinion'], ENCODER_QOS)
    deadline = time.monotonic() + 30
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        for i in range(n_batches):
            first = i * size
            pub.publish(encoder_intervals_msg(EncoderBatch(
                'pinion', 3600, first, 1.0 + i * 0.06, expected_intervals(first, size))))
            time.sleep(0.002)
        time.sleep(1.0)  # let reliable delivery finish before the writer goes away
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
