"""What an environment is: a task, the scenario it flies, the action interface, reward and termination.

Every default of the environments is defined here once (docs/gym.md lists them). An
environment is made from an :class:`EnvConfig`; ``gymnasium.make("fxtquad/Hover-v0", **fields)``
passes its keyword arguments to it, so any field can be set there, e.g.::

    gymnasium.make("fxtquad/Hover-v0", action="motors",
                   changes={"vehicle": {"preset": "paper-limited"}, "wind": {"mean": [2.0, 0.0, 0.0]}})

The flight itself is a scenario (docs/scenarios.md): the task's base tables, then
``scenario`` (a shipped scenario name, a TOML path or a full scenario table) if given instead,
then ``changes`` (tables replaced or updated, as :meth:`fxtquad.scenario.Scenario.with_changes`),
so every condition of the robustness lab (vehicle preset, motors, wind and turbulence, sensors,
model error, disturbances, plant) is available to a policy. The environment then sets the
scenario's duration to the episode length, its initial state to the reference's start plus a
random offset (:class:`InitialSpread`), its seed per episode and its controller rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field

from ..control.rate_loop import RateLoopGains
from ..validation import NonNegVec3, Vec3, bounded_float

_STRICT = ConfigDict(strict=True, extra="forbid", frozen=True)

#: The policy rate when neither the configuration nor the scenario's ``[controller] rate`` sets one [Hz].
DEFAULT_CONTROL_RATE = 100.0


class InitialSpread(BaseModel):
    """Half-widths of the uniform random offsets added to the reference's initial point at each reset.

    Each entry of the initial eq. 7 state is the reference's start (position, yaw; zero
    velocity, roll, pitch and rates) plus ``uniform(-w, w)`` drawn per axis.

    Parameters
    ----------
    position : list of 3 floats
        x, y, z [m].
    velocity : list of 3 floats
        [m/s].
    attitude : list of 3 floats
        roll, pitch, yaw [rad].
    rates : list of 3 floats
        Euler-angle rates [rad/s].
    """

    model_config = _STRICT
    position: NonNegVec3 = [0.5, 0.5, 0.5]
    velocity: NonNegVec3 = [0.2, 0.2, 0.2]
    attitude: NonNegVec3 = [0.1, 0.1, 0.1]
    rates: NonNegVec3 = [0.1, 0.1, 0.1]


class Reward(BaseModel):
    """Reward weights: per control step ``exp(-cost) - crash_penalty * terminated``, computed on the true state.

    ``cost = position * |p - p_ref| + velocity * |v - v_ref| + yaw * |wrap(psi - psi_ref)|
    + rates * |(dphi, dtheta, dpsi)| + action * |a - a_hover|^2`` (Euclidean norms; ``a`` the
    clipped normalised action, ``a_hover`` the action that holds the nominal model's weight), so a
    step is worth between 0 and 1 and staying up always pays.

    Parameters
    ----------
    position : float
        [1/m].
    velocity : float
        [s/m].
    yaw : float
        [1/rad].
    rates : float
        [s/rad].
    action : float
        [1] (actions are normalised to [-1, 1]).
    crash_penalty : float
        Subtracted at a terminating step [1].
    """

    model_config = _STRICT
    position: bounded_float(0.0, 1e6) = 1.0
    velocity: bounded_float(0.0, 1e6) = 0.1
    yaw: bounded_float(0.0, 1e6) = 0.1
    rates: bounded_float(0.0, 1e6) = 0.05
    action: bounded_float(0.0, 1e6) = 0.05
    crash_penalty: bounded_float(0.0, 1e9) = 10.0


class Termination(BaseModel):
    """When an episode ends early (``terminated``), checked on the true state at every control step.

    An episode also terminates when the engine ends the flight (a state out of the scenario's
    ``[limits]`` or non-finite, a non-finite command or output).

    Parameters
    ----------
    max_distance : float
        Largest distance from the reference position [m] (the box a policy must stay in).
    max_tilt : float
        Largest tilt of the thrust axis from vertical, ``acos(cos(roll) cos(pitch))`` [rad].
    """

    model_config = _STRICT
    max_distance: bounded_float(gt=0.0, le=1e6) = 2.0  # m: the campaigns' failure distance
    max_tilt: bounded_float(gt=0.0, le=math.pi) = 1.0  # rad (57.3 deg)


#: The actions a policy may command (docs/gym.md, "Actions").
ACTIONS = ("thrust-rates", "motors")


class EnvConfig(BaseModel):
    """An environment (module docstring). Units: s, Hz, rad/s.

    Attributes
    ----------
    task : str
        A name of :data:`TASKS`: the base scenario, episode length and initial spread.
    scenario : str or dict, optional
        Instead of the task's base tables: a shipped scenario name, a TOML path, or a full
        scenario table (as read from TOML).
    changes : dict
        Scenario tables replaced or updated on top (``{"vehicle": {"preset": "hummingbird"}}``).
    action : {"thrust-rates", "motors"}
        Collective thrust + body rates through the package's rate loop, or the four motor forces.
    control_rate : float, optional
        Policy rate [Hz]; default: the scenario's ``[controller] rate``, else
        :data:`DEFAULT_CONTROL_RATE`. ``1 / (rate dt)`` must be whole.
    episode_length : float, optional
        [s], a whole number of control periods; default: the task's.
    initial : InitialSpread, optional
        Default: the task's.
    max_rates : list of 3 floats
        Body rates commanded by actions of +-1 (``thrust-rates``) [rad/s].
    rate_loop : RateLoopGains
        Gains of the inner rate loop (``thrust-rates``).
    reward : Reward
    termination : Termination
    """

    model_config = _STRICT
    task: str = "hover"
    scenario: Union[str, dict[str, Any]] | None = None
    changes: dict[str, Any] = Field(default_factory=dict)
    action: Literal["thrust-rates", "motors"] = "thrust-rates"
    control_rate: bounded_float(gt=0.0, le=1e7) | None = None
    episode_length: bounded_float(gt=0.0, le=1e6) | None = None
    initial: InitialSpread | None = None
    max_rates: Vec3 = [2.0, 2.0, 1.0]  # rad/s
    rate_loop: RateLoopGains = RateLoopGains()
    reward: Reward = Reward()
    termination: Termination = Termination()


@dataclass(frozen=True)
class Task:
    """A registered task: its base scenario tables, episode length [s] and initial spread."""

    tables: dict
    episode_length: float
    initial: InitialSpread = field(default_factory=InitialSpread)
    doc: str = ""


def waypoint_course() -> str:
    """Path of the shipped waypoint course of the ``waypoints`` task (CSV, docs/gym.md)."""
    return str(resources.files("fxtquad.scenario").joinpath("data", "gym-waypoints.csv"))


_BASE = {"scenario": {"name": "gym", "dt": 1e-3, "duration": 10.0}, "vehicle": {"preset": "crazyflie"}}
_TRACK_START = InitialSpread(position=[0.1, 0.1, 0.1], velocity=[0.1, 0.1, 0.1], attitude=[0.05, 0.05, 0.05],
                             rates=[0.05, 0.05, 0.05])

#: Task name -> :class:`Task`. The vehicle is the ``crazyflie`` preset (real motors: 0-0.144 N
#: each, 72 ms lag) unless ``changes`` says otherwise.
TASKS: dict[str, Task] = {
    "hover": Task({**_BASE, "reference": {"kind": "hover", "position": [0.0, 0.0, 1.0]}}, 5.0,
                  doc="hold a point from random initial offsets"),
    "spiral": Task({**_BASE, "reference": {"kind": "spiral"}}, 10.0, _TRACK_START,
                   doc="the paper's spiral (eq. 79: 8 m radius, 0.2 rad/s, climbing 0.2 m/s)"),
    "figure-eight": Task({**_BASE, "reference": {"kind": "figure-eight", "radius": 1.0, "period": 10.0,
                                                 "z": 1.0}}, 10.0, _TRACK_START,
                         doc="a 2 m x 1 m figure-eight in 10 s"),
    "waypoints": Task({**_BASE, "reference": {"kind": "waypoints", "file": waypoint_course()}}, 10.0, _TRACK_START,
                      doc="a waypoint course (quintic spline through 6 points in 10 s)"),
}

__all__ = ["ACTIONS", "DEFAULT_CONTROL_RATE", "EnvConfig", "InitialSpread", "Reward", "TASKS", "Task", "Termination",
           "waypoint_course"]
