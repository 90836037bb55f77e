"""Wall time of ``diagnose`` on a 100-revolution recording, process start included.

Target (issue 4): <= 3 s once the curves are cached. The recording is made with gear_sim's
``make_bag`` (tooth 15, depth 0.8, 100 revolutions, default noisy encoder chain, mcap) and
the curves are built into a temporary cache beforehand (not timed). Printed, each the best
of three runs (median beside it):

* ``python -m gear_te_monitor.diagnose`` from this checkout, JSON only, and with --figures;
* the installed executable (``install/gear_te_monitor/lib/gear_te_monitor/diagnose``) when
  ``make build`` has installed it;
* the named baseline: a bare interpreter start (``python -c pass``), and the import of the
  diagnose module (what every run pays before reading a byte);
* in-process: opening and decoding the recording, and the pipeline only (every batch through
  MonitorPipeline plus the final analysis, batches already decoded).

Run with ``make bench`` or ``source scripts/env.sh && python bench/bench_diagnose.py``.
"""

import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

REPO = Path(__file__).resolve().parents[1]
SRC = [str(p.parent) for p in sorted((REPO / 'src').glob('*/setup.py'))]  # every Python package
sys.path[:0] = SRC  # this checkout ahead of an installed copy
TARGET_S = 3.0
REVOLUTIONS = 100
RUNS = 3
INSTALLED = REPO / 'install' / 'gear_te_monitor' / 'lib' / 'gear_te_monitor' / 'diagnose'


def env() -> dict:
    e = dict(os.environ)
    e['PYTHONPATH'] = os.pathsep.join(SRC + [e.get('PYTHONPATH', '')])
    return e


def timed_runs(cmd: list, check_json: Path | None = None) -> list:
    times = []
    for _ in range(RUNS):
        t0 = time.perf_counter()
        r = subprocess.run(cmd, capture_output=True, text=True, env=env())
        times.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise SystemExit(f'bench_diagnose: {" ".join(map(str, cmd))} failed '
                             f'({r.returncode}): {r.stderr.strip()}')
    if check_json is not None:
        import json

        data = json.loads(check_json.read_text())
        if data['state'] != 'crack' or data['tooth_id'] != 15:
            raise SystemExit(f'bench_diagnose: unexpected diagnosis {data["message"]!r}')
    return times


def row(name: str, times: list, target: bool = True) -> None:
    best, med = min(times), statistics.median(times)
    ratio = f'{best / TARGET_S:>8.2f}' if target else f'{"":>8}'
    print(f'{name:<44} {best:>7.3f} {med:>7.3f} {ratio}')


def main() -> None:
    from gear_io.sources import open_recording
    from gear_sim.make_bag import main as make_bag
    from gear_te_monitor.cli import curves_for, load_rig_or_fail
    from gear_te_monitor.diagnose import replay
    from gear_te_monitor.pipeline import MonitorSettings

    with tempfile.TemporaryDirectory(prefix='bench_diagnose_') as tmp:
        tmp = Path(tmp)
        bag, cache, out = tmp / 'd08_100rev', tmp / 'curves', tmp / 'd.json'
        if make_bag([str(bag), '--crack-tooth', '15', '--crack-depth', '0.8',
                     '--revolutions', str(REVOLUTIONS)]) != 0:
            raise SystemExit('bench_diagnose: make_bag failed')
        rig, settings = load_rig_or_fail(None), MonitorSettings()
        curves, _, _ = curves_for(rig, settings.max_order(rig.pinion.teeth),
                                  settings.revolutions, str(cache), progress=False)
        size = sum(f.stat().st_size for f in bag.iterdir())
        print(f'recording: {REVOLUTIONS} pinion revolutions, tooth 15 depth 0.8, mcap, '
              f'{size / 1e6:.1f} MB; curves cached; best and median of {RUNS} runs')
        print(f'{"":<44} {"best s":>7} {"med s":>7} {"x target":>8}')
        py = [sys.executable]
        args = [str(bag), '--json', str(out), '--curves-cache', str(cache)]
        row('python -m gear_te_monitor.diagnose', timed_runs(
            py + ['-m', 'gear_te_monitor.diagnose', *args], out))
        row('  ... with --figures (6 PNGs)', timed_runs(
            py + ['-m', 'gear_te_monitor.diagnose', *args, '--figures', str(tmp / 'f')], out))
        if INSTALLED.is_file():
            row('installed executable (make build)', timed_runs([str(INSTALLED), *args], out))
        else:
            print(f'{"installed executable":<44} not built (make build)')
        row('baseline: python -c pass', timed_runs(py + ['-c', 'pass']), target=False)
        row('baseline: import gear_te_monitor.diagnose', timed_runs(
            py + ['-c', 'import gear_te_monitor.diagnose']), target=False)

        decode, pipeline = [], []
        for _ in range(RUNS):
            t0 = time.perf_counter()
            batches = list(open_recording(bag).batches())
            decode.append(time.perf_counter() - t0)
            run = replay(batches, rig, settings, curves, progress=False)
            pipeline.append(run.seconds)
        row('in-process: open + decode the recording', decode, target=False)
        row('in-process: pipeline only (feed + analysis)', pipeline, target=False)
        pulses = sum(b.intervals.size for _, b in batches)
        print(f'pipeline only: {pulses / min(pipeline):.3e} pulses/s over {pulses} pulses, '
              f'{run.revolutions_complete} revolutions; diagnosis: {run.analysis.message}')
        print(f'target: diagnose <= {TARGET_S:.1f} s wall for {REVOLUTIONS} revolutions, '
              'process start included, curves cached')


if __name__ == '__main__':
    main()
