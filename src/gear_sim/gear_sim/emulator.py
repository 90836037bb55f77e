"""The counter-device emulator fed by the gear model: frames over UDP to this machine.

Usage::

    python -m gear_sim.emulator --port 47800 --synthetic --crack-tooth 15 \
        --crack-depth 0.8 --revolutions 40

The intervals come from :class:`gear_sim.encoder.EncoderStream` (the paper's rig unless
``--rig``), whose counter already counts in ticks of ``rig.encoder.clock_hz``; framing, pacing,
fault injection and the loopback-only rule are :mod:`gear_io.emulator`'s (same options). It
lives here, with the model, so that the encoder bridge needs no simulator at run time.
"""
from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
import sys

import numpy as np

from gear_io.emulator import EmulatorError, TimedFrame, emulator_parser, serve
from gear_io.frame import Frame
from gear_rig.rig import RigError, load_rig
from gear_sim.encoder import EncoderStream
from gear_sim.stiffness import CrackSpec


def synthetic_frames(revolutions: int | None, crack_tooth: int = 15, crack_depth: float = 0.0,
                     speed_rpm: float | None = None, seed: int = 0, rig_path: str | None = None,
                     frame_counts: int = 3600) -> Iterator[TimedFrame]:
    """Frames from the encoder model (endless if ``revolutions`` is None).

    The model's counter counts in ticks of ``rig.encoder.clock_hz``; its intervals are those
    counts divided by the clock, so the counts are recovered exactly.

    Raises:
        EmulatorError: For a rig whose clock is not a whole number of Hz, or a bad rig file.
    """
    try:
        rig = load_rig(rig_path)
    except RigError as err:
        raise EmulatorError(str(err)) from None
    clock = rig.encoder.clock_hz
    if not clock or clock != int(clock):
        raise EmulatorError(f'the rig\'s encoder clock_hz {clock!r} is not an integer Hz')
    clock = int(clock)
    crack = CrackSpec(int(crack_tooth), float(crack_depth)) if crack_depth > 0 else None
    stream = EncoderStream(rig, crack, batch_size=frame_counts, revolutions=revolutions,
                           seed=seed, speed_rpm=speed_rpm)
    seq = {'pinion': 0, 'gear': 0}
    for b in stream:
        counts = np.rint(b.intervals * clock).astype(np.uint32)
        ticks0 = int(round(b.stamp_s * clock))
        frame = Frame(b.encoder_id, seq[b.encoder_id], clock, b.first_pulse_index, ticks0,
                      counts)
        seq[b.encoder_id] += 1
        yield TimedFrame((ticks0 + int(counts.sum(dtype=np.uint64))) / clock, frame)


def _model_frames(args: argparse.Namespace) -> Iterator[TimedFrame]:
    return synthetic_frames(args.revolutions, args.crack_tooth, args.crack_depth,
                            args.speed_rpm, args.seed, args.rig, args.frame_counts)


def main(argv: Sequence[str] | None = None) -> int:
    """The emulator CLI over the gear model; exit 0, or 2 with one line on stderr."""
    ap = emulator_parser('python -m gear_sim.emulator',
                         'Counter-device emulator (UDP to loopback) fed by the gear model.')
    ap.add_argument('--synthetic', action='store_true',
                    help='accepted for the older command line; the model is the only source')
    ap.add_argument('--rig', help='rig YAML (default: Table 1)')
    ap.add_argument('--crack-tooth', type=int, default=15)
    ap.add_argument('--crack-depth', type=float, default=0.0, help='0 = healthy')
    ap.add_argument('--speed-rpm', type=float, default=None)
    ap.add_argument('--revolutions', type=int, default=None,
                    help='pinion revolutions to send (default endless)')
    ap.add_argument('--seed', type=int, default=0)
    return serve(ap.parse_args(argv), _model_frames)


if __name__ == '__main__':
    sys.exit(main())
