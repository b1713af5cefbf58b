"""``cf-pid``: the Crazyflie firmware's cascaded PID position controller (release 2025.12.1).

Built from the facts sheet ``crazyflie-firmware-2025.12.1.md`` (sections 2.1-2.6; the sheet cites
``bitcraze/crazyflie-firmware`` at tag 2025.12.1 by file and line), in the firmware's own units:
positions m, velocities m/s, angles deg (pitch with the firmware's legacy sign, positive nose
up), rates deg/s, thrust and torques in PWM counts. Twelve PID elements (:func:`pid_element`,
the firmware's ``pid.c``) in four loops::

    100 Hz  position (yaw-aligned frame)   v_des  = PID_pos(p_sp, p)                 [m -> m/s]
            velocity                       pitch_L = -PID_vx(v_des_x, v_x)            [m/s -> deg]
                                           roll    = -PID_vy(v_des_y, v_y)           (each clamped to 20 deg)
                                           T = 1000 PID_vz(v_des_z, v_z) + 36000      [PWM, >= 20000, <= 65535]
    500 Hz  attitude                       rate_des = PID_att(att_des, att)           [deg -> deg/s]
            rate                           out = PID_rate(rate_des, gyro)             [deg/s -> PWM, int16]
                                           control = (out_r, out_p, -out_y)

The position loop rotates the set-point and the estimate by the estimated yaw; the set-point's
velocity, acceleration and yaw rate are not used (abs mode ignores them, sheet 2.4). There is no
tilt compensation of the thrust (sheet 2.5). The yaw set-point is the reference yaw (abs mode).
Then the shared motor path of :mod:`.crazyflie` (mixer, battery compensation, cap, thrust map).

State (declared, :data:`S`): per element its integral, previous measurement and derivative
low-pass (two biquad states), the gyro filter, and the held outputs of the slower loops
(desired roll and pitch, thrust, the three control torques). Two of them are offsets, so that
the zero state is a vehicle hovering at rest: the z-velocity integral from the value that
holds the hover count (:func:`~.crazyflie.hover_count`) and the held thrust from that count.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_controller, jit_function, jit_helper, sincos
from ..params import field_layout, pack_fields, segments, tunable
from ..layout import DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from ._common import M, MODEL_SIZE, model_vector
from .crazyflie import (H, INT16_MAX, TICK, FirmwareController, clamp, firmware_inputs, gain, gyro_filter,
                        hardware_vector, held_outputs, lowpass_coefficients, phase, trunc)

_DEG = 180.0 / math.pi



class CfPIDGains(BaseModel):
    """The firmware's PID defaults (``platform_defaults_cf2.h``; sheet 2.2-2.3), defined here only.

    x and y share their gains, as do roll and pitch (equal in the firmware). Units: position
    loop m/s per m (ki per m s, kd per m/s); velocity loop deg per m/s for x, y and
    thrust/1000 per m/s for z; attitude deg/s per deg; rate PWM per deg/s. ``*_ilimit`` clamp the
    integrals (firmware units times s); ``tilt_limit`` [deg]; ``vel_max_*`` [m/s];
    ``thrust_base``, ``thrust_min`` [PWM]; the derivative low-pass cut-offs [Hz].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    pos_kp_xy: float = gain(2.0, 0.2, 20.0)
    pos_ki_xy: float = gain(0.0, 0.0, 5.0, log=False)
    pos_kd_xy: float = gain(0.0, 0.0, 5.0, log=False)
    pos_kp_z: float = gain(2.0, 0.2, 20.0)
    pos_ki_z: float = gain(0.5, 0.01, 10.0)
    pos_kd_z: float = gain(0.0, 0.0, 5.0, log=False)
    vel_kp_xy: float = gain(25.0, 2.0, 200.0)
    vel_ki_xy: float = gain(1.0, 0.01, 50.0)
    vel_kd_xy: float = gain(0.0, 0.0, 20.0, log=False)
    vel_kp_z: float = gain(25.0, 2.0, 200.0)
    vel_ki_z: float = gain(15.0, 0.5, 150.0)
    vel_kd_z: float = gain(0.0, 0.0, 20.0, log=False)
    att_kp_rp: float = gain(6.0, 0.5, 50.0)
    att_ki_rp: float = gain(3.0, 0.01, 30.0)
    att_kd_rp: float = gain(0.0, 0.0, 2.0, log=False)
    att_kp_yaw: float = gain(6.0, 0.5, 50.0)
    att_ki_yaw: float = gain(1.0, 0.01, 20.0)
    att_kd_yaw: float = gain(0.35, 0.01, 5.0)
    rate_kp_rp: float = gain(250.0, 20.0, 2000.0)
    rate_ki_rp: float = gain(500.0, 5.0, 5000.0)
    rate_kd_rp: float = gain(2.5, 0.05, 25.0)
    rate_kp_yaw: float = gain(120.0, 10.0, 1000.0)
    rate_ki_yaw: float = gain(16.7, 0.5, 200.0)
    rate_kd_yaw: float = gain(0.0, 0.0, 5.0, log=False)
    posvel_ilimit: float = gain(5000.0, 1.0, 5000.0, limit=True)
    att_ilimit_rp: float = gain(20.0, 1.0, 200.0, limit=True)
    att_ilimit_yaw: float = gain(360.0, 10.0, 3600.0, limit=True)
    rate_ilimit_rp: float = gain(33.3, 1.0, 300.0, limit=True)
    rate_ilimit_yaw: float = gain(166.7, 5.0, 1500.0, limit=True)
    tilt_limit: float = Field(20.0, gt=0, lt=90.0, allow_inf_nan=False,
                              json_schema_extra=tunable(5.0, 60.0, log=False, limit=True))  # deg
    vel_max_xy: float = Field(1.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 5.0, limit=True))
    vel_max_z: float = Field(1.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 5.0, limit=True))
    thrust_base: float = Field(36000.0, ge=0, le=65535.0, allow_inf_nan=False,
                               json_schema_extra=tunable(20000.0, 60000.0))  # PWM
    thrust_min: float = Field(20000.0, ge=0, le=65535.0, allow_inf_nan=False,
                              json_schema_extra=tunable(5000.0, 40000.0, limit=True))  # PWM
    posvel_dfilter_cutoff: float = Field(20.0, gt=0, lt=50.0, allow_inf_nan=False,
                                         json_schema_extra=tunable(2.0, 45.0))  # Hz, at 100 Hz
    att_dfilter: bool = False
    att_dfilter_cutoff: float = Field(15.0, gt=0, lt=250.0, allow_inf_nan=False,
                                      json_schema_extra=tunable(2.0, 200.0))  # Hz, at 500 Hz
    rate_dfilter: bool = False
    rate_dfilter_cutoff: float = Field(30.0, gt=0, lt=250.0, allow_inf_nan=False,
                                       json_schema_extra=tunable(2.0, 200.0))  # Hz, at 500 Hz


#: Index of each gain in the packed parameters (after the model block).
G = field_layout(CfPIDGains, MODEL_SIZE)
#: The firmware's thrust scale (``position_controller_pid.c:70``) and output-limit factor (``:63``, ``:65-68``).
THRUST_SCALE = 1000.0
LIMIT_FACTOR = 1.1
#: The twelve PID elements, in state and parameter order.
ELEMENTS = ("x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "roll_rate", "pitch_rate", "yaw_rate")
N_EL = len(ELEMENTS)
#: Per-element derived parameters (:func:`element_vector`).
EP = segments("CfPidElement", [("kp", 1), ("ki", 1), ("kd", 1), ("ilimit", 1), ("olimit", 1), ("dt", 1),
                               ("filt", 1), ("b", 3), ("a", 2), ("wrap", 1), ("preload", 1)])
#: Per-element states: integral, previous measurement, derivative low-pass (w1, w2).
ES = segments("CfPidElementState", [("integ", 1), ("prev", 1), ("w1", 1), ("w2", 1)])
#: Controller state blocks.
S = segments("CfPidState", [("el", N_EL * ES.size), ("gyro", 6), ("roll_des", 1), ("pitch_des", 1),
                            ("thrust", 1), ("roll", 1), ("pitch", 1), ("yaw", 1)])
STATE_NAMES = (tuple(f"{e}_{s}" for e in ELEMENTS for s in ("integral", "prev", "lpf_w1", "lpf_w2"))
               + tuple(f"gyro_lpf_{a}_{w}" for a in ("p", "q", "r") for w in ("w1", "w2"))
               + ("roll_des", "pitch_des_legacy", "thrust_offset", "control_roll", "control_pitch", "control_yaw"))
#: Offsets of the blocks after the gains: the elements' parameters, then the hardware block.
OFF_EL = MODEL_SIZE + len(G)
OFF_H = OFF_EL + N_EL * EP.size


def element_vector(gains: CfPIDGains, hover_integral: float) -> np.ndarray:
    """The per-element block :data:`EP` x 12: gains, limits, step, derivative filter, wrap, integral preload."""
    gn = gains
    pos_dt, att_dt = 10 * TICK, 2 * TICK
    posf = lowpass_coefficients(gn.posvel_dfilter_cutoff, 1.0 / pos_dt)
    attf = lowpass_coefficients(gn.att_dfilter_cutoff, 1.0 / att_dt)
    ratef = lowpass_coefficients(gn.rate_dfilter_cutoff, 1.0 / att_dt)
    vxy = LIMIT_FACTOR * gn.vel_max_xy
    vz = LIMIT_FACTOR * max(gn.vel_max_z, 0.5)
    tilt = LIMIT_FACTOR * gn.tilt_limit
    thr = float(int(65535 / 2)) / THRUST_SCALE
    rows = [  # kp, ki, kd, ilimit, olimit, dt, filter on, coefficients, wrap
        (gn.pos_kp_xy, gn.pos_ki_xy, gn.pos_kd_xy, gn.posvel_ilimit, vxy, pos_dt, 1.0, posf, 0.0),
        (gn.pos_kp_xy, gn.pos_ki_xy, gn.pos_kd_xy, gn.posvel_ilimit, vxy, pos_dt, 1.0, posf, 0.0),
        (gn.pos_kp_z, gn.pos_ki_z, gn.pos_kd_z, gn.posvel_ilimit, vz, pos_dt, 1.0, posf, 0.0),
        (gn.vel_kp_xy, gn.vel_ki_xy, gn.vel_kd_xy, gn.posvel_ilimit, tilt, pos_dt, 1.0, posf, 0.0),
        (gn.vel_kp_xy, gn.vel_ki_xy, gn.vel_kd_xy, gn.posvel_ilimit, tilt, pos_dt, 1.0, posf, 0.0),
        (gn.vel_kp_z, gn.vel_ki_z, gn.vel_kd_z, gn.posvel_ilimit, thr, pos_dt, 1.0, posf, 0.0),
        (gn.att_kp_rp, gn.att_ki_rp, gn.att_kd_rp, gn.att_ilimit_rp, 0.0, att_dt, float(gn.att_dfilter), attf, 0.0),
        (gn.att_kp_rp, gn.att_ki_rp, gn.att_kd_rp, gn.att_ilimit_rp, 0.0, att_dt, float(gn.att_dfilter), attf, 0.0),
        (gn.att_kp_yaw, gn.att_ki_yaw, gn.att_kd_yaw, gn.att_ilimit_yaw, 0.0, att_dt, float(gn.att_dfilter), attf,
         1.0),
        (gn.rate_kp_rp, gn.rate_ki_rp, gn.rate_kd_rp, gn.rate_ilimit_rp, 0.0, att_dt, float(gn.rate_dfilter), ratef,
         0.0),
        (gn.rate_kp_rp, gn.rate_ki_rp, gn.rate_kd_rp, gn.rate_ilimit_rp, 0.0, att_dt, float(gn.rate_dfilter), ratef,
         0.0),
        (gn.rate_kp_yaw, gn.rate_ki_yaw, gn.rate_kd_yaw, gn.rate_ilimit_yaw, 0.0, att_dt, float(gn.rate_dfilter),
         ratef, 0.0),
    ]
    out = np.zeros((N_EL, EP.size))
    for i, (kp, ki, kd, il, ol, dt, filt, (b0, b1, b2, a1, a2), wrap) in enumerate(rows):
        out[i] = (kp, ki, kd, il, ol, dt, filt, b0, b1, b2, a1, a2, wrap, 0.0)
    out[ELEMENTS.index("vz"), EP.preload] = hover_integral
    return out.ravel()


@jit_helper
def wrap180(a):
    """An angle [deg] wrapped to [-180, 180)."""
    return a - 360.0 * math.floor((a + 180.0) / 360.0)


@jit_function  # called 13 times: compiled once, not copied into each call site
def pid_element(ref, meas, xc, dxc, k, g, p):
    """One firmware PID element (``pid.c:58-145``; sheet 2.1): its output, and its state's step in ``dxc``.

    ``xc[k:k+4]`` is its state (integral minus its preload, previous measurement, low-pass w1, w2),
    ``g[p:p+14]`` its parameters (:data:`EP`). Error ``e = ref - meas`` (wrapped for yaw);
    derivative of the measurement, ``-(meas - prev) / dt``, low-passed when the element's filter is
    on; integral ``s + e dt`` clamped to ``+-ilimit`` (when nonzero) and kept running through
    saturation; output ``kp e + kd d + ki s`` clamped to ``+-olimit`` (when nonzero).
    """
    dt = g[p + EP.dt]
    e = ref - meas
    inc = meas - xc[k + ES.prev]
    if g[p + EP.wrap] > 0.0:
        e = wrap180(e)
        inc = wrap180(inc)
    d = -inc / dt
    w1 = xc[k + ES.w1]
    w2 = xc[k + ES.w2]
    if g[p + EP.filt] > 0.0:
        w0 = d - g[p + EP.a] * w1 - g[p + EP.a + 1] * w2
        d = g[p + EP.b] * w0 + g[p + EP.b + 1] * w1 + g[p + EP.b + 2] * w2
        w2 = w1
        w1 = w0
    pre = g[p + EP.preload]
    s = (xc[k + ES.integ] + pre) + e * dt
    il = g[p + EP.ilimit]
    if il != 0.0:
        s = clamp(s, -il, il)
    out = g[p + EP.kp] * e + g[p + EP.kd] * d + g[p + EP.ki] * s
    ol = g[p + EP.olimit]
    if ol != 0.0:
        out = clamp(out, -ol, ol)
    h = g[OFF_H + H.period]
    dxc[k + ES.integ] = ((s - pre) - xc[k + ES.integ]) / h
    dxc[k + ES.prev] = (meas - xc[k + ES.prev]) / h
    dxc[k + ES.w1] = (w1 - xc[k + ES.w1]) / h
    dxc[k + ES.w2] = (w2 - xc[k + ES.w2]) / h
    return out


@jit_helper
def _el(ref, meas, xc, dxc, i, g):
    return pid_element(ref, meas, xc, dxc, S.el + ES.size * i, g, OFF_EL + EP.size * i)


@jit_controller
def cf_pid_kernel(t, x, xc, r, g, u, dxc, aux):
    """The firmware's cascaded PID and motor path (module docstring); aux = desired roll, pitch [rad]."""
    hw = OFF_H
    h = g[hw + H.period]
    tick, att, pos = phase(t, g, hw)
    for i in range(S.size):
        dxc[i] = 0.0
    wp, wq, wr = gyro_filter(x, xc, dxc, S.gyro, tick, g, hw)
    t_h = g[hw + H.t_hover]
    roll_des = xc[S.roll_des]
    pitch_des = xc[S.pitch_des]
    t_int, c_r, c_p, c_y = held_outputs(xc, S.thrust, t_h)  # thrust, roll, pitch, yaw: consecutive states
    if pos > 0.0:  # position and velocity loops, 100 Hz, in the frame of the estimated yaw
        sp, cp = sincos(x[PSI])
        xb_sp = cp * r[REF.x] + sp * r[REF.y]
        yb_sp = -sp * r[REF.x] + cp * r[REF.y]
        xb = cp * x[X] + sp * x[Y]
        yb = -sp * x[X] + cp * x[Y]
        vdx = _el(xb_sp, xb, xc, dxc, 0, g)
        vdy = _el(yb_sp, yb, xc, dxc, 1, g)
        vdz = _el(r[REF.z], x[Z], xc, dxc, 2, g)
        vbx = cp * x[DX] + sp * x[DY]
        vby = -sp * x[DX] + cp * x[DY]
        tl = g[G.tilt_limit]
        pitch_new = clamp(-_el(vdx, vbx, xc, dxc, 3, g), -tl, tl)
        roll_new = clamp(-_el(vdy, vby, xc, dxc, 4, g), -tl, tl)
        thrust = THRUST_SCALE * _el(vdz, x[DZ], xc, dxc, 5, g) + g[G.thrust_base]
        if thrust < g[G.thrust_min]:
            thrust = g[G.thrust_min]
        t_new = math.floor(clamp(thrust, 0.0, 65535.0))
        # the held set-points as the engine will hold them (xc + h dxc), from this tick on
        dxc[S.roll_des] = (roll_new - xc[S.roll_des]) / h
        dxc[S.pitch_des] = (pitch_new - xc[S.pitch_des]) / h
        roll_des = xc[S.roll_des] + h * dxc[S.roll_des]
        pitch_des = xc[S.pitch_des] + h * dxc[S.pitch_des]
        dxc[S.thrust] = ((t_new - t_h) - xc[S.thrust]) / h
        t_int = t_new
    if att > 0.0:  # attitude and rate loops, 500 Hz (legacy pitch: positive nose up)
        yaw_des = wrap180(r[REF.yaw] * _DEG)
        rr = _el(roll_des, x[PHI] * _DEG, xc, dxc, 6, g)
        rp = _el(pitch_des, -x[THETA] * _DEG, xc, dxc, 7, g)
        ry = _el(yaw_des, x[PSI] * _DEG, xc, dxc, 8, g)
        c_r = trunc(clamp(_el(rr, wp * _DEG, xc, dxc, 9, g), -INT16_MAX, INT16_MAX))
        c_p = trunc(clamp(_el(rp, -wq * _DEG, xc, dxc, 10, g), -INT16_MAX, INT16_MAX))
        c_y = -trunc(clamp(_el(ry, wr * _DEG, xc, dxc, 11, g), -INT16_MAX, INT16_MAX))
        dxc[S.roll] = (c_r - xc[S.roll]) / h
        dxc[S.pitch] = (c_p - xc[S.pitch]) / h
        dxc[S.yaw] = (c_y - xc[S.yaw]) / h
    # mixer, battery compensation, cap, thrust map: the eq. 5 inputs
    firmware_inputs(t_int, c_r, c_p, c_y, g, hw, g[M.moment_gain], u, t)
    aux[0] = roll_des / _DEG
    aux[1] = -pitch_des / _DEG


class CfPID(FirmwareController):
    """The Crazyflie firmware's cascaded PID (module docstring; docs/controllers.md).

    Parameters as :class:`~fxtquad.control.crazyflie.FirmwareController`'s (gains: :class:`CfPIDGains`).
    """

    name = "cf-pid"
    kernel = staticmethod(cf_pid_kernel)
    gains_class = CfPIDGains
    state_names = STATE_NAMES

    def hover_integral(self, hw_vec) -> float:
        """The z-velocity integral [m] that holds the hover count: thrust ``T_h + 0.5`` at rest."""
        ki = self.gains.vel_ki_z
        if ki == 0.0:
            return 0.0
        return (hw_vec[H.t_hover] + 0.5 - self.gains.thrust_base) / (THRUST_SCALE * ki)

    def preload(self, name: str, vehicle) -> float:
        """The z-velocity integral's hover value :meth:`hover_integral` [m]; 0 for every other entry."""
        if name != "vz_integral":
            return 0.0
        return self.hover_integral(hardware_vector(self.hardware, vehicle, self._period))

    def params(self, vehicle) -> np.ndarray:
        """Model block, gains, the elements' block :data:`EP` x 12, the hardware block :data:`~.crazyflie.H`."""
        hw = hardware_vector(self.hardware, vehicle, self._period)
        return np.concatenate([model_vector(vehicle), pack_fields(self.gains),
                               element_vector(self.gains, self.hover_integral(hw)), hw])


__all__ = ["CfPID", "CfPIDGains", "ELEMENTS", "EP", "ES", "S", "STATE_NAMES", "cf_pid_kernel", "pid_element"]
