"""Bit-exact digest of the chain's diagnoses, to show a speed change changes no result.

Runs :class:`gear_te_monitor.pipeline.MonitorPipeline` over a few simulated streams
(healthy and cracked, 1000 and 1500 rpm, a graduation error, a lost batch) and diagnoses
after every revolution (the live monitor's ``update_every`` = 1), then writes every field
of every :class:`~gear_te_monitor.analysis.Analysis` (the estimate, the message, the TSA
and its band-limited copy, the localiser's result, indicators, metrics, the depth with
its families, the tooth scores and decision, the detection with its noise and z) with
floats as exact hex strings. Run it on two versions of the code and compare::

    python bench/diagnosis_digest.py --out before.json      # on the old code
    python bench/diagnosis_digest.py --compare before.json  # on the new code

``--compare`` prints the number of diagnoses compared and every field that differs, and
exits 1 on any difference. The offline timeline (``diagnose --timeline``) of one stream is
included the same way.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
import sys
import tempfile

import numpy as np


def exact(obj: object) -> object:
    """``obj`` as JSON with every float as its exact hex form (NaN, inf included)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: exact(getattr(obj, f.name)) for f in dataclasses.fields(obj)
                if f.name not in ('template',)}
    if isinstance(obj, dict):
        return {str(k): exact(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [exact(v) for v in obj]
    if isinstance(obj, np.ndarray):
        if np.iscomplexobj(obj):
            return {'re': exact(obj.real.ravel().tolist()),
                    'im': exact(obj.imag.ravel().tolist()), 'shape': list(obj.shape)}
        return {'v': exact(obj.ravel().tolist()), 'shape': list(obj.shape),
                'dtype': str(obj.dtype)}
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj).hex() if math.isfinite(obj) else repr(float(obj))
    if obj is None or isinstance(obj, str):
        return obj
    raise TypeError(f'cannot digest {type(obj).__name__}')


def streams():
    """(name, rig, batches) of the streams diagnosed."""
    from gear_rig.rig import load_rig
    from gear_sim.encoder import CounterSettings, EncoderStream
    from gear_sim.stiffness import CrackSpec

    rig = load_rig()
    yield 'crack15_q0.8_1000rpm', rig, list(EncoderStream(
        rig, CrackSpec(15, 0.8), batch_size=1800, revolutions=75, seed=3))
    yield 'healthy_1000rpm', rig, list(EncoderStream(
        rig, None, batch_size=1800, revolutions=70, seed=4))
    yield 'crack1_q0.3_1000rpm', rig, list(EncoderStream(
        rig, CrackSpec(1, 0.3), batch_size=1800, revolutions=70, seed=5))
    yield 'crack44_q0.5_1500rpm', rig, list(EncoderStream(
        rig, CrackSpec(44, 0.5), batch_size=1800, revolutions=40, seed=6, speed_rpm=1500.0))
    grad = CounterSettings(graduation_error=5e-6)
    yield 'healthy_graduation5e-6', rig, list(EncoderStream(
        rig, None, batch_size=1800, revolutions=40, seed=7, counter=grad))
    lost = list(EncoderStream(rig, CrackSpec(15, 0.5), batch_size=1800, revolutions=40,
                              seed=8))
    del lost[31]  # one batch lost: a revolution with missing samples or dropped
    yield 'crack15_q0.5_lost_batch', rig, lost


def digest(cache_dir: str) -> dict:
    """Every diagnosis of every stream, exact."""
    from gear_te_monitor.curves import load_or_build_curves
    from gear_te_monitor.pipeline import MonitorPipeline, MonitorSettings
    from gear_te_monitor.timeline import parse_step, run_timeline

    out: dict = {}
    settings = MonitorSettings()
    for name, rig, batches in streams():
        curves = load_or_build_curves(rig, settings.max_order(rig.pinion.teeth), cache_dir)
        pipe = MonitorPipeline(rig, settings, curves)
        rows = []
        for i, b in enumerate(batches):
            if pipe.feed(b) and pipe.update_due:
                rows.append(exact(pipe.evaluate(stamp_s=float(i), final=False)))
        rows.append(exact(pipe.evaluate(stamp_s=-1.0)))
        out[name] = rows
        print(f'{name}: {len(rows)} diagnoses', file=sys.stderr)
        if name == 'crack15_q0.8_1000rpm':
            def curves_at(op, c=curves, r=rig):  # noqa: ANN001, ANN202 - the op's average
                if not op.depth_revolutions:
                    return c, None
                return load_or_build_curves(r, settings.max_order(r.pinion.teeth), cache_dir,
                                            n_avg=op.depth_revolutions), None

            tl = run_timeline(iter(batches), rig, settings, parse_step('10'),
                              curves_at=curves_at)
            out['timeline_' + name] = exact(tl.rows)
    return out


def differences(a: object, b: object, path: str = '') -> list[str]:
    """Paths where ``a`` and ``b`` differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        diff = [f'{path}.{k}: only in one' for k in set(a) ^ set(b)]
        for k in sorted(set(a) & set(b)):
            diff += differences(a[k], b[k], f'{path}.{k}')
        return diff
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [f'{path}: length {len(a)} vs {len(b)}']
        diff = []
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            diff += differences(x, y, f'{path}[{i}]')
        return diff
    return [] if a == b else [f'{path}: {a!r} vs {b!r}']


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    p.add_argument('--out', type=Path, help='write the digest here')
    p.add_argument('--compare', type=Path, help='compare with a digest written before')
    p.add_argument('--cache-dir', default=tempfile.gettempdir() + '/gear_bench_curves')
    args = p.parse_args()
    d = digest(args.cache_dir)
    if args.out:
        args.out.write_text(json.dumps(d))
    if args.compare:
        ref = json.loads(args.compare.read_text())
        diff = differences(ref, d)
        n = sum(len(v) for v in d.values())
        for line in diff[:40]:
            print(line)
        print(f'{n} diagnoses/timeline rows compared: '
              f'{"identical" if not diff else f"{len(diff)} fields differ"}')
        return 1 if diff else 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
