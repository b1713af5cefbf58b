"""The environment: wind (mean, turbulence, gusts), aerodynamic drag and external disturbances."""

from .registry import DEFAULT_ENVIRONMENT, ENVIRONMENTS, environment_block_of
from .turbulence import low_altitude_scales
from .wind import Aero, Disturbance, Gust, Wind, environment_block

__all__ = ["Aero", "DEFAULT_ENVIRONMENT", "ENVIRONMENTS", "Disturbance", "Gust", "Wind", "environment_block",
           "environment_block_of", "low_altitude_scales"]
