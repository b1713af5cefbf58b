"""The README's test command from an empty JIT cache, timed (target: 5 minutes on 2 cores).

Run from a clone with the test extras installed::

    python benchmarks/bench_tests.py [--record docs/data/benchmarks.json]

It runs ``python -m pytest -q -n 2`` (the README's second line, after its ``pip install``) in a
fresh process with ``NUMBA_CACHE_DIR`` pointing at an empty temporary directory, so every kernel
is compiled as on a fresh machine, and prints its wall and CPU seconds (user + sys of the process
tree) beside the load average before and after. pytest's own summary (tests passed, skipped,
failed and its seconds) is printed as it gives it. The test run must pass: a failing suite is not
timed.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: The README's test command (after its pip install), and its target [s, wall].
COMMAND = [sys.executable, "-m", "pytest", "-q", "-n", "2"]
TARGET_SECONDS = 300.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", metavar="JSON", help="store the timing as the record 'test-suite' in this file "
                    "(docs/data/benchmarks.json; the docs' table is generated from it)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    print(f"load average {load0:.2f} at the start")
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(tmp) / "cache"))
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        run = subprocess.run(COMMAND, cwd=ROOT, env=env, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = next((line for line in reversed(run.stdout.splitlines()) if re.search(r"\d+ passed", line)), "")
    print(summary or run.stdout[-2000:])
    if run.returncode != 0:
        print(run.stdout[-4000:] + run.stderr[-2000:], file=sys.stderr)
        print(f"the test command failed (exit {run.returncode}): not timed", file=sys.stderr)
        return 1
    load1 = os.getloadavg()[0]
    print(f"{' '.join(COMMAND[1:])}: {wall:.1f} s wall, {cpu:.1f} s CPU (target <= {TARGET_SECONDS:g} s: "
          f"{'met' if wall <= TARGET_SECONDS else 'NOT met'}); load average {load1:.2f} at the end")
    if args.record:
        from fxtquad.reporting.benchmarks import write_record

        write_record(args.record, "test-suite", command="python benchmarks/bench_tests.py",
                     columns=["wall [s]", "CPU [s]"], load=[round(load0, 2), round(load1, 2)],
                     note=f"`python -m pytest -q -n 2` from an empty numba cache; pytest said: {summary.strip('= ')}.",
                     rows=[{"what": "the README's test command, empty cache", "values": [wall, cpu], "spec": ".0f",
                            "judge": "wall [s]", "target": TARGET_SECONDS, "sense": "<=", "unit": "s"}])
        print(f"recorded in {args.record}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
