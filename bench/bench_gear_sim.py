"""Cost of the gear model (gear_sim.dynamics) and the synthetic encoders (gear_sim.encoder).

Figures, each the best of several runs on this machine, with ratios against the targets:

* one noise-free steady-state revolution, K_m evaluation included (target <= 0.05 s),
  split into K_m evaluation (14 400 angles) and the periodic RK4 solve, healthy and with a
  q = 0.8 crack; baseline: plain RK4 time stepping (``simulate``) over the N_disc + 1 = 4
  revolutions the spec's procedure needs for one noise-free revolution (section 4.6);
* cost vs revolutions: ``simulate`` grows linearly, the steady state does not grow at all
  (a noise-free response repeats), the encoder stream grows linearly with pulses;
* cost vs K_m evaluation size: mesh_stiffness at 3 600 .. 57 600 angles (exact face
  integration and 200 discrete slices) and the steady state at 3 600 .. 28 800 steps;
* encoder synthesis in pulses per second over both encoders, batches created as the
  ``sim`` node consumes them (target >= 2.1 M pulses/s = 20x the Table 1 rig's 104 760),
  for several batch sizes, with drift and graduation errors, and the cost of an
  operating-point switch (new steady state and edge tables).

Run with ``make bench`` or ``.venv/bin/python bench/bench_gear_sim.py``.
"""

import math
from pathlib import Path
import sys
import time

try:
    from gear_sim import dynamics as dyn
except ImportError:  # plain checkout without the colcon install
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "gear_sim"))
    from gear_sim import dynamics as dyn

import numpy as np

from gear_rig.rig import load_rig
from gear_sim.encoder import CounterSettings, EncoderStream, SpeedDrift
from gear_sim.stiffness import CrackSpec, mesh_stiffness

TARGET_STEADY_S = 0.05
TARGET_PULSES_PER_S = 2.1e6
CRACK = CrackSpec(15, 0.8)


def best(fn, repeat=5):
    """Smallest wall time [s] of ``repeat`` calls of ``fn``."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def line(label, value, unit, target=None, better="lower"):
    text = f"  {label:<58s} {value:10.4g} {unit}"
    if target is not None:
        ratio = target / value if better == "lower" else value / target
        text += f"   target {target:g} {unit}, x{ratio:.1f} {'OK' if ratio >= 1 else 'MISS'}"
    print(text)


def bench_steady_state(rig):
    print("steady state, one noise-free revolution (7200 RK4 steps, 3600 samples):")
    theta = np.arange(14400) * (2 * math.pi / 14400)
    for name, crack in (("healthy", None), ("crack q=0.8", CRACK)):
        t_km = best(lambda c=crack: mesh_stiffness(rig, theta, c))
        km = dyn.km_grid(lambda th, c=crack: mesh_stiffness(rig, th, c))
        t_solve = best(lambda k=km: dyn.steady_state(rig, km=k))
        t_total = best(lambda c=crack: dyn.steady_state(rig, c))
        line(f"{name}: K_m at 14 400 angles", t_km, "s")
        line(f"{name}: periodic RK4 solve (affine maps + blocked scan)", t_solve, "s")
        line(f"{name}: total steady_state(rig, crack)", t_total, "s", TARGET_STEADY_S)
    t_sim = best(lambda: dyn.simulate(rig, 1, CRACK), repeat=2)
    n_disc = dyn.discard_revolutions(1.0)
    line("baseline: plain RK4 time stepping, per revolution", t_sim, "s")
    line(f"baseline: N_disc + 1 = {n_disc + 1} revolutions for one steady revolution",
         (n_disc + 1) * t_sim, "s")
    print(f"  speed-up of the periodic solve over the baseline: "
          f"x{(n_disc + 1) * t_sim / t_total:.0f} (spec [ref] numpy cost ~1.2 s/revolution)")


def bench_revolutions(rig):
    print("cost vs revolutions R:")
    ss = dyn.steady_state(rig, CRACK)
    for revs in (1, 2, 4):
        t = best(lambda r=revs: dyn.simulate(rig, r, CRACK), repeat=1)
        line(f"simulate (plain RK4), R = {revs}", t, "s")
    t = best(lambda: dyn.steady_state(rig, CRACK))
    line("steady_state, any R (noise-free response repeats)", t, "s")
    for revs in (10, 100, 1000):
        def run(r=revs):
            stream = EncoderStream(rig, batch_size=3600, revolutions=r, seed=1,
                                   response_fn=lambda rg, c: ss)
            for _ in stream:
                pass
        t = best(run, repeat=2)
        line(f"encoder stream, R = {revs} (incl. 1 edge-table build)", t, "s")


def bench_km_size(rig):
    print("cost vs K_m evaluation size:")
    for n in (3600, 14400, 57600):
        theta = np.arange(n) * (2 * math.pi / n)
        t_exact = best(lambda th=theta: mesh_stiffness(rig, th, CRACK))
        line(f"mesh_stiffness exact face integration, {n} angles", t_exact, "s")
    for n, slices in ((14400, 50), (14400, 200)):
        theta = np.arange(n) * (2 * math.pi / n)
        t = best(lambda th=theta, s=slices: mesh_stiffness(rig, th, CRACK, method="slices",
                                                         n_slices=s), repeat=2)
        line(f"mesh_stiffness {slices} discrete slices, {n} angles", t, "s")
    for steps in (3600, 7200, 14400, 28800):
        t = best(lambda s=steps: dyn.steady_state(rig, CRACK, steps_per_rev=s,
                                                  store_every=s // 3600))
        line(f"steady_state incl. K_m, {steps} steps/rev ({2 * steps} K_m angles)", t, "s")


def pulses_per_second(rig, ss, batch_size, seconds=1.5, **kw):
    stream = EncoderStream(rig, batch_size=batch_size, seed=1, response_fn=lambda r, c: ss,
                           **kw)
    next(stream)
    best_rate = 0.0
    for _ in range(3):
        n, t0 = 0, time.perf_counter()
        while time.perf_counter() - t0 < seconds / 3:
            for _ in range(50):
                n += next(stream).intervals.size
        best_rate = max(best_rate, n / (time.perf_counter() - t0))
    return best_rate


def bench_encoder(rig):
    print("encoder synthesis (both encoders, 80 MHz, 37 ppm, 1 ns jitter), batches created:")
    ss = dyn.steady_state(rig, CRACK)
    for size in (100, 360, 3600):
        line(f"batch size {size}", pulses_per_second(rig, ss, size), "pulses/s",
             TARGET_PULSES_PER_S, better="higher")
    line("batch size 360, +-2 % drift over 10 s", pulses_per_second(
        rig, ss, 360, drift=SpeedDrift(0.02, 10.0)), "pulses/s", TARGET_PULSES_PER_S,
        better="higher")
    counter = CounterSettings(80e6, 37.0, 1e-9, graduation_error=1e-5)
    line("batch size 360, graduation errors", pulses_per_second(
        rig, ss, 360, counter=counter), "pulses/s", TARGET_PULSES_PER_S, better="higher")
    line("batch size 360, ideal timing", pulses_per_second(
        rig, ss, 360, counter=CounterSettings.ideal()), "pulses/s", TARGET_PULSES_PER_S,
        better="higher")
    print(f"  (Table 1 rig in real time: {3600 * 1000 / 60 * (1 + 44 / 59):,.0f} pulses/s)")
    stream = EncoderStream(rig, batch_size=360, seed=1)
    stream.take(20)
    depths = iter(np.linspace(0.05, 1.0, 40))
    t = best(lambda: stream.set_operating_point(crack=CrackSpec(15, float(next(depths)))),
             repeat=5)
    line("operating-point switch (steady state + edge tables)", t, "s")


def main():
    rig = load_rig()
    print(f"gear_sim bench on rig {rig.gearbox_name}, numpy {np.__version__}")
    bench_steady_state(rig)
    bench_revolutions(rig)
    bench_km_size(rig)
    bench_encoder(rig)


if __name__ == "__main__":
    main()
