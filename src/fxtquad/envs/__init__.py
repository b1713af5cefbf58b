"""Gymnasium environments on fxtquad's vehicles, conditions and engine (docs/gym.md).

``import fxtquad.envs`` registers, for each task of :data:`~.config.TASKS`::

    fxtquad/Hover-v0        hold a point from random initial offsets
    fxtquad/Spiral-v0       follow the paper's spiral (eq. 79)
    fxtquad/FigureEight-v0  follow a figure-eight
    fxtquad/Waypoints-v0    follow a waypoint course

``gymnasium.make(id, **fields)`` gives a :class:`QuadEnv`, ``gymnasium.make_vec(id, num_envs,
vectorization_mode="vector_entry_point", **fields)`` a :class:`QuadVectorEnv` (N vehicles in one
compiled call); ``fields`` are those of :class:`EnvConfig` (scenario, changes, action,
control_rate, episode_length, initial, reward, termination, ...). A trained policy flies as a
controller through :class:`PolicyController`.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .config import ACTIONS, DEFAULT_CONTROL_RATE, TASKS, EnvConfig, InitialSpread, Reward, Termination
from .core import OBS, OBS_NAMES, OBS_SIZE, Fleet, Setup
from .env import QuadEnv, QuadVectorEnv, make_config
from .policy import PolicyController, as_policy

#: Task name -> registered Gymnasium id.
ENV_IDS = {task: "fxtquad/" + "".join(w.capitalize() for w in task.split("-")) + "-v0" for task in TASKS}

for _task, _id in ENV_IDS.items():
    if _id not in registry:  # importing twice (a reload) does not register twice
        register(id=_id, entry_point="fxtquad.envs.env:QuadEnv", vector_entry_point="fxtquad.envs.env:QuadVectorEnv",
                 kwargs={"task": _task})
del _task, _id

__all__ = ["ACTIONS", "DEFAULT_CONTROL_RATE", "ENV_IDS", "EnvConfig", "Fleet", "InitialSpread", "OBS", "OBS_NAMES",
           "OBS_SIZE", "PolicyController", "QuadEnv", "QuadVectorEnv", "Reward", "Setup", "TASKS", "Termination",
           "as_policy", "make_config"]
