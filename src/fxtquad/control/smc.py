"""Sliding-mode control with a boundary layer, cascaded like the PID.

Position loop, per axis (e = p_d - p, de = v_d - v)::

    s = de + lam e
    a = a_d + lam de + k s + eta sat(s / phi_b)

so that, ignoring the attitude lag, ``ds/dt = -k s - eta sat(s / phi_b)`` (the
exponential reaching law with the signum replaced by a saturation). The desired
acceleration goes through the inverse solution
(:func:`~fxtquad.control._common.thrust_and_attitude`) for the thrust u1 and the
desired roll and pitch.

Attitude loop, per angle (e = angle_d - angle, yaw error wrapped)::

    s = de + lam e
    angular acceleration = dd_angle_d + lam de + k s + eta sat(s / phi_b)
    u_i = (J_i * angular acceleration - gyroscopic term of eq. 6) / moment_gain

which cancels eq. 6's gyroscopic terms exactly (for the nominal model). Yaw rate and
acceleration come from the reference; the roll and pitch set-points come from the
position loop and have no analytic derivative, so a first-order filter of phi_d,
theta_d (time constant ``tau_d``, declared controller state) supplies the dirty
derivative ``(angle_d - filtered) / tau_d``; their second derivatives are taken as 0.

Inside the boundary layer ``|s| < phi_b`` the law is linear with slope ``eta / phi_b``
in s; outside it the switching term is bounded by ``eta``. Shrinking ``phi_b``
towards zero recovers the discontinuous ``sgn(s)`` law and its chattering, which stays
bounded (the switching term never exceeds ``eta``): in the attitude loop once
``eta_att / phi_att`` exceeds about ``2 / dt`` (sample-rate switching; with
dt = 1 ms that is ``phi_att`` below about 1e-3 rad/s), in the position loop once
its in-layer gain ``eta_xy / phi_xy`` outruns the attitude loop (above about
40 1/s with the other defaults, i.e. ``phi_xy`` below about 0.026 m/s: a limit
cycle through the cascade's attitude lag). The default layers sit a factor 3
(position) and 20 (attitude) above those thresholds, so the default flight is free
of chattering and a user can shrink them to see it. ``eta_z`` = 3 m/s^2 covers a
model-mass error of +-20 % (which needs 0.25 g), so the altitude error then stays
inside the layer, ``|e_z| <~ phi_z / lam_z``.
Beware that with the ``paper`` preset (moment_gain = l, erratum E3) any chattering
of the moment inputs maps to motor forces of tens to thousands of newtons.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller, jit_helper
from ._common import M, MODEL_SIZE, thrust_and_attitude, wrap
from ..params import field_layout, tunable
from .base import KernelController


class SMCGains(BaseModel):
    """Boundary-layer sliding-mode gains (defaults defined here only).

    Per loop (``xy``: x and y, ``z``, ``att``: roll and pitch, ``yaw``):
    ``lam`` [1/s] the surface slope, ``k`` [1/s] the linear reaching gain, ``eta``
    the switching gain [m/s^2 for position, rad/s^2 for attitude], ``phi`` the
    boundary-layer half-width in s [m/s for position, rad/s for attitude].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    lam_xy: float = Field(1.5, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 20.0))   # 1/s
    k_xy: float = Field(1.5, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 30.0))     # 1/s
    eta_xy: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 30.0))   # m/s^2
    phi_xy: float = Field(0.08, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.005, 2.0))  # m/s
    lam_z: float = Field(2.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 30.0))
    k_z: float = Field(2.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 50.0))
    eta_z: float = Field(3.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 50.0))
    phi_z: float = Field(0.02, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.002, 2.0))
    lam_att: float = Field(10.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.5, 200.0))  # 1/s
    k_att: float = Field(10.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 300.0))    # 1/s
    eta_att: float = Field(2.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 200.0))  # rad/s^2
    phi_att: float = Field(0.02, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.002, 2.0))  # rad/s
    lam_yaw: float = Field(6.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.3, 100.0))
    k_yaw: float = Field(6.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.1, 200.0))
    eta_yaw: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 100.0))
    phi_yaw: float = Field(0.02, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.002, 2.0))
    tau_d: float = Field(0.02, gt=0, allow_inf_nan=False,
                         json_schema_extra=tunable(0.002, 0.3))  # s, desired-attitude differentiator
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(0.17, 1.4, log=False, limit=True))  # rad
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False,
                          json_schema_extra=tunable(0.2, 5.0, limit=True))  # m/s^2, least upward specific force


#: Index of each gain in the packed parameters (after the model block), from SMCGains's fields.
G = field_layout(SMCGains, MODEL_SIZE)


@jit_helper
def sat(z):
    """Unit saturation: ``z`` clipped to [-1, 1] (the boundary-layer ``sgn``)."""
    if z > 1.0:
        return 1.0
    if z < -1.0:
        return -1.0
    return z


@jit_helper
def smc_accel(e, de, dd_ref, lam, k, eta, phi_b):
    """One surface ``s = de + lam e`` and its reaching-law acceleration.

    Parameters
    ----------
    e, de : float
        Error (reference - actual) and its derivative [m, m/s or rad, rad/s].
    dd_ref : float
        Reference second derivative [m/s^2 or rad/s^2].
    lam, k, eta, phi_b : float
        Surface slope [1/s], linear reaching gain [1/s], switching gain and
        boundary-layer half-width (> 0).

    Returns
    -------
    float
        Commanded second derivative ``dd_ref + lam de + k s + eta sat(s / phi_b)``.
    """
    s = de + lam * e
    return dd_ref + lam * de + k * s + eta * sat(s / phi_b)


@jit_controller
def smc_kernel(t, x, xc, r, g, u, dxc, aux):
    """Sliding-mode law with a boundary layer (module docstring)."""
    m = g[M.m]
    # position loop -------------------------------------------------------
    ax = smc_accel(r[REF.x] - x[X], r[REF.vx] - x[DX], r[REF.ax], g[G.lam_xy], g[G.k_xy], g[G.eta_xy], g[G.phi_xy])
    ay = smc_accel(r[REF.y] - x[Y], r[REF.vy] - x[DY], r[REF.ay], g[G.lam_xy], g[G.k_xy], g[G.eta_xy], g[G.phi_xy])
    az = smc_accel(r[REF.z] - x[Z], r[REF.vz] - x[DZ], r[REF.az], g[G.lam_z], g[G.k_z], g[G.eta_z], g[G.phi_z])
    psi_d = r[REF.yaw]
    u1, phi_d, theta_d = thrust_and_attitude(ax, ay, az, psi_d, x[PHI], x[THETA], m, g[M.g],
                                             g[G.tilt_max], g[G.fz_min])
    # desired-attitude differentiator (declared state xc = filtered phi_d, theta_d)
    tau = g[G.tau_d]
    dphi_d = (phi_d - xc[0]) / tau
    dtheta_d = (theta_d - xc[1]) / tau
    # attitude loop -------------------------------------------------------
    aphi = smc_accel(phi_d - x[PHI], dphi_d - x[DPHI], 0.0, g[G.lam_att], g[G.k_att], g[G.eta_att], g[G.phi_att])
    ath = smc_accel(theta_d - x[THETA], dtheta_d - x[DTHETA], 0.0, g[G.lam_att], g[G.k_att], g[G.eta_att], g[G.phi_att])
    apsi = smc_accel(wrap(psi_d - x[PSI]), r[REF.yaw_rate] - x[DPSI], r[REF.yaw_acc], g[G.lam_yaw], g[G.k_yaw], g[G.eta_yaw], g[G.phi_yaw])
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    u[0] = u1
    u[1] = (jx * aphi - x[DTHETA] * x[DPSI] * (jy - jz)) / k
    u[2] = (jy * ath - x[DPHI] * x[DPSI] * (jz - jx)) / k
    u[3] = (jz * apsi - x[DPHI] * x[DTHETA] * (jx - jy)) / k
    aux[0] = phi_d
    aux[1] = theta_d
    dxc[0] = dphi_d
    dxc[1] = dtheta_d


class SMC(KernelController):
    """Boundary-layer sliding-mode control (see module docstring).

    Controller state: ``phi_d_filt``, ``theta_d_filt`` [rad], the low-passed desired
    roll and pitch whose difference to the set-points gives their rates.

    Parameters
    ----------
    gains : SMCGains, optional
        Defaults are :class:`SMCGains`'s.
    """

    name = "smc"
    state_names = ("phi_d_filt", "theta_d_filt")
    kernel = staticmethod(smc_kernel)
    gains_class = SMCGains

    def __init__(self, gains: SMCGains | None = None):
        self.gains = self.make_gains(gains)


    def initial_state(self, x0, r0, vehicle):
        """Filter states start at the initial set-points, so the rate estimate starts at 0."""
        _, _, aux = self.compute(0.0, x0, np.zeros(self.state_size), r0, vehicle)
        return aux.copy()
