"""The benchmark suite's time targets: full suite and ``--quick`` for one controller, and identity.

Run from the repository root::

    python benchmarks/bench_suite.py [--controller fxt-ibs-sat] [--workers 2] [--repeat 3] [--skip-full]

Targets (one controller, ``--workers 2``):

* full suite (``fxtquad bench run``) <= 300 s, median of ``--repeat`` runs into fresh directories;
* ``--quick`` <= 60 s, likewise;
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--controller", default="fxt-ibs-sat")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-full", action="store_true", help="Only the quick bench.")
    args = ap.parse_args()
    from fxtquad.bench import load_suite

    load_suite()  # imports and the suite's own checks, outside the timings
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    root = Path(tempfile.mkdtemp(prefix="bench-suite-"))
    try:
        for quick, target in ((True, 60.0), (False, 300.0)):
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
    finally:
        shutil.rmtree(root, ignore_errors=True)
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
