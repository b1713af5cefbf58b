"""``cf-mellinger``: the Crazyflie firmware's Mellinger controller (release 2025.12.1).

Built from the facts sheet ``crazyflie-firmware-2025.12.1.md`` (section 3; ``bitcraze/crazyflie-firmware``
at tag 2025.12.1, ``src/modules/src/controller/controller_mellinger.c``). The whole law runs on the
500 Hz ticks (dt = 2 ms) and holds its output in between; per tick, with the estimate
(p, v, R) and the high-level commander's set-point (p_d, v_d, a_d, yaw psi_d, body rates w_d)::

    e_p = p_d - p,  e_v = v_d - v,   I_p += e_p dt  (clamped to 2, 2, 0.4 m s)
    F_d = m a_d + K_p e_p + K_d e_v + K_i I_p + m g e_z                      [N]
    T   = F_d . R e_z
    z_d = F_d / |F_d|,  y_d = unit(z_d x (cos psi_d, sin psi_d, 0)),  x_d = y_d x z_d
    e_R = vee(R_d^T R - R^T R_d)                        (no 1/2; then e_R,y negated: legacy pitch)
    e_w = w_d - w   (gyro; y negated),  de_w = (e_w - e_w,prev) / dt        (roll, pitch)
    I_m += -e_R dt  (clamped to 1, 1, 1500)
    M_xy = -kR_xy e_R + kw_xy e_w + ki_m_xy I_m + kd_omega_rp de_w,   M_z = -kR_z e_R,z + kw_z e_w,z + ki_m_z I_m,z
    control = (132000 T, clamp(M_x), clamp(M_y), clamp(-M_z))   (torques within +-32000, int16)

with zero torques and all six integrals reset when the thrust is not positive. The set-point's
body rates are those the high-level commander computes from the reference by differential
flatness (``pptraj.c:314-327``; sheet 1.3): ``z_b = unit(a + g e_z)``, ``y_b = unit(z_b x (cos psi,
sin psi, 0))``, ``x_b = y_b x z_b``, ``h = (jerk - (z_b . jerk) z_b) / |a + g e_z|``,
``w_d = (-h . y_b, h . x_b, dpsi (z_b)_z)``. Then the shared motor path of :mod:`.crazyflie`.

State (:data:`S`): the six integrals (the z position integral as an offset from the value that
holds the hover count), the previous roll and pitch rate errors, the gyro filter and the held
outputs (thrust, torques, desired roll and pitch).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_controller, jit_function, jit_helper, sincos
from ..params import field_layout, pack_fields, segments, tunable
from ..layout import DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from ._common import M, MODEL_SIZE, model_vector
from .crazyflie import (ATT_DIVIDER, GRAVITY, H, TICK, FirmwareController, clamp, firmware_inputs, gain,
                        gyro_filter, hardware_vector, held_outputs, phase, trunc)
from ._common import cross
from .se3 import attitude_error, zyx_angles, zyx_matrix

#: |F_d| [N] and |z_d x x_c| below which the degenerate branches are taken.
_TINY = 1e-12
#: Saturation of the torque outputs (``controller_mellinger.c:284-315``).
TORQUE_LIMIT = 32000.0



class CfMellingerGains(BaseModel):
    """The firmware's ``ctrlMel`` defaults (``controller_mellinger.c:50-90``; sheet 3.1), defined here only.

    ``mass`` [kg] (the firmware's CF_MASS), ``mass_thrust`` [PWM per N]; position gains in
    N/m, N/(m/s), N/(m s) and their integral ranges [m s]; attitude gains in PWM units per rad,
    per rad/s, per rad s, and per rad/s^2 for ``kd_omega_rp``; ``i_range_m_*`` [rad s].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    mass: float = Field(0.029, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 0.1))
    mass_thrust: float = Field(132000.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(5e4, 3e5))
    kp_xy: float = gain(0.4, 0.04, 4.0)
    kd_xy: float = gain(0.2, 0.02, 2.0)
    ki_xy: float = gain(0.05, 0.001, 1.0)
    i_range_xy: float = gain(2.0, 0.1, 20.0, limit=True)
    kp_z: float = gain(1.25, 0.1, 12.0)
    kd_z: float = gain(0.4, 0.04, 4.0)
    ki_z: float = gain(0.05, 0.001, 1.0)
    i_range_z: float = gain(0.4, 0.05, 4.0, limit=True)
    kR_xy: float = gain(70000.0, 5000.0, 500000.0)
    kw_xy: float = gain(20000.0, 1000.0, 200000.0)
    ki_m_xy: float = gain(0.0, 0.0, 5000.0, log=False)
    i_range_m_xy: float = gain(1.0, 0.1, 10.0, limit=True)
    kR_z: float = gain(60000.0, 5000.0, 500000.0)
    kw_z: float = gain(12000.0, 1000.0, 100000.0)
    ki_m_z: float = gain(500.0, 10.0, 5000.0)
    i_range_m_z: float = gain(1500.0, 10.0, 15000.0, limit=True)
    kd_omega_rp: float = gain(200.0, 5.0, 2000.0)


#: Index of each gain in the packed parameters (after the model block).
G = field_layout(CfMellingerGains, MODEL_SIZE)
#: Derived block after the gains: the z integral's preload, then the hardware block.
D = segments("CfMellingerDerived", [("iz0", 1)])
OFF_D = MODEL_SIZE + len(G)
OFF_H = OFF_D + D.size
#: Controller state blocks.
S = segments("CfMellingerState", [("ip", 3), ("im", 3), ("ew_prev", 2), ("gyro", 6), ("thrust", 1), ("roll", 1),
                                  ("pitch", 1), ("yaw", 1), ("phi_d", 1), ("theta_d", 1)])
STATE_NAMES = (("int_ex", "int_ey", "int_ez_offset", "int_eR_x", "int_eR_y", "int_eR_z", "ew_prev_x", "ew_prev_y")
               + tuple(f"gyro_lpf_{a}_{w}" for a in ("p", "q", "r") for w in ("w1", "w2"))
               + ("thrust_offset", "control_roll", "control_pitch", "control_yaw", "phi_d", "theta_d"))


@jit_helper
def flat_rates(a0, a1, a2, j0, j1, j2, psi, dpsi, g):
    """The high-level commander's body-rate set-point [rad/s] from acceleration, jerk and yaw (module docstring)."""
    b0 = a0
    b1 = a1
    b2 = a2 + g
    n = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
    if n < _TINY:
        return 0.0, 0.0, 0.0
    z0 = b0 / n
    z1 = b1 / n
    z2 = b2 / n
    sp, cp = sincos(psi)
    y0, y1, y2 = cross(z0, z1, z2, cp, sp, 0.0)
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ny < _TINY:
        return 0.0, 0.0, dpsi * z2
    y0 /= ny
    y1 /= ny
    y2 /= ny
    x0, x1, x2 = cross(y0, y1, y2, z0, z1, z2)
    pj = z0 * j0 + z1 * j1 + z2 * j2
    h0 = (j0 - pj * z0) / n
    h1 = (j1 - pj * z1) / n
    h2 = (j2 - pj * z2) / n
    return -(h0 * y0 + h1 * y1 + h2 * y2), h0 * x0 + h1 * x1 + h2 * x2, dpsi * z2


@jit_helper
def _set(xc, dxc, k, new, h):
    """State ``k`` stepped to ``new``: its ``dxc``."""
    dxc[k] = (new - xc[k]) / h


@jit_function  # the whole 500 Hz tick: compiled once, not copied into the kernel
def _law(x, xc, r, g, dxc, aux, wp, wq, wr, h):
    """One 500 Hz tick of the law: the new held outputs ``(thrust count, roll, pitch, yaw)``, the state's step."""
    dt = ATT_DIVIDER * TICK
    m = g[G.mass]
    # position part: errors, integrals (z as an offset from its hover preload), desired force
    ep = (r[REF.x] - x[X], r[REF.y] - x[Y], r[REF.z] - x[Z])
    ev = (r[REF.vx] - x[DX], r[REF.vy] - x[DY], r[REF.vz] - x[DZ])
    iz0 = g[OFF_D + D.iz0]
    ix = clamp(xc[S.ip] + ep[0] * dt, -g[G.i_range_xy], g[G.i_range_xy])
    iy = clamp(xc[S.ip + 1] + ep[1] * dt, -g[G.i_range_xy], g[G.i_range_xy])
    iz = clamp((xc[S.ip + 2] + iz0) + ep[2] * dt, -g[G.i_range_z], g[G.i_range_z])
    F0 = m * r[REF.ax] + g[G.kp_xy] * ep[0] + g[G.kd_xy] * ev[0] + g[G.ki_xy] * ix
    F1 = m * r[REF.ay] + g[G.kp_xy] * ep[1] + g[G.kd_xy] * ev[1] + g[G.ki_xy] * iy
    F2 = m * r[REF.az] + g[G.kp_z] * ep[2] + g[G.kd_z] * ev[2] + g[G.ki_z] * iz + m * GRAVITY
    R = zyx_matrix(x[PHI], x[THETA], x[PSI])
    T = F0 * R[2] + F1 * R[5] + F2 * R[8]
    # desired attitude from the force and the set-point yaw
    n = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
    if n > _TINY:
        zd0 = F0 / n
        zd1 = F1 / n
        zd2 = F2 / n
    else:
        zd0 = R[2]
        zd1 = R[5]
        zd2 = R[8]
    sy, cy = sincos(r[REF.yaw])
    y0, y1, y2 = cross(zd0, zd1, zd2, cy, sy, 0.0)
    ny = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if ny > _TINY:
        y0 /= ny
        y1 /= ny
        y2 /= ny
    else:  # z_d along the heading: keep the current body y axis
        y0 = R[1]
        y1 = R[4]
        y2 = R[7]
    x0, x1, x2 = cross(y0, y1, y2, zd0, zd1, zd2)
    Rd = (x0, y0, zd0, x1, y1, zd1, x2, y2, zd2)
    eh, _ = attitude_error(R, Rd)  # vee(...) / 2
    erx = 2.0 * eh[0]
    ery = -2.0 * eh[1]  # legacy pitch sign
    erz = 2.0 * eh[2]
    # rate errors (legacy y), their derivative, attitude integrals
    wd0, wd1, wd2 = flat_rates(r[REF.ax], r[REF.ay], r[REF.az], r[REF.jx], r[REF.jy], r[REF.jz], r[REF.yaw],
                               r[REF.yaw_rate], GRAVITY)
    ewx = wd0 - wp
    ewy = -(wd1 - wq)
    ewz = wd2 - wr
    dewx = (ewx - xc[S.ew_prev]) / dt
    dewy = (ewy - xc[S.ew_prev + 1]) / dt
    imx = clamp(xc[S.im] - erx * dt, -g[G.i_range_m_xy], g[G.i_range_m_xy])
    imy = clamp(xc[S.im + 1] - ery * dt, -g[G.i_range_m_xy], g[G.i_range_m_xy])
    imz = clamp(xc[S.im + 2] - erz * dt, -g[G.i_range_m_z], g[G.i_range_m_z])
    Mx = -g[G.kR_xy] * erx + g[G.kw_xy] * ewx + g[G.ki_m_xy] * imx + g[G.kd_omega_rp] * dewx
    My = -g[G.kR_xy] * ery + g[G.kw_xy] * ewy + g[G.ki_m_xy] * imy + g[G.kd_omega_rp] * dewy
    Mz = -g[G.kR_z] * erz + g[G.kw_z] * ewz + g[G.ki_m_z] * imz
    thrust = g[G.mass_thrust] * T
    if thrust > 0.0:
        o_r = trunc(clamp(Mx, -TORQUE_LIMIT, TORQUE_LIMIT))
        o_p = trunc(clamp(My, -TORQUE_LIMIT, TORQUE_LIMIT))
        o_y = trunc(clamp(-Mz, -TORQUE_LIMIT, TORQUE_LIMIT))
    else:  # no thrust: no torques, all six integrals reset
        o_r = 0.0
        o_p = 0.0
        o_y = 0.0
        ix = 0.0
        iy = 0.0
        iz = 0.0
        imx = 0.0
        imy = 0.0
        imz = 0.0
    phi_d, theta_d, _ = zyx_angles(Rd)
    # state: everything advances on the 500 Hz ticks only, the outputs are held in between
    _set(xc, dxc, S.ip, ix, h)
    _set(xc, dxc, S.ip + 1, iy, h)
    _set(xc, dxc, S.ip + 2, iz - iz0, h)
    _set(xc, dxc, S.im, imx, h)
    _set(xc, dxc, S.im + 1, imy, h)
    _set(xc, dxc, S.im + 2, imz, h)
    _set(xc, dxc, S.ew_prev, ewx, h)
    _set(xc, dxc, S.ew_prev + 1, ewy, h)
    t_h = g[OFF_H + H.t_hover]
    if thrust > 1e12:  # a command far beyond the cap (errors of kilometres): floor() stays exact
        thrust = 1e12
    if thrust < -1e12:
        thrust = -1e12
    t_new = math.floor(thrust)
    _set(xc, dxc, S.thrust, t_new - t_h, h)
    _set(xc, dxc, S.roll, o_r, h)
    _set(xc, dxc, S.pitch, o_p, h)
    _set(xc, dxc, S.yaw, o_y, h)
    _set(xc, dxc, S.phi_d, phi_d, h)
    _set(xc, dxc, S.theta_d, theta_d, h)
    aux[0] = xc[S.phi_d] + h * dxc[S.phi_d]  # as the engine will hold them, from this tick on
    aux[1] = xc[S.theta_d] + h * dxc[S.theta_d]
    return t_new, o_r, o_p, o_y


@jit_controller
def cf_mellinger_kernel(t, x, xc, r, g, u, dxc, aux):
    """The firmware's Mellinger controller and motor path (module docstring); aux = desired roll, pitch [rad]."""
    hw = OFF_H
    h = g[hw + H.period]
    tick, att, _ = phase(t, g, hw)
    for i in range(S.size):
        dxc[i] = 0.0
    wp, wq, wr = gyro_filter(x, xc, dxc, S.gyro, tick, g, hw)
    t_h = g[hw + H.t_hover]
    t_int, c_r, c_p, c_y = held_outputs(xc, S.thrust, t_h)  # thrust, roll, pitch, yaw: consecutive states
    aux[0] = xc[S.phi_d]
    aux[1] = xc[S.theta_d]
    if att > 0.0:  # the whole law on the 500 Hz ticks; its outputs held in between
        t_int, c_r, c_p, c_y = _law(x, xc, r, g, dxc, aux, wp, wq, wr, h)
    firmware_inputs(t_int, c_r, c_p, c_y, g, hw, g[M.moment_gain], u, t)


class CfMellinger(FirmwareController):
    """The Crazyflie firmware's Mellinger controller (module docstring; docs/controllers.md).

    Parameters as :class:`~fxtquad.control.crazyflie.FirmwareController`'s (gains: :class:`CfMellingerGains`).
    """

    name = "cf-mellinger"
    kernel = staticmethod(cf_mellinger_kernel)
    gains_class = CfMellingerGains
    state_names = STATE_NAMES

    def preload(self, name: str, vehicle) -> float:
        """The z position integral's hover value [m s] for ``int_ez_offset`` (:meth:`params`); 0 for every other entry."""
        if name != "int_ez_offset":
            return 0.0
        return float(self.params(vehicle)[OFF_D + D.iz0])

    def params(self, vehicle) -> np.ndarray:
        """Model block, gains, the z integral's preload :data:`D`, the hardware block :data:`~.crazyflie.H`."""
        hw = hardware_vector(self.hardware, vehicle, self._period)
        gn = self.gains
        iz0 = ((hw[H.t_hover] + 0.5) / gn.mass_thrust - gn.mass * GRAVITY) / gn.ki_z if gn.ki_z > 0 else 0.0
        iz0 = min(max(iz0, -gn.i_range_z), gn.i_range_z)
        return np.concatenate([model_vector(vehicle), pack_fields(gn), [iz0], hw])


__all__ = ["CfMellinger", "CfMellingerGains", "S", "STATE_NAMES", "cf_mellinger_kernel", "flat_rates"]
