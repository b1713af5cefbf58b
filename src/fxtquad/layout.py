"""The signals' layouts, defined once: every kernel indexes by these names.

A leaf module (it imports nothing of the package). The names are integer constants or
namedtuples of them: numba folds them into the compiled code, so ``r[REF.yaw]`` costs what
``r[15]`` costs, bit for bit.

========================  ====  ==============================================================
layout                    size  entries
========================  ====  ==============================================================
eq. 7 state ``x``          12   ``phi, dphi, theta, dtheta, psi, dpsi, z, dz, x, dx, y, dy``
                                (rad, rad/s, m, m/s; z up)
command ``u``               4   eq. 5 inputs: total thrust [N] and three moment inputs
plant input ``uin``        13   applied ``u`` (4), wind [m/s] (3), external force [N] (3),
                                external torque [N m] (3)
environment output          9   wind [m/s] (3), external force, world frame [N] (3), external
                                torque, body frame [N m] (3)
reference ``r``            18   position [m], velocity, acceleration, jerk, snap (3 each), yaw
                                [rad], yaw rate [rad/s], yaw acceleration [rad/s^2]
plant measurements          3   specific force ``ax, ay, az`` in body axes [m/s^2]
sensor output          12 + 3   the eq. 7 state as measured, then the measurements a law reads
========================  ====  ==============================================================
"""

from __future__ import annotations

from collections import namedtuple

#: The eq. 7 state, in the paper's order.
STATE_NAMES = ("phi", "dphi", "theta", "dtheta", "psi", "dpsi", "z", "dz", "x", "dx", "y", "dy")
STATE = namedtuple("StateLayout", STATE_NAMES)(*range(len(STATE_NAMES)))
PHI, DPHI, THETA, DTHETA, PSI, DPSI, Z, DZ, X, DX, Y, DY = STATE
STATE_SIZE = len(STATE_NAMES)

#: The controller's command (eq. 5 inputs).
INPUT_SIZE = 4

#: The environment block's output.
ENV_NAMES = ("wind_x", "wind_y", "wind_z", "fd_x", "fd_y", "fd_z", "td_x", "td_y", "td_z")
ENV = namedtuple("EnvironmentLayout", ENV_NAMES)(*range(len(ENV_NAMES)))
ENV_SIZE = len(ENV_NAMES)
#: Offsets of the wind, the external force and the external torque in the environment output.
ENV_WIND, ENV_FORCE, ENV_TORQUE = ENV.wind_x, ENV.fd_x, ENV.td_x

#: The plant input: the applied command, then the environment output.
PLANT_INPUT_SIZE = INPUT_SIZE + ENV_SIZE
U_WIND, U_FORCE, U_TORQUE = INPUT_SIZE + ENV_WIND, INPUT_SIZE + ENV_FORCE, INPUT_SIZE + ENV_TORQUE

#: The reference vector.
REF_NAMES = ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "jx", "jy", "jz", "sx", "sy", "sz",
             "yaw", "yaw_rate", "yaw_acc")
REF = namedtuple("ReferenceLayout", REF_NAMES)(*range(len(REF_NAMES)))
REF_SIZE = len(REF_NAMES)
POS = slice(REF.x, REF.z + 1)
VEL = slice(REF.vx, REF.vz + 1)
ACC = slice(REF.ax, REF.az + 1)
JERK = slice(REF.jx, REF.jz + 1)
SNAP = slice(REF.sx, REF.sz + 1)
YAW, YAW_RATE, YAW_ACC = REF.yaw, REF.yaw_rate, REF.yaw_acc

#: The plants' measurements: the specific force an accelerometer at the centre of mass reads.
SPECIFIC_FORCE = ("ax", "ay", "az")
ACCEL_SIZE = len(SPECIFIC_FORCE)
#: The largest sensor output: the eq. 7 state, then the specific force.
SENSOR_SIZE = STATE_SIZE + ACCEL_SIZE

__all__ = ["ACC", "ACCEL_SIZE", "DPHI", "DPSI", "DTHETA", "DX", "DY", "DZ", "ENV", "ENV_FORCE", "ENV_NAMES",
           "ENV_SIZE", "ENV_TORQUE", "ENV_WIND", "INPUT_SIZE", "JERK", "PHI", "PLANT_INPUT_SIZE", "POS", "PSI", "REF",
           "REF_NAMES", "REF_SIZE", "SENSOR_SIZE", "SNAP", "SPECIFIC_FORCE", "STATE", "STATE_NAMES", "STATE_SIZE",
           "THETA", "U_FORCE", "U_TORQUE", "U_WIND", "VEL", "X", "Y", "YAW", "YAW_ACC", "YAW_RATE", "Z"]
