"""Cascaded PID: the baseline the paper compares against.

Position loop (per axis, e = p_d - p)::

    a = a_d + kp e + kd (v_d - v) + ki xi,     d(xi)/dt = e  (clamped, see below)

then the inverse solution (:func:`~fxtquad.control._common.thrust_and_attitude`)
gives thrust u1 and desired roll/pitch; the attitude loop (per angle, e = angle_d -
angle, yaw error wrapped)::

    angular acceleration = kp e - kd rate + ki xi,   u_i = J_i * accel / moment_gain

Anti-windup: each integrator stops integrating when it is at its limit and the error
would push it further (conditional integration), so |xi| exceeds its limit by at most one
step's increment.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller
from ._common import M, MODEL_SIZE, thrust_and_attitude, wrap
from ..params import field_layout, tunable
from .base import KernelController

Gain = Field(ge=0, allow_inf_nan=False)


class PIDGains(BaseModel):
    """Cascaded-PID gains (defaults defined here only). Units: 1/s^2, 1/s, 1/s^3, rad."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    kp_xy: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.05, 50.0))   # 1/s^2
    kd_xy: float = Field(1.6, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.05, 30.0))   # 1/s
    ki_xy: float = Field(0.1, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-3, 20.0))   # 1/s^3
    kp_z: float = Field(4.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 100.0))
    kd_z: float = Field(3.2, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 50.0))
    ki_z: float = Field(0.5, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-3, 50.0))
    kp_att: float = Field(36.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1.0, 3000.0))  # 1/s^2
    kd_att: float = Field(8.4, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.3, 200.0))   # 1/s
    ki_att: float = Field(4.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-3, 200.0))   # 1/s^3
    kp_yaw: float = Field(16.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.5, 1000.0))
    kd_yaw: float = Field(8.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 200.0))
    ki_yaw: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-3, 100.0))
    # m s: ki_z*5 = 2.5 m/s^2 covers a 25 % mass error
    i_max_pos: float = Field(5.0, gt=0, allow_inf_nan=False,
                             json_schema_extra=tunable(0.5, 50.0, limit=True))
    i_max_att: float = Field(0.5, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.05, 5.0, limit=True))   # rad s
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(0.17, 1.4, log=False, limit=True))  # rad
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False,
                          json_schema_extra=tunable(0.2, 5.0, limit=True))  # m/s^2, least upward specific force


#: Index of each gain in the packed parameters (after the model block), from PIDGains's fields.
G = field_layout(PIDGains, MODEL_SIZE)


@jit_controller
def pid_kernel(t, x, xc, r, g, u, dxc, aux):
    """Cascaded PID (module docstring); state: integrals of the x, y, z, roll, pitch, yaw errors."""
    m = g[M.m]
    imp = g[G.i_max_pos]
    ima = g[G.i_max_att]
    # position loop -------------------------------------------------------
    ex = r[REF.x] - x[X]
    ey = r[REF.y] - x[Y]
    ez = r[REF.z] - x[Z]
    ax = r[REF.ax] + g[G.kp_xy] * ex + g[G.kd_xy] * (r[REF.vx] - x[DX]) + g[G.ki_xy] * xc[0]
    ay = r[REF.ay] + g[G.kp_xy] * ey + g[G.kd_xy] * (r[REF.vy] - x[DY]) + g[G.ki_xy] * xc[1]
    az = r[REF.az] + g[G.kp_z] * ez + g[G.kd_z] * (r[REF.vz] - x[DZ]) + g[G.ki_z] * xc[2]
    psi_d = r[REF.yaw]
    u1, phi_d, theta_d = thrust_and_attitude(ax, ay, az, psi_d, x[PHI], x[THETA], m, g[M.g],
                                             g[G.tilt_max], g[G.fz_min])
    # attitude loop -------------------------------------------------------
    ephi = phi_d - x[PHI]
    eth = theta_d - x[THETA]
    epsi = wrap(psi_d - x[PSI])
    aphi = g[G.kp_att] * ephi - g[G.kd_att] * x[DPHI] + g[G.ki_att] * xc[3]
    ath = g[G.kp_att] * eth - g[G.kd_att] * x[DTHETA] + g[G.ki_att] * xc[4]
    apsi = g[G.kp_yaw] * epsi + g[G.kd_yaw] * (r[REF.yaw_rate] - x[DPSI]) + g[G.ki_yaw] * xc[5]
    k = g[M.moment_gain]
    u[0] = u1
    u[1] = g[M.Jx] * aphi / k
    u[2] = g[M.Jy] * ath / k
    u[3] = g[M.Jz] * apsi / k
    aux[0] = phi_d
    aux[1] = theta_d
    # integrators with conditional-integration anti-windup ----------------
    errs = (ex, ey, ez, ephi, eth, epsi)
    for i in range(6):
        lim = imp if i < 3 else ima
        e = errs[i]
        if (xc[i] >= lim and e > 0.0) or (xc[i] <= -lim and e < 0.0):
            dxc[i] = 0.0
        else:
            dxc[i] = e


class PID(KernelController):
    """Cascaded PID with anti-windup (see module docstring).

    Parameters
    ----------
    gains : PIDGains, optional
        Defaults are :class:`PIDGains`'s.
    """

    name = "pid"
    state_names = ("int_ex", "int_ey", "int_ez", "int_ephi", "int_etheta", "int_epsi")
    kernel = staticmethod(pid_kernel)
    gains_class = PIDGains

    def __init__(self, gains: PIDGains | None = None):
        self.gains = self.make_gains(gains)

