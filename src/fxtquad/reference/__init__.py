"""References: the spiral of eq. 79, a figure-eight, set-points and waypoint splines (contract in :mod:`.base`).

Each kind is registered in :data:`REFERENCES` with its ``[reference]`` table model and builder.
"""

from .base import (ACC, JERK, POS, REF_SIZE, REFERENCES, SNAP, VEL, YAW, YAW_ACC, YAW_RATE, Reference, ReferenceKind,
                   register_reference)
from .trajectories import (FigureEightSpec, HoverSpec, SpiralSpec, StepXSpec, figure_eight, hover, setpoint, spiral,
                           step_x)
from .waypoints import WaypointsSpec, load_waypoints, waypoints_from_arrays

__all__ = [
    "ACC", "JERK", "POS", "REF_SIZE", "REFERENCES", "SNAP", "VEL", "YAW", "YAW_ACC", "YAW_RATE", "Reference",
    "ReferenceKind", "register_reference", "FigureEightSpec", "HoverSpec", "SpiralSpec", "StepXSpec", "WaypointsSpec",
    "figure_eight", "hover", "setpoint", "spiral", "step_x", "load_waypoints", "waypoints_from_arrays",
]
