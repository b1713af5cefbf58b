"""The disturbance observers: per-step cost, what sensor noise costs the estimate, how fast they settle.

Run: ``python benchmarks/bench_observer.py [cost] [noise] [settling] [steps] [gusts] [conditions] [hover]
[sines] [delay] [hummingbird]`` (all by default). Prints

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
   laws: median position RMS after 10 s of the 100-s spiral over the seeds the report uses;
6. (``hover``) a 0.3 N step force at 5 s while hovering: peak error, recovery to 10 mm and 1 mm,
   steady error, on ``paper`` (fxt-ibs and its observer laws) and ``paper-limited`` (the -sat ones);
7. (``sines``) the ESO's largest error on sine disturbances of 0.1-1 Hz at w0 = 30 and 150 rad/s,
   measured and its residual bound, as shares of the amplitude;
8. (``delay``) fxt-ibs-fxo on the ``sensors`` condition, seeds 0-10, at three attitude bounds;
9. (``hummingbird``) the spirals on which fxt-ibs-do once flipped: fxt-ibs-do and fxt-ibs-fxo beside fxt-ibs.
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

def _md(blocks) -> str:
    from fxtquad.reporting.document import _block_md

    return "\n\n".join(_block_md(b) for b in blocks)


SIGMAS = (0.0, 0.0005, 0.001, 0.002, 0.005, 0.01)
BANDWIDTHS = (10.0, 30.0, 100.0, 150.0)
FORCE = 0.3  # N, along x


def per_step(repeats: int = 21, record: str | None = None) -> None:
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
    kernels = kernel_cost(list(names))  # one call: it interleaves the laws, so their differences are paired
    for n in names:
        eng = statistics.median(walls[n]) / steps * 1e9
        ker = kernels[n]
        res[n] = (eng, ker)
        print(f"{n:<18}{eng:>16.1f}{ker:>16.1f}")
    rows = [{"what": f"`{n}`", "values": [res[n][1], None, res[n][0], None], "spec": ".0f"} for n in names]
    for do, base in (("fxt-ibs-do", "fxt-ibs"), ("fxt-ibs-sat-do", "fxt-ibs-sat"), ("fxt-ibs-fxo", "fxt-ibs"),
                     ("fxt-ibs-sat-fxo", "fxt-ibs-sat")):
        pair = [a - b for a, b in zip(walls[do], walls[base])]
        share = statistics.median(pair) / steps * 1e9
        smooth = do.endswith("-do")  # the target is the smooth observer's (the ESO); the fixed-time one is shown
        print(f"observer cost {do} - {base}: engine {share:+.1f} ns/step (median of paired differences), kernel "
              f"{res[do][1] - res[base][1]:+.1f} ns/step"
              + (f" (target <= {OBSERVER_COST_TARGET:g} ns)" if smooth else ""))
        row = rows[names.index(do)]
        row["values"][1], row["values"][3] = res[do][1] - res[base][1], share
        if smooth:
            row.update(judge=OBSERVER_COST_COLUMNS[3], target=OBSERVER_COST_TARGET, sense="<=", unit="ns/step")
    if record:
        from fxtquad.reporting.benchmarks import write_record

        write_record(record, "observer-cost", command="python benchmarks/bench_observer.py cost", rows=rows,
                     columns=list(OBSERVER_COST_COLUMNS),
                     note=(f"The kernel alone (benchmarks/kernel_cost.py, 1000 states of its 100-s spiral) and the "
                           f"engine (100-s spiral, {repeats} interleaved rounds), CPU-time medians; the share on the "
                           "base law (fxt-ibs or fxt-ibs-sat) as the median of the paired differences."))
        print(f"recorded in {record}")


#: The per-step cost table's columns, and the target of an observer's share on its base law [ns per step].
OBSERVER_COST_COLUMNS = ("kernel [ns]", "observer's share, kernel [ns]", "engine [ns/step]",
                         "observer's share, engine, paired [ns/step]")
OBSERVER_COST_TARGET = 150.0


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
    from fxtquad.experiments.observer import SETTLING_TOL, open_loop_errors, settled_after, settling_blocks, \
        settling_table

    print("\n3. settling time of the estimate against the initial estimation error (x channel, exact rate)")
    st = settling_table()
    print(_md(settling_blocks(st)))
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
    from fxtquad.control.fxt_sat import FxtSatGains, derived_gains
    from fxtquad.experiments.observer import BASE_LAW, DO_LAW, WIND_CONDITION, gust_blocks, gust_window_curve, \
        horizontal_authority
    from fxtquad.plant.vehicle import PRESETS

    print(f"\n4. {WIND_CONDITION}: position RMS outside the W s after each gust, {DO_LAW} against {BASE_LAW}")
    for seed in (0, 1, 2):
        sc = condition_scenario(WIND_CONDITION, seed)
        curve = gust_window_curve(fxtquad.simulate(sc, DO_LAW), fxtquad.simulate(sc, BASE_LAW), horizontal_authority())
        curve["seed"] = seed
        print(_md(gust_blocks(curve)))
    tilt = derived_gains(FxtSatGains(), PRESETS["paper-limited"])["tilt_max"]
    print(f"   {BASE_LAW}'s tilt bound on paper-limited: {math.degrees(tilt):.1f} deg, a horizontal force of "
          f"{horizontal_authority():.3f} N")


def conditions() -> None:
    from fxtquad.experiments.beyond import CONDITIONS, SEEDS, condition_scenario

    names = ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-fxo", "fxt-ibs-sat", "fxt-ibs-sat-do", "fxt-ibs-sat-fxo")
    print("\n5. position RMS after 10 s of the 100-s spiral [m], median over seeds; (k of n): k of the n seeds "
          "failed by the report's rule (the `failed` metric: did not complete, or more than 2 m off), and the median "
          "then includes them, as the report's observer table does; a flip (tilt >= 60 deg) is marked 'flip'")
    print(f"   {'condition':<14}" + "".join(f"{n:>24}" for n in names))
    for cond, (_, _, random) in CONDITIONS.items():
        cells = []
        for n in names:
            vals, fails, flips = [], 0, 0
            seeds = SEEDS if random else SEEDS[:1]
            for seed in seeds:
                r = fxtquad.simulate(condition_scenario(cond, seed), n)
                fails += bool(r.metrics["failed"])
                flips += not (r.status.value == "completed" and r.metrics["max_tilt"] < math.radians(60.0))
                vals.append(r.metrics["position_rms_after"])
            med = statistics.median(vals)
            note = (f" ({fails} of {len(seeds)}{', flip' if flips else ''})" if fails else "")
            cells.append(f"{med:.3g}{note}")
        print(f"   {cond:<14}" + "".join(f"{c:>24}" for c in cells))


def _step_flight(name, preset, duration):
    sc = load_scenario("hover").with_changes(
        vehicle={"preset": preset}, scenario={"duration": duration},
        disturbance={"force": {"kind": "step", "start": 5.0, "value": [FORCE, 0.0, 0.0]}})
    return fxtquad.simulate(sc, name)


def hover() -> None:
    from fxtquad.metrics import recovery_time

    print(f"\n6. hover, {FORCE} N step along x at t = 5 s: peak position error, time back within 10 mm and 1 mm "
          "for good (recovery_time), largest error over the last 2 s")
    print(f"   {'preset':<14}{'controller':<17}{'status':>10}{'peak [m]':>11}{'to 10 mm [s]':>14}"
          f"{'to 1 mm [s]':>13}{'steady [m]':>12}")
    for preset, names, duration in (("paper", ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-fxo"), 15.0),
                                    ("paper-limited", ("fxt-ibs-sat", "fxt-ibs-sat-do", "fxt-ibs-sat-fxo"), 30.0)):
        for n in names:
            r = _step_flight(n, preset, duration)
            e = np.linalg.norm(r.position - r.references[:, :3], axis=1)
            print(f"   {preset:<14}{n:<17}{r.status.value:>10}{e.max():>11.3g}"
                  f"{recovery_time(r.t, r.position - r.references[:, :3], [5.0], 0.01):>14.3g}"
                  f"{recovery_time(r.t, r.position - r.references[:, :3], [5.0], 1e-3):>13.3g}"
                  f"{e[r.t >= r.t[-1] - 2.0].max():>12.2g}")


def sines() -> None:
    from fxtquad.control.observer import ObserverGains, residual_bound
    from fxtquad.experiments.observer import open_loop_errors

    print("\n7. the ESO on a sine disturbance d = A sin(2 pi f t) (x channel, exact rate, 1-ms Euler steps): largest "
          "|d - d_hat| over t >= 2 s as a share of A, and residual_bound (2 sqrt(30) (2 pi f)^2 A / w0^2) as a share of A")
    print(f"   {'f [Hz]':>7}" + "".join(f"{'w0=' + format(b, 'g') + ' measured':>20}{'bound':>9}" for b in (30.0, 150.0)))
    for f in (0.1, 0.2, 0.3, 0.35, 0.4, 0.5, 1.0):
        om = 2.0 * math.pi * f
        cells = []
        for bw in (30.0, 150.0):
            gn = ObserverGains(obs_bw_pos=bw)
            ts, err = open_loop_errors("eso", lambda t: (math.sin(om * t), (1.0 - math.cos(om * t)) / om),
                                       dt=1e-3, duration=2.0 + 2.0 / f, gains=gn)
            cells.append(f"{100 * np.abs(err[ts >= 2.0]).max():>19.2f}%{100 * residual_bound(gn, accel_max=om * om):>8.2f}%")
        print(f"   {f:>7g}" + "".join(cells))


def delay() -> None:
    from fxtquad.experiments.beyond import condition_scenario

    print("\n8. fxt-ibs-fxo on the 'sensors' condition (200 Hz, 5 ms delay, noise), 100-s spiral, seeds 0-10, "
          "against the attitude bound fxo_time_att")
    for t_att in (0.2, 0.25, 0.3):
        ctrl = make_controller("fxt-ibs-fxo", {"fxo_time_att": t_att})
        flown = [fxtquad.simulate(condition_scenario("sensors", seed), ctrl) for seed in range(11)]
        ok = [r.status.value == "completed" and r.metrics["max_tilt"] < math.radians(60.0) for r in flown]
        print(f"   fxo_time_att = {t_att:g} s: {sum(ok)} of {len(ok)} seeds fly (failed seeds: "
              f"{[s for s, o in enumerate(ok) if not o]})")


def hummingbird() -> None:
    print("\n9. where fxt-ibs-do once flipped: the spiral on real-motor presets, fxt-ibs-do / fxt-ibs-fxo beside fxt-ibs")
    print(f"   {'flight':<34}{'controller':<14}{'status':>12}{'max tilt [deg]':>16}{'position RMS [m]':>18}")
    for preset, duration in (("hummingbird", 100.0), ("hummingbird", 20.0), ("crazyflie", 20.0),
                             ("paper-limited", 20.0)):
        sc = load_scenario("spiral").with_changes(vehicle={"preset": preset}, scenario={"duration": duration})
        for n in ("fxt-ibs", "fxt-ibs-do", "fxt-ibs-fxo"):
            r = fxtquad.simulate(sc, n)
            print(f"   {preset + f', {duration:g}-s spiral':<34}{n:<14}{r.status.value:>12}"
                  f"{math.degrees(r.metrics['max_tilt']):>16.1f}{r.metrics['position_rms']:>18.3g}")


if __name__ == "__main__":
    table = (("cost", per_step), ("noise", noise_curve), ("settling", settling), ("steps", steps),
             ("gusts", gusts), ("conditions", conditions), ("hover", hover), ("sines", sines), ("delay", delay),
             ("hummingbird", hummingbird))
    args = sys.argv[1:]
    record = None
    if "--record" in args:  # --record JSON: the cost table into docs/data/benchmarks.json
        i = args.index("--record")
        if i + 1 >= len(args):
            sys.exit("bench_observer.py: --record needs a file (docs/data/benchmarks.json)")
        record, args = args[i + 1], args[:i] + args[i + 2:]
    parts = args or [name for name, _ in table]
    for part, fn in table:
        if part in parts:
            fn(record=record) if fn is per_step else fn()
