"""Wall and CPU time of ``fxtquad validate`` over every shipped real flight, once compiled.

The target is at most 60 s. The first run compiles the firmware controllers and the engine's
loop (numba's disk cache keeps them), so the command is run twice and the second run is timed.
Print the load (``uptime``) beside the numbers: the machine is shared.

    python benchmarks/bench_validate_real.py [--data DIR]
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time


def run(data: str, out: str) -> tuple[float, float]:
    """One ``fxtquad validate`` in a child process: (wall, CPU) [s]."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "fxtquad.cli", "validate", "--data", data, "--out", out, "--force"],
                   check=True, capture_output=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


#: The target: validate over every shipped flight, once compiled [s, wall].
TARGET_SECONDS = 60.0


def main() -> None:
    from fxtquad.realdata import shipped_data

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(shipped_data()))
    ap.add_argument("--record", metavar="JSON", help="store the timings as the record 'validate' in this file "
                    "(docs/data/benchmarks.json; the docs' table is generated from it)")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "v")
        w0, c0 = run(args.data, out)
        w1, c1 = run(args.data, out)
    load = os.getloadavg()
    print(f"first run (may compile): wall {w0:.1f} s, CPU {c0:.1f} s")
    print(f"compiled: wall {w1:.1f} s, CPU {c1:.1f} s (target <= {TARGET_SECONDS:g} s); load {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    if args.record:
        from fxtquad.reporting.benchmarks import write_record

        shipped = os.path.abspath(args.data) == os.path.abspath(str(shipped_data()))
        write_record(args.record, "validate", command="python benchmarks/bench_validate_real.py"
                     + ("" if shipped else f" --data {args.data}"), columns=["wall [s]", "CPU [s]"],
                     load=[round(load0, 2), round(load[0], 2)],
                     note="`fxtquad validate` over every flight below the data folder, twice into one output folder.",
                     rows=[{"what": "first run (compiles the firmware controllers and the engine)", "values": [w0, c0],
                            "spec": ".1f"},
                           {"what": "**compiled**", "values": [w1, c1], "spec": ".1f", "judge": "wall [s]",
                            "target": TARGET_SECONDS, "sense": "<=", "unit": "s"}])
        print(f"recorded in {args.record}")


if __name__ == "__main__":
    main()
