"""Campaign validation cost: how long the check before the first flight takes (docs/campaigns.md, "Validation").

Run from the repository root::

    python benchmarks/bench_validation.py [--repeat N]

Two cases, each timed ``--repeat`` times (median and min of the wall time, with the
machine's 1-min load average, since the machine is shared):

* the shipped ``robustness`` campaign, checked flight by flight (it is below
  ``EXACT_FLIGHTS``): its size, the time, and the time per flight;
* the same campaign with 10x the samples (180,000 flights), checked by field ranges: its
  normal draws (the initial position) are drawn for every flight to find their extremes, so
  the time per flight is that of the draws;
* a 215 x 215 x 215 grid of ``vehicle.m``, ``vehicle.Jx``, ``vehicle.Jz`` (9.9 M points),
  checked by field ranges: the number of validations and the time.
"""

from __future__ import annotations

import argparse
import os
import tomllib
from importlib import resources
import statistics
import time


def _timed(fn, repeat: int) -> tuple[float, float, object]:
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), min(times), out


def big_grid() -> dict:
    """The campaign mapping of the 215^3 grid (as tests/test_campaign_hardening.py builds it)."""
    vals = [0.1 + i * 0.001 for i in range(215)]
    return {"campaign": {"name": "grid", "base": "hover", "controllers": ["pid"], "samples": 1},
            "set": {"scenario.duration": 0.2},
            "grid": {"vehicle.m": list(vals), "vehicle.Jx": list(vals), "vehicle.Jz": list(vals)}}


def main(argv=None):
    from fxtquad.campaign.spec import EXACT_FLIGHTS, campaign_from_data, load_campaign

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    load_campaign("robustness", check=False)  # imports, the base scenario, the controllers: not the check
    print(f"load average {os.getloadavg()[0]:.1f}; medians (min) of {args.repeat} runs")
    med, best, camp = _timed(lambda: load_campaign("robustness"), args.repeat)
    print(f"robustness: {camp.size} flights (<= {EXACT_FLIGHTS}: flight by flight), {med:.2f} s ({best:.2f} s), "
          f"{1e3 * med / camp.size:.3f} ms per flight")
    raw = tomllib.loads(resources.files("fxtquad.campaign").joinpath("data", "robustness.toml").read_text())
    raw["campaign"]["samples"] *= 10
    med, best, camp = _timed(lambda: campaign_from_data(raw), args.repeat)
    print(f"robustness, 10x samples: {camp.size} flights (by field ranges, normal draws for every flight), "
          f"{med:.2f} s ({best:.2f} s), {1e6 * med / camp.size:.1f} us per flight")
    checks = []
    data = big_grid()

    def grid():
        checks.clear()
        return campaign_from_data(data, progress=lambda done, total: checks.append(total))

    med, best, camp = _timed(grid, args.repeat)
    print(f"215^3 grid: {camp.size} points, {checks[-1]} validations by field ranges, {med:.3f} s ({best:.3f} s)")


if __name__ == "__main__":
    main()
