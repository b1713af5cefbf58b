"""Actuators: what turns the controller's command into the inputs the plant receives."""

from .motors import Actuators, Faults, actuator_block, mixer, motor_forces, motor_forces4, motor_forces_of

__all__ = ["Actuators", "Faults", "actuator_block", "mixer", "motor_forces", "motor_forces4", "motor_forces_of"]
