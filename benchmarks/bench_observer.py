"""The disturbance observer (issue 13): its per-step cost and what sensor noise costs its estimate.

Run: ``python benchmarks/bench_observer.py``. Prints

1. per-step cost in the compiled engine: the 100-s spiral (100 000 steps) flown with
   ``fxt-ibs`` and ``fxt-ibs-do`` (and the ``-sat`` pair), median wall time per step over
   repeated flights, and the kernel alone (fxtquad.experiments.timing); target: the observer
   adds <= 0.15 us per step;
2. the noise curve: RMS error of the force estimate against the applied force, hovering with
   a constant 0.3 N force, against the position-noise sigma 0..0.01 m (velocity noise 0), and
   with velocity noise 10/s x the position sigma (a motion-capture system differentiating
   positions), for three observer bandwidths (the trade-off the gains set).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

import fxtquad
from fxtquad.control import make_controller
from fxtquad.experiments.timing import time_controller
from fxtquad.scenario import load_scenario

SIGMAS = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.01)
BANDWIDTHS = (10.0, 30.0, 100.0)
FORCE = 0.3  # N, along x


def per_step(repeats: int = 21) -> None:
    print("1. per-step cost, compiled engine, 100-s spiral (100 000 steps); flights interleaved, medians")
    names = ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-sat", "fxt-ibs-sat-do")
    ctrls = {n: make_controller(n) for n in names}
    flights = {n: fxtquad.simulate("spiral", c) for n, c in ctrls.items()}  # warm (compiles)
    walls = {n: [] for n in names}
    for _ in range(repeats):
        for n in names:
            t0 = time.perf_counter()
            fxtquad.simulate("spiral", ctrls[n])
            walls[n].append(time.perf_counter() - t0)
    steps = len(flights[names[0]].t) - 1
    print(f"{'controller':<18}{'engine ns/step':>16}{'kernel ns/step':>16}")
    res = {}
    for n in names:
        eng = statistics.median(walls[n]) / steps * 1e9
        ker = time_controller(ctrls[n], flights[n], flights[n].vehicle, repeats=repeats)["compiled_us"] * 1e3
        res[n] = (eng, ker)
        print(f"{n:<18}{eng:>16.1f}{ker:>16.1f}")
    for do, base in (("fxt-ibs-do", "fxt-ibs"), ("fxt-ibs-sat-do", "fxt-ibs-sat")):
        pair = [a - b for a, b in zip(walls[do], walls[base])]
        print(f"observer cost {do} - {base}: engine {statistics.median(pair) / steps * 1e9:+.1f} ns/step "
              f"(median of paired differences), kernel {res[do][1] - res[base][1]:+.1f} ns/step (target <= 150 ns)")


def _hover(sigma_p, sigma_v, bw, seed=0, name="fxt-ibs-do"):
    sensors = {"position_noise": sigma_p, "velocity_noise": sigma_v}
    sc = load_scenario("hover").with_changes(
        scenario={"duration": 10.0, "seed": seed}, sensors=sensors,
        disturbance={"force": {"kind": "constant", "value": [FORCE, 0.0, 0.0]}})
    r = fxtquad.simulate(sc, make_controller(name, {"obs_bw_pos": bw} if bw else None))
    if r.disturbance_estimate is None:
        pos = r.position[r.t >= 2.0] - r.references[r.t >= 2.0, :3]
        return r.status.value, float("nan"), float(np.sqrt(np.mean(np.sum(pos ** 2, axis=1))))
    w = r.t >= 2.0
    err = r.disturbance_estimate[w, :3] - r.external_force[w]
    pos = r.position[w] - r.references[w, :3]
    return (r.status.value, float(np.sqrt(np.mean(np.sum(err ** 2, axis=1)))),
            float(np.sqrt(np.mean(np.sum(pos ** 2, axis=1)))))


def noise_curve() -> None:
    print(f"\n2. force-estimate RMS error [N] (|dhat - f| over x, y, z, t >= 2 s) and position RMS [m];")
    print(f"   hover, fxt-ibs-do on paper, constant {FORCE} N along x; columns: observer bandwidth obs_bw_pos")
    for label, vel in (("position noise only", 0.0), ("velocity noise = 10/s x position sigma", 10.0)):
        print(f"\n   {label}")
        print(f"   {'sigma_p [m]':>11}" + "".join(f"{'w0=' + format(b, 'g'):>24}" for b in BANDWIDTHS)
              + f"{'fxt-ibs position':>18}")
        for s in SIGMAS:
            cells = []
            for bw in BANDWIDTHS:
                status, e, p = _hover(s, vel * s, bw)
                cells.append(f"{e:>10.3g} N {p:>9.2g} m" if status == "completed" else f"{status:>24}")
            base = _hover(s, vel * s, None, name="fxt-ibs")
            print(f"   {s:>11g}" + "".join(f"{c:>24}" for c in cells) + f"{base[2]:>16.2g} m")


if __name__ == "__main__":
    per_step()
    noise_curve()
