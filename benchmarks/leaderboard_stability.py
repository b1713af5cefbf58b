"""How stable is the leaderboard's order? The same leaderboard under two seed roots.

Run from the repository root::

    python benchmarks/leaderboard_stability.py [--seeds 20261225 7] [--quick] [-c pid -c smc ...] [--gains both]

Each seed root is the suite (default ``fxtquad-2``) with ``[suite] seed`` replaced: the same
tasks, vehicles and conditions, other draws and other turbulence and noise (another suite
hash: the two leaderboards are never ranked together, only their orders compared). For each
it benches every row (``fxtquad bench leaderboard`` into ``--root/seed-S``, resumed) and
prints Kendall's tau between the two orders (:func:`scipy.stats.kendalltau`) and every row
whose rank under the second seed lies outside its rank interval under the first, and the other
way round. Target: tau >= 0.8 and no row outside its interval.

``--into docs/data/leaderboard.json`` writes the result into that leaderboard's ``stability``
field (``kendall_tau``, ``rows``, ``moved``, ``seeds``, ``suite``, ``quick``, ``command``), from
which the README and docs/performance.md compute the stability claim
(:func:`fxtquad.reporting.claims.leaderboard_claims`: "not measured" on other rows than the
leaderboard's).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time
import tomllib
from pathlib import Path


def variant(suite: str, seed: int, out: Path) -> Path:
    """A copy of shipped suite ``suite`` with ``[suite] seed = seed`` (and the files it names) in ``out``."""
    import tomli_w

    from fxtquad.scenario.suite import load_suite

    su = load_suite(suite)
    data = json.loads(json.dumps(su.data))
    data["suite"]["seed"] = int(seed)
    out.mkdir(parents=True, exist_ok=True)
    for f in Path(su.base_dir).glob("*.csv"):
        shutil.copy(f, out / f.name)
    path = out / f"{su.name}-seed-{seed}.toml"
    path.write_text(tomli_w.dumps(data))
    tomllib.loads(path.read_text())
    return path


def compare(a: dict, b: dict) -> dict:
    """Kendall's tau between two leaderboards' orders, and the rows that left their rank interval."""
    from scipy.stats import kendalltau

    key = lambda r: (r["controller"], r["gains"])  # noqa: E731
    ra = {key(r): r for r in a["rows"]}
    rb = {key(r): r for r in b["rows"]}
    common = [k for k in ra if k in rb]
    tau = kendalltau([ra[k]["rank"] for k in common], [rb[k]["rank"] for k in common]).statistic
    moved = []
    for k in common:
        lo, hi = ra[k]["rank_interval"]
        lo2, hi2 = rb[k]["rank_interval"]
        if not (lo <= rb[k]["rank"] <= hi) or not (lo2 <= ra[k]["rank"] <= hi2):
            moved.append((k, ra[k]["rank"], [lo, hi], rb[k]["rank"], [lo2, hi2]))
    return {"rows": len(common), "tau": float(tau), "moved": moved}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default=None, help="A shipped suite (default: the default suite).")
    ap.add_argument("--seeds", type=int, nargs=2, default=[20261225, 7])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("-c", "--controller", action="append", default=None)
    ap.add_argument("--gains", default="both")
    ap.add_argument("--root", default="out/stability")
    ap.add_argument("-j", "--workers", type=int, default=2)
    ap.add_argument("--into", default=None, help="A leaderboard.json to record the result in (its 'stability').")
    args = ap.parse_args()
    from fxtquad.bench.tools import leaderboard
    from fxtquad.control import builtin_names
    from fxtquad.scenario.suite import DEFAULT_SUITE

    names = args.controller or list(builtin_names())
    root = Path(args.root)
    boards = []
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    for seed in args.seeds:
        path = variant(args.suite or DEFAULT_SUITE, seed, root / "suites")
        t0, c0 = time.perf_counter(), time.process_time()
        md, _ = leaderboard(names, root / f"seed-{seed}", root / f"leaderboard-{seed}.md", suite=str(path),
                            quick=args.quick, workers=args.workers, gains=args.gains,
                            command=f"benchmarks/leaderboard_stability.py seed {seed}")
        boards.append(json.loads(md.with_suffix(".json").read_text()))
        print(f"seed {seed}: {len(boards[-1]['rows'])} rows in {time.perf_counter() - t0:.0f} s "
              f"(load {os.getloadavg()[0]:.2f})")
    got = compare(*boards)
    print(f"Kendall's tau between the orders of seeds {args.seeds[0]} and {args.seeds[1]} over {got['rows']} rows: "
          f"{got['tau']:.3f} (target >= 0.8: {'met' if got['tau'] >= 0.8 else 'NOT met'})")
    print(f"rows whose rank left the other seed's rank interval: {len(got['moved'])} "
          f"(target 0: {'met' if not got['moved'] else 'NOT met'})")
    for (c, g), r1, i1, r2, i2 in got["moved"]:
        print(f"  {c} ({g}): rank {r1} in {i1} -> rank {r2} in {i2}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    if args.into:
        record(Path(args.into), got, args, boards[0]["suite"])


def record(path: Path, got: dict, args, suite: dict) -> None:
    """Write ``got`` (:func:`compare`) into the ``stability`` field of the leaderboard JSON at ``path``."""
    data = json.loads(path.read_text())
    data["stability"] = {"kendall_tau": got["tau"], "rows": got["rows"],
                         "moved": [[c, g, r1, i1, r2, i2] for (c, g), r1, i1, r2, i2 in got["moved"]],
                         "seeds": list(args.seeds), "suite": suite["name"], "quick": bool(args.quick),
                         "command": "python benchmarks/leaderboard_stability.py " + " ".join(sys.argv[1:])}
    path.write_text(json.dumps(data, indent=1) + "\n")


if __name__ == "__main__":
    main()
