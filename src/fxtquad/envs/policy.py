"""A trained policy flown as a controller: the environments' observation and action, inside any flight.

:class:`PolicyController` is a :class:`~fxtquad.control.PythonController`: ``simulate()`` (and
whatever takes a controller object) flies it on a scenario like any built-in law. At each of
its decisions it builds the observation from what the controller slot receives (the measured
state, the reference) with the environments' own compiled kernel, asks the policy for an
action, and turns it into the command with the environments' own compiled kernels
(:func:`~.core.command_kernel`, then :class:`~fxtquad.control.external.ExternalCommand`'s or
the rate loop's kernel), so an episode of :class:`~.env.QuadEnv` and the flight of
``simulate(env.episode_scenario(), env.policy_controller(policy))`` are the same flight (tested).

Fly it on the scenarios its configuration makes (:meth:`PolicyController.scenario`, or an
environment's ``episode_scenario``): they carry its controller rate, the policy's for
``motors``, every engine step for ``thrust-rates`` (the rate loop runs at every step, the policy
every ``setup.every``; the held decision is the declared state ``thrust_sp, p_sp, q_sp, r_sp``).
On another scenario (a benchmark's vehicles) the actions are normalised to that flight's nominal
model, as in an environment made of that scenario.
"""

from __future__ import annotations

import numpy as np

from ..control.base import PythonController
from ..errors import InputError
from .core import OBS_SIZE, RESET, STEP, Setup, _entry, command_kernel, observe_kernel
from .env import make_config


class _Predict:
    """A Stable-Baselines3 model's ``predict`` as a callable ``obs -> action``.

    Loaded from a zip, it pickles as the zip's path (and loads again where it is unpickled: a
    campaign's worker process), not as the model.
    """

    def __init__(self, model=None, path=None, algorithm: str = "PPO", deterministic: bool = True):
        self.path, self.algorithm, self.deterministic = path, algorithm, deterministic
        self.model = model if model is not None else self._load()

    def _load(self):
        try:
            import stable_baselines3 as sb3
        except ImportError:
            raise InputError("policy: loading a Stable-Baselines3 zip needs stable-baselines3 "
                             "(pip install 'fxtquad[rl]')") from None
        cls = getattr(sb3, self.algorithm, None)
        if cls is None:
            raise InputError(f"policy: stable_baselines3 has no algorithm {self.algorithm!r}")
        try:
            return cls.load(self.path, device="cpu")
        except (OSError, ValueError, KeyError) as err:
            raise InputError(f"policy: cannot load {self.path}: {err}") from None

    def __call__(self, obs):
        if self.model is None:
            self.model = self._load()
        return self.model.predict(obs, deterministic=self.deterministic)[0]

    def __getstate__(self):
        state = dict(self.__dict__)
        if self.path is not None:
            state["model"] = None
        return state


def as_policy(policy, algorithm: str = "PPO", deterministic: bool = True):
    """A callable ``obs (OBS_SIZE,) float32 -> action (4,)`` from a callable, a Stable-Baselines3 model or its zip.

    Parameters
    ----------
    policy : callable, object with ``predict`` or str / path
        A path is loaded with ``stable_baselines3.<algorithm>.load`` (needs the ``rl`` extra).
    algorithm : str
        The Stable-Baselines3 class of a zip (``"PPO"``, ``"SAC"``, ...).
    deterministic : bool
        Passed to ``predict`` (the mean action of a stochastic policy).

    Raises
    ------
    InputError
        Not a policy, or a zip that cannot be loaded.
    """
    if isinstance(policy, str) or hasattr(policy, "__fspath__"):
        return _Predict(path=str(policy), algorithm=algorithm, deterministic=deterministic)
    if hasattr(policy, "predict"):
        return _Predict(model=policy, deterministic=deterministic)
    if callable(policy):
        return policy
    raise InputError(f"policy: expected a callable obs -> action, a Stable-Baselines3 model or a zip path, "
                     f"got {type(policy).__name__}")


class PolicyController(PythonController):
    """A policy with the observation and action conventions of an environment configuration.

    Parameters
    ----------
    policy : callable, Stable-Baselines3 model or zip path
        See :func:`as_policy`.
    config : EnvConfig or mapping, optional
        The environment's configuration (what it was trained on); ``**fields`` add to it.
    algorithm, deterministic
        See :func:`as_policy`.

    Attributes
    ----------
    setup : Setup
        The resolved configuration (scenario, controller block, periods).
    """

    name = "policy"

    def __init__(self, policy, config=None, *, algorithm: str = "PPO", deterministic: bool = True, **fields):
        self.config = make_config(config, fields)
        self.setup = Setup(self.config)
        self.policy = as_policy(policy, algorithm, deterministic)
        self._block = self.setup.controller
        self.state_names = tuple(self._block.state_names)
        self.aux_size = self._block.aux_size
        self._model = None  # the nominal model the parameters below are for (the flight's, at the first call)
        self._use(self.setup.model)
        self._every = 1 if self.config.action == "motors" else self.setup.every
        self._dt = self.setup.scenario.scenario.dt
        self._obs = np.zeros((1, OBS_SIZE), dtype=np.float32)
        self._one = np.zeros((1, 1))
        self._out = np.zeros((1, 1))
        self._reward = np.zeros(1)
        self._flags = np.zeros(1, dtype=bool), np.zeros(1, dtype=bool)
        self._raw = np.zeros((1, 4))
        self._act = np.zeros((1, 4))
        self._reset, self._step = np.array([RESET]), np.array([STEP])
        self._entries = None

    def _kernels(self):
        """The kernels' compiled entry points (no per-call type dispatch: the policy runs in the Python loop)."""
        if self._entries is None:
            self._entries = tuple(_entry(k) for k in (observe_kernel, command_kernel, self._block.kernel))
        return self._entries

    def __getstate__(self):
        return {**self.__dict__, "_entries": None}  # entry points do not pickle; found again where it lands

    def _use(self, model) -> None:
        """Normalise actions to ``model``'s motor limits and run the rate loop on its inertia."""
        self._model = model
        self._g = self._block.params(model)[None, :]
        self._ep = self.setup.params_for(model)

    def scenario(self, seed: int = 0, episode: int = 0):
        """The scenario of the environment's episode ``(seed, episode)`` (:meth:`~.core.Setup.episode_scenario`)."""
        return self.setup.episode_scenario(seed, episode)

    def observation(self, x, r) -> np.ndarray:
        """(OBS_SIZE,) float32: the environments' observation of eq. 7 state ``x`` (12,) and reference ``r`` (18,)."""
        x = np.ascontiguousarray(x, dtype=float)[None, :]
        r = np.ascontiguousarray(r, dtype=float)[None, :]
        self._kernels()[0](self._reset, x, 0, x, 0, r, 0, self._out, 0, self._act, self._ep, self._obs,
                           self._reward, *self._flags)
        return self._obs[0].copy()

    def initial_state(self, x0, r0, vehicle):
        return self._block.initial_state(x0, r0, self.setup.model)

    def law(self, t, x, xc, r, vehicle):
        if vehicle is not self._model:  # another flight's model (a bench's vehicles): its limits and inertia
            self._use(vehicle)
        n = int(np.floor(t / self._dt + 0.5))
        g = self._g
        if n % self._every == 0:  # a decision: observe, ask the policy, write the command
            self._raw[0] = np.asarray(self.policy(self.observation(x, r)), dtype=float).reshape(4)
            self._kernels()[1](self._step, self._raw, self._act, g, self._ep)
        u, dxc, aux = np.zeros(4), np.zeros(self.state_size), np.zeros(self.aux_size)
        self._kernels()[2](float(t), np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(xc, dtype=float),
                           np.ascontiguousarray(r, dtype=float), g[0], u, dxc, aux)
        return u, dxc, aux


__all__ = ["PolicyController", "as_policy"]
