"""Speed of the Gymnasium environments: env steps per second, single and vectorised.

Run from the repository root (on a quiet machine: check ``uptime``)::

    python benchmarks/bench_gym.py [--repeat 7] [--steps 3000] [--vector 256]

Every case is the registered ``fxtquad/Hover-v0`` (crazyflie, dt = 1 ms, control at 100 Hz:
10 engine steps per env step, episodes of 5 s) unless it says otherwise; ``--steps`` env steps
(vector: ``--steps / 10`` vector steps of ``--vector`` vehicles), ``--repeat`` times, resets
included where the actions end episodes. Two rates are printed:

* ``median`` (the target's measure): every ``step()`` and every ``reset()`` is timed alone, and
  the rate is the steps divided by (steps x the median step time + resets x the median reset
  time). A shared machine deschedules a process for milliseconds at a time, which no median of
  single calls sees; this is what a quiet machine gives.
* ``whole runs``: the median over repeats of the wall time of the whole run, as this machine
  gave it, preemptions included.

* ``hover action``: the constant action that holds the model's weight (no feedback: the
  vehicle drifts out of the 2 m box after ~2 s, so an episode starts every ~200 steps);
* ``random actions``: uniform in [-1, 1] (the vehicle tips over within ~0.1-0.5 s: many resets);
* ``windy + sensors``: the random blocks on (Dryden turbulence, a noisy delayed sensor), whose
  numbers are drawn again at every reset.

The baseline measured in the same run: Gymnasium's ``SyncVectorEnv`` over single environments
(what the vector environment replaces). Targets: single >= 20,000 env steps/s, vector (256)
>= 200,000 (``--record FILE`` stores the table, judged only at 256 vehicles).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

TARGET_SINGLE = 20_000
TARGET_VECTOR = 200_000
#: The vector environment's size the vector target is set for.
TARGET_VECTOR_SIZE = 256
WINDY_SENSORS = {"wind": {"mean": [1.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "light", "altitude": 10.0},
                 "aero": {"drag": [0.01, 0.01, 0.02]},
                 "sensors": {"rate": 200.0, "delay": 0.005, "position_noise": 0.002, "velocity_noise": 0.01,
                             "attitude_noise": 0.002, "rate_noise": 0.01}}
CONFIGS = (({}, ""), ({"action": "motors"}, ", motors"), ({"changes": WINDY_SENSORS}, ", windy + sensors"))


def _call_us(fn, n, repeat):
    """Median time of one call of ``fn()`` [us] over ``repeat`` runs of ``n`` calls (after one warm-up run)."""
    times = []
    for r in range(repeat + 1):
        for _ in range(n):
            t0 = time.perf_counter()
            fn()
            if r:
                times.append(time.perf_counter() - t0)
    return 1e6 * statistics.median(times)


def _rates(step, reset, actions, vehicles, repeat):
    """(median-based rate, whole-run rate) of env steps per second (module docstring)."""
    step_t, reset_t, runs = [], [], []
    resets = 0
    for r in range(repeat + 1):  # the first run warms up
        n_resets = 0
        t_run = time.perf_counter()
        for a in actions:
            t0 = time.perf_counter()
            ended = step(a)
            t1 = time.perf_counter()
            step_t.append(t1 - t0)
            if ended:
                reset()
                reset_t.append(time.perf_counter() - t1)
                n_resets += 1
        if r:
            runs.append(time.perf_counter() - t_run)
            resets += n_resets
        else:
            step_t.clear()
            reset_t.clear()
    n = len(actions) * repeat
    cost = n * statistics.median(step_t) + (resets * statistics.median(reset_t) if resets else 0.0)
    return n * vehicles / cost, len(actions) * vehicles / statistics.median(runs)


def _single(env, actions, repeat):
    env.reset(seed=0)

    def step(a):
        _, _, term, trunc, _ = env.step(a)
        return term or trunc
    return _rates(step, env.reset, actions, 1, repeat)


def _vector(venv, actions, repeat):
    venv.reset(seed=0)

    def step(a):
        venv.step(a)
        return False  # autoreset: the resets are inside the steps
    return _rates(step, None, actions, venv.num_envs, repeat)


def _actions(kind, hover, n, shape):
    if kind == "hover action":
        return [hover] * n if len(shape) == 1 else [np.tile(hover, (shape[0], 1))] * n
    rng = np.random.default_rng(0)
    return list(rng.uniform(-1.0, 1.0, (n, *shape)).astype(np.float32))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--steps", type=int, default=3000, help="env steps per run")
    ap.add_argument("--vector", type=int, default=256, help="vehicles of the vector environment")
    ap.add_argument("--record", metavar="JSON", help="store the table as the record 'gym' in this file "
                    "(docs/data/benchmarks.json: the docs' table and its verdicts are generated from it)")
    args = ap.parse_args(argv)
    import gymnasium as gym

    import fxtquad.envs as E

    load0 = os.getloadavg()[0]
    print(f"load average {load0:.2f} on {os.cpu_count()} cores; {args.repeat} runs per case")
    rows = []
    env = E.QuadEnv()
    hover = env.setup.hover_action
    n = args.steps
    for config, label in CONFIGS:
        e = E.QuadEnv(**config)
        for kind in ("hover action", "random actions"):
            rate, whole = _single(e, _actions(kind, e.setup.hover_action, n, (4,)), args.repeat)
            rows.append((f"single, {kind}{label}", rate, whole, TARGET_SINGLE))
    nv = args.vector
    m = max(1, n // 10)
    for config, label in CONFIGS:
        v = E.QuadVectorEnv(nv, **config)
        for kind in ("hover action", "random actions"):
            rate, whole = _vector(v, _actions(kind, v.setup.hover_action, m, (nv, 4)), args.repeat)
            rows.append((f"vector of {nv}, {kind}{label}", rate, whole,
                         TARGET_VECTOR if nv == TARGET_VECTOR_SIZE else None))
    # baseline: Gymnasium's own vectorisation of the single environment
    sync = gym.vector.SyncVectorEnv([lambda: E.QuadEnv()] * 16)
    acts = _actions("random actions", hover, m, (16, 4))
    rate, whole = _vector(sync, acts, args.repeat)
    rows.append(("baseline: SyncVectorEnv of 16 single envs, random actions", rate, whole, None))

    print(f"\n{'case':<58} {'env steps/s':>12} {'whole runs':>11}  target (on the median)")
    for name, rate, whole, target in rows:
        verdict = "" if target is None else (f">= {target:,}: " + ("met" if rate >= target else "NOT met"))
        print(f"{name:<58} {rate:>12,.0f} {whole:>11,.0f}  {verdict}")
    if args.record:
        from fxtquad.reporting.benchmarks import write_record

        opts = {"--repeat": (args.repeat, 7), "--steps": (args.steps, 3000), "--vector": (args.vector, TARGET_VECTOR_SIZE)}
        command = "python benchmarks/bench_gym.py" + "".join(f" {k} {v}" for k, (v, d) in opts.items() if v != d)
        write_record(args.record, "gym", command=command, columns=["env steps/s", "whole runs"],
                     load=[round(load0, 2), round(os.getloadavg()[0], 2)],
                     note=("`fxtquad/Hover-v0`, crazyflie, thrust-rates, dt = 1 ms, control at 100 Hz; env steps/s from "
                           "the median step and reset times, whole runs with preemptions included."),
                     rows=[{"what": name, "values": [rate, whole], "spec": ",.0f",
                            **({} if target is None else {"judge": "env steps/s", "target": target, "sense": ">=",
                                                          "unit": "steps/s"})} for name, rate, whole, target in rows])
        print(f"recorded in {args.record}")

    print("\nper episode start (reset), median [us]:")
    for config, label in (({}, "nominal"), ({"changes": WINDY_SENSORS}, "windy + sensors")):
        e = E.QuadEnv(**config)
        e.reset(seed=0)
        print(f"  {label:<20} {_call_us(e.reset, 200, args.repeat):8.1f}")

    return 0


if __name__ == "__main__":
    raise SystemExit(main())
