"""Simulation: the compiled RK4 engine, the result object and ``simulate``."""

from .result import SimulationResult, Status, TIMESERIES_COLUMNS
from .simulate import simulate

__all__ = ["SimulationResult", "Status", "TIMESERIES_COLUMNS", "simulate"]
