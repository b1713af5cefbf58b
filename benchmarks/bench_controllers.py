"""Per-step compute time of every controller and the 100-s spiral wall time of each.

Run: ``python benchmarks/bench_controllers.py``. Medians over repeated batches; the
compiled per-step figure calls each kernel from a compiled loop on states recorded from
its own spiral flight (see fxtquad/experiments/timing.py), and is compared with the
paper's Table 3 (28.69 us with integral terms).
"""

from __future__ import annotations

import statistics
import time

import fxtquad
from fxtquad.control import REGISTRY, make_controller
from fxtquad.experiments.paper_values import TABLE3
from fxtquad.experiments.timing import call_overhead, time_controller


def main(repeats: int = 7) -> None:
    print(f"{'controller':<16}{'step compiled':>15}{'step python':>14}{'vs paper':>10}{'spiral 100 s':>14}  status")
    print("-" * 80)
    first = None
    for name in REGISTRY:
        ctrl = make_controller(name)
        fxtquad.simulate("spiral", ctrl)  # warm
        walls = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            r = fxtquad.simulate("spiral", ctrl)
            walls.append(time.perf_counter() - t0)
        first = first or r
        flight = r if len(r.t) > 100 else fxtquad.simulate("hover", ctrl)
        t = time_controller(ctrl, flight, flight.vehicle, repeats=repeats)
        ratio = TABLE3["with_integral_ms"] * 1e3 / t["compiled_us"]
        print(f"{name:<16}{t['compiled_us']:>12.3f} us{t['python_us']:>11.1f} us{ratio:>9.0f}x"
              f"{statistics.median(walls) * 1e3:>11.1f} ms  {r.status.value} ({r.t[-1]:.3g} s flown)")
    print(f"\ncall overhead of the timing harness (empty kernel): {call_overhead(first):.3f} us")
    print("paper (Table 3): with integral 28.69 us, without 59.33 us")


if __name__ == "__main__":
    main()
