"""Closed-form references: the eq. 79 spiral, a figure-eight and fixed set-points."""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import BaseModel

from ..layout import REF
from .._jit import sincos
from ..blocks import jit_reference
from ..validation import Angle, Length, Rate, Speed, Vec3Length, bounded_float
from .base import SPEC_CONFIG, Reference, register_reference


@jit_reference
def spiral_kernel(t, p, r):
    """Eq. 79 generalised: x = R sin(w t), y = R sin(w t + phase), z = z0 + vz t, psi = psi0.

    p = [R (m), w (rad/s), phase (rad), z0 (m), vz (m/s), psi0 (rad)].
    """
    rad = p[0]
    w = p[1]
    ax = w * t
    ay = w * t + p[2]
    sx, cx = sincos(ax)
    sy, cy = sincos(ay)
    w2 = w * w
    r[REF.x] = rad * sx
    r[REF.y] = rad * sy
    r[REF.z] = p[3] + p[4] * t
    r[REF.vx] = rad * w * cx
    r[REF.vy] = rad * w * cy
    r[REF.vz] = p[4]
    r[REF.ax] = -rad * w2 * sx
    r[REF.ay] = -rad * w2 * sy
    r[REF.az] = 0.0
    r[REF.jx] = -rad * w2 * w * cx
    r[REF.jy] = -rad * w2 * w * cy
    r[REF.jz] = 0.0
    r[REF.sx] = rad * w2 * w2 * sx
    r[REF.sy] = rad * w2 * w2 * sy
    r[REF.sz] = 0.0
    r[REF.yaw] = p[5]
    r[REF.yaw_rate] = 0.0
    r[REF.yaw_acc] = 0.0


@jit_reference
def setpoint_kernel(t, p, r):
    """Constant position and yaw: p = [x, y, z (m), psi (rad)]; all derivatives zero."""
    for i in range(18):
        r[i] = 0.0
    r[REF.x] = p[0]
    r[REF.y] = p[1]
    r[REF.z] = p[2]
    r[REF.yaw] = p[3]


@jit_reference
def figure_eight_kernel(t, p, r):
    """Lemniscate of Gerono: x = R sin(w t), y = (R/2) sin(2 w t), z = z0, psi = psi0.

    p = [R (m), w = 2 pi / period (rad/s), z0 (m), psi0 (rad)]. The path crosses itself at
    the origin, where it starts (t = 0) with velocity (R w, R w, 0); its peak speed is
    ``R w sqrt(2)`` there.
    """
    rad = p[0]
    w = p[1]
    s1, c1 = sincos(w * t)
    s2, c2 = sincos(2.0 * w * t)
    h = 0.5 * rad
    w2 = w * w
    q = 2.0 * w  # the y channel's rate
    q2 = q * q
    for i in range(18):
        r[i] = 0.0
    r[REF.x] = rad * s1
    r[REF.y] = h * s2
    r[REF.z] = p[2]
    r[REF.vx] = rad * w * c1
    r[REF.vy] = h * q * c2
    r[REF.ax] = -rad * w2 * s1
    r[REF.ay] = -h * q2 * s2
    r[REF.jx] = -rad * w2 * w * c1
    r[REF.jy] = -h * q2 * q * c2
    r[REF.sx] = rad * w2 * w2 * s1
    r[REF.sy] = h * q2 * q2 * s2
    r[REF.yaw] = p[3]


def figure_eight(radius: float = 1.0, period: float = 10.0, z: float = 0.0, yaw: float = 0.0) -> Reference:
    """A figure-eight (lemniscate of Gerono) in the horizontal plane at height ``z``.

    Parameters
    ----------
    radius : float
        Half-width along x [m]; the half-height along y is ``radius / 2``.
    period : float
        Time of one full eight [s] (the y channel runs at twice the rate).
    z : float
        Height [m].
    yaw : float
        Constant yaw [rad].
    """
    return Reference("figure-eight", figure_eight_kernel,
                     np.array([radius, 2.0 * math.pi / period, z, yaw], dtype=float))


def spiral(radius: float = 8.0, omega: float = 0.2, phase: float = math.pi / 2, z0: float = -8.0,
           climb_rate: float = 0.2, yaw: float = 0.0) -> Reference:
    """The paper's spiral (eq. 79) with its printed defaults.

    Parameters
    ----------
    radius : float
        Horizontal amplitude R [m].
    omega : float
        Angular rate w [rad/s].
    phase : float
        Phase of y relative to x [rad] (pi/2 makes a circle).
    z0 : float
        Altitude at t = 0 [m].
    climb_rate : float
        Vertical speed [m/s].
    yaw : float
        Constant yaw [rad].
    """
    return Reference("spiral", spiral_kernel, np.array([radius, omega, phase, z0, climb_rate, yaw], float))


def setpoint(position=(0.0, 0.0, 0.0), yaw: float = 0.0, kind: str = "hover") -> Reference:
    """A fixed point: position [m] and yaw [rad], all derivatives zero."""
    x, y, z = (float(v) for v in position)
    return Reference(kind, setpoint_kernel, np.array([x, y, z, float(yaw)]))


def step_x(step: float = 1.0, yaw: float = 0.0) -> Reference:
    """Fig. 13's experiment: a fixed point ``step`` m along x.

    The shipped ``step-x`` scenario starts the vehicle hovering at the origin through its
    ``[initial]`` table; without one, a scenario starts on the reference (the default).
    """
    return setpoint((step, 0.0, 0.0), yaw, kind="step-x")


def hover(position=(0.0, 0.0, 0.0), yaw: float = 0.0) -> Reference:
    """Hold a position [m] and yaw [rad]."""
    return setpoint(position, yaw, kind="hover")


# --- the scenario tables of these references ----------------------------------------
class SpiralSpec(BaseModel):
    """Eq. 79 spiral options (defaults as printed)."""

    model_config = SPEC_CONFIG
    kind: Literal["spiral"]
    radius: Length = 8.0  # m
    omega: Rate = 0.2  # rad/s
    phase: Angle = math.pi / 2  # rad
    z0: Length = -8.0  # m
    climb_rate: Speed = 0.2  # m/s
    yaw: Angle = 0.0  # rad


class StepXSpec(BaseModel):
    """Fig. 13: a fixed point ``step`` m along x."""

    model_config = SPEC_CONFIG
    kind: Literal["step-x"]
    step: Length = 1.0  # m
    yaw: Angle = 0.0  # rad


class HoverSpec(BaseModel):
    """Hold a position [m] and yaw [rad]."""

    model_config = SPEC_CONFIG
    kind: Literal["hover"]
    position: Vec3Length = [0.0, 0.0, 0.0]
    yaw: Angle = 0.0


class FigureEightSpec(BaseModel):
    """A figure-eight (lemniscate of Gerono): ``radius`` [m], ``period`` [s], height ``z`` [m], ``yaw`` [rad]."""

    model_config = SPEC_CONFIG
    kind: Literal["figure-eight"]
    radius: bounded_float(ge=0.0, le=1e6) = 1.0  # m
    period: bounded_float(ge=1e-3, le=1e7) = 10.0  # s
    z: Length = 0.0  # m
    yaw: Angle = 0.0  # rad


register_reference(SpiralSpec, lambda s, base_dir: spiral(s.radius, s.omega, s.phase, s.z0, s.climb_rate, s.yaw))
register_reference(StepXSpec, lambda s, base_dir: step_x(s.step, s.yaw))
register_reference(HoverSpec, lambda s, base_dir: hover(s.position, s.yaw))
register_reference(FigureEightSpec, lambda s, base_dir: figure_eight(s.radius, s.period, s.z, s.yaw))
