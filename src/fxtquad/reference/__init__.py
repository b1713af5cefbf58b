"""References: the spiral of eq. 79, set-points and waypoint splines (contract in :mod:`.base`)."""

from .base import ACC, JERK, POS, REF_SIZE, SNAP, VEL, YAW, YAW_ACC, YAW_RATE, Reference
from .trajectories import hover, setpoint, spiral, step_x
from .waypoints import load_waypoints, waypoints_from_arrays

__all__ = [
    "ACC", "JERK", "POS", "REF_SIZE", "SNAP", "VEL", "YAW", "YAW_ACC", "YAW_RATE", "Reference",
    "hover", "setpoint", "spiral", "step_x", "load_waypoints", "waypoints_from_arrays",
]
