"""Regenerate every shipped tuned gain set (``fxtquad/control/data/gains``) and time it.

For each shipped objective (``track-ideal``, ``track-real``) this runs what

    fxtquad tune --controller all --objective OBJECTIVE --budget BUDGET --seed SHIPPED_SEED --out DIR/OBJECTIVE

runs (``BUDGET`` the objective's shipped budget, :func:`fxtquad.control.tuned.shipped_budget`; the
objective's controllers; ``track-real`` once per vehicle), then installs the finished studies as
the package's tuned sets with their provenance (:func:`fxtquad.tuning.shipped.install`).
An interrupted run continues where it stopped when started again with the same ``--out``.

Prints the wall time of every study and of the whole set, and the load average before and
after (the machine may be shared: timings under a load above ~1.5 on 2 cores are not the
machine's own).

    python benchmarks/regenerate_tuned.py --out out/tuned [--workers 2] [--no-install]
    python benchmarks/regenerate_tuned.py --out out/tuned --controllers pid,se3 --objectives track-real
"""

from __future__ import annotations

import argparse
import json
import os
import shlex
import time
from pathlib import Path


def main(argv=None) -> int:
    from fxtquad.tuning import load_objective, shipped_objectives, tune
    from fxtquad.tuning.shipped import SHIPPED_SEED, install, shipped_budget

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="directory of the tuning runs (one per objective)")
    ap.add_argument("--budget", type=int, default=None, help="default: each objective's shipped budget")
    ap.add_argument("--seed", type=int, default=SHIPPED_SEED)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--objectives", default=",".join(shipped_objectives()))
    ap.add_argument("--controllers", default="all", help="comma-separated names, or all")
    ap.add_argument("--no-install", action="store_true", help="do not write the package's tuned sets")
    args = ap.parse_args(argv)
    out = Path(args.out)
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    total = {}
    for name in args.objectives.split(","):
        obj = load_objective(name)
        ctrls = obj.controllers if args.controllers == "all" else tuple(args.controllers.split(","))
        budget = args.budget if args.budget is not None else shipped_budget(name)
        cmd = shlex.join(["fxtquad", "tune", "--controller", args.controllers, "--objective", name, "--budget",
                          str(budget), "--seed", str(args.seed), "--out", str(out / name)])
        t1 = time.perf_counter()

        def progress(done, n, label, _last=[0.0]):
            now = time.perf_counter()
            if now - _last[0] > 30 or done == n:
                _last[0] = now
                print(f"  {label}: {done}/{n} trials, {now - t1:.0f} s", flush=True)

        res = tune(obj, ctrls, out / name, budget=budget, seed=args.seed, workers=args.workers,
                   progress=progress, command=cmd)
        total[name] = time.perf_counter() - t1
        if res.interrupted:
            print("interrupted; run the same command again to continue")
            return 130
        data = json.loads((out / name / "tuning.json").read_text())
        print(f"{name}: {len(data['studies'])} studies in {total[name]:.0f} s (this run)")
        for e in data["studies"]:
            print(f"  {e['study']:28s} {e['n_params']:3d} params  wall {e['wall_time']:7.1f} s  train "
                  f"{e['default']['train']:.4g} -> {e['tuned']['train']:.4g}  test {e['default']['test']:.4g} -> "
                  f"{e['tuned']['test']:.4g}  flat at trial {e['flattened_at']} of {e['trials']}, last third "
                  f"{100 * e['last_third_gain']:.1f} %")
        if not args.no_install:
            for p in install(out / name):
                print(f"  installed {p}")
    load1 = os.getloadavg()
    print(f"whole set: {time.perf_counter() - t0:.0f} s; load average {load0[0]:.2f} before, {load1[0]:.2f} after")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
