"""The paper's quadrotor model (eq. 6) as a pure right-hand side.

State order is the paper's eq. 7::

    x = [phi, dphi, theta, dtheta, psi, dpsi, z, dz, x, dx, y, dy]

angles in rad, rates in rad/s, positions in m (z up, gravity along -z),
velocities in m/s. Inputs are eq. 5's ``u = [u1, u2, u3, u4]``: total thrust [N]
and the three moment inputs (see ``Vehicle.moment_model``).

Deviations from the printed eq. 6 are listed in docs/paper-errata.md:
E1 (sign of ``sin(phi)cos(psi)`` in the y equation) is corrected here; E3 (l
entering twice) is kept for the ``paper-eq6`` moment model, as printed.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit_helper, jit_plant, sincos
from .vehicle import P_ARM, P_G, P_JX, P_JY, P_JZ, P_M

PHI, DPHI, THETA, DTHETA, PSI, DPSI, Z, DZ, X, DX, Y, DY = range(12)
STATE_SIZE = 12
STATE_NAMES = ("phi", "dphi", "theta", "dtheta", "psi", "dpsi", "z", "dz", "x", "dx", "y", "dy")
#: Column names of the time series, in a user-friendly order, with their state index.
STATE_COLUMNS = (
    ("x", X), ("y", Y), ("z", Z), ("dx", DX), ("dy", DY), ("dz", DZ),
    ("phi", PHI), ("theta", THETA), ("psi", PSI), ("dphi", DPHI), ("dtheta", DTHETA), ("dpsi", DPSI),
)
INPUT_SIZE = 4


def state_vector(position, velocity, attitude, rates) -> np.ndarray:
    """Pack physical quantities into the eq. 7 state vector.

    Parameters
    ----------
    position : (3,) array_like
        x, y, z [m].
    velocity : (3,) array_like
        dx, dy, dz [m/s].
    attitude : (3,) array_like
        roll phi, pitch theta, yaw psi [rad].
    rates : (3,) array_like
        dphi, dtheta, dpsi [rad/s].

    Returns
    -------
    (12,) ndarray
    """
    s = np.zeros(STATE_SIZE)
    s[[X, Y, Z]] = position
    s[[DX, DY, DZ]] = velocity
    s[[PHI, THETA, PSI]] = attitude
    s[[DPHI, DTHETA, DPSI]] = rates
    return s


@jit_plant
def quadrotor_rhs(t, x, u, p, dx):
    """Eq. 6 (corrected, erratum E1): ``dx = f(x, u)``; t is unused (time-invariant)."""
    m = p[P_M]
    sphi, cphi = sincos(x[PHI])
    sth, cth = sincos(x[THETA])
    spsi, cpsi = sincos(x[PSI])
    a = u[0] / m
    dx[PHI] = x[DPHI]
    dx[THETA] = x[DTHETA]
    dx[PSI] = x[DPSI]
    dx[X] = x[DX]
    dx[Y] = x[DY]
    dx[Z] = x[DZ]
    dx[DX] = (cphi * sth * cpsi + sphi * spsi) * a
    dx[DY] = (cphi * sth * spsi - sphi * cpsi) * a  # printed "+ sin(phi)cos(psi)": E1
    dx[DZ] = cphi * cth * a - p[P_G]
    jx = p[P_JX]
    jy = p[P_JY]
    jz = p[P_JZ]
    k = p[P_ARM]  # l for the printed eq. 6 (E3), 1 for the physical model
    dx[DPHI] = (k * u[1] + x[DTHETA] * x[DPSI] * (jy - jz)) / jx
    dx[DTHETA] = (k * u[2] + x[DPHI] * x[DPSI] * (jz - jx)) / jy
    dx[DPSI] = (k * u[3] + x[DPHI] * x[DTHETA] * (jx - jy)) / jz


@jit_helper
def motor_forces(u, l, f):
    """Invert eq. 5: motor forces ``f = [F1, F2, F3, F4]`` [N] from ``u``.

    Eq. 5: u1 = F1+F2+F3+F4, u2 = (F4-F2) l, u3 = (F3-F1) l, u4 = (F4+F2-F1-F3) l.
    """
    s24 = 0.5 * (u[0] + u[3] / l)  # F2 + F4
    s13 = 0.5 * (u[0] - u[3] / l)  # F1 + F3
    d42 = u[1] / l  # F4 - F2
    d31 = u[2] / l  # F3 - F1
    f[0] = 0.5 * (s13 - d31)
    f[1] = 0.5 * (s24 - d42)
    f[2] = 0.5 * (s13 + d31)
    f[3] = 0.5 * (s24 + d42)


def mixer(forces, l):
    """Eq. 5 forward: inputs ``u`` from motor forces ``[F1..F4]`` [N], arm ``l`` [m]."""
    f1, f2, f3, f4 = np.asarray(forces, dtype=float)
    return np.array([f1 + f2 + f3 + f4, (f4 - f2) * l, (f3 - f1) * l, (f4 + f2 - f1 - f3) * l])


def motor_forces_of(u, l) -> np.ndarray:
    """Motor forces for one input vector (Python convenience around :func:`motor_forces`)."""
    f = np.zeros(4)
    motor_forces(np.ascontiguousarray(u, dtype=float), float(l), f)
    return f
