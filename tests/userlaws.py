"""Controllers "of a user's own", importable as ``userlaws:<name>`` by the tests (and their worker processes).

``PythonPD`` and ``pd_kernel`` are the same PID law (three declared integrals, a helper both
call), in plain Python and through :func:`fxtquad.control.kernel`; ``RaisesLater`` raises from its law at t >= 0.5 s.
"""

from __future__ import annotations

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from fxtquad.control import REF, PythonController, kernel, layout, thrust_and_attitude, wrap
from fxtquad.plant import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z


class PDGains(BaseModel):
    """PD gains. Units: 1/s^2, 1/s, rad, m/s^2."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)
    kp: float = Field(2.0, ge=0)
    kd: float = Field(2.5, ge=0)
    ki: float = Field(0.5, ge=0)
    kp_att: float = Field(64.0, ge=0)
    kd_att: float = Field(16.0, ge=0)
    kp_yaw: float = Field(16.0, ge=0)
    kd_yaw: float = Field(8.0, ge=0)
    tilt_max: float = Field(0.6, gt=0, lt=1.5)
    fz_min: float = Field(1.0, ge=0)


@njit(inline="always", error_model="numpy")
def pid_axis(a_ref, e, e_rate, integral, kp, kd, ki):
    """Desired acceleration of one axis [m/s^2] from its error [m], error rate [m/s] and integral [m s]."""
    return a_ref + kp * e + kd * e_rate + ki * integral


@njit(inline="always", error_model="numpy")
def moments(att_d, att, rates, j, k, kp, kd, kp_yaw, kd_yaw, yaw_rate_d):
    """The three moment inputs [N m or N] of PD attitude loops on (roll, pitch, yaw) tuples."""
    return (j[0] * (kp * (att_d[0] - att[0]) - kd * rates[0]) / k,
            j[1] * (kp * (att_d[1] - att[1]) - kd * rates[1]) / k,
            j[2] * (kp_yaw * wrap(att_d[2] - att[2]) + kd_yaw * (yaw_rate_d - rates[2])) / k)


class PythonPD(PythonController):
    """PID on position (the integrals are declared state), the inverse solution, PD on attitude."""

    name = "user-python-pd"
    gains_class = PDGains
    state_names = ("int_ex", "int_ey", "int_ez")

    def __init__(self, gains=None):
        self.gains = self.make_gains(gains)

    def law(self, t, x, xc, r, vehicle):
        p = self.gains
        e = r[0:3] - x[[X, Y, Z]]
        a = [pid_axis(r[6 + i], e[i], r[3 + i] - x[(DX, DY, DZ)[i]], xc[i], p.kp, p.kd, p.ki) for i in range(3)]
        u1, phi_d, theta_d = thrust_and_attitude(a[0], a[1], a[2], r[15], x[PHI], x[THETA], vehicle.m, vehicle.g,
                                                 p.tilt_max, p.fz_min)
        m = moments((phi_d, theta_d, r[15]), (x[PHI], x[THETA], x[PSI]), (x[DPHI], x[DTHETA], x[DPSI]),
                    (vehicle.Jx, vehicle.Jy, vehicle.Jz), vehicle.moment_gain, p.kp_att, p.kd_att, p.kp_yaw,
                    p.kd_yaw, r[16])
        u = np.array([u1, m[0], m[1], m[2]])
        return u, e, np.array([phi_d, theta_d])


P = layout(PDGains)


@kernel(layout=P, state_names=("int_ex", "int_ey", "int_ez"), name="user-kernel-pd")
def pd_kernel(t, x, xc, r, g, u, dxc, aux):
    """The same law as PythonPD, compiled."""
    ex = r[REF.x] - x[X]
    ey = r[REF.y] - x[Y]
    ez = r[REF.z] - x[Z]
    ax = pid_axis(r[REF.ax], ex, r[REF.vx] - x[DX], xc[0], g[P.kp], g[P.kd], g[P.ki])
    ay = pid_axis(r[REF.ay], ey, r[REF.vy] - x[DY], xc[1], g[P.kp], g[P.kd], g[P.ki])
    az = pid_axis(r[REF.az], ez, r[REF.vz] - x[DZ], xc[2], g[P.kp], g[P.kd], g[P.ki])
    u1, phi_d, theta_d = thrust_and_attitude(ax, ay, az, r[REF.yaw], x[PHI], x[THETA], g[P.m], g[P.g],
                                             g[P.tilt_max], g[P.fz_min])
    m = moments((phi_d, theta_d, r[REF.yaw]), (x[PHI], x[THETA], x[PSI]), (x[DPHI], x[DTHETA], x[DPSI]),
                (g[P.Jx], g[P.Jy], g[P.Jz]), g[P.moment_gain], g[P.kp_att], g[P.kd_att], g[P.kp_yaw], g[P.kd_yaw],
                r[REF.yaw_rate])
    u[0] = u1
    u[1] = m[0]
    u[2] = m[1]
    u[3] = m[2]
    dxc[0] = ex
    dxc[1] = ey
    dxc[2] = ez
    aux[0] = phi_d
    aux[1] = theta_d


class RaisesLater(PythonController):
    """Hovers, then raises ZeroDivisionError from its law at t >= 0.5 s."""

    name = "raises-later"

    def law(self, t, x, xc, r, vehicle):
        if t >= 0.5:
            raise ZeroDivisionError("the user's law divided by zero")
        return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)


def make_stiff_pd(gains=None):
    """A factory (not a class): PythonPD with a stiffer position loop by default."""
    return PythonPD(gains if gains is not None else PDGains(kp=3.0, kd=3.0))
