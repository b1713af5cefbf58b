"""The benchmark suite's time targets: full suite and ``--quick`` for one controller, and identity.

Run from the repository root::

    python benchmarks/bench_suite.py [--controller fxt-ibs-sat] [--workers 2] [--repeat 3] [--skip-full] [--suite S]
    python benchmarks/bench_suite.py --cpu-sample 10 [--controller fxt-ibs-sat] [--gains tuned]
    python benchmarks/bench_suite.py --leaderboard --cpu-sample 50

Targets (one controller, ``--workers 2``, the default suite ``fxtquad-2``):

* full suite (``fxtquad bench run``) <= 60 s, median of ``--repeat`` runs into fresh directories;
* ``--quick`` <= 20 s, likewise;
* the whole leaderboard (every built-in controller, default and tuned) <= 20 min.

On a loaded machine wall times say little; ``--cpu-sample N`` measures **CPU seconds** instead:
it flies every N-th cell flight of the full suite in this process (the runner's chunks through
the batch engine, :func:`fxtquad.campaign.runner.fly_or_refuse`), takes ``time.process_time``,
and projects a row's CPU (the cells plus, per search, the stress flights a bench flies: 4
samples x ~14 values) and its wall time on 2 cores (CPU / 2: the flights are independent).
``--leaderboard`` does it for every row of ``fxtquad bench leaderboard`` and sums them.
* a rerun on the same directory (nothing left to fly) and a run with 1 worker give a
  ``scorecard.json`` byte-identical to the 2-worker one (checked on the quick bench, and on
  the full one unless ``--skip-full``).

Every run is a fresh process tree (the campaign runner's forkserver and workers start anew);
the compiled kernels come from numba's disk cache. The machine's load (``os.getloadavg``) is
printed before and after: the targets are meant for a machine with a load below ~1.5.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path


def one(controller: str, out: Path, quick: bool, workers: int) -> tuple[float, bytes, int]:
    from fxtquad.bench.run import run_bench

    t0 = time.perf_counter()
    res = run_bench(controller, out, quick=quick, workers=workers)
    return time.perf_counter() - t0, (out / "scorecard.json").read_bytes(), res.scorecard["flights"]


#: Stress flights per search a bench flies beyond round 0 (4 samples x ~3 values x ~4 rounds), and at round 0.
STRESS_FLIGHTS = 4 * 2 + 4 * 3 * 4


def cpu_row(controller: str, gains, every: int, suite=None) -> dict:
    """CPU seconds of every ``every``-th cell flight of one row, flown here, and the row's projection."""
    import numpy as np

    from fxtquad.bench import load_suite
    from fxtquad.bench.run import SPLIT, resolve_gains
    from fxtquad.campaign.runner import LOCAL_CHUNK, fly_or_refuse
    from fxtquad.control import make_controller

    su = load_suite(suite) if suite else load_suite()
    g = resolve_gains(su, controller, gains)
    jobs = [j for v in su.vehicles for j in su.jobs(SPLIT, controller, g["given"][v] or None, vehicles=[v])]
    pick = jobs[::every]
    ctrls = {v: make_controller(controller, g["given"][v] or None) for v in su.vehicles}
    fly_or_refuse([(pick[0].scenario, ctrls[pick[0].vehicle])])  # compile outside the timing
    c0, w0 = time.process_time(), time.perf_counter()
    for i in range(0, len(pick), LOCAL_CHUNK):
        chunk = pick[i:i + LOCAL_CHUNK]
        fly_or_refuse([(j.scenario, ctrls[j.vehicle]) for j in chunk])
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    per = cpu / len(pick)
    n_stress = len(su.stress) * len(su.vehicles) * STRESS_FLIGHTS
    row_cpu = per * (len(jobs) + n_stress * float(np.mean([s.samples for s in su.stress.values()])) / 4)
    return {"controller": controller, "gains": gains or "default", "sampled": len(pick), "cpu": cpu, "wall": wall,
            "cpu_per_flight": per, "row_flights": len(jobs) + n_stress, "row_cpu": row_cpu, "row_wall_2": row_cpu / 2}


def cpu_main(args) -> None:
    rows = []
    if args.leaderboard:
        from fxtquad.bench import load_suite
        from fxtquad.bench.tools import leaderboard_entries
        from fxtquad.control import builtin_names

        su = load_suite(args.suite) if args.suite else load_suite()
        entries = [(c, g) for c, g, _ in leaderboard_entries(list(builtin_names()), "both", su.vehicles)]
    else:
        entries = [(args.controller, args.gains)]
    load0 = os.getloadavg()[0]
    print(f"load average before: {load0:.2f}")
    if entries:  # the first row's sample once untimed: every kernel its flights need compiled (not only the first's)
        cpu_row(*entries[0], args.cpu_sample, args.suite)
    for c, g in entries:
        r = cpu_row(c, g, args.cpu_sample, args.suite)
        rows.append(r)
        print(f"{c} ({r['gains']}): {r['sampled']} flights in {r['cpu']:.1f} CPU s ({r['wall']:.1f} s wall, load "
              f"{os.getloadavg()[0]:.2f}); row of ~{r['row_flights']} flights: {r['row_cpu']:.0f} CPU s, "
              f"{r['row_wall_2']:.0f} s on 2 cores (target <= {ROW_TARGET:g} s: "
              f"{'met' if r['row_wall_2'] <= ROW_TARGET else 'NOT met'})")
    if len(rows) > 1:
        total = sum(r["row_cpu"] for r in rows)
        print(f"leaderboard: {len(rows)} rows, {total:.0f} CPU s, {total / 2 / 60:.1f} min on 2 cores "
              f"(target <= {LEADERBOARD_TARGET / 60:g} min: {'met' if total / 2 <= LEADERBOARD_TARGET else 'NOT met'})")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.record:
        record_cpu(args, rows, load0)


#: The targets [s on 2 cores]: one controller's full scorecard, the whole leaderboard, and the full suite
#: of an online-solving law (its own target, beside the scorecard's).
ROW_TARGET, LEADERBOARD_TARGET, SOLVING_TARGET = 60.0, 1200.0, 600.0
#: The quick subset's target for one controller [s on 2 cores].
QUICK_TARGET = 20.0
SOLVING = ("mpc", "nmpc")


def record_cpu(args, rows, load0) -> None:
    """Store the CPU projections as the record ``suite-cost`` (docs/data/benchmarks.json)."""
    from fxtquad.reporting.benchmarks import write_record

    cols = ["flights sampled", "their CPU [s]", "row CPU [s]", "row on 2 cores [s]"]
    out = []
    for r in rows:
        vals = [r["sampled"], r["cpu"], r["row_cpu"], r["row_wall_2"]]
        out.append({"what": f"`{r['controller']}` ({r['gains']}), ~{r['row_flights']} flights", "values": vals,
                    "spec": ".4g", "judge": cols[3], "target": ROW_TARGET, "sense": "<=", "unit": "s",
                    "projected": True})
        if r["controller"] in SOLVING:
            out.append({"what": f"`{r['controller']}` ({r['gains']}): its full suite", "values": vals, "spec": ".4g",
                        "judge": cols[3], "target": SOLVING_TARGET, "sense": "<=", "unit": "s", "projected": True})
    if len(rows) > 1:
        total = sum(r["row_cpu"] for r in rows)
        out.append({"what": f"**the whole leaderboard, {len(rows)} rows**",
                    "values": [sum(r["sampled"] for r in rows), sum(r["cpu"] for r in rows), total, total / 2],
                    "spec": ".4g", "judge": cols[3], "target": LEADERBOARD_TARGET, "sense": "<=", "unit": "s",
                    "projected": True})
    parts = [f"--cpu-sample {args.cpu_sample}",
             "--leaderboard" if args.leaderboard else f"--controller {args.controller}",
             f"--gains {args.gains}" if args.gains and not args.leaderboard else "",
             f"--suite {args.suite}" if args.suite else ""]
    cmd = "python benchmarks/bench_suite.py " + " ".join(a for a in parts if a)
    write_record(args.record, "suite-cost", command=cmd, columns=cols, rows=out,
                 load=[round(load0, 2), round(os.getloadavg()[0], 2)],
                 note=("Every N-th cell flight of the full suite flown in one process (the runner's batches); a row's "
                       "CPU projected from them with its stress flights, on 2 cores at CPU / 2 (the flights are "
                       "independent). Projections, not a timed leaderboard."))
    print(f"recorded in {args.record}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="fxt-ibs-sat")
    ap.add_argument("--gains", default=None, help="None (defaults), a gains file or 'tuned'.")
    ap.add_argument("--suite", default=None, help="Default: the default suite.")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-full", action="store_true", help="Only the quick bench.")
    ap.add_argument("--cpu-sample", type=int, default=0, help="Measure CPU seconds on every N-th cell flight.")
    ap.add_argument("--leaderboard", action="store_true", help="With --cpu-sample: every leaderboard row.")
    ap.add_argument("--record", metavar="JSON", help="Store the numbers in this file (docs/data/benchmarks.json; the "
                    "docs' tables are generated from it): with --cpu-sample the projections as the record "
                    "'suite-cost', else the timed benches as 'suite-wall'")
    args = ap.parse_args()
    if args.leaderboard and not args.cpu_sample:
        ap.error("--leaderboard needs --cpu-sample N")
    if args.cpu_sample:
        return cpu_main(args)
    from fxtquad.bench import load_suite

    load_suite()  # imports and the suite's own checks, outside the timings
    load0 = os.getloadavg()[0]
    print(f"load average before: {load0:.2f}")
    root = Path(tempfile.mkdtemp(prefix="bench-suite-"))
    recorded = []
    try:
        for quick, target in ((True, QUICK_TARGET), (False, ROW_TARGET)):
            if not quick and args.skip_full:
                continue
            name = "quick" if quick else "full"
            times, cards = [], []
            for i in range(args.repeat):
                t, card, n = one(args.controller, root / f"{name}-{i}", quick, args.workers)
                times.append(t)
                cards.append(card)
                print(f"{name} run {i}: {t:.1f} s, {n} flights, load {os.getloadavg()[0]:.2f}")
            med = statistics.median(times)
            print(f"{name}: median {med:.1f} s over {args.repeat} (target <= {target:.0f} s): "
                  f"{'met' if med <= target else 'NOT met'}; ratio {med / target:.2f}")
            t_re, card_re, _ = one(args.controller, root / f"{name}-0", quick, args.workers)
            t_1, card_1, _ = one(args.controller, root / f"{name}-w1", quick, 1)
            same = all(c == cards[0] for c in cards) and card_re == cards[0] and card_1 == cards[0]
            print(f"{name}: rerun {t_re:.1f} s (nothing to fly), 1 worker {t_1:.1f} s; scorecard.json byte-identical "
                  f"across {args.repeat} runs, the rerun and 1 vs {args.workers} workers: {'met' if same else 'NOT met'}")
            recorded.append({"what": f"`{args.controller}` ({args.gains or 'default'}), {name} suite, {n} flights",
                             "values": [med, min(times), max(times), t_re, t_1, 1.0 if same else 0.0],
                             "spec": ".1f", "judge": "median [s]", "target": target, "sense": "<=", "unit": "s"})
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.record:
        from fxtquad.reporting.benchmarks import write_record

        write_record(args.record, "suite-wall", command="python benchmarks/bench_suite.py" + "".join(
            f" {k} {v}" for k, v in (("--controller", args.controller), ("--gains", args.gains),
                                     ("--suite", args.suite), ("--workers", args.workers),
                                     ("--repeat", args.repeat)) if v is not None) + (
            " --skip-full" if args.skip_full else ""),
            columns=["median [s]", "fastest [s]", "slowest [s]", "rerun, nothing to fly [s]", "1 worker [s]",
                     "scorecard byte-identical (1 = yes)"],
            rows=recorded, load=[round(load0, 2), round(os.getloadavg()[0], 2)],
            note=(f"`fxtquad bench run` into fresh directories, {args.repeat} times, `--workers {args.workers}`; "
                  "then a rerun on the first directory and a run with one worker, whose scorecard.json must equal "
                  "the first byte for byte."))
        print(f"recorded in {args.record}")


if __name__ == "__main__":
    main()
