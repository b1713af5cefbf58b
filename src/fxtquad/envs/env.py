"""The Gymnasium interface: :class:`QuadEnv` (one vehicle) and :class:`QuadVectorEnv` (N vehicles, one compiled call).

Both fly the same :class:`~.core.Fleet` (one row, or N), so a sub-environment of the vector
environment flies exactly the episodes of a :class:`QuadEnv` given the same seeds and actions
(tested against ``gymnasium.vector.SyncVectorEnv``).

Seeding (the campaigns' rules, :mod:`fxtquad.campaign.spec`): ``reset(seed=s)`` starts episode
``(s, 0)``; each later ``reset()`` (or autoreset) of the same environment starts the next one,
``(s, 1), (s, 2), ...``; episode ``(s, K)`` draws its initial offsets from
``SeedSequence(s, spawn_key=(K, 0))`` and its scenario seed (turbulence, noise) from
``SeedSequence(s, spawn_key=(K, 1))``. A reset without a seed before any seeded one takes the
root from Gymnasium's ``np_random`` (operating-system entropy). The vector environment seeds its
sub-environments as Gymnasium's own do: ``seed`` -> ``seed + i`` for sub-environment i (or a list).
"""

from __future__ import annotations

import numpy as np
from gymnasium import Env, spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from pydantic import ValidationError

from ..errors import InputError, validation_message
from .config import EnvConfig
from .core import OBS_SIZE, STEP, Fleet, Setup

#: Largest root seed (numpy's SeedSequence takes any non-negative integer; TOML's int64 keeps this).
_MAX_ROOT = 2**63 - 1


def make_config(config=None, fields=None) -> EnvConfig:
    """An :class:`~.config.EnvConfig` from a config (or a mapping of its fields) and/or keyword fields.

    Raises
    ------
    InputError
        A bad field (one line naming it).
    """
    data = {}
    if isinstance(config, EnvConfig):
        data = config.model_dump(exclude_unset=True)
    elif config is not None:
        data = dict(config)
    data.update(fields or {})
    try:
        return EnvConfig.model_validate(data, strict=False) if data else EnvConfig()
    except ValidationError as err:
        raise InputError(validation_message(err, prefix="env")) from None


def _spaces():
    big = float(np.finfo(np.float32).max)  # unbounded in principle; finite so that checkers and wrappers can scale
    obs = spaces.Box(-big, big, (OBS_SIZE,), np.float32)
    act = spaces.Box(-1.0, 1.0, (4,), np.float32)
    return obs, act


def _check_seed(seed):
    """``seed`` as a Python int (a numpy integer too, which Gymnasium's own seeding refuses), or None."""
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, (int, np.integer))
                             or not 0 <= seed <= _MAX_ROOT):
        raise InputError(f"seed: expected an integer in 0..2^63-1, got {seed!r}")
    return None if seed is None else int(seed)


def check_action(action, shape: tuple, what: str = "action") -> np.ndarray:
    """``action`` as an array of exactly ``shape``, or :class:`InputError` (what Gymnasium's ``Box`` would refuse).

    Real numbers only (floats of any precision, integers); never broadcast or reshaped: a
    scalar, ``None``, a string, booleans, complex numbers, objects or any other shape are
    refused in one line. Values outside [-1, 1] are clipped later and NaN ends the episode
    (docs/gym.md), as before.

    Parameters
    ----------
    action : array_like
    shape : tuple of int
        ``(4,)``, or ``(num_envs, 4)`` for the vector environment.
    what : str
        Names the argument in the message.
    """
    if type(action) is np.ndarray and action.shape == shape and action.dtype.kind in "fiu":
        return action  # the usual case, checked in ~100 ns
    if action is None or isinstance(action, (str, bytes)):
        raise InputError(f"{what}: expected an array of shape {shape} of real numbers, got {action!r:.60}")
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError) as err:
        raise InputError(f"{what}: not an array of shape {shape}: {err}") from None
    if arr.dtype.kind not in "fiu":
        raise InputError(f"{what}: expected real numbers (float or int), got dtype {arr.dtype} ({action!r:.60})")
    if arr.shape != shape:
        raise InputError(f"{what}: expected shape {shape}, got shape {arr.shape} (actions are never broadcast "
                         "or reshaped)")
    return arr


def _check_options(options) -> dict:
    if options is None:
        return {}
    if not isinstance(options, dict):
        raise InputError(f"options: expected a dict or None, got {type(options).__name__}")
    return options


class _Episodes:
    """The episode numbering of one environment (module docstring)."""

    def __init__(self):
        self.root = None
        self.k = -1

    def next(self, seed, rng) -> tuple[int, int]:
        if _check_seed(seed) is not None:
            self.root, self.k = int(seed), 0
        elif self.root is None:
            self.root, self.k = int(rng.integers(0, _MAX_ROOT, dtype=np.int64)), 0
        else:
            self.k += 1
        return self.root, self.k


class QuadEnv(Env):
    """One quadrotor of an :class:`~.config.EnvConfig` (docs/gym.md: spaces, units, reward, termination).

    Parameters
    ----------
    config : EnvConfig or mapping, optional
    **fields
        Fields of :class:`~.config.EnvConfig` (what ``gymnasium.make`` passes).
    """

    metadata = {"render_modes": []}

    def __init__(self, config=None, render_mode=None, **fields):
        self.config = make_config(config, fields)
        self.setup = Setup(self.config)
        self._fleet = Fleet(self.setup, 1)
        self.observation_space, self.action_space = _spaces()
        self.render_mode = render_mode
        self._episodes = _Episodes()
        self._ended = "step: call reset() first"

    @property
    def episode(self) -> tuple[int, int]:
        """``(root, K)`` of the current episode."""
        return self._episodes.root, self._episodes.k

    @property
    def t(self) -> float:
        """Time of the current step [s]."""
        return float(self._fleet.k[0]) * self.setup.scenario.scenario.dt

    @property
    def true_state(self) -> np.ndarray:
        """(12,) the true eq. 7 state now (rad, rad/s, m, m/s): for diagnostics, never part of the observation."""
        fl = self._fleet
        return fl._truth[0, fl._t_at:fl._t_at + 12].copy()

    def episode_scenario(self):
        """The current episode as a scenario (:meth:`~.core.Setup.episode_scenario`)."""
        return self.setup.episode_scenario(*self.episode)

    def policy_controller(self, policy, **options):
        """``policy`` (a callable or a Stable-Baselines3 model) as a controller with this environment's conventions."""
        from .policy import PolicyController

        return PolicyController(policy, self.config, **options)

    def reset(self, *, seed=None, options=None):
        seed = _check_seed(seed)
        _check_options(options)
        super().reset(seed=seed)
        self._fleet.start([0], [self._episodes.next(seed, self.np_random)])
        self._fleet.run()
        self._ended = None
        return self._fleet.obs[0].copy(), {"t": 0.0}

    def step(self, action):
        if self._ended:
            raise InputError(self._ended)
        fl = self._fleet
        fl.raw[0] = check_action(action, (4,))
        fl.what[0] = STEP
        fl.run()
        term, trunc = bool(fl.terminated[0]), bool(fl.truncated[0])
        if term or trunc:
            self._ended = "step: the episode has ended; call reset()"
        return fl.obs[0].copy(), float(fl.reward[0]), term, trunc, {"t": self.t}


class QuadVectorEnv(VectorEnv):
    """``num_envs`` quadrotors of one :class:`~.config.EnvConfig`, stepped in one compiled call.

    Parameters
    ----------
    num_envs : int
    config : EnvConfig or mapping, optional
    autoreset_mode : AutoresetMode or str
        Gymnasium's: ``NEXT_STEP`` (default; the step after an episode ended returns the next
        episode's first observation, reward 0, and ignores that sub-environment's action),
        ``SAME_STEP`` (the ended episode's last observation in ``infos["final_obs"]``) or
        ``DISABLED`` (reset them with ``reset(options={"reset_mask": ...})``).
    **fields
        Fields of :class:`~.config.EnvConfig`.

    Notes
    -----
    ``infos`` is empty except for ``final_obs`` / ``final_info`` in ``SAME_STEP`` mode.
    """

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int, config=None, autoreset_mode=AutoresetMode.NEXT_STEP, render_mode=None,
                 **fields):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise InputError(f"num_envs: expected a positive integer, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.config = make_config(config, fields)
        self.setup = Setup(self.config)
        self._fleet = Fleet(self.setup, self.num_envs)
        self.single_observation_space, self.single_action_space = _spaces()
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = render_mode
        self._episodes = [_Episodes() for _ in range(self.num_envs)]
        self._done = np.zeros(self.num_envs, dtype=bool)
        self._all = np.arange(self.num_envs)

    @property
    def episodes(self) -> list[tuple[int, int]]:
        """``(root, K)`` of each sub-environment's current episode."""
        return [(e.root, e.k) for e in self._episodes]

    def episode_scenario(self, i: int):
        """Sub-environment ``i``'s current episode as a scenario."""
        e = self._episodes[i]
        return self.setup.episode_scenario(e.root, e.k)

    def _seeds(self, seed):
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            _check_seed(seed)
            return [_check_seed(int(seed) + i) for i in range(self.num_envs)]
        try:
            seed = list(seed)
        except TypeError:
            raise InputError(f"seed: expected an integer, a list of {self.num_envs} or None, got {seed!r:.60}") from None
        if len(seed) != self.num_envs:
            raise InputError(f"seed: a list of {self.num_envs} seeds expected, got {len(seed)}")
        return [_check_seed(s) for s in seed]

    def _rows(self, mask) -> np.ndarray:
        """The sub-environments a ``reset_mask`` selects: booleans, one per sub-environment."""
        if mask is None:
            return self._all
        m = np.asarray(mask) if not isinstance(mask, (str, bytes)) else np.asarray(None)
        if m.dtype != np.bool_ or m.shape != (self.num_envs,):
            raise InputError(f"options.reset_mask: expected {self.num_envs} booleans (one per sub-environment), "
                             f"got shape {m.shape} of dtype {m.dtype}")
        return np.flatnonzero(m)

    def _start(self, rows, seeds=None) -> None:
        self._fleet.start(rows, [self._episodes[i].next(None if seeds is None else seeds[i], self.np_random)
                                 for i in rows])
        self._done[rows] = False

    def reset(self, *, seed=None, options=None):
        seeds = self._seeds(seed)
        rows = self._rows(_check_options(options).get("reset_mask"))
        self._start(rows, seeds)
        self._fleet.run()
        return self._fleet.obs.copy(), {}

    def step(self, actions):
        fl = self._fleet
        actions = check_action(actions, (self.num_envs, 4), "actions")
        infos: dict = {}
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            ended = np.flatnonzero(self._done)
            if ended.size:
                self._start(ended)
            going = np.flatnonzero(fl.what == 0) if ended.size else self._all
            fl.act(going, actions[going])
            fl.run()
        else:
            if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
                raise InputError("step: sub-environments "
                                 f"{np.flatnonzero(self._done).tolist()} ended and were not reset "
                                 "(autoreset is disabled: reset(options={'reset_mask': ...}))")
            fl.act(self._all, actions)
            fl.run()
        obs, rew = fl.obs.copy(), fl.reward.copy()
        term, trunc = fl.terminated.copy(), fl.truncated.copy()
        self._done = term | trunc
        if self.autoreset_mode == AutoresetMode.SAME_STEP and self._done.any():
            ended = np.flatnonzero(self._done)
            for i in ended:
                infos = self._add_info(infos, {"final_obs": obs[i].copy(), "final_info": {}}, int(i))
            self._start(ended)
            fl.run()
            obs[ended] = fl.obs[ended]
        return obs, rew, term, trunc, infos


__all__ = ["QuadEnv", "QuadVectorEnv", "check_action", "make_config"]
