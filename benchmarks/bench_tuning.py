"""The tuning targets, measured: met / not met with the numbers.

1. Tuning one controller on ``track-real`` at the shipped budget (its three vehicles) takes at
   most 10 min on 2 cores -- read from a regeneration's ``tuning.json`` (``--from DIR``, written
   by ``benchmarks/regenerate_tuned.py``: every controller, the slowest and the median given),
   or measured afresh for ``--controller`` (default ``fxt-ibs-sat-do``, the costliest law).
2. Tuned beats default on the test flights for every study -- from the same ``tuning.json``
   files; where it does not, the study and both costs are listed.
3. Kill and rerun -- ``fxtquad tune`` in a subprocess, SIGKILLed at a random moment (seeded),
   run again: the trial count equals the budget, each trial number once.
4. The observer on real motors -- a 0.26 N step force in x at 5 s in hover on ``paper-limited``:
   the time after the step until the position error stays within 0.01 m, for ``fxt-ibs-sat``,
   ``fxt-ibs-sat-do`` (and the fixed-time observer's ``fxt-ibs-sat-fxo``), with the default and
   with the tuned (``track-real``) gains.

Prints the load average: on a shared machine timings under a load above ~1.5 (2 cores) are not
the machine's own.

    python benchmarks/bench_tuning.py --from out/tuned
    python benchmarks/bench_tuning.py --controller pid          # time one fresh track-real tuning
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from fxtquad.reporting.claims import TUNING_WALL_TARGET as TARGET_SECONDS  # one definition, the docs' too

STEP_FORCE = 0.26  # N, x
STEP_START = 5.0  # s
BAND = 0.01  # m
HOVER_SECONDS = 40.0


def _studies(root: Path, objective: str) -> list[dict]:
    path = root / objective / "tuning.json"
    return json.loads(path.read_text())["studies"] if path.is_file() else []


def target_time(args) -> None:
    print("1. tuning one controller on track-real at the shipped budget (target <= 10 min on 2 cores)")
    if args.src:
        per = {}
        for e in _studies(Path(args.src), "track-real"):
            per[e["controller"]] = per.get(e["controller"], 0.0) + e["wall_time"]
        if not per:
            print("   no track-real tuning.json under --from")
            return
        worst = max(per, key=per.get)
        print(f"   per controller (3 vehicles, trials' wall time): " + ", ".join(f"{c} {t:.0f} s" for c, t in per.items()))
        print(f"   slowest {worst} {per[worst]:.0f} s, median {statistics.median(per.values()):.0f} s: "
              f"{'met' if per[worst] <= TARGET_SECONDS else 'NOT met'}")
        return
    from fxtquad.tuning import load_objective, tune
    from fxtquad.tuning.shipped import shipped_budget

    obj = load_objective("track-real")
    budget = args.budget or shipped_budget("track-real")
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        tune(obj, [args.controller], Path(tmp) / "t", budget=budget, seed=0, workers=args.workers)
        dt = time.perf_counter() - t0
    print(f"   {args.controller}: {dt:.0f} s for 3 vehicles x {budget} trials: "
          f"{'met' if dt <= TARGET_SECONDS else 'NOT met'}")


def target_test(args) -> None:
    print("2. tuned beats default on the test flights, every study")
    if not args.src:
        print("   needs --from DIR (a regeneration)")
        return
    worse, n = [], 0
    for objective in ("track-ideal", "track-real"):
        for e in _studies(Path(args.src), objective):
            n += 1
            if not e["tuned"]["test"] < e["default"]["test"]:
                worse.append(f"{objective}/{e['study']} (default {e['default']['test']:.4g}, tuned {e['tuned']['test']:.4g})")
    print(f"   {n - len(worse)} of {n} studies: " + ("met" if not worse else "NOT met for " + "; ".join(worse)))


def target_kill(args) -> None:
    print("3. kill at a random moment and rerun: the budget's trials, none twice")
    rng = random.Random(args.seed)
    budget = 300  # ~40 s of trials at ~8 per second: the kill (2-12 s after the store appears) lands mid-run
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "k"
        cmd = [sys.executable, "-m", "fxtquad.cli", "tune", "--controller", "pid", "--objective", "track-real",
               "--vehicle", "crazyflie-nb", "--budget", str(budget), "--out", str(out), "-q"]
        proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        while not (out / "study.sqlite").exists() and proc.poll() is None:
            time.sleep(0.1)
        wait = rng.uniform(2.0, 12.0)
        time.sleep(wait)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        before = _numbers(out)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        after = _numbers(out)
    ok = after == list(range(budget))
    print(f"   killed {wait:.1f} s after the store appeared with {len(before)} trials stored; after the rerun "
          f"{len(after)} trials, numbers {'0..' + str(budget - 1) + ' each once' if ok else after}: "
          f"{'met' if ok else 'NOT met'}")


def _numbers(out: Path) -> list:
    con = sqlite3.connect(out / "study.sqlite")
    try:
        return [n for (n,) in con.execute("SELECT number FROM trials ORDER BY number")]
    finally:
        con.close()


def recovery_time(controller: str, gains) -> tuple[float, float]:
    """``(time after the step to stay within BAND [s], peak error [m])`` of the step-force hover."""
    import numpy as np

    from fxtquad import simulate
    from fxtquad.metrics import settling_time, tracking_errors
    from fxtquad.scenario import load_scenario

    sc = load_scenario("hover").with_changes(
        scenario={"duration": HOVER_SECONDS}, vehicle={"preset": "paper-limited"},
        disturbance={"force": {"kind": "step", "start": STEP_START, "value": [STEP_FORCE, 0.0, 0.0]}},
        controller={"gains": gains} if gains else {})
    r = simulate(sc, controller)
    e = tracking_errors(r)[:, :3]
    w = r.t >= STEP_START
    if r.status.value != "completed":
        return float("inf"), float("nan")
    ts = settling_time(r.t[w], e[w], BAND) - STEP_START
    return ts, float(np.max(np.linalg.norm(e[w], axis=1)))


def target_observer(args) -> None:
    print(f"4. {STEP_FORCE} N step force at {STEP_START} s in hover on paper-limited: time back within {BAND} m")
    from fxtquad.tuning.shipped import tuned_sets

    have = {t.controller for t in tuned_sets() if t.objective == "track-real" and t.vehicle == "paper-limited"}
    for name in ("fxt-ibs-sat", "fxt-ibs-sat-do", "fxt-ibs-sat-fxo"):
        # the sets were not tuned under a force step: named, they fly anyway (docs/tuning.md, section 4)
        for label, gains in (("default", None), ("tuned", "tuned:track-real")):
            if gains and name not in have:
                print(f"   {name:15s} {label}: no tuned set")
                continue
            ts, peak = recovery_time(name, gains)
            print(f"   {name:15s} {label:8s} back within {BAND} m after {ts:.2f} s (peak {peak:.3f} m)")


def tables(args) -> None:
    """Markdown tables of a regeneration (docs/tuning.md, "Results"): one row per study."""
    if not args.src:
        print("   needs --from DIR (a regeneration)")
        return
    for objective in ("track-ideal", "track-real"):
        studies = _studies(Path(args.src), objective)
        if not studies:
            continue
        print(f"\n{objective}:\n")
        print("| study | tuned parameters | wall [s] | train cost: default -> tuned | test cost: default -> tuned | "
              "best within 1 % from trial | best fell in the last third |")
        print("|---|---|---|---|---|---|---|")
        for e in studies:
            worse = "" if e["tuned"]["test"] < e["default"]["test"] else " (not better)"
            print(f"| `{e['study']}` | {e['n_params']} | {e['wall_time']:.0f} | {e['default']['train']:.3g} -> "
                  f"{e['tuned']['train']:.3g} | {e['default']['test']:.3g} -> **{e['tuned']['test']:.3g}**{worse} | "
                  f"{e['flattened_at']} | {100 * e['last_third_gain']:.1f} % |")


def windy(args) -> None:
    """The shipped ``track-ideal`` sets off their objective: the windy spiral (wind, drag, noisy delayed sensors)."""
    import fxtquad
    from fxtquad.control import make_controller
    from fxtquad.tuning.shipped import tuned_sets

    names = sorted({t.controller for t in tuned_sets() if t.objective == "track-ideal"})
    print("\nwindy-spiral (preset paper), default vs track-ideal tuned gains: status, x RMS [m]")
    for n in names:
        cells = []
        for gains in (None, "tuned"):
            r = fxtquad.simulate("windy-spiral", make_controller(n, gains, vehicle="paper") if gains else n)
            cells.append(f"{r.status.value} {r.metrics['x_rms']:.3g}")
        print(f"   {n:16s} default: {cells[0]:22s} tuned: {cells[1]}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from", dest="src", help="a regeneration directory (benchmarks/regenerate_tuned.py --out)")
    ap.add_argument("--controller", default="fxt-ibs-sat-do")
    ap.add_argument("--budget", type=int, default=None)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--seed", type=int, default=0, help="seed of the kill moment")
    ap.add_argument("--only", default="1,2,3,4", help="comma-separated: 1, 2, 3, 4, tables, windy")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} at the start")
    for key, fn in (("1", target_time), ("2", target_test), ("3", target_kill), ("4", target_observer),
                    ("tables", tables), ("windy", windy)):
        if key in args.only.split(","):
            fn(args)
    print(f"load average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
