"""Plant: vehicle parameters (Table 1) and the eq. 6 dynamics."""

from .quadrotor import (
    DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, STATE_NAMES, STATE_SIZE, THETA, X, Y, Z,
    mixer, motor_forces_of, quadrotor_rhs, state_vector,
)
from .vehicle import PAPER, PRESETS, Vehicle, get_vehicle

__all__ = [
    "DPHI", "DPSI", "DTHETA", "DX", "DY", "DZ", "PHI", "PSI", "STATE_NAMES", "STATE_SIZE",
    "THETA", "X", "Y", "Z", "PAPER", "PRESETS", "Vehicle", "get_vehicle", "mixer",
    "motor_forces_of", "quadrotor_rhs", "state_vector",
]
