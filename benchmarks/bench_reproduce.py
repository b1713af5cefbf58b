"""``fxtquad reproduce`` end to end, as on a fresh install: JIT compile included.

Run: ``python benchmarks/bench_reproduce.py``. Runs the command twice in subprocesses
with an empty numba cache directory: the first compiles every kernel (a fresh install),
the second loads them from the cache. Prints wall times and the split between
simulations and figures that the report records.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def run_once(out: Path, cache: str) -> float:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fxtquad.cli", "reproduce", "--out", str(out), "--quiet"],
                   check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cache = str(Path(tmp) / "numba-cache")
        for label in ("fresh (compiles)", "cached"):
            out = Path(tmp) / label.split()[0]
            wall = run_once(out, cache)
            res = json.loads((out / "results.json").read_text())
            print(f"{label:<18} wall {wall:6.1f} s   simulations {res['simulation_seconds']:5.1f} s   "
                  f"figures + html {res.get('figure_seconds', float('nan')):5.1f} s")


if __name__ == "__main__":
    main()
