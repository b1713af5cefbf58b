"""The paper's quadrotor model (eq. 6) as a pure right-hand side.

State order is the paper's eq. 7::

    x = [phi, dphi, theta, dtheta, psi, dpsi, z, dz, x, dx, y, dy]

angles in rad, rates in rad/s, positions in m (z up, gravity along -z),
velocities in m/s. The plant input ``uin`` (:data:`PLANT_INPUT_SIZE` entries) is what the actuator
and environment blocks deliver::

    uin[0:4]    eq. 5 inputs actually applied: total thrust [N] and the three moment
                inputs (see ``Vehicle.moment_model``)
    uin[4:7]    wind velocity at the vehicle, world frame [m/s]
    uin[7:10]   external force, world frame [N]
    uin[10:13]  external torque, body frame [N m] (added to the moments of eq. 6)

With the environment on (parameter ``env``), quadratic drag acts on the air-relative
velocity in body axes, ``F_b = -c * |v_b| * v_b`` (c = ``[cx, cy, cz]`` N/(m/s)^2,
RotorPy's parasitic drag), with the body axes of the ZYX attitude (whose third
column is eq. 6's thrust direction). With it off (the ideal paper case) none of that
is computed, and the right-hand side is eq. 6 exactly.

Deviations from the printed eq. 6 are listed in docs/paper-errata.md:
E1 (sign of ``sin(phi)cos(psi)`` in the y equation) is corrected here; E3 (l
entering twice) is kept for the ``paper-eq6`` moment model, as printed.
"""

from __future__ import annotations

import numpy as np

import math
from collections import namedtuple

from .._jit import sincos
from .payload import L as PL
from .payload import SIGNAL as PAYLOAD_SIGNAL
from .payload import gravity_torque, payload_params
from ..blocks import PlantBlock, jit_measure, jit_output, jit_plant, null_project
from ..actuators.motors import mixer, motor_forces, motor_forces_of  # noqa: F401  (eq. 5, re-exported)

from ..layout import (DPHI, DPSI, DTHETA, DX, DY, DZ, INPUT_SIZE, PHI, PLANT_INPUT_SIZE, PSI,  # noqa: F401
                      SPECIFIC_FORCE, STATE_NAMES, STATE_SIZE, THETA, U_FORCE, U_TORQUE, U_WIND, X, Y, Z)
#: Column names of the time series, in a user-friendly order, with their state index.
STATE_COLUMNS = (
    ("x", X), ("y", Y), ("z", Z), ("dx", DX), ("dy", DY), ("dz", DZ),
    ("phi", PHI), ("theta", THETA), ("psi", PSI), ("dphi", DPHI), ("dtheta", DTHETA), ("dpsi", DPSI),
)
# The plant input (applied eq. 5 inputs, wind, external force, external torque), the sizes and
# the plants' measurement (:attr:`fxtquad.blocks.PlantBlock.measurements`: the specific force an
# accelerometer at the centre of mass reads, body axes [m/s^2], ``f_b = R^T (a + g e3)``) are
# :mod:`fxtquad.layout`'s.
#: Limit group of each state (see ``[limits]``): position, velocity, angle, rate.
STATE_GROUPS = ("angle", "rate", "angle", "rate", "angle", "rate",
                "position", "velocity", "position", "velocity", "position", "velocity")

#: Packed plant parameters, in this order (``P.<name>`` is the index): the vehicle's
#: attributes, then the environment switch and the drag coefficients.
PLANT_PARAMS = ("m", "Jx", "Jy", "Jz", "l", "g", "moment_gain", "env", "cx", "cy", "cz")
P = namedtuple("PlantLayout", PLANT_PARAMS)(*range(len(PLANT_PARAMS)))


def plant_params(vehicle, drag=(0.0, 0.0, 0.0), environment: bool = False) -> np.ndarray:
    """The eq. 6 plant's parameter vector.

    Parameters
    ----------
    vehicle : Vehicle
    drag : (3,) array_like
        Quadratic drag coefficients in body axes [N/(m/s)^2].
    environment : bool
        Whether wind, drag and external force/torque are computed (off: eq. 6 exactly).
    """
    vals = {n: getattr(vehicle, n) for n in PLANT_PARAMS[:7]}
    vals.update(env=1.0 if environment else 0.0, cx=drag[0], cy=drag[1], cz=drag[2])
    return np.array([float(vals[n]) for n in PLANT_PARAMS])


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
    """Eq. 6 (corrected, erratum E1): ``dx = f(x, uin)``; t is unused (time-invariant)."""
    m = p[P.m]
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
    dx[DZ] = cphi * cth * a - p[P.g]
    jx = p[P.Jx]
    jy = p[P.Jy]
    jz = p[P.Jz]
    k = p[P.moment_gain]  # l for the printed eq. 6 (E3), 1 for the physical model
    dx[DPHI] = (k * u[1] + x[DTHETA] * x[DPSI] * (jy - jz)) / jx
    dx[DTHETA] = (k * u[2] + x[DPHI] * x[DPSI] * (jz - jx)) / jy
    dx[DPSI] = (k * u[3] + x[DPHI] * x[DTHETA] * (jx - jy)) / jz
    if p[P.env] > 0.0:
        # body axes b1, b2, b3 of R = Rz(psi) Ry(theta) Rx(phi) (columns); b3 is the thrust axis above
        r00 = cpsi * cth
        r10 = spsi * cth
        r20 = -sth
        r01 = cpsi * sth * sphi - spsi * cphi
        r11 = spsi * sth * sphi + cpsi * cphi
        r21 = cth * sphi
        r02 = cpsi * sth * cphi + spsi * sphi
        r12 = spsi * sth * cphi - cpsi * sphi
        r22 = cth * cphi
        vx = x[DX] - u[U_WIND]
        vy = x[DY] - u[U_WIND + 1]
        vz = x[DZ] - u[U_WIND + 2]
        b0 = r00 * vx + r10 * vy + r20 * vz
        b1 = r01 * vx + r11 * vy + r21 * vz
        b2 = r02 * vx + r12 * vy + r22 * vz
        sp = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        d0 = -p[P.cx] * sp * b0
        d1 = -p[P.cy] * sp * b1
        d2 = -p[P.cz] * sp * b2
        dx[DX] += (r00 * d0 + r01 * d1 + r02 * d2 + u[U_FORCE]) / m
        dx[DY] += (r10 * d0 + r11 * d1 + r12 * d2 + u[U_FORCE + 1]) / m
        dx[DZ] += (r20 * d0 + r21 * d1 + r22 * d2 + u[U_FORCE + 2]) / m
        dx[DPHI] += u[U_TORQUE] / jx
        dx[DTHETA] += u[U_TORQUE + 1] / jy
        dx[DPSI] += u[U_TORQUE + 2] / jz


def drag_force(states: np.ndarray, wind: np.ndarray, drag) -> np.ndarray:
    """The quadratic drag of :func:`quadrotor_rhs` in the world frame [N], vectorised over rows.

    Parameters
    ----------
    states : (N, 12) ndarray
        Eq. 7 states (attitude [rad], velocity [m/s]).
    wind : (N, 3) ndarray
        Wind velocity at the vehicle, world frame [m/s].
    drag : (3,) array_like
        Body-axis coefficients [N/(m/s)^2].

    Returns
    -------
    (N, 3) ndarray
        ``R (-c |v_b| v_b)`` with ``v_b = R' (v - wind)``, R the ZYX attitude: the force the
        plant adds when its environment is on (what a disturbance observer should see as
        "truth" under wind, with the external force ``fd_*``).
    """
    x = np.atleast_2d(np.asarray(states, dtype=float))
    phi, th, psi = x[:, PHI], x[:, THETA], x[:, PSI]
    cphi, sphi, cth, sth, cpsi, spsi = np.cos(phi), np.sin(phi), np.cos(th), np.sin(th), np.cos(psi), np.sin(psi)
    r = np.empty((len(x), 3, 3))
    r[:, 0, 0], r[:, 1, 0], r[:, 2, 0] = cpsi * cth, spsi * cth, -sth
    r[:, 0, 1], r[:, 1, 1], r[:, 2, 1] = cpsi * sth * sphi - spsi * cphi, spsi * sth * sphi + cpsi * cphi, cth * sphi
    r[:, 0, 2], r[:, 1, 2], r[:, 2, 2] = cpsi * sth * cphi + spsi * sphi, spsi * sth * cphi - cpsi * sphi, cth * cphi
    v = x[:, [DX, DY, DZ]] - np.atleast_2d(wind)
    vb = np.einsum("nji,nj->ni", r, v)
    fb = -np.asarray(drag, dtype=float) * np.linalg.norm(vb, axis=1, keepdims=True) * vb
    return np.einsum("nij,nj->ni", r, fb)


@jit_measure
def eq6_specific_force(x, dx, p, m):
    """Specific force in body axes [m/s^2] from the eq. 7 state x and its derivative dx (12,) each.

    ``m = R^T (dx[DX, DY, DZ] + g e3)`` with R the ZYX attitude of x: the acceleration the
    plant integrates, every force included, less gravity.
    """
    sphi, cphi = sincos(x[PHI])
    sth, cth = sincos(x[THETA])
    spsi, cpsi = sincos(x[PSI])
    a0 = dx[DX]
    a1 = dx[DY]
    a2 = dx[DZ] + p[P.g]
    m[0] = cpsi * cth * a0 + spsi * cth * a1 - sth * a2
    m[1] = (cpsi * sth * sphi - spsi * cphi) * a0 + (spsi * sth * sphi + cpsi * cphi) * a1 + cth * sphi * a2
    m[2] = (cpsi * sth * cphi + spsi * sphi) * a0 + (spsi * sth * cphi - cpsi * sphi) * a1 + cth * cphi * a2


_NP = len(PLANT_PARAMS)


@jit_plant
def quadrotor_payload_rhs(t, x, u, p, dx):
    """Eq. 6 carrying a payload from its start (:mod:`.payload`): the parameters switch, the
    payload's gravity torque ``r x R^T (0, 0, -mass g)`` adds to the moments.

    p = [eq. 6 parameters before (PLANT_PARAMS), after, payload.L entries].
    """
    tail = 2 * _NP
    if p[tail + PL.on] == 0.0:  # before the payload's step (its event sets the switch)
        quadrotor_rhs(t, x, u, p[:_NP], dx)
        return
    q = p[_NP:tail]
    quadrotor_rhs(t, x, u, q, dx)
    sphi, cphi = sincos(x[PHI])
    sth, cth = sincos(x[THETA])
    w = p[tail + PL.weight]
    fx = w * sth  # R^T (0, 0, -w), R = Rz Ry Rx: minus w times the third row of R
    fy = -w * cth * sphi
    fz = -w * cth * cphi
    tx, ty, tz = gravity_torque(p, tail, fx, fy, fz)
    dx[DPHI] += tx / q[P.Jx]
    dx[DTHETA] += ty / q[P.Jy]
    dx[DPSI] += tz / q[P.Jz]


@jit_output
def eq6_output(x, p, y):
    """The eq. 6 plant's state is the eq. 7 state: ``y = x``."""
    for i in range(STATE_SIZE):
        y[i] = x[i]



def eq6_plant(vehicle, y0, drag=(0.0, 0.0, 0.0), environment: bool = False, dt: float = 0.0, payload=None):
    """The eq. 6 plant as a wired block (its state is the eq. 7 state).

    Parameters
    ----------
    vehicle : Vehicle
    y0 : (12,) array_like
        Initial eq. 7 state (the plant's initial state itself).
    drag : (3,) array_like
        Quadratic drag coefficients, body axes [N/(m/s)^2].
    environment : bool
        Compute wind, drag and external force/torque (off: eq. 6 exactly, bit for bit).
    dt : float
        Integration step [s]; unused (the plant registry's common signature).
    payload : Payload, optional
        A point mass from its start on (:mod:`.payload`); without one the kernel is eq. 6 alone.
    """
    p = plant_params(vehicle, drag, environment)
    kern, signals, events = quadrotor_rhs, (), ()
    if payload is not None:
        p, events = payload_params(p, P, payload, vehicle.g)
        kern, signals = quadrotor_payload_rhs, ((PAYLOAD_SIGNAL, payload.mass_at),)
    return PlantBlock("eq6", kern, p, np.array(y0, dtype=float),
                      state_names=STATE_NAMES, output=eq6_output, state_is_output=True, groups=STATE_GROUPS,
                      project=null_project, needs_project=False, measure=eq6_specific_force,
                      measurements=SPECIFIC_FORCE, time_signals=signals, events=events)
