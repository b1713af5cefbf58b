"""Campaign throughput benchmark: drone-steps per second of a campaign on this machine.

Run from the repository root::

    python benchmarks/bench_campaign.py [--flights N] [--duration S] [--workers W] [--repeat R]

Two cases, both the paper's spiral with ``fxt-ibs`` at dt = 1 ms (issue 9's targets):

* ``ideal``: the shipped ``spiral`` (target >= 10 M drone-steps/s on 2 cores);
* ``real``: the same with a 10 ms motor lag (on the paper's vehicle), 3 m/s wind with moderate
  Dryden turbulence and the windy-spiral's sensor (target >= 5 M drone-steps/s).

For each: (a) ``run_campaign`` end to end (chunks of flights in worker processes, each chunk
one call of the batch engine with metrics online, rows committed to SQLite), with metrics
over every step (``log_every = 1``, what ``simulate()`` reports) and over every 10th;
(b) the batch engine alone (``fly_batch``, set-up included) in this process, on one core;
(c) the compiled loop alone (``engine.run``, no logging, no metrics) on one core. Then, for
the ideal case, what one step costs block by block (ns per call, compiled, median): the
reference, one plant right-hand side (RK4 calls it 4 times), the controller and the online
metrics of one row. Medians of ``--repeat`` runs; drone-steps are the steps actually flown;
the ratio is to the issue's target.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time

# a 10 ms motor lag: fxt-ibs diverges on the ideal vehicle with 20 ms or more (and then flies fewer steps)
REAL = {"actuators": {"time_constant": 0.01},
        "wind": {"mean": [3.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "moderate"},
        "sensors": {"rate": 200.0, "delay": 0.005, "position_noise": 0.001, "velocity_noise": 0.01,
                    "attitude_noise": 0.002, "rate_noise": 0.01}}
TARGETS = {"ideal": 10e6, "real": 5e6}
#: The campaign the targets are set for: 1000 flights of 100 s.
TARGET_FLIGHTS, TARGET_DURATION = 1000, 100.0


def campaign_data(case: str, flights: int, duration: float, log_every: int) -> dict:
    sets = {"scenario.duration": duration, "output.log_every": log_every}
    if case == "real":
        for table, vals in REAL.items():
            sets[table] = vals
    return {"campaign": {"name": f"bench-{case}", "base": "spiral", "controllers": ["fxt-ibs"], "samples": flights,
                         "seed": 1},
            "set": sets, "random": {"initial.position": {"normal": {"mean": [0.0, 8.0, -8.0], "std": [0.1] * 3}}}}


def bench_campaign(case, flights, duration, log_every, workers, repeat):
    from fxtquad.campaign import campaign_from_data
    from fxtquad.campaign.runner import run_campaign

    from fxtquad.campaign.store import Store

    camp = campaign_from_data(campaign_data(case, flights, duration, log_every))
    dt = camp.sample(0).scenario.scenario.dt
    times = []
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = run_campaign(camp, tmp, workers=workers)
            times.append(time.perf_counter() - t0)
            assert res.complete
            st = Store.open(tmp)
            rows = st.rows()
            st.close()
    steps = sum(round(r["duration"] / dt) for r in rows)
    completed = sum(r["status"] == "completed" for r in rows)
    t = statistics.median(times)
    return t, steps / t, completed


def bench_batch(case, flights, duration, repeat):
    from fxtquad.campaign import campaign_from_data
    from fxtquad.simulation.batch import fly_batch

    camp = campaign_from_data(campaign_data(case, flights, duration, 1))
    jobs = [(camp.sample(k).scenario, "fxt-ibs") for k in range(flights)]
    fly_batch(jobs[:1])
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        res = fly_batch(jobs)
        times.append(time.perf_counter() - t0)
    steps = sum(r.steps for r in res)
    t = statistics.median(times)
    return t, steps / t, sum(r.status.value == "completed" for r in res)


def bench_loop(case, duration, repeat):
    from fxtquad.campaign import campaign_from_data
    from fxtquad.control import make_controller
    from fxtquad.simulation import engine
    from fxtquad.simulation.flight import wire

    camp = campaign_from_data(campaign_data(case, 1, duration, 1))
    sc = camp.sample(0).scenario.resolved()
    ctrl = make_controller("fxt-ibs")
    n = sc.n_steps
    engine.run(wire(sc, ctrl), n, n)
    times = []
    for _ in range(max(3, repeat)):
        t0 = time.perf_counter()
        flight = wire(sc, ctrl)  # noise generation and set-up included: a campaign pays it per flight
        out = engine.run(flight, n, n)
        times.append(time.perf_counter() - t0)
    t = statistics.median(times)
    return t, out.steps / t, int(out.status == engine.STATUS_COMPLETED)


def breakdown(n=100_000, repeat=5):
    """ns per call of each block of the ideal fxt-ibs spiral step, compiled."""
    import numba
    import numpy as np

    from fxtquad.control import make_controller
    from fxtquad.metrics.online import accumulate, metric_params, new_accumulator
    from fxtquad.scenario.config import load_scenario
    from fxtquad.simulation import simulate
    from fxtquad.simulation.flight import wire

    sc = load_scenario("spiral").resolved()
    f = wire(sc, make_controller("fxt-ibs"))
    ks = f.kernels()  # block_kernels() order: plant first, controller and reference last
    plant, ctrl, ref = ks[0], ks[-2], ks[-1]
    res = simulate(sc, "fxt-ibs")
    T, Y, R, U = (np.ascontiguousarray(a) for a in (res.t, res.states, res.references, res.inputs))
    AUX, F, XC = (np.ascontiguousarray(a) for a in (res.desired_attitude, res.motor_forces, res.controller_states))
    m = min(n, len(T))

    @numba.njit
    def b_ref(ref, pr, T, m):
        r = np.zeros(18)
        s = 0.0
        for k in range(m):
            ref(T[k], pr, r)
            s += r[0]
        return s

    @numba.njit
    def b_plant(plant, pp, Y, U, m):
        uin = np.zeros(13)
        dx = np.zeros(12)
        s = 0.0
        for k in range(m):
            for i in range(4):
                uin[i] = U[k, i]
            plant(0.0, Y[k], uin, pp, dx)
            s += dx[5]
        return s

    @numba.njit
    def b_ctrl(ctrl, pc, T, Y, XC, R, m):
        u = np.zeros(4)
        dxc = np.zeros(XC.shape[1])
        aux = np.zeros(2)
        s = 0.0
        for k in range(m):
            ctrl(T[k], Y[k], XC[k], R[k], pc, u, dxc, aux)
            s += u[0]
        return s

    @numba.njit
    def b_acc(T, Y, R, U, AUX, F, mp, ev, acc, m):
        for k in range(m):
            accumulate(T[k], Y[k], R[k], U[k], AUX[k], F[k], mp, ev, acc)
        return acc[0]

    mp, ev = metric_params(f.vehicle, f.actuator.signals, [])
    calls = {"reference": lambda: b_ref(ref, f.reference.params, T, m),
             "plant right-hand side (x4 per step)": lambda: b_plant(plant, f.plant.params, Y, U, m),
             "controller fxt-ibs": lambda: b_ctrl(ctrl, f.controller_params, T, Y, XC, R, m),
             "online metrics, one row (one call)": lambda: b_acc(T, Y, R, U, AUX, F, mp, ev, new_accumulator(1)[0], m)}
    out = {}
    for name, call in calls.items():
        call()
        times = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            call()
            times.append(time.perf_counter() - t0)
        out[name] = statistics.median(times) / m * 1e9
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=100)
    ap.add_argument("--duration", type=float, default=100.0)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--record", metavar="JSON", help="store the throughputs as the record 'campaign' in this file "
                    "(docs/data/benchmarks.json; the docs' table is generated from it)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    rows = {}
    print(f"{args.flights} flights of {args.duration:g} s at dt = 1 ms, fxt-ibs; medians of {args.repeat}")
    print(f"{'case':6} {'path':34} {'seconds':>9} {'completed':>9} {'drone-steps/s':>14} {'/target':>8}")
    for case in ("ideal", "real"):
        for log_every in (1, 10):
            t, rate, ok = bench_campaign(case, args.flights, args.duration, log_every, args.workers, args.repeat)
            print(f"{case:6} {'campaign, log_every=' + str(log_every):34} {t:9.2f} {ok:9d} {rate:14.4g} "
                  f"{rate / TARGETS[case]:8.3f}")
            rows.setdefault(case, []).append(rate)
        nb = min(args.flights, 20)
        t, rate, ok = bench_batch(case, nb, args.duration, args.repeat)
        print(f"{case:6} {f'batch engine alone, {nb} flights, 1 core':34} {t:9.3f} {ok:9d} {rate:14.4g} "
              f"{rate / TARGETS[case]:8.3f}")
        rows[case].append(rate)
        t, loop_rate, ok = bench_loop(case, args.duration, args.repeat)
        print(f"{case:6} {'compiled loop alone, 1 core':34} {t:9.3f} {ok:9d} {loop_rate:14.4g} "
              f"{loop_rate / TARGETS[case]:8.3f}")
        rows[case].append(loop_rate)
        print(f"{case:6} per step, 1 core: batch engine {1e9 / rate:.0f} ns, bare loop {1e9 / loop_rate:.0f} ns "
              f"(online metrics and per-flight set-up: {1e9 / rate - 1e9 / loop_rate:.0f} ns)")
    if args.record:
        from fxtquad.reporting.benchmarks import write_record

        what = {"ideal": "ideal spiral, `fxt-ibs`", "real": "+ 10 ms motor lag, 3 m/s wind + moderate Dryden, sensors"}
        at_target = args.flights >= TARGET_FLIGHTS and args.duration == TARGET_DURATION
        opts = {"--flights": (args.flights, 100), "--duration": (args.duration, 100.0), "--workers": (args.workers, None),
                "--repeat": (args.repeat, 3)}
        write_record(args.record, "campaign", command="python benchmarks/bench_campaign.py"
                     + "".join(f" {k} {v:g}" if isinstance(v, float) else f" {k} {v}"
                               for k, (v, d) in opts.items() if v != d),
                     columns=["campaign, metrics every step [steps/s]", "campaign, log_every = 10 [steps/s]",
                              "batch engine alone, 1 core [steps/s]", "compiled loop alone, 1 core [steps/s]"],
                     load=[round(load0, 2), round(os.getloadavg()[0], 2)],
                     note=f"{args.flights} flights of {args.duration:g} s at dt = 1 ms, medians of {args.repeat}."
                     + ("" if at_target else f" The targets are set for {TARGET_FLIGHTS} flights of "
                        f"{TARGET_DURATION:g} s, so this run is not judged."),
                     rows=[{"what": what[c], "values": v, "spec": ",.0f",
                            **({"judge": "campaign, metrics every step [steps/s]", "target": TARGETS[c], "sense": ">=",
                                "unit": "steps/s"} if at_target else {})} for c, v in rows.items()])
        print(f"recorded in {args.record}")
    print("\none ideal fxt-ibs step, block by block (ns per call, compiled, median):")
    for name, ns in breakdown().items():
        print(f"  {name:40} {ns:7.1f}")


if __name__ == "__main__":
    main()
