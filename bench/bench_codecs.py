"""Encode/decode rates of the EncoderIntervals codec (gear_msgs_py.codecs).

Prints encodes and decodes per second for 3600- and 60000-interval batches, against the
target of 20,000 encodes/s for 3600 intervals, and against the naive baseline of assigning
the ndarray to the float64[] field (ros-env.md: ~100x slower). Run with `make bench` or
`source scripts/env.sh && python bench/bench_codecs.py`.
"""
import time

from gear_msgs.msg import EncoderIntervals
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.codecs import encoder_batch_from_msg, encoder_intervals_msg

TARGET_ENCODES_3600 = 20_000.0


def rate(fn, min_time=0.5):
    """Calls per second of ``fn`` (best of three runs of at least ``min_time`` s each)."""
    best = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while True:
            fn()
            n += 1
            dt = time.perf_counter() - t0
            if dt >= min_time:
                break
        best = max(best, n / dt)
    return best


def naive_encode(batch):
    msg = EncoderIntervals()
    msg.encoder_id = batch.encoder_id
    msg.pulses_per_rev = batch.pulses_per_rev
    msg.first_pulse_index = batch.first_pulse_index
    msg.intervals = batch.intervals
    return msg


def main():
    rng = np.random.default_rng(0)
    print(f'{"intervals":>9} {"encode/s":>10} {"decode/s":>10} {"naive enc/s":>11} '
          f'{"ratio":>6} {"ser+deser/s":>11}')
    for n in (3600, 60000):
        b = EncoderBatch('pinion', 3600, 0, 1.0, rng.uniform(1e-5, 2e-5, n))
        msg = encoder_intervals_msg(b)
        enc = rate(lambda: encoder_intervals_msg(b))
        dec = rate(lambda: encoder_batch_from_msg(msg).intervals.sum())
        naive = rate(lambda: naive_encode(b), min_time=0.2)
        wire = rate(lambda: deserialize_message(serialize_message(msg), EncoderIntervals))
        print(f'{n:>9} {enc:>10.0f} {dec:>10.0f} {naive:>11.0f} {enc / naive:>5.0f}x '
              f'{wire:>11.0f}')
        if n == 3600:
            verdict = 'meets' if enc >= TARGET_ENCODES_3600 else 'MISSES'
            print(f'          encode 3600: {enc:.0f}/s = {enc / TARGET_ENCODES_3600:.1f}x the '
                  f'{TARGET_ENCODES_3600:.0f}/s target ({verdict} it)')


if __name__ == '__main__':
    main()
