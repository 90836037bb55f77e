"""Publish model encoder data with a scripted sequence of faults (issue 11 fault injection).

Usage: ``fault_player.py --tooth T --depth Q --seed S --rate R PHASE [PHASE ...]``; each
PHASE is ``name:seconds`` (rig time) or ``name:arg:seconds``:

* ``clean:D``: the model's batches as they are (gear_sim.encoder.EncoderStream, default
  80 MHz counter chain, 1000 rpm).
* ``silent:ENC:D``: encoder ENC (``pinion`` or ``gear``) publishes nothing; the other runs.
* ``ratio:F:D``: the gear shaft turns F times slower for D s: gear intervals x F with
  stamps that agree with them (a real speed-ratio error). Afterwards the gear resumes at
  the model's edges, its pulse index jumping ahead (lost pulses, bridged on the stamps).
* ``misalign:F:D``: gear intervals x F, stamps left true (wrong but plausible intervals).
* ``speed:RPM:D``: the pinion speed changes to RPM at the phase start.
* ``absurd:KIND:D``: CRC-valid frames with absurd content as the live bridge converts
  them: ``tick`` (1-tick counts), ``hz1`` (a 1 Hz clock for counts and stamp), ``maxc``
  (counts of 2^32-1).

Batches go out at ``rate`` times real time (by their rig stamps) once both encoder topics
have a subscriber. At each phase start it prints ``PHASE <index> <name> <monotonic s>``
(CLOCK_MONOTONIC is one clock for every process of the machine) and ``DONE <monotonic s>``
at the end.
"""
import argparse
import sys
import time

from gear_msgs.msg import EncoderIntervals
import numpy as np
import rclpy

from gear_msgs_py.batch import EncoderBatch
from gear_msgs_py.codecs import encoder_intervals_msg
from gear_msgs_py.topics import ENCODER_QOS, ENCODER_TOPICS
from gear_rig.rig import load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.tooth_stiffness import CrackSpec


def parse_phase(text: str) -> tuple[str, str, float]:
    """``name:seconds`` or ``name:arg:seconds`` -> (name, arg, seconds)."""
    parts = text.split(':')
    if len(parts) == 2:
        return parts[0], '', float(parts[1])
    return parts[0], parts[1], float(parts[2])


def absurd(kind: str, b: EncoderBatch, clock_hz: float) -> EncoderBatch:
    """The batch a live bridge makes of an absurd but CRC-valid frame of ``kind``."""
    n = len(b.intervals)
    if kind == 'tick':
        return EncoderBatch(b.encoder_id, b.pulses_per_rev, b.first_pulse_index, b.stamp_s,
                            np.full(n, 1.0 / clock_hz))
    if kind == 'hz1':
        return EncoderBatch(b.encoder_id, b.pulses_per_rev, b.first_pulse_index,
                            b.stamp_s * clock_hz, np.round(np.asarray(b.intervals) * clock_hz))
    if kind == 'maxc':
        return EncoderBatch(b.encoder_id, b.pulses_per_rev, b.first_pulse_index, b.stamp_s,
                            np.full(n, (2.0**32 - 1) / clock_hz))
    raise ValueError(f'unknown absurd kind {kind!r}')


class Script:
    """Turns the model's batches into the scripted ones (None: publish nothing)."""

    def __init__(self, phases: list[tuple[str, str, float]], stream: EncoderStream,
                 clock_hz: float) -> None:
        self.phases, self.stream, self.clock_hz = phases, stream, clock_hz
        starts = np.cumsum([0.0] + [p[2] for p in phases])
        self.starts, self.end = starts[:-1], float(starts[-1])
        self.current = -1
        self.ratio: dict | None = None  # gear time base of a ratio phase
        self.gear_resume_s = -1.0  # gear batches before this stamp are dropped

    def phase_at(self, t: float) -> int:
        return int(np.searchsorted(self.starts, t, side='right') - 1)

    def apply(self, b: EncoderBatch) -> EncoderBatch | None:
        i = max(self.phase_at(b.stamp_s), self.current)  # the two encoders interleave
        name, arg, _ = self.phases[i]
        if i != self.current:
            self.current = i
            print(f'PHASE {i} {name} {time.monotonic():.6f}', flush=True)
            if name == 'speed':
                self.stream.set_operating_point(speed_rpm=float(arg))
        gear = b.encoder_id == 'gear'
        if name != 'ratio' and self.ratio is not None:
            self.gear_resume_s, self.ratio = self.ratio['t'], None
        if gear and b.stamp_s < self.gear_resume_s:
            return None
        if name == 'silent' and b.encoder_id == arg:
            return None
        if name == 'ratio' and gear:
            f = float(arg)
            if self.ratio is None:
                self.ratio = {'t': b.stamp_s, 'k': b.first_pulse_index}
            iv = np.asarray(b.intervals) * f
            out = EncoderBatch('gear', b.pulses_per_rev, self.ratio['k'], self.ratio['t'], iv)
            self.ratio['t'] += float(np.sum(iv))
            self.ratio['k'] += iv.size
            return out
        if name == 'misalign' and gear:
            return EncoderBatch('gear', b.pulses_per_rev, b.first_pulse_index, b.stamp_s,
                                np.asarray(b.intervals) * float(arg))
        if name == 'absurd':
            return absurd(arg, b, self.clock_hz)
        return b


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--tooth', type=int, default=15)
    ap.add_argument('--depth', type=float, default=0.8)
    ap.add_argument('--seed', type=int, default=0)
    ap.add_argument('--rate', type=float, default=2.0)
    ap.add_argument('phases', nargs='+')
    args = ap.parse_args()
    phases = [parse_phase(p) for p in args.phases]
    rig = load_rig()
    stream = EncoderStream(rig, CrackSpec(args.tooth, args.depth), batch_size=1800,
                           seed=args.seed)
    script = Script(phases, stream, float(rig.encoder.clock_hz))
    rclpy.init()
    node = rclpy.create_node('fault_player')
    pubs = {e: node.create_publisher(EncoderIntervals, t, ENCODER_QOS)
            for e, t in ENCODER_TOPICS.items()}
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() == 0 for p in pubs.values()) \
            and time.monotonic() < deadline:
        time.sleep(0.05)
    try:
        t0_wall, t0_rig = time.monotonic(), None
        for b in stream:
            if b.stamp_s >= script.end:
                break
            t0_rig = b.stamp_s if t0_rig is None else t0_rig
            wait = t0_wall + (b.stamp_s - t0_rig) / args.rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            out = script.apply(b)
            if out is not None:
                pubs[out.encoder_id].publish(encoder_intervals_msg(out))
        print(f'DONE {time.monotonic():.6f}', flush=True)
        time.sleep(1.0)  # let reliable delivery finish before the writer goes away
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
