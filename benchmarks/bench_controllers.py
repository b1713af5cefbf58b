"""Per-step compute time of every controller and the 100-s spiral wall time of each.

Run: ``python benchmarks/bench_controllers.py`` (``--solving`` for the online-solving laws only; ``--solving --json
docs/data/solving.json`` also writes their timings, from which docs/performance.md and docs/controllers.md compute
the per-step claims: :func:`fxtquad.reporting.claims.solving_claims`). Medians over repeated batches; the
compiled per-step figure calls each kernel from a compiled loop on states recorded from
its own spiral flight (see fxtquad/experiments/timing.py), and is compared with the
paper's Table 3 (28.69 us with integral terms). The last table times every law against
fxt-ibs back to back, round after round (the ratio a shared machine skews least).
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
    for name in (n for n in REGISTRY if REGISTRY[n].compiled):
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
    solving()
    interleaved()


def interleaved(rounds: int = 21, base: str = "fxt-ibs") -> None:
    """Per-step time of every law against ``base``'s, measured back to back in each round (min of 3
    batches), then the median over the rounds: the ratio a busy machine cannot skew the way it skews
    two separate medians."""
    ctrls = {n: make_controller(n) for n in REGISTRY if REGISTRY[n].compiled}
    runs = {}
    for n, c in ctrls.items():
        r = fxtquad.simulate("spiral", c)
        runs[n] = r if len(r.t) > 100 else fxtquad.simulate("hover", c)
    times = {n: [] for n in ctrls}
    ratios = {n: [] for n in ctrls}
    for _ in range(rounds):
        row = {n: time_controller(c, runs[n], runs[n].vehicle, repeats=3)["compiled_us_min"] for n, c in ctrls.items()}
        for n in ctrls:
            times[n].append(row[n])
            ratios[n].append(row[n] / row[base])
    print(f"\ninterleaved, {rounds} rounds (min of 3 batches per round, median over rounds):")
    for n in ctrls:
        print(f"{n:<16}{statistics.median(times[n]):>8.3f} us   {statistics.median(ratios[n]):>5.2f}x {base}")


def solving(seconds: float = 10.0, presets=("paper-limited", "crazyflie", "hummingbird"), json_path=None) -> dict:
    """The laws that solve online (``mpc``, ``nmpc``): each call of the law timed inside a flight of the
    spiral's first ``seconds`` on each real-motor vehicle; the median over the solves (the control
    steps of the MPC) with its distribution-free 95 % interval, over the held steps, and the mean per
    engine step (what a flight pays). Returned, and written to ``json_path`` when given [s]."""
    import datetime
    import json
    import os

    import numpy as np

    from fxtquad.experiments.timing import median_interval
    from fxtquad.scenario import load_scenario

    load0 = os.getloadavg()[0]
    rows = []

    print(f"\nonline-solving laws, the spiral's first {seconds:g} s (median per solve = per MPC control step):")
    print(f"{'controller':<10}{'vehicle':<15}{'solves':>7}{'median solve':>14}{'p90 solve':>11}{'median hold':>13}"
          f"{'mean/step':>11}  status")
    for name in (n for n in REGISTRY if REGISTRY[n].solves_online):
        for preset in presets:
            ctrl = make_controller(name)
            sc = load_scenario("spiral").with_changes(vehicle={"preset": preset}, scenario={"duration": seconds})
            fxtquad.simulate(sc.with_changes(scenario={"duration": 0.1}), ctrl)  # build the solver, warm
            ctrl = ctrl.with_period(sc.scenario.dt)
            law, calls = ctrl.law, []

            def timed(t, x, xc, r, vehicle, _law=law, _c=ctrl):
                due = fxtquad.control.mpc.solve_due(t, _c.period, _c.sample_time)
                t0 = time.perf_counter()
                out = _law(t, x, xc, r, vehicle)
                calls.append((due, time.perf_counter() - t0))
                return out

            ctrl.law = timed
            r = fxtquad.simulate(sc, ctrl)
            solve = np.array([d for due, d in calls if due]) * 1e3
            hold = np.array([d for due, d in calls if not due]) * 1e6
            per = np.mean([d for _, d in calls]) * 1e6
            print(f"{name:<10}{preset:<15}{len(solve):>7}{np.median(solve):>11.3f} ms{np.percentile(solve, 90):>8.3f} ms"
                  f"{np.median(hold):>10.1f} us{per:>8.1f} us  {r.status.value}")
            med, lo, hi = median_interval(solve * 1e-3)
            rows.append({"controller": name, "vehicle": preset, "solves": int(len(solve)), "median_solve_s": med,
                         "median_solve_low_s": lo, "median_solve_high_s": hi,
                         "p90_solve_s": float(np.percentile(solve, 90)) * 1e-3,
                         "median_hold_s": float(np.median(hold)) * 1e-6, "mean_step_s": per * 1e-6,
                         "status": r.status.value})
    out = {"schema": "fxtquad-solving/1", "fxtquad_version": fxtquad.__version__,
           "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
           "load": 0.5 * (load0 + os.getloadavg()[0]), "cores": os.cpu_count(), "seconds": seconds,
           "table3_with_integral_ms": TABLE3["with_integral_ms"],
           "command": "python benchmarks/bench_controllers.py --solving --json " + str(json_path), "rows": rows}
    if json_path:
        from pathlib import Path

        Path(json_path).write_text(json.dumps(out, indent=1) + "\n")
    return out


if __name__ == "__main__":
    import sys

    if "--solving" in sys.argv:
        solving(json_path=sys.argv[sys.argv.index("--json") + 1] if "--json" in sys.argv else None)
    else:
        main()
