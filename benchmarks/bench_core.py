"""Core speed benchmark: compiled engine, JIT compile/cache times, pure-Python path.

Run from the repository root::

    python benchmarks/bench_core.py [--repeat N] [--skip-compile]

Prints one table. The case is the shipped 100-s ``spiral`` scenario at dt = 1 ms with
the ``pid`` controller (100,000 RK4 steps, every step logged).

(a) compiled, warm: ``engine.run`` alone (log allocation + compiled loop) and the
    whole ``fxtquad.simulate`` call; median and min of ``--repeat`` runs.
(d) the robustness blocks: the same spiral with motors (limits + 50 ms lag, on
    paper-physical so that the flight stays up), moderate Dryden wind with drag, and a
    200 Hz delayed noisy sensor, all on, for pid and fxt-ibs; ratio to the ideal run of
    the same controller (target <= 2x), plus the set-up cost (noise generation,
    filter discretisation) on its own.
(b) JIT: a fresh subprocess with ``NUMBA_CACHE_DIR`` pointing at an empty temporary
    directory times ``import fxtquad`` plus the first ``simulate`` (cold: everything
    compiles), then a second subprocess with the same directory (from cache), which
    must report cache hits for the engine loop.
(c) pure-Python path on a 2-s spiral: ``simulate(..., python=True)`` (Python loop and
    plant, compiled PID kernel called from Python) and ``PID().python_twin()`` (the law in
    Python, its kernel's source, called back from the compiled loop:
    ``benchmarks/bench_python_controller.py`` measures that path's overhead), as ns/step,
    extrapolated 100-s seconds and ratio to compiled.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

_CHILD = r"""
import json, time
t0 = time.perf_counter()
import fxtquad
from fxtquad.simulation import engine
t1 = time.perf_counter()
r = fxtquad.simulate("spiral", "pid")
t2 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first": t2 - t1,
                  "hits": sum(engine.run_loop.dispatcher.stats.cache_hits.values()),
                  "misses": sum(engine.run_loop.dispatcher.stats.cache_misses.values()),
                  "status": r.status.value}))
"""


def _times(fn, repeat):
    fn()  # warm
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


def _child(cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    d = json.loads(p.stdout.strip().splitlines()[-1])
    d["wall"] = wall
    return d


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=9, help="timed runs per case (>= 7 recommended)")
    ap.add_argument("--skip-compile", action="store_true", help="skip the cold/cached subprocess timings")
    args = ap.parse_args(argv)

    import fxtquad
    from fxtquad.control import PID, make_controller
    from fxtquad.scenario.config import load_scenario
    from fxtquad.simulation import engine
    from fxtquad.simulation.flight import wire

    # (a) compiled, warm ---------------------------------------------------------------
    sc = load_scenario("spiral").resolved()
    n = sc.n_steps
    flight = wire(sc, PID())
    t_loop = _times(lambda: engine.run(flight, n, sc.output.log_every), args.repeat)
    t_sim = _times(lambda: fxtquad.simulate("spiral", "pid"), args.repeat)
    # simulate() without the loop: scenario loading/validation, set-up, result object
    real_run, canned = engine.run, engine.run(flight, n, sc.output.log_every)
    engine.run = lambda *a, **k: canned
    try:
        t_stub = _times(lambda: fxtquad.simulate("spiral", "pid"), 5 * args.repeat)
    finally:
        engine.run = real_run

    # (c) pure-Python path ---------------------------------------------------------------
    short = load_scenario("spiral").with_changes(scenario={"duration": 2.0})
    n_short = short.n_steps
    py_repeat = max(3, args.repeat // 3)
    t_py = _times(lambda: fxtquad.simulate(short, "pid", python=True), py_repeat)
    t_twin = _times(lambda: fxtquad.simulate(short, PID().python_twin()), py_repeat)

    med_sim = statistics.median(t_sim)
    print(f"fxtquad core benchmark  (numba {__import__('numba').__version__}, numpy {np.__version__}, "
          f"python {sys.version.split()[0]})")
    print(f"case: spiral 100 s, dt = {sc.scenario.dt * 1e3:g} ms, pid, {n} steps, log_every = "
          f"{sc.output.log_every}; {args.repeat} runs (python path: {py_repeat} runs of 2 s)\n")
    hdr = f"{'case':44s} {'median':>10s} {'min':>10s} {'ns/step':>9s} {'100-s run':>10s} {'x compiled':>10s}"
    print(hdr)
    print("-" * len(hdr))

    def line(label, ts, steps):
        med = statistics.median(ts)
        ns = med / steps * 1e9
        full = ns * n * 1e-9
        print(f"{label:44s} {med * 1e3:8.2f}ms {min(ts) * 1e3:8.2f}ms {ns:9.0f} {full:9.3f}s "
              f"{full / med_sim:10.1f}")

    line("(a) engine.run (alloc log + compiled loop)", t_loop, n)
    line("(a) fxtquad.simulate('spiral', 'pid')", t_sim, n)
    line("(c) simulate(python=True)  [2 s]", t_py, n_short)
    line("(c) simulate(PID().python_twin()) [2 s]", t_twin, n_short)
    over = statistics.median(t_sim) - statistics.median(t_loop)
    print(f"\nsimulate() minus engine.run (medians): {over * 1e3:.2f} ms; "
          f"simulate() Python-side work alone (engine.run stubbed): {statistics.median(t_stub) * 1e3:.2f} ms")

    # (d) robustness blocks on ----------------------------------------------------------------
    robust = load_scenario("spiral").with_changes(
        vehicle={"preset": "paper-physical"}, actuators={"force_min": 0.0, "force_max": 1.3, "time_constant": 0.05},
        wind={"mean": [3.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "moderate"},
        aero={"drag": [0.01, 0.01, 0.02]},
        sensors={"rate": 200.0, "delay": 0.005, "position_noise": 0.001, "attitude_noise": 0.002}).resolved()
    print(f"\n(d) robustness blocks (motors + Dryden + drag + sensors) on the same 100-s spiral, "
          f"{args.repeat} runs:")
    print(f"{'controller':12s} {'ideal engine':>13s} {'all on engine':>14s} {'ratio':>6s} "
          f"{'all on simulate':>16s} {'wire (set-up)':>14s}")
    for name in ("pid", "fxt-ibs"):
        ctrl = make_controller(name)
        f_ideal = wire(sc, ctrl)
        f_on = wire(robust, ctrl)
        ti = statistics.median(_times(lambda: engine.run(f_ideal, n, 1), args.repeat))
        to = statistics.median(_times(lambda: engine.run(f_on, n, 1), args.repeat))
        ts = statistics.median(_times(lambda: fxtquad.simulate(robust, name), args.repeat))
        tw = statistics.median(_times(lambda: wire(robust, ctrl), args.repeat))
        print(f"{name:12s} {ti * 1e3:11.2f}ms {to * 1e3:12.2f}ms {to / ti:6.2f} {ts * 1e3:14.2f}ms "
              f"{tw * 1e3:12.2f}ms")

    # (b) JIT compile cold / from cache ---------------------------------------------------
    if not args.skip_compile:
        with tempfile.TemporaryDirectory(prefix="fxtquad-numba-") as d:
            cold = _child(d)
            warm = _child(d)
        print("\nJIT (subprocess, fresh NUMBA_CACHE_DIR):")
        print(f"{'':24s} {'import':>9s} {'1st simulate':>13s} {'process wall':>13s}  loop cache hits/misses")
        for label, c in (("cold (compile all)", cold), ("from cache", warm)):
            print(f"{label:24s} {c['import']:8.2f}s {c['first']:12.2f}s {c['wall']:12.2f}s  "
                  f"{c['hits']}/{c['misses']}")
        if warm["hits"] < 1:
            print("WARNING: the second process did not hit the cache for engine.run_loop")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
