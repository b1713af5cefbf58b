"""Actuators: what turns the controller's command into the inputs the plant receives (models in :data:`ACTUATORS`)."""

from .motors import Actuators, Faults, actuator_block, mixer, motor_forces, motor_forces4, motor_forces_of
from .registry import ACTUATORS, DEFAULT_ACTUATOR, actuator_block_of

__all__ = ["ACTUATORS", "Actuators", "DEFAULT_ACTUATOR", "Faults", "actuator_block", "actuator_block_of", "mixer",
           "motor_forces", "motor_forces4", "motor_forces_of"]
