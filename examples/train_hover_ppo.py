"""Train a PPO hover policy on ``fxtquad/Hover-v0`` with Stable-Baselines3, then judge it beside the built-in laws.

Run from the repository root (needs the ``gym`` and ``rl`` extras)::

    pip install '.[gym,rl]'
    python examples/train_hover_ppo.py --out out/ppo-hover            # 1.5 M steps: 8 min on a busy 2-core machine
    python examples/train_hover_ppo.py --out out/ppo-hover --steps 200000   # a first look

Writes ``OUT/policy.zip`` (the Stable-Baselines3 model), ``OUT/training.json`` (steps, minutes,
mean episode return as it went) and ``OUT/evaluation.json``, and prints the evaluation: the
trained policy, flown as a controller (``fxtquad.envs.PolicyController``) through
``fxtquad.simulate`` on held-out episodes (seeds never trained on: root 10**6), beside ``pid`` and
``fxt-ibs-sat`` flying the very same scenarios (same vehicle, initial offsets, sensors: none),
and the constant hover action as the floor. The task: the ``crazyflie`` preset (real motors,
72 ms lag), thrust + body-rate actions at 100 Hz, 5-s episodes from offsets of up to 0.5 m,
0.2 m/s, 0.1 rad and 0.1 rad/s per axis.
"""

from __future__ import annotations

import argparse
import json
import shutil
import time
from pathlib import Path

import numpy as np

ENV_ID = "fxtquad/Hover-v0"
EVAL_ROOT = 10**6  # the evaluation's episode seeds: never among the training's (make_vec_env seeds 0..n-1)


def _train(args, out: Path) -> dict:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env

    import gymnasium as gym

    import fxtquad.envs  # noqa: F401  (registers the ids)

    torch.set_num_threads(args.threads)
    env = make_vec_env(lambda: gym.make(ENV_ID), n_envs=args.envs, seed=args.seed)
    model = PPO("MlpPolicy", env, n_steps=512, batch_size=2048, n_epochs=10, learning_rate=3e-4, gamma=0.99,
                gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
                policy_kwargs={"net_arch": [128, 128], "log_std_init": -1.0},
                seed=args.seed, device="cpu", verbose=0)
    history = []
    t0 = time.perf_counter()

    class Progress(BaseCallback):
        def _on_rollout_end(self):
            infos = list(self.model.ep_info_buffer)
            if infos:
                ret = float(np.mean([e["r"] for e in infos]))
                length = float(np.mean([e["l"] for e in infos]))
                minutes = (time.perf_counter() - t0) / 60
                history.append({"steps": self.num_timesteps, "minutes": round(minutes, 2),
                                "mean_return": round(ret, 2), "mean_length": round(length, 1)})
                if len(history) % 10 == 1:
                    print(f"  {self.num_timesteps:>9,} steps  {minutes:5.1f} min  mean return {ret:7.1f}  "
                          f"mean length {length:5.1f} of 500", flush=True)

        def _on_step(self):
            return True

    model.learn(total_timesteps=args.steps, callback=Progress())
    minutes = (time.perf_counter() - t0) / 60
    model.save(out / "policy.zip")
    info = {"env": ENV_ID, "steps": model.num_timesteps, "minutes": round(minutes, 2), "envs": args.envs,
            "seed": args.seed, "threads": args.threads, "history": history}
    (out / "training.json").write_text(json.dumps(info, indent=1))
    print(f"trained {model.num_timesteps:,} steps in {minutes:.1f} min")
    return info


def _evaluate(args, out: Path) -> dict:
    import gymnasium as gym

    import fxtquad
    from fxtquad.envs import PolicyController
    from fxtquad.plant.quadrotor import X, Y, Z

    env = gym.make(ENV_ID).unwrapped
    trained = PolicyController(str(out / "policy.zip"))  # the zip, as a user would fly it
    hover = PolicyController(lambda obs: env.setup.hover_action)
    returns = []
    for k in range(args.eval_episodes):  # the environment's own return of the trained policy
        obs, _ = env.reset(seed=EVAL_ROOT) if k == 0 else env.reset()
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(trained.policy(obs))
            total += r
            done = term or trunc
        returns.append(total)
    rows = {}
    contenders = (("PPO policy", trained), ("hover action", hover), ("pid", "pid"), ("fxt-ibs-sat", "fxt-ibs-sat"))
    for name, ctrl in contenders:
        ms = []
        for k in range(args.eval_episodes):
            res = fxtquad.simulate(env.setup.episode_scenario(EVAL_ROOT, k), ctrl)
            m = res.metrics
            final = float(np.linalg.norm(res.states[-1, [X, Y, Z]] - res.references[-1, :3]))
            ms.append((res.status.value == "completed" and m["max_position_error"] <= 2.0, m["position_rms"],
                       m["max_position_error"], final, m["max_tilt"]))
        ok, rms, peak, final, tilt = (np.array(c, dtype=float) for c in zip(*ms))
        rows[name] = {"success": int(ok.sum()), "of": len(ms), "position_rms_median": float(np.median(rms)),
                      "max_error_median": float(np.median(peak)), "final_error_median": float(np.median(final)),
                      "max_tilt_median_deg": float(np.degrees(np.median(tilt)))}
    report = {"episodes": args.eval_episodes, "root": EVAL_ROOT, "policy_mean_return": float(np.mean(returns)),
              "controllers": rows}
    (out / "evaluation.json").write_text(json.dumps(report, indent=1))
    print(f"\nheld-out episodes: {args.eval_episodes} (root {EVAL_ROOT}); the policy's mean return "
          f"{np.mean(returns):.1f} of at most 500")
    print(f"{'controller':<14} {'success':>8} {'position RMS [m]':>17} {'max error [m]':>14} {'final error [m]':>16} "
          f"{'max tilt [deg]':>15}   (medians)")
    for name, r in rows.items():
        print(f"{name:<14} {r['success']:>4}/{r['of']:<3} {r['position_rms_median']:>17.4f} "
              f"{r['max_error_median']:>14.4f} {r['final_error_median']:>16.4f} {r['max_tilt_median_deg']:>15.1f}")
    return report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, default=1_500_000, help="environment steps to train")
    ap.add_argument("--envs", type=int, default=16, help="environments sampled in parallel (in one process)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (more than one on a busy 2-core machine was 17x slower: measured)")
    ap.add_argument("--eval-episodes", type=int, default=20)
    ap.add_argument("--out", type=Path, default=Path("out/ppo-hover"))
    ap.add_argument("--evaluate-only", action="store_true", help="evaluate OUT/policy.zip again without training")
    args = ap.parse_args(argv)
    from fxtquad.outputs import staged_output

    # OUT is written whole or not at all (a killed run leaves the previous output as it was)
    with staged_output(args.out, command="examples/train_hover_ppo.py") as tmp:
        if args.evaluate_only:
            for name in ("policy.zip", "training.json"):
                shutil.copy2(args.out / name, tmp / name)
        else:
            _train(args, tmp)
        _evaluate(args, tmp)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
