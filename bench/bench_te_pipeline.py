"""Throughput of the TE-speed pipeline (gear_te_monitor.te, .tsa) in encoder pulses per second.

Pulses are counted over both encoders (3600 pinion + 2684.7 gear pulses per pinion
revolution at 44/59 teeth). Four figures are printed, each the best of three runs, data
generation and process start excluded:

* streaming: ``TeSpeedStream.feed`` with batches of 3600 intervals per encoder, interleaved
  in arrival order, plus ``finish`` (and with batches of 360, the sim node's default);
* streaming + TSA: the same, each emitted revolution added to a 10-revolution
  ``TsaAccumulator`` and its mean read (what the monitor node does per revolution);
* offline: ``te_speed_revolutions`` over the same batches (the ``diagnose`` path);
* offline + TSA + metrics: offline, then one 10-revolution TSA and its condition metrics per
  10 revolutions;
* streaming + TSA with 0.1 % of the intervals of both encoders lost at random (batches cut
  at each loss, as gear_sim's ``--drop-pulses``): revolutions come out with a few NaN
  samples and the TSA is the nan-aware mean.

Each is compared with the 5 M pulses/s target as a ratio; the naive baseline is a per-pulse
Python loop of eq. 20 with ``np.interp`` per sample, measured on a short stretch.
Run with ``make bench`` or ``source scripts/env.sh && python bench/bench_te_pipeline.py``.
"""

import math
from pathlib import Path
import sys
import time

import numpy as np

try:
    from gear_te_monitor import te, tsa
except ImportError:  # run straight from a checkout without scripts/env.sh
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "gear_te_monitor"))
    from gear_te_monitor import te, tsa

TARGET_PULSES_PER_S = 5e6
LINES = 3600
N1, N2 = 44, 59
R_P = 63.9396e-3
R_G = 85.7372e-3
OMEGA = 1000.0 * 2.0 * math.pi / 60.0
N_REV = 200


def synthetic_batches(n_rev: int, seed: int = 0) -> tuple[list, list, int]:
    """Batches of noisy intervals (1 ns jitter, 80 MHz-like) for n_rev pinion revolutions."""
    rng = np.random.default_rng(seed)
    dth = 2.0 * math.pi / LINES
    n_p = n_rev * LINES
    n_g = int(n_p * N1 / N2) + 2 * LINES
    t_p = np.arange(n_p + 1) * (dth / OMEGA) + rng.normal(0.0, 1e-9, n_p + 1)
    t_g = np.arange(n_g + 1) * (dth / (OMEGA * N1 / N2)) - 1e-3 + rng.normal(0.0, 1e-9, n_g + 1)
    d_p, d_g = np.diff(t_p), np.diff(t_g)
    pb = [(s, float(t_p[s]), d_p[s : s + LINES], LINES) for s in range(0, n_p, LINES)]
    gb = [(s, float(t_g[s]), d_g[s : s + LINES], LINES) for s in range(0, n_g, LINES)]
    return pb, gb, n_p + n_g


def recut(batches: list, size: int) -> list:
    """The same intervals in batches of ``size`` (stamps from the cumulative sums)."""
    out = []
    for k0, stamp, dt, ppr in batches:
        t = stamp + np.concatenate(([0.0], np.cumsum(dt)))
        out += [(k0 + s, float(t[s]), dt[s : s + size], ppr) for s in range(0, dt.size, size)]
    return out


def drop_pulses(batches: list, fraction: float, seed: int = 1) -> list:
    """Lose each interval with probability ``fraction``; pieces keep true indices and stamps."""
    rng = np.random.default_rng(seed)
    out = []
    for k0, stamp, dt, ppr in batches:
        keep = np.flatnonzero(rng.random(dt.size) >= fraction)
        t = stamp + np.concatenate(([0.0], np.cumsum(dt)))
        for run in np.split(keep, np.flatnonzero(np.diff(keep) > 1) + 1):
            if run.size:
                out.append((k0 + int(run[0]), float(t[run[0]]), dt[run], ppr))
    return out


def arrival(pb: list, gb: list) -> list:
    tagged = [(b[1] + float(b[2].sum()), "pinion", b) for b in pb]
    tagged += [(b[1] + float(b[2].sum()), "gear", b) for b in gb]
    tagged.sort(key=lambda x: x[0])
    return [(eid, b) for _, eid, b in tagged]


def best_of(fn, runs: int = 3) -> float:
    best = math.inf
    for _ in range(runs):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_stream(feed: list, with_tsa: bool) -> int:
    stream = te.TeSpeedStream(R_P, R_G, LINES, LINES)
    acc = tsa.TsaAccumulator(10, LINES)
    n = 0
    for eid, b in feed:
        for rev in stream.feed(eid, *b):
            n += 1
            if with_tsa:
                acc.add(rev.te_speed)
                _ = acc.mean
    n += len(stream.finish())
    return n


def run_offline(pb: list, gb: list, with_metrics: bool) -> int:
    res = te.te_speed_revolutions(pb, gb, R_P, R_G, LINES, LINES)
    if with_metrics:
        for i in range(0, res.te_speed.shape[0] - 9, 10):
            tsa.condition_metrics(tsa.tsa(res.te_speed[i : i + 10]), N1)
    return res.te_speed.shape[0]


def naive_rate(pb: list, gb: list) -> float:
    """Per-pulse Python loop of eq. 20 with np.interp per sample (pulses/s, both encoders)."""
    dth = 2.0 * math.pi / LINES
    d_g = np.concatenate([b[2] for b in gb[:2]])
    t_g = gb[0][1] + np.concatenate(([0.0], np.cumsum(d_g)))
    tau, w_g = 0.5 * (t_g[:-1] + t_g[1:]), dth / d_g
    d_p = pb[0][2]
    t0 = time.perf_counter()
    t = pb[0][1]
    out = []
    for dt in d_p:
        out.append(R_P * dth / dt - R_G * float(np.interp(t + 0.5 * dt, tau, w_g)))
        t += dt
    elapsed = time.perf_counter() - t0
    return d_p.size * (1.0 + N1 / N2) / elapsed


def main() -> None:
    pb, gb, n_pulses = synthetic_batches(N_REV)
    feed = arrival(pb, gb)
    feed_360 = arrival(recut(pb, 360), recut(gb, 360))
    assert run_stream(feed, False) == run_offline(pb, gb, False) == N_REV
    feed_lossy = arrival(drop_pulses(pb, 1e-3), drop_pulses(gb, 1e-3, seed=2))
    assert run_stream(feed_lossy, True) >= 0.95 * N_REV  # a few NaN samples, not dropped
    rows = [
        ("streaming (batches of 3600)", lambda: run_stream(feed, False)),
        ("streaming (batches of 360)", lambda: run_stream(feed_360, False)),
        ("streaming + TSA(10)", lambda: run_stream(feed, True)),
        ("offline te_speed_revolutions", lambda: run_offline(pb, gb, False)),
        ("offline + TSA + metrics", lambda: run_offline(pb, gb, True)),
        ("streaming + TSA, 0.1 % lost", lambda: run_stream(feed_lossy, True)),
    ]
    print(f"{N_REV} pinion revolutions, {n_pulses / 1e6:.2f} M pulses (both encoders)")
    print(f"{'path':<30} {'pulses/s':>12} {'x target':>9} {'rev/s':>8}")
    for name, fn in rows:
        rate = n_pulses / best_of(fn)
        print(
            f"{name:<30} {rate:>12.3e} {rate / TARGET_PULSES_PER_S:>8.2f}x "
            f"{rate / (LINES * (1 + N1 / N2)):>8.0f}"
        )
    naive = naive_rate(pb, gb)
    print(f"{'naive per-pulse loop':<30} {naive:>12.3e} {naive / TARGET_PULSES_PER_S:>8.2f}x")
    print(f"target: {TARGET_PULSES_PER_S:.1e} pulses/s (both encoders)")


if __name__ == "__main__":
    main()
