"""A newcomer's first minutes: ``import fxtquad``, ``fxtquad --help``, a first flight, from an empty JIT cache.

Run: ``python benchmarks/bench_first_contact.py [--repeat 5]``. Every command runs in a fresh
subprocess with ``NUMBA_CACHE_DIR`` pointing at an empty temporary directory (what a fresh
install has), so nothing compiled by an earlier run is reused:

* ``python -c "import fxtquad"`` and ``fxtquad --help``: median of ``--repeat`` runs (targets 2 s);
* the first ``fxtquad run --scenario spiral --controller fxt-ibs`` with an empty cache (target
  20 s), then the same command again with the cache it left (what every later run pays);
* the CPU time (user + sys of the process tree) beside each wall time: on a shared machine the
  wall time includes waiting for a core, the CPU time does not.

The load average is printed before and after: timings under a load above ~1.5 on 2 cores are
not the machine's own. ``fxtquad reproduce`` end to end: ``benchmarks/bench_reproduce.py``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall and CPU seconds (the child's user + sys) of one command, which must succeed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of the import and --help commands (median)")
    args = ap.parse_args(argv)
    cli = [sys.executable, "-m", "fxtquad.cli"]
    print(f"load average {os.getloadavg()[0]:.2f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"), PYTHONDONTWRITEBYTECODE="1")
        rows = []
        for label, cmd in (("import fxtquad", [sys.executable, "-c", "import fxtquad"]),
                           ("fxtquad --help", [*cli, "--help"])):
            runs = [timed(cmd, env) for _ in range(args.repeat)]
            rows.append((label, statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs),
                         "2 s"))
        flight = [*cli, "run", "--scenario", "spiral", "--controller", "fxt-ibs", "--out", str(Path(tmp) / "run")]
        wall, cpu = timed(flight, env)
        rows.append(("first `fxtquad run` spiral fxt-ibs (empty cache)", wall, cpu, "20 s"))
        wall, cpu = timed([*flight, "--force"], env)
        rows.append(("the same again (cache filled)", wall, cpu, ""))
    print(f"\n| what | wall [s] | CPU [s] | target |\n|---|---|---|---|")
    for label, wall, cpu, target in rows:
        print(f"| {label} | {wall:.2f} | {cpu:.2f} | {target} |")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
