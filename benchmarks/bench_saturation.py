"""Per-step cost of the saturation-aware law against fxt-ibs (target: <= 1.5x).

Run: ``python benchmarks/bench_saturation.py``. Each kernel is called from a compiled loop on
states recorded from its own 100-s spiral (fxtquad/experiments/timing.py); medians over
repeated batches, and the ratio of the medians. The ideal vehicle is flown by both laws; the
saturation-aware law is also timed on ``paper-limited`` (where fxt-ibs flips, so its states
there would not be a flight).
"""

from __future__ import annotations

import statistics

import fxtquad
from fxtquad.control import make_controller
from fxtquad.experiments.timing import time_controller
from fxtquad.scenario import load_scenario


def _flight(name: str, preset: str):
    ctrl = make_controller(name)
    sc = load_scenario("spiral").with_changes(vehicle={"preset": preset})
    return ctrl, fxtquad.simulate(sc, ctrl)


def main(rounds: int = 9) -> None:
    cases = [("fxt-ibs", "paper"), ("fxt-ibs-sat", "paper"), ("fxt-ibs-sat", "paper-limited"),
             ("fxt-bs", "paper"), ("fxt-bs-sat", "paper-limited")]
    flights = [_flight(n, p) for n, p in cases]
    times = [[] for _ in cases]
    for _ in range(rounds):  # interleaved, so that load on a shared machine hits every case alike
        for i, (ctrl, run) in enumerate(flights):
            times[i].append(time_controller(ctrl, run, run.vehicle, python_calls=1)["compiled_us"])
    med = [statistics.median(t) for t in times]
    print(f"{'controller':<14}{'vehicle':<15}{'compiled step':>14}{'vs fxt-ibs':>12}")
    for (name, preset), m in zip(cases, med):
        print(f"{name:<14}{preset:<15}{m:>11.3f} us{m / med[0]:>11.2f}x")
    print("target: fxt-ibs-sat within 1.5x of fxt-ibs")


if __name__ == "__main__":
    main()
