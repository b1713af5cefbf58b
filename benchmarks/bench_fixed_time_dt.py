"""The attitude fixed-time check against the integration step: where do the settling times converge?

Run: ``python benchmarks/bench_fixed_time_dt.py [--dts 1e-3,1e-4,1e-5] [--duration 2]``. Every
controller of Table 2 (default gains) flies the attitude check's flights (initial yaw-rate errors
1e2-1e5 rad/s, :mod:`fxtquad.experiments.fixed_time`) at each step; printed: the settling time per
initial error and step, the largest change from one step to the next finer one, and the verdict
judged at each step. docs/fxt-ibs.md cites its output.
"""

from __future__ import annotations

import argparse
import math
import os
import time

from fxtquad.experiments.fixed_time import ATT_E0, attitude_rows, judge
from fxtquad.experiments.paper import CONTROLLERS


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dts", default="1e-3,1e-4,1e-5", help="steps [s], coarse to fine")
    ap.add_argument("--duration", type=float, default=2.0, help="length of each flight [s]")
    ap.add_argument("--controllers", default=",".join(CONTROLLERS))
    args = ap.parse_args(argv)
    dts = [float(v) for v in args.dts.split(",")]
    names = args.controllers.split(",")
    print(f"load {os.getloadavg()[0]:.1f} (1-min average) on {os.cpu_count()} cores; flights of {args.duration:g} s")
    curves = {}
    for dt in dts:
        t0 = time.perf_counter()
        rows = attitude_rows(names, dt=dt, duration=args.duration)
        for r in rows:
            curves.setdefault(r["controller"], {}).setdefault(dt, []).append(r["settling_time"])
        print(f"dt = {dt:g} s: {len(rows)} flights in {time.perf_counter() - t0:.1f} s", flush=True)
    head = "".join(f"{e:>9g}" for e in ATT_E0)
    for n in names:
        print(f"\n{n}: settling time [s] into the rate ball, per initial yaw-rate error [rad/s]")
        print(f"{'dt [s]':>9}{head}  verdict")
        for dt in dts:
            ts = curves[n][dt]
            v = judge(ATT_E0, ts)
            print(f"{dt:>9g}" + "".join(f"{t:>9.4f}" if math.isfinite(t) else f"{'inf':>9}" for t in ts)
                  + f"  {v['verdict'].value}")
        for a, b in zip(dts, dts[1:]):
            diff = [abs(x - y) for x, y in zip(curves[n][a], curves[n][b]) if math.isfinite(x) and math.isfinite(y)]
            same = sum(math.isfinite(x) == math.isfinite(y) for x, y in zip(curves[n][a], curves[n][b]))
            print(f"  {a:g} -> {b:g}: largest change {max(diff, default=float('nan')):.4f} s; "
                  f"{same}/{len(ATT_E0)} flights agree on settling")


if __name__ == "__main__":
    main()
