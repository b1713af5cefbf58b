"""Metrics: pure functions of the simulation result."""

from .core import (
    AXES, SETTLING_TOL, TRANSIENT, commanded_tilt, compute_metrics, control_effort, error_stats,
    infeasible_share, settling_time, tilt, tracking_errors,
)

__all__ = ["AXES", "SETTLING_TOL", "TRANSIENT", "commanded_tilt", "compute_metrics", "control_effort",
           "error_stats", "infeasible_share", "settling_time", "tilt", "tracking_errors"]
