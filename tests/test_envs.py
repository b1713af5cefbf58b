"""The Gymnasium environments hold to their interface and to their documented definitions.

* the clients that define the interface accept every registered id (Gymnasium's ``check_env``;
  Stable-Baselines3's when it is installed);
* an episode is a function of its seed (bit for bit), its rows are those ``wire()`` builds for
  the episode's scenario, and flying that scenario with the policy as a controller through
  ``simulate()`` is the same flight;
* the vector environment is N single environments (``SyncVectorEnv``), whatever N, in both
  autoreset modes;
* observation, action mapping, reward, termination and the rate loop follow their definitions
  (docs/gym.md), computed here independently.
"""

from __future__ import annotations

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import fxtquad.envs as E
from fxtquad.actuators.motors import motor_forces_of
from fxtquad.campaign.spec import flight_seed
from fxtquad.control.rate_loop import RateLoopGains
from fxtquad.errors import InputError
from fxtquad.plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
from fxtquad.plant.vehicle import get_vehicle
from fxtquad.simulation import simulate
from fxtquad.simulation.engine import flight_arrays as _arrays
from fxtquad.simulation.flight import wire

#: Random blocks on (turbulence, a noisy delayed sensor), so that seeds matter.
WINDY_SENSORS = {"wind": {"mean": [1.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "light", "altitude": 10.0},
                 "aero": {"drag": [0.01, 0.01, 0.02]},
                 "sensors": {"rate": 200.0, "delay": 0.005, "position_noise": 0.002, "velocity_noise": 0.01,
                             "attitude_noise": 0.002, "rate_noise": 0.01}}
#: An input delay and a rotor fault: the actuator's parameters hold the first command (its delay line).
DELAY_FAULT = {"actuators": {"delay": 0.01}, "faults": {"motors": [2], "efficiency": 0.8, "start": 0.5}}
ZERO_SPREAD = {"position": [0.0] * 3, "velocity": [0.0] * 3, "attitude": [0.0] * 3, "rates": [0.0] * 3}
ARRAY_NAMES = ("PP", "PA", "PE", "PS", "PC", "PR", "X0", "XA0", "XC0", "SE0", "SS0", "SA0", "U0", "BOUNDS", "SCHED")


def _no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fn(*args, **kwargs)
    return [str(w.message) for w in caught]


# --- policies the tests fly -----------------------------------------------------------------
class RatesPD:
    """Hover by thrust + body rates: PD on the observation (a crude law, good enough to stay up)."""

    def __init__(self, setup):
        self.a_h = float(setup.hover_action[0])
        self.max_rates = np.array(setup.config.max_rates)

    def __call__(self, obs):
        e, v, att = obs[0:3], obs[3:6], obs[6:9]
        acc = -2.0 * e - 1.5 * v
        rates = np.array([6.0 * (-acc[1] / 9.81 - att[0]), 6.0 * (acc[0] / 9.81 - att[1]), -2.0 * att[2]])
        return np.concatenate([[self.a_h + acc[2] / 9.81], rates / self.max_rates]).astype(np.float32)


class MotorsPD:
    """Hover by motor forces: PD thrust and moments, eq. 5 inverted with the model's arm."""

    def __init__(self, setup):
        m = setup.model
        self.m, self.g, self.l, self.J = m.m, m.g, m.l, np.array([m.Jx, m.Jy, m.Jz])
        self.lo, self.hi = m.force_floor, m.force_limit

    def __call__(self, obs):
        e, v, att, w = obs[0:3], obs[3:6], obs[6:9], obs[9:12]
        acc = -2.0 * e - 1.5 * v
        att_d = np.array([-acc[1] / self.g, acc[0] / self.g, 0.0])
        tau = self.J * (4.0 * (att_d - att) - 3.0 * w)
        f = motor_forces_of([self.m * (self.g + acc[2]), *tau], self.l)
        return (2.0 * (f - self.lo) / (self.hi - self.lo) - 1.0).astype(np.float32)


POLICIES = {"thrust-rates": RatesPD, "motors": MotorsPD}


def _rollout(env, seed, policy=None, actions=None, steps=60):
    """Observations, rewards and flags of ``steps`` steps from ``reset(seed)`` (resetting at an end)."""
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for i in range(steps):
        a = policy(obs) if policy is not None else actions[i]
        obs, r, te, tr, _ = env.step(a)
        out.append(np.concatenate([obs, [r, te, tr]]))
        if te or tr:
            obs, _ = env.reset()
            out.append(obs)
    return out


# --- the interface ----------------------------------------------------------------------------
def test_every_task_is_registered():
    assert set(E.ENV_IDS) == set(E.TASKS)
    assert E.ENV_IDS["hover"] == "fxtquad/Hover-v0" and E.ENV_IDS["figure-eight"] == "fxtquad/FigureEight-v0"
    for env_id in E.ENV_IDS.values():
        assert env_id in gym.registry


@pytest.mark.parametrize("action", E.ACTIONS)
@pytest.mark.parametrize("env_id", list(E.ENV_IDS.values()))
def test_gymnasium_check_env_passes_for_every_registered_id(env_id, action):
    env = gym.make(env_id, action=action)
    assert _no_warnings(check_env, env.unwrapped) == []


def test_stable_baselines3_check_env_passes_for_every_registered_id():
    sb3 = pytest.importorskip("stable_baselines3.common.env_checker", reason="needs the rl extra")
    for env_id in E.ENV_IDS.values():
        for action in E.ACTIONS:
            assert _no_warnings(sb3.check_env, gym.make(env_id, action=action).unwrapped, warn=True) == []


def test_make_vec_gives_the_compiled_vector_env():
    venv = gym.make_vec("fxtquad/Hover-v0", num_envs=4, vectorization_mode="vector_entry_point", action="motors")
    assert isinstance(venv.unwrapped, E.QuadVectorEnv) and venv.num_envs == 4
    obs, _ = venv.reset(seed=1)
    assert obs.shape == (4, E.OBS_SIZE) and obs.dtype == np.float32
    obs, rew, term, trunc, _ = venv.step(np.zeros((4, 4), dtype=np.float32))
    assert rew.shape == term.shape == trunc.shape == (4,) and venv.observation_space.contains(obs)


@pytest.mark.parametrize("fields, match", [
    ({"task": "loop"}, "task: unknown task 'loop'"),
    ({"control_rate": 300.0}, "control_rate"),  # 1 / (300 Hz * 1 ms) is not whole
    ({"episode_length": 0.105}, "episode_length: 0.105 s is not a whole number of control periods"),
    ({"action": "torques"}, "env.action"),
    ({"rewards": {}}, "env.rewards"),
    ({"changes": {"vehicle": {"preset": "x"}}}, "vehicle.preset"),
])
def test_bad_configurations_are_one_line_input_errors(fields, match):
    with pytest.raises(InputError, match=match) as err:
        E.QuadEnv(**fields)
    assert "\n" not in str(err.value)


def test_bad_seeds_are_input_errors():
    env = E.QuadEnv()
    with pytest.raises(InputError, match="seed: expected an integer"):
        env.reset(seed=-1)
    with pytest.raises(InputError, match="seed"):
        E.QuadVectorEnv(2).reset(seed=[1, 2, 3])


# --- seeds ------------------------------------------------------------------------------------
def test_the_same_seed_gives_the_same_episodes_bit_for_bit():
    actions = np.random.default_rng(0).uniform(-0.3, 0.3, (120, 4)).astype(np.float32)
    a = _rollout(E.QuadEnv(changes=WINDY_SENSORS, episode_length=0.5), 5, actions=actions, steps=120)
    b = _rollout(E.QuadEnv(changes=WINDY_SENSORS, episode_length=0.5), 5, actions=actions, steps=120)
    c = _rollout(E.QuadEnv(changes=WINDY_SENSORS, episode_length=0.5), 6, actions=actions, steps=120)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_episodes_follow_the_campaign_seed_rules():
    """Episode (s, K): offsets from SeedSequence(s, spawn_key=(K, 0)), scenario seed flight_seed(s, K)."""
    env = E.QuadEnv()
    env.reset(seed=9)
    env.reset()
    env.reset()
    assert env.episode == (9, 2)
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(9, spawn_key=(2, 0))))
    spread = E.TASKS["hover"].initial
    half = np.zeros(12)
    half[[X, Y, Z]], half[[DX, DY, DZ]] = spread.position, spread.velocity
    half[[PHI, THETA, PSI]], half[[DPHI, DTHETA, DPSI]] = spread.attitude, spread.rates
    start = np.zeros(12)
    start[Z] = 1.0  # the hover task's point
    np.testing.assert_array_equal(env.true_state, start + rng.uniform(-1, 1, 12) * half)
    assert env.episode_scenario().scenario.seed == flight_seed(9, 2)


@pytest.mark.parametrize("action, changes", [
    ("thrust-rates", {}),
    ("motors", WINDY_SENSORS),
    ("thrust-rates", {"plant": {"model": "rigid-body"}, "model": {"mass_scale": 1.2}}),
    ("motors", {"vehicle": {"preset": "paper-limited"}}),
    ("motors", {"vehicle": {"preset": "paper-limited"}, **DELAY_FAULT}),
])
def test_an_episode_is_the_flight_wire_builds_for_its_scenario(action, changes):
    env = E.QuadEnv(action=action, changes=changes)
    s, fl = env.setup, env._fleet
    first = {"XA0", "U0", "SA0"}  # set by the first command (next test): the lag state, a delay line
    for root, k in ((3, 0), (3, 5), (2**40 + 1, 2)):
        fl.start([0], [(root, k)])
        ref = _arrays(wire(s.episode_scenario(root, k), s.controller))
        for name, rows, arr in zip(ARRAY_NAMES, fl._rows, ref):
            if name not in first:
                assert np.array_equal(rows[0], arr), name


@pytest.mark.parametrize("action, changes", [
    ("thrust-rates", {}),  # crazyflie: lagged motors
    ("motors", {}),
    ("thrust-rates", {**WINDY_SENSORS, "actuators": {"time_constant": 0.0}}),
    ("motors", {"plant": {"model": "rigid-body"}, "vehicle": {"preset": "hummingbird"}}),
    ("thrust-rates", DELAY_FAULT),
])
def test_the_policy_flown_by_simulate_is_the_episode(action, changes):
    """simulate(episode scenario, PolicyController(policy)) flies the env's episode: its states at the pauses."""
    env = E.QuadEnv(action=action, changes=changes, episode_length=2.0)
    policy = POLICIES[action](env.setup)
    obs, _ = env.reset(seed=11)
    states, steps = [env.true_state], [0]
    for _ in range(200):
        obs, _, term, trunc, _ = env.step(policy(obs))
        states.append(env.true_state)
        steps.append(int(env._fleet.k[0]))
        if term or trunc:
            break
    assert len(steps) > 60, "the test policy should hold the vehicle past the fault (0.5 s)"
    res = simulate(env.episode_scenario(), env.policy_controller(policy))
    assert res.status.value == "completed"
    # the same flight, up to the last bits of the uncompiled (simulate) against the compiled (env) loop
    np.testing.assert_allclose(res.states[steps], np.array(states), rtol=1e-12, atol=1e-12)


# --- the vector environment ------------------------------------------------------------------
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP])
def test_the_vector_env_is_n_single_envs(mode):
    fields = {"episode_length": 0.3, "changes": WINDY_SENSORS}  # truncations every 30 steps, terminations
    n = 3
    venv = E.QuadVectorEnv(n, autoreset_mode=mode, **fields)
    sync = SyncVectorEnv([lambda: E.QuadEnv(**fields)] * n, autoreset_mode=mode)
    rng = np.random.default_rng(1)
    o1, _ = venv.reset(seed=7)
    o2, _ = sync.reset(seed=7)
    assert np.array_equal(o1, o2)
    ends = 0
    for _ in range(90):
        a = (rng.uniform(-0.6, 0.6, (n, 4)) + venv.setup.hover_action).astype(np.float32)
        r1, r2 = venv.step(a), sync.step(a)
        for x, y in zip(r1[:4], r2[:4]):
            assert np.array_equal(x, y)
        ends += int(np.sum(r1[2] | r1[3]))
        if mode == AutoresetMode.SAME_STEP:
            i1, i2 = r1[4], r2[4]
            assert np.array_equal(i1.get("_final_obs", np.zeros(n, bool)), i2.get("_final_obs", np.zeros(n, bool)))
            for i in np.flatnonzero(i1.get("_final_obs", np.zeros(n, bool))):
                assert np.array_equal(i1["final_obs"][i], i2["final_obs"][i])
    assert ends >= 6  # the autoreset was exercised


def test_episodes_do_not_depend_on_the_vector_size():
    rng = np.random.default_rng(2)
    actions = rng.uniform(-0.5, 0.5, (60, 6, 4)).astype(np.float32)
    small, large = E.QuadVectorEnv(2, episode_length=0.2), E.QuadVectorEnv(6, episode_length=0.2)
    a, b = small.reset(seed=3)[0], large.reset(seed=3)[0]
    assert np.array_equal(a, b[:2])
    for t in range(60):
        ra, rb = small.step(actions[t, :2]), large.step(actions[t])
        for x, y in zip(ra[:4], rb[:4]):
            assert np.array_equal(x, y[:2])
    assert small.episodes == large.episodes[:2]


def test_autoreset_disabled_refuses_to_step_an_ended_episode():
    venv = E.QuadVectorEnv(2, episode_length=0.02, autoreset_mode=AutoresetMode.DISABLED)
    venv.reset(seed=0)
    hover = np.tile(venv.setup.hover_action, (2, 1))
    venv.step(hover)
    *_, trunc, _ = venv.step(hover)
    assert trunc.all()
    with pytest.raises(InputError, match="not reset"):
        venv.step(hover)
    venv.reset(options={"reset_mask": np.array([True, True])})
    venv.step(hover)


# --- definitions --------------------------------------------------------------------------------
def _wrap(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def test_the_observation_is_the_measurement_relative_to_the_reference():
    bias = {"position_bias": [0.3, -0.2, 0.1], "velocity_bias": [0.05, 0.0, -0.05], "attitude_bias": [0.02, -0.01, 0.3],
            "rate_bias": [0.01, 0.02, -0.03]}
    env = E.QuadEnv(task="figure-eight", changes={"sensors": bias})
    obs, _ = env.reset(seed=1)
    for _ in range(7):
        obs, *_ = env.step(env.setup.hover_action)
    y, r = env.true_state, env.setup.reference.evaluate(env.t)
    m = y + np.concatenate([[0.02, 0.01, -0.01, 0.02, 0.3, -0.03], [0.1, -0.05], [0.3, 0.05], [-0.2, 0.0]])
    expected = np.concatenate([
        m[[X, Y, Z]] - r[0:3], m[[DX, DY, DZ]] - r[3:6], [m[PHI], m[THETA], _wrap(m[PSI] - r[15])],
        m[[DPHI, DTHETA, DPSI]], r[3:6], r[6:9], r[0:3], [r[15]]]).astype(np.float32)
    np.testing.assert_allclose(obs, expected, rtol=2e-7, atol=1e-7)  # m rounded once more than the sensor's sum
    assert abs(obs[0] - (y[X] - r[0])) > 0.29  # the measured, not the true, position


def test_reward_and_termination_follow_their_definitions():
    env = E.QuadEnv(action="motors")
    w, v = env.config.reward, get_vehicle("crazyflie")
    a_hover = 2.0 * (v.m * v.g / 4.0) / v.actuators.force_max - 1.0
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    for _ in range(40):
        a = rng.uniform(-1.3, 1.3, 4)  # beyond [-1, 1] too: clipped
        _, reward, term, trunc, _ = env.step(a)
        y, r = env.true_state, env.setup.reference.evaluate(env.t)
        cost = (w.position * np.linalg.norm(y[[X, Y, Z]] - r[0:3])
                + w.velocity * np.linalg.norm(y[[DX, DY, DZ]] - r[3:6])
                + w.yaw * abs(_wrap(y[PSI] - r[15])) + w.rates * np.linalg.norm(y[[DPHI, DTHETA, DPSI]])
                + w.action * np.sum((np.clip(a, -1, 1) - a_hover) ** 2))
        tilt = math.acos(math.cos(y[PHI]) * math.cos(y[THETA]))
        out = np.linalg.norm(y[[X, Y, Z]] - r[0:3]) > 2.0 or tilt > 1.0
        assert term == out and not trunc
        assert reward == pytest.approx(math.exp(-cost) - (w.crash_penalty if term else 0.0), rel=1e-12, abs=1e-15)
        if term:
            break
    assert term, "random motor commands should tip the vehicle over"


@pytest.mark.parametrize("start, ends", [
    ({"attitude": [1.2, 0.0, 0.0]}, "tilt"),  # beyond the 1 rad tilt limit
    ({"position": [2.5, 0.0, 1.0]}, "box"),  # 2.5 m from the reference, beyond 2 m
])
def test_leaving_the_box_or_the_tilt_limit_terminates(start, ends):
    env = E.QuadEnv(initial=ZERO_SPREAD, changes={"initial": start})
    env.reset(seed=0)
    _, reward, term, trunc, _ = env.step(env.setup.hover_action)
    assert term and not trunc and reward < -9.0


def test_an_engine_divergence_terminates_with_the_last_observation():
    env = E.QuadEnv(initial=ZERO_SPREAD, changes={"limits": {"velocity": 0.05}})
    obs0, _ = env.reset(seed=0)
    obs, reward, term, trunc, _ = env.step(np.array([1.0, 0.0, 0.0, 0.0]))  # full thrust: 0.05 m/s within 10 ms
    assert term and not trunc and reward == -env.config.reward.crash_penalty
    assert np.array_equal(obs, obs0) and env._fleet.OUT[0, 0] == 1  # diverged


def test_episodes_are_truncated_at_their_length():
    env = E.QuadEnv(episode_length=0.1)
    obs, _ = env.reset(seed=2)
    policy = RatesPD(env.setup)
    flags = []
    for _ in range(10):
        obs, _, term, trunc, _ = env.step(policy(obs))
        flags.append((term, trunc))
    assert flags == [(False, False)] * 9 + [(False, True)] and env.t == pytest.approx(0.1)


def test_motor_actions_are_forces_normalised_to_the_model_limits():
    env = E.QuadEnv(action="motors", changes={"vehicle": {"preset": "paper-limited"}})
    env.reset(seed=0)
    a = np.array([-1.0, -0.25, 0.5, 1.0])
    env.step(a)
    m = env.setup.model
    hover = m.m * m.g / 4.0
    np.testing.assert_allclose(motor_forces_of(env._fleet.PC[0, :4], m.l), (a + 1.0) * hover, rtol=1e-14, atol=1e-16)
    np.testing.assert_allclose(env.setup.hover_action, 0.0, atol=1e-7)  # 0..2x hover: hover is a = 0


def test_the_rate_loop_is_a_first_order_loop_of_its_bandwidth():
    """Ideal motors, roll rate commanded from rest: dphi/dt = K (p_d - dphi) with the moment held over
    each 1-ms step, so dphi_n = p_d (1 - (1 - K dt)^n) exactly (-> p_d (1 - exp(-K t)) as dt -> 0)."""
    env = E.QuadEnv(initial=ZERO_SPREAD, changes={"vehicle": {"preset": "paper-physical"}})
    env.reset(seed=0)
    k, dt = env.config.rate_loop.k_roll_pitch, env.setup.scenario.scenario.dt
    p_d = 0.5 * env.config.max_rates[0]
    for _ in range(5):
        env.step(np.array([0.0, 0.5, 0.0, 0.0]))
        y, n = env.true_state, int(env._fleet.k[0])
        assert y[DPHI] == pytest.approx(p_d * (1.0 - (1.0 - k * dt) ** n), rel=1e-12)
        assert abs(y[DPHI] - p_d * (1.0 - math.exp(-k * env.t))) < 0.01 * p_d
        assert y[DTHETA] == y[DPSI] == 0.0


def test_the_rate_loop_gains_are_capped_by_the_motor_lag():
    k = RateLoopGains().bandwidths(get_vehicle("crazyflie"))
    np.testing.assert_allclose(k, [0.5 / 0.072, 0.5 / 0.072, 0.5 / 0.072])
    np.testing.assert_array_equal(RateLoopGains().bandwidths(get_vehicle("paper-physical")), [20.0, 20.0, 10.0])


def test_a_stable_baselines3_zip_flies_as_a_controller(tmp_path):
    sb3 = pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    env = E.QuadEnv(episode_length=0.5)
    model = sb3.PPO("MlpPolicy", env, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.save(tmp_path / "policy.zip")
    pc = E.PolicyController(str(tmp_path / "policy.zip"), episode_length=0.5)
    obs, _ = env.reset(seed=5)
    states, steps = [env.true_state], [0]
    while True:
        obs, _, term, trunc, _ = env.step(model.predict(obs, deterministic=True)[0])
        states.append(env.true_state)
        steps.append(int(env._fleet.k[0]))
        if term or trunc:
            break
    res = simulate(pc.scenario(5, 0), pc)
    np.testing.assert_allclose(res.states[steps], np.array(states), rtol=1e-12, atol=1e-12)


# --- the documentation ----------------------------------------------------------------------------
def test_the_quick_start_of_docs_gym_md_runs():
    import re
    from pathlib import Path

    src = (Path(__file__).resolve().parents[1] / "docs" / "gym.md").read_text()
    code = re.search(r"```python\n(.*?)```", src, re.S).group(1)
    ns: dict = {}
    exec(compile(code, "gym.md", "exec"), ns)
    assert ns["env"].observation_space.contains(ns["obs"])


def test_the_documented_defaults_are_the_config_defaults():
    import json
    import re
    from pathlib import Path

    src = (Path(__file__).resolve().parents[1] / "docs" / "gym.md").read_text()
    defaults = E.EnvConfig().model_dump()
    checked = 0
    for field, text in re.findall(r"^\| `(\w+)` \| `([^`]+)` \|", src, re.M):
        assert json.loads(text) == defaults[field], field
        checked += 1
    assert checked == 7
    lengths = re.findall(r"^\| `fxtquad/\w+-v0` \| `[\w-]+` \| .*? \| (\d+) s \|", src, re.M)
    assert len(lengths) == len(E.TASKS)
    for task, row in zip(E.TASKS.values(), lengths):
        assert float(row) == task.episode_length


def test_stepping_outside_an_episode_is_refused():
    env = E.QuadEnv(episode_length=0.01)
    with pytest.raises(InputError, match="reset"):
        env.step(env.setup.hover_action)
    env.reset(seed=0)
    *_, trunc, _ = env.step(env.setup.hover_action)
    assert trunc
    with pytest.raises(InputError, match="ended"):
        env.step(env.setup.hover_action)


def test_a_policy_controller_pickles_with_its_zip_as_a_path(tmp_path):
    import pickle

    sb3 = pytest.importorskip("stable_baselines3", reason="needs the rl extra")
    sb3.PPO("MlpPolicy", E.QuadEnv(), n_steps=16, batch_size=16, device="cpu").save(tmp_path / "p.zip")
    pc = E.PolicyController(tmp_path / "p.zip")
    obs = E.QuadEnv().reset(seed=0)[0]
    again = pickle.loads(pickle.dumps(pc))
    assert again.policy.model is None  # travels as its path, loads where it lands
    np.testing.assert_array_equal(again.policy(obs), pc.policy(obs))
    with pytest.raises(InputError, match="cannot load"):
        E.PolicyController(tmp_path / "missing.zip")


def test_a_policy_flies_by_module_attr_like_any_controller(tmp_path):
    """The controller plugins' module:attr reference reaches a PolicyController (run, campaign files)."""
    (tmp_path / "my_policies.py").write_text(
        "import numpy as np\n"
        "from fxtquad.envs import PolicyController\n"
        "hover = PolicyController(lambda obs: np.array([0.02365, -0.3 * obs[1], 0.3 * obs[0], 0.0], np.float32),"
        " episode_length=0.5)\n")
    env = E.QuadEnv(episode_length=0.5)
    obs, _ = env.reset(seed=2)
    states, steps = [], []
    for _ in range(50):
        obs, *_ = env.step(np.array([0.02365, -0.3 * obs[1], 0.3 * obs[0], 0.0], dtype=np.float32))
        states.append(env.true_state)
        steps.append(int(env._fleet.k[0]))
    res = simulate(env.episode_scenario(), f"{tmp_path / 'my_policies.py'}:hover")
    assert res.controller == "policy"
    np.testing.assert_allclose(res.states[steps], np.array(states), rtol=1e-12, atol=1e-12)


def test_a_policy_on_another_vehicle_is_normalised_to_that_vehicle():
    """Trained on the crazyflie, flown on a hummingbird scenario (a benchmark's vehicles): the actions
    mean the hummingbird's motor limits and the rate loop runs on its inertia, as in its environment."""
    env = E.QuadEnv(changes={"vehicle": {"preset": "hummingbird"}}, episode_length=1.0)
    policy = RatesPD(env.setup)
    obs, _ = env.reset(seed=4)
    states, steps = [], []
    for _ in range(100):
        obs, *_ = env.step(policy(obs))
        states.append(env.true_state)
        steps.append(int(env._fleet.k[0]))
    res = simulate(env.episode_scenario(), E.PolicyController(policy, episode_length=1.0))  # crazyflie config
    np.testing.assert_allclose(res.states[steps], np.array(states), rtol=1e-12, atol=1e-12)
