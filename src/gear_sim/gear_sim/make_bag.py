"""``make_bag``: write a rosbag2 recording of synthetic encoders from the gear model.

Usage (contract)::

    make_bag OUT --crack-tooth N --crack-depth Q --revolutions R [--speed-rpm S]
             [--storage mcap|sqlite3] [--seed K] [--rig FILE] [--force]
             [--crack-growth Q0:Q1 [--crack-onset-s T] [--growth-step DQ]]

Crack depth 0 records a healthy gear. ``--crack-growth Q0:Q1`` records a growing crack
instead (:mod:`gear_sim.crack_growth`, model.md 5.1): healthy for the first T seconds
(``--crack-onset-s``, default 0), then the depth rises linearly from Q0 to Q1 over the rest of
the recording (R revolutions at the pinion speed), stepped at revolution boundaries by DQ
(default 0.005). A schedule outside [0, 1], decreasing, or whose onset is not before the end
exits 2 with one line. Exit 0 on success, 2 on bad arguments or an unusable
rig with one line on stderr. An existing OUT is never overwritten without ``--force``, and
``--force`` replaces only a recording make_bag wrote (``metadata.yaml`` and its storage files,
nothing else); the new recording appears only when complete (SIGINT and SIGTERM remove the
partial one and leave an old OUT as it was).
"""
from __future__ import annotations

import argparse
from collections.abc import Iterator, Sequence
import signal
import sys
from types import FrameType
from typing import TYPE_CHECKING, NoReturn

import numpy as np

from gear_msgs_py.batch import EncoderBatch

if TYPE_CHECKING:
    from gear_rig.rig import Rig
    from gear_sim.crack_growth import CrackGrowth


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f'make_bag: {message}\n')


def build_parser() -> argparse.ArgumentParser:
    """The command-line interface."""
    p = _Parser(prog='make_bag', description='Write a rosbag2 recording of synthetic encoders '
                'from the 6-DOF helical gear model (gear_sim).')
    p.add_argument('out', help='output bag directory (must not exist unless --force)')
    p.add_argument('--crack-tooth', type=int, default=15, help='cracked pinion tooth 1..N1')
    p.add_argument('--crack-depth', type=float, default=0.0,
                   help='crack depth ratio in [0, 1]; 0 = healthy')
    p.add_argument('--revolutions', type=int, default=20, help='pinion revolutions (>= 1)')
    p.add_argument('--speed-rpm', type=float, default=None, help="pinion speed (rig's default)")
    p.add_argument('--power', type=float, default=None, help="transmitted power W (rig's)")
    p.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    p.add_argument('--seed', type=int, default=0, help='noise seed')
    p.add_argument('--rig', default=None, help="rig YAML (default: the paper's Table 1 rig)")
    p.add_argument('--batch-size', type=int, default=1800, help='intervals per message')
    p.add_argument('--noise-free', action='store_true',
                   help='ideal encoders: no clock quantisation, jitter or ppm offset')
    p.add_argument('--speed-fluctuation', type=float, default=0.0, metavar='FRACTION',
                   help='slow speed fluctuation amplitude, e.g. 0.05 for +-5 %%')
    p.add_argument('--fluctuation-period', type=float, default=10.0, metavar='S',
                   help='period of the speed fluctuation [s]')
    p.add_argument('--drop-pulses', type=float, default=0.0, metavar='FRACTION',
                   help='lose this fraction of pulses at random (index gaps), e.g. 0.001')
    p.add_argument('--crack-growth', metavar='Q0:Q1', default=None,
                   help='growing crack: depth rising linearly from Q0 to Q1 over the recording '
                        '(after --crack-onset-s); replaces --crack-depth')
    p.add_argument('--crack-onset-s', metavar='T', type=float, default=0.0,
                   help='with --crack-growth: healthy for the first T seconds [s]')
    p.add_argument('--growth-step', metavar='DQ', type=float, default=None,
                   help='with --crack-growth: depth quantum the model steps the crack by '
                        '(default 0.005)')
    p.add_argument('--force', action='store_true',
                   help='replace an existing OUT that make_bag wrote')
    return p


class _Terminated(BaseException):
    """SIGTERM arrived: unwinds like KeyboardInterrupt so the partial recording is removed."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    """SIGTERM handler: raise :class:`_Terminated` in the main thread."""
    raise _Terminated


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point; returns the exit code (130 after SIGINT, 143 after SIGTERM)."""
    args = build_parser().parse_args(argv)
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave SIGTERM alone
        previous = None
    try:
        return _run(args)
    except KeyboardInterrupt:
        print('make_bag: interrupted; the partial recording was removed', file=sys.stderr)
        return 130
    except _Terminated:
        print('make_bag: terminated; the partial recording was removed', file=sys.stderr)
        return 143
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _run(args: argparse.Namespace) -> int:
    from gear_io.bag_writer import RecordingExistsError, drop_pulses, write_bag
    from gear_rig.rig import RigError, load_rig
    from gear_rig.text import one_line
    from gear_sim.crack_growth import GrowthError
    from gear_sim.encoder import CounterSettings, EncoderStream, SpeedDrift
    from gear_sim.scenario import Scenario, scenario_problem, scenario_rig

    def fail(msg: str) -> int:
        print(f'make_bag: {msg}', file=sys.stderr)
        return 2

    try:
        rig = load_rig(args.rig)
    except (RigError, OSError) as exc:
        return fail(one_line(exc))
    sc = Scenario(args.crack_tooth, args.crack_depth, args.speed_rpm, args.power)
    problem = scenario_problem(rig, sc)
    if problem:
        return fail(problem)
    if not 0 <= args.seed < 2**63:
        return fail(f'--seed = {args.seed} must be in 0..2^63-1')
    if args.revolutions < 1:
        return fail(f'--revolutions = {args.revolutions} must be >= 1')
    if args.batch_size < 1 or args.batch_size > 1_000_000:
        return fail(f'--batch-size = {args.batch_size} must be in 1..1000000')
    if not 0.0 <= args.drop_pulses < 0.5:
        return fail(f'--drop-pulses = {args.drop_pulses} must be in [0, 0.5)')
    if not abs(args.speed_fluctuation) < 0.5 or not args.fluctuation_period > 0:
        return fail('--speed-fluctuation must be below 0.5 and --fluctuation-period > 0')
    drift = (SpeedDrift(args.speed_fluctuation, args.fluctuation_period)
             if args.speed_fluctuation else None)
    rig = scenario_rig(rig, sc)
    try:
        growth = _growth(args, rig)
    except GrowthError as exc:
        return fail(str(exc))
    stream = EncoderStream(rig, sc.crack(), batch_size=args.batch_size, growth=growth,
                           revolutions=args.revolutions, seed=args.seed, drift=drift,
                           counter=CounterSettings.ideal() if args.noise_free else None)
    rng = np.random.default_rng([args.seed, 7])

    def batches() -> Iterator[EncoderBatch]:
        for batch in stream:
            yield from drop_pulses(batch, args.drop_pulses, rng)

    from tqdm import tqdm

    lines = rig.encoder.lines
    total = int(args.revolutions * lines * (1 + rig.pinion.teeth / rig.gear.teeth))
    with tqdm(total=total, unit='pulse', unit_scale=True, desc='make_bag', disable=None,
              file=sys.stderr) as bar:
        try:
            counts = write_bag(args.out, batches(), storage=args.storage, force=args.force,
                               progress=bar.update)
        except RecordingExistsError as exc:
            return fail(one_line(exc))
        except OSError as exc:
            return fail(one_line(f'cannot write {args.out}: {exc}'))
    n = sum(counts.values())
    crack = (f'depth {sc.crack_depth:g}' if growth is None else
             f'depth growing {growth.q0:g} -> {growth.q1:g} from {growth.onset_s:g} s '
             f'({growth.rate_per_hour:.4g} per hour)')
    print(f'make_bag: wrote {args.out} ({args.storage}): {n} messages, '
          f'{args.revolutions} revolutions, crack tooth {sc.crack_tooth} {crack}',
          file=sys.stderr)
    return 0


def _growth(args: argparse.Namespace, rig: Rig) -> CrackGrowth | None:
    """The growth schedule the flags ask for (None: a fixed crack); GrowthError if bad."""
    from gear_sim.crack_growth import DEFAULT_STEP, CrackGrowth, GrowthError, parse_growth

    if args.crack_growth is None:
        if args.crack_onset_s or args.growth_step is not None:
            raise GrowthError('--crack-onset-s and --growth-step need --crack-growth Q0:Q1')
        return None
    q0, q1 = parse_growth(args.crack_growth)
    if args.crack_depth:
        raise GrowthError('--crack-growth replaces --crack-depth: give one of them')
    record_s = args.revolutions * 60.0 / rig.operation.pinion_speed_rpm
    onset = float(args.crack_onset_s)
    if not onset < record_s:
        raise GrowthError(f'--crack-onset-s {onset:g} must be before the end of the recording '
                          f'({args.revolutions} revolutions = {record_s:g} s)')
    step = DEFAULT_STEP if args.growth_step is None else float(args.growth_step)
    return CrackGrowth(args.crack_tooth, q0, q1, onset, record_s - onset, step)


if __name__ == '__main__':
    sys.exit(main())
