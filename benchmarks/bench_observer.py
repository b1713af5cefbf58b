"""The disturbance observers: per-step cost, what sensor noise costs the estimate, how fast they settle.

Run: ``python benchmarks/bench_observer.py [cost] [noise] [settling] [steps] [gusts] [conditions]``
(all by default). Prints

1. per-step cost in the compiled engine: the 100-s spiral (100 000 steps) flown with
   ``fxt-ibs`` and its ``-do`` (smooth ESO) and ``-fxo`` (fixed-time) variants (and the
   ``-sat`` ones), median wall time per step over repeated flights, and the kernel alone
   (fxtquad.experiments.timing); target: the smooth observer adds <= 0.15 us per step;
2. the noise curve: RMS error of the force estimate against the applied force, hovering with
   a constant 0.3 N force, against the position-noise sigma 0..0.01 m (velocity noise 0), and
   with velocity noise 10/s x the position sigma (a motion-capture system differentiating
   positions), for three ESO bandwidths and the fixed-time observer (the trade-off the gains set);
3. the settling time of the estimate against the initial estimation error, 1e-2 .. 1e4
   (fxtquad.experiments.observer.settling_table: the report's table), with the continuous-time
   references (the fixed-time observer's exact formula, the ESO at a 100x finer step) and the
   rate error past which the ESO's explicit step diverges at dt = 1 ms (position and attitude);
   (``steps``) the fixed-time observer's worst settling over many initial errors at h = 1-10 ms;
4. the wind ratio outside the gusts as a curve over the window left out after each gust,
   on ``wind-limited``, seeds 0-2 (fxtquad.experiments.observer.gust_window_curve);
5. (``conditions``) the "Beyond the paper" conditions flown by the observer laws and their base
   laws: median position RMS after 10 s of the 100-s spiral over the seeds the report uses.
"""

from __future__ import annotations

import math
import statistics
import sys
import time

import numpy as np

import fxtquad
from fxtquad.control import make_controller
from kernel_cost import main as kernel_cost
from fxtquad.scenario import load_scenario

SIGMAS = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.01)
BANDWIDTHS = (10.0, 30.0, 100.0)
FORCE = 0.3  # N, along x


def per_step(repeats: int = 21) -> None:
    print("1. per-step cost, compiled engine, 100-s spiral (100 000 steps); flights interleaved, CPU-time medians")
    names = ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-fxo", "fxt-ibs-sat", "fxt-ibs-sat-do", "fxt-ibs-sat-fxo")
    ctrls = {n: make_controller(n) for n in names}
    flights = {n: fxtquad.simulate("spiral", c) for n, c in ctrls.items()}  # warm (compiles)
    walls = {n: [] for n in names}
    for _ in range(repeats):
        for n in names:
            t0 = time.process_time()  # CPU time of this process: less disturbed by a shared machine's load
            fxtquad.simulate("spiral", ctrls[n])
            walls[n].append(time.process_time() - t0)
    steps = len(flights[names[0]].t) - 1
    print(f"{'controller':<18}{'engine ns/step':>16}{'kernel ns/step':>16}")
    res = {}
    for n in names:
        eng = statistics.median(walls[n]) / steps * 1e9
        ker = kernel_cost([n])[n]
        res[n] = (eng, ker)
        print(f"{n:<18}{eng:>16.1f}{ker:>16.1f}")
    for do, base in (("fxt-ibs-do", "fxt-ibs"), ("fxt-ibs-sat-do", "fxt-ibs-sat"), ("fxt-ibs-fxo", "fxt-ibs"),
                     ("fxt-ibs-sat-fxo", "fxt-ibs-sat")):
        pair = [a - b for a, b in zip(walls[do], walls[base])]
        print(f"observer cost {do} - {base}: engine {statistics.median(pair) / steps * 1e9:+.1f} ns/step "
              f"(median of paired differences), kernel {res[do][1] - res[base][1]:+.1f} ns/step (target <= 150 ns)")


def _hover(sigma_p, sigma_v, bw, seed=0, name="fxt-ibs-do"):
    sensors = {"position_noise": sigma_p, "velocity_noise": sigma_v}
    sc = load_scenario("hover").with_changes(
        scenario={"duration": 10.0, "seed": seed}, sensors=sensors,
        disturbance={"force": {"kind": "constant", "value": [FORCE, 0.0, 0.0]}})
    r = fxtquad.simulate(sc, make_controller(name, {"obs_bw_pos": bw} if bw and name.endswith("-do") else None))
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
    print(f"   hover on paper, constant {FORCE} N along x; columns: fxt-ibs-do at ESO bandwidths obs_bw_pos, "
          "then fxt-ibs-fxo (defaults)")
    for label, vel in (("position noise only", 0.0), ("velocity noise = 10/s x position sigma", 10.0)):
        print(f"\n   {label}")
        print(f"   {'sigma_p [m]':>11}" + "".join(f"{'w0=' + format(b, 'g'):>24}" for b in BANDWIDTHS)
              + f"{'fxo':>24}{'fxt-ibs position':>18}")
        for s in SIGMAS:
            cells = []
            for bw, name in [(bw, "fxt-ibs-do") for bw in BANDWIDTHS] + [(None, "fxt-ibs-fxo")]:
                status, e, p = _hover(s, vel * s, bw, name=name)
                cells.append(f"{e:>10.3g} N {p:>9.2g} m" if status == "completed" else f"{status:>24}")
            base = _hover(s, vel * s, None, name="fxt-ibs")
            print(f"   {s:>11g}" + "".join(f"{c:>24}" for c in cells) + f"{base[2]:>16.2g} m")


def _divergence_threshold(channel: str, dt: float = 1e-3) -> float:
    """Smallest initial rate error [m/s or rad/s] for which the ESO's explicit step diverges (bisection)."""
    from fxtquad.experiments.observer import open_loop_errors

    def diverges(e1):
        _, err = open_loop_errors("eso", 1.0, e1, 1.0, dt=dt, duration=0.5, channel=channel)
        return not np.isfinite(err[-1])

    lo, hi = 1.0, 1e5
    if not diverges(hi):
        return math.inf
    for _ in range(40):
        mid = math.sqrt(lo * hi)
        lo, hi = (lo, mid) if diverges(mid) else (mid, hi)
    return hi


def settling() -> None:
    from fxtquad.control.fxo import settling_time
    from fxtquad.experiments.observer import SETTLING_TOL, open_loop_errors, settled_after, settling_md, \
        settling_table
    from fxtquad.experiments.report import _table

    print("\n3. settling time of the estimate against the initial estimation error (x channel, exact rate)")
    st = settling_table()
    print(settling_md(st, _table))
    print("\n   continuous-time references: fixed-time observer (exact time-change formula, to zero error) and "
          f"ESO at a 100x finer step (dt = 1e-5 s), to {SETTLING_TOL:g} m/s^2")
    print(f"   {'kind':<12}{'e0':>8}{'fxo exact [s]':>16}{'ESO fine [s]':>14}")
    for r in st["rows"]:
        e1, e2 = (0.0, r["e0"]) if r["kind"] == "disturbance" else (r["e0"], 0.0)
        ts, err = open_loop_errors("eso", 1.0 + e2 if r["kind"] == "rate" else r["e0"], e1,
                                   1.0 if r["kind"] == "rate" else 0.0, dt=1e-5, duration=2.0)
        fine = settled_after(ts, err, SETTLING_TOL, 1e-5) if np.isfinite(err[-1]) else math.nan
        print(f"   {r['kind']:<12}{r['e0']:>8g}{settling_time(e1, e2):>16.3f}{fine:>14.3f}")
    for ch, unit in (("pos", "m/s"), ("att", "rad/s")):
        print(f"   ESO explicit step at dt = 1 ms diverges for initial rate errors beyond "
              f"{_divergence_threshold(ch):.3g} {unit} ({ch} channel)")


def steps() -> None:
    from fxtquad.control.fxo import FxoGains
    from fxtquad.experiments.observer import open_loop_errors, settled_after

    bound = FxoGains().fxo_time_pos
    print("\n3b. fixed-time observer at several steps h: worst settling (to 1e-9 of the largest initial error) over")
    print("    e1 = R cos(a) [m/s], e2 = 30/s R sin(a) [m/s^2], R = 1e-2 .. 1e6, 24 directions a")
    for h in (1e-3, 2e-3, 5e-3, 1e-2):
        worst, where = 0.0, None
        for lr in range(-2, 7):
            for a in np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False):
                e1, e2 = 10.0 ** lr * math.cos(a), 30.0 * 10.0 ** lr * math.sin(a)
                ts, err = open_loop_errors("fxo", 1.0 + e2, e1, 1.0, dt=h, duration=1.0)
                t = settled_after(ts, err, 1e-9 * max(1.0, abs(e1), abs(e2)), h)
                if t > worst:
                    worst, where = t, (e1, e2)
        print(f"    h = {h * 1e3:g} ms: {worst:.3f} s (bound {bound:g} s; T + {(worst - bound) / h:+.0f} h) "
              f"at e1 = {where[0]:.3g} m/s, e2 = {where[1]:.3g} m/s^2")


def gusts() -> None:
    from fxtquad.experiments.beyond import condition_scenario
    from fxtquad.experiments.observer import BASE_LAW, DO_LAW, WIND_CONDITION, gust_md, gust_window_curve, \
        horizontal_authority
    from fxtquad.experiments.report import _table

    print(f"\n4. {WIND_CONDITION}: position RMS outside the W s after each gust, {DO_LAW} against {BASE_LAW}")
    for seed in (0, 1, 2):
        sc = condition_scenario(WIND_CONDITION, seed)
        curve = gust_window_curve(fxtquad.simulate(sc, DO_LAW), fxtquad.simulate(sc, BASE_LAW), horizontal_authority())
        curve["seed"] = seed
        print(gust_md(curve, _table))


def conditions() -> None:
    from fxtquad.experiments.beyond import CONDITIONS, SEEDS, condition_scenario

    names = ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-fxo", "fxt-ibs-sat", "fxt-ibs-sat-do", "fxt-ibs-sat-fxo")
    print("\n5. position RMS after 10 s of the 100-s spiral [m], median over seeds (failed flights: count)")
    print(f"   {'condition':<14}" + "".join(f"{n:>17}" for n in names))
    for cond, (_, _, random) in CONDITIONS.items():
        cells = []
        for n in names:
            vals, fails = [], 0
            for seed in (SEEDS if random else SEEDS[:1]):
                r = fxtquad.simulate(condition_scenario(cond, seed), n)
                ok = r.status.value == "completed" and r.metrics["max_tilt"] < math.radians(60.0)
                fails += not ok
                vals.append(r.metrics["position_rms_after"] if ok else math.nan)
            med = statistics.median(vals) if fails == 0 else math.nan
            cells.append(f"{med:>13.3g}" + (f" ({fails})" if fails else "    "))
        print(f"   {cond:<14}" + "".join(cells))


if __name__ == "__main__":
    parts = sys.argv[1:] or ["cost", "noise", "settling", "steps", "gusts", "conditions"]
    for part, fn in (("cost", per_step), ("noise", noise_curve), ("settling", settling), ("steps", steps),
                     ("gusts", gusts), ("conditions", conditions)):
        if part in parts:
            fn()
