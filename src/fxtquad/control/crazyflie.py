"""What the Crazyflie firmware's two position controllers share: ticks, filters, PID element, mixer, motors.

``cf-pid`` (:mod:`.cf_pid`) and ``cf-mellinger`` (:mod:`.cf_mellinger`) are the on-board position
controllers of the stock Crazyflie 2.1 firmware, release 2025.12.1, built from the facts sheet
``crazyflie-firmware-2025.12.1.md`` (which cites ``bitcraze/crazyflie-firmware`` at that tag by
file and line; docs/controllers.md gives the equations). Both end in the firmware's motor path,
modelled here once:

* **Ticks.** The firmware runs a 1 kHz tick (sheet 1.1): the attitude and rate loops (and the
  whole Mellinger) on even ticks (500 Hz), the PID's position and velocity loops on ticks that
  are multiples of 10 (100 Hz). The controller must be called at a whole multiple of 1 kHz
  (``with_period``); the tick of a call is ``round(t / period)`` counted in calls, as
  :mod:`.rate_loop` counts its decisions. Between updates every output is held, and the held
  values are declared state (``dxc = (new - held) / period`` at an update, 0 otherwise).
* **Gyro filter.** The firmware's sensor driver low-passes the gyro with a second-order
  Butterworth at 80 Hz sampled at 1 kHz before anything reads it (sheet 1.1); here it runs on
  the body rates ``(p, q, r)`` of the eq. 7 state, every tick, as declared state.
* **Mixer** (legacy, sheet 4.2): ``m1 = T - r + p + Y``, ``m2 = T - r - p - Y``,
  ``m3 = T + r - p + Y``, ``m4 = T + r + p - Y`` with ``r = trunc(roll / 2)``,
  ``p = trunc(pitch / 2)``, integer results.
* **Battery compensation, cap, PWM** (sheet 4.3): each command through the firmware's
  compensation (:func:`~fxtquad.actuators.thrust_map.compensated_pwm`, with its compiled-in map),
  then the cap (the excess over 65535 of the largest taken off all four), the idle floor 0 and
  the PWM resolution (16 bits: the integer ratio; 8 bits: the timer's ``ratio >> 8``).
* **Motor thrust**: the vehicle's own :class:`~fxtquad.actuators.thrust_map.ThrustMap` at the
  battery voltage (:class:`CrazyflieHardware`; default the firmware's published map: a stock
  vehicle whose motors are what the firmware assumes), per motor, X layout (sheet 4.1).
* **Forces to the eq. 5 inputs.** The four motor forces of the *reference vehicle* (the vehicle
  the thrust map belongs to: by default the ``crazyflie`` preset) give its thrust and moments,
  ``T = sum f``, ``tau_x = d (f3 + f4 - f1 - f2)``, ``tau_y = d (f2 + f3 - f1 - f4)``,
  ``tau_z = kappa (f2 + f4 - f1 - f3)`` (``d = arm / sqrt 2``, kappa the map's torque ratio).
  Flown on another vehicle they are scaled by dynamic similarity, the thrust by ``m / m_ref`` and
  each moment by ``J / J_ref``, so that the vehicle feels the accelerations the reference would
  (exactly 1 on the reference itself). Then ``u = (T, tau_x, tau_y, tau_z) / (1, k, k, k)`` with
  k the moment gain of :class:`~fxtquad.plant.Vehicle`. The thrust is evaluated about the hover
  command: ``u1 = m g + s_F (sum f - sum f_hover)``, where ``f_hover`` is the chain's output at
  the hover count ``T_h`` (the integer command of the reference's hover, computed once by the
  same compiled chain), so that hovering at
  rest is an exact equilibrium; the offset ``m g - s_F sum f_hover`` this adds is below one PWM
  count's thrust (about 2e-6 N per motor on the 16-bit path).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_helper, sincos
from .._jit import clip as clamp
from ..actuators.thrust_map import FIRMWARE_MAPS, PWM_MAX, ThrustMap, compensated_pwm, motor_thrust
from ..errors import InputError
from ..params import segments, tunable
from ..plant.quadrotor import DPHI, DPSI, DTHETA, PHI, THETA
from ..plant.vehicle import PRESETS
from .base import KernelController

#: The firmware's tick [s] (1 kHz, sheet 1.1).
TICK = 1e-3
#: Ticks per attitude/rate update (500 Hz) and per PID position/velocity update (100 Hz).
ATT_DIVIDER = 2
POS_DIVIDER = 10
#: The firmware's gravity [m/s^2] (``physicalConstants.h:29``).
GRAVITY = 9.81
#: int16 range the rate outputs saturate to.
INT16_MAX = 32767.0

_REF = PRESETS["crazyflie"]


class CrazyflieHardware(BaseModel):
    """The vehicle side of the firmware's motor path and the firmware's build options (module docstring).

    Parameters
    ----------
    propellers : {"2.1+", "upgrade", "legacy"}
        The propeller set the firmware was built for: its compensation map (default of a
        stock cf2 build: 2.1+, sheet 0.1).
    battery_compensation : bool
        ``ENABLE_THRUST_BAT_COMPENSATED`` (on in a stock build).
    thrust_map : ThrustMap
        The motors' own map (default: the firmware's map of ``propellers``).
    battery_voltage : float
        Battery voltage over the flight [V] when ``battery_trace`` is empty (constant: the
        firmware's supply filter sits at it).
    battery_trace : tuple of float
        The battery voltage as a time series [V], sampled every ``battery_step`` from t = 0 and
        interpolated linearly between samples (held after the last); empty: ``battery_voltage``.
        The firmware's compensation then reads its supply filter of this series (``V_s += 0.01
        (V_bat - V_s)`` every 1 ms tick, sheet 4.3, started at the first sample), the motors the
        series itself.
    battery_step : float
        Spacing of ``battery_trace`` [s].
    battery_coefficient : float
        ``beta`` [1/V]: the motors' thrust is the map's times ``1 + beta (V_bat - battery_v_ref)``
        (an identified vehicle's battery term; 0: the map alone).
    battery_v_ref : float
        [V].
    motor_gains : tuple of 4 float
        Each motor's thrust relative to the map [-] (M1..M4; an identified vehicle's: a worn
        propeller or an offset centre of mass); 1: the map.
    pwm_bits : int
        PWM resolution the motors see: 16 (the integer ratio) or down to 8 (the brushed timer's).
    gyro_cutoff : float
        Cut-off of the gyro's low-pass [Hz] (80 in the firmware); 0 turns it off (a gyro that
        is already filtered, as a logged one is).
    mass, Jx, Jy, Jz, arm : float
        The reference vehicle the map belongs to [kg, kg m^2, m] (default: the ``crazyflie``
        preset); forces are scaled to the flown vehicle by ``m / mass`` and ``J / J_ref``.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    propellers: str = Field("2.1+", pattern=r"^(2\.1\+|upgrade|legacy)$")
    battery_compensation: bool = True
    thrust_map: ThrustMap = FIRMWARE_MAPS["2.1+"]
    battery_voltage: float = Field(3.7, gt=0, le=100.0, allow_inf_nan=False)  # V, a LiPo cell's nominal
    battery_trace: tuple[float, ...] = ()
    battery_step: float = Field(0.01, gt=0, le=10.0, allow_inf_nan=False)  # s, the logs' row
    battery_coefficient: float = Field(0.0, ge=-10.0, le=10.0, allow_inf_nan=False)  # 1/V
    battery_v_ref: float = Field(3.7, gt=0, le=100.0, allow_inf_nan=False)  # V
    motor_gains: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    pwm_bits: int = Field(16, ge=1, le=16)
    gyro_cutoff: float = Field(80.0, ge=0, lt=500.0, allow_inf_nan=False)
    mass: float = Field(_REF.m, gt=0, allow_inf_nan=False)
    Jx: float = Field(_REF.Jx, gt=0, allow_inf_nan=False)
    Jy: float = Field(_REF.Jy, gt=0, allow_inf_nan=False)
    Jz: float = Field(_REF.Jz, gt=0, allow_inf_nan=False)
    arm: float = Field(_REF.l, gt=0, allow_inf_nan=False)

    @classmethod
    def of(cls, vehicle, **changes) -> "CrazyflieHardware":
        """The hardware whose reference vehicle is ``vehicle`` (no scaling when flying it), with ``changes``."""
        return cls(mass=vehicle.m, Jx=vehicle.Jx, Jy=vehicle.Jy, Jz=vehicle.Jz, arm=vehicle.l, **changes)


#: The derived block both laws append to their parameters (:func:`hardware_vector`).
H = segments("CfHardwareLayout", [
    ("period", 1), ("calls_per_tick", 1),
    ("gyro_on", 1), ("gb0", 1), ("gb1", 1), ("gb2", 1), ("ga1", 1), ("ga2", 1),
    ("comp", 1), ("fw", 4), ("fw_min", 1), ("fw_max", 1),
    ("map", 4), ("vbat", 1), ("pwm_step", 1),
    ("s_f", 1), ("s_x", 1), ("s_y", 1), ("s_z", 1), ("d", 1), ("kappa", 1),
    ("mg", 1), ("t_hover", 1), ("f_hover", 1),
    ("bat_n", 1), ("bat_step", 1), ("beta", 1), ("v_ref", 1), ("gains", 4)])
#: Per firmware tick, the share of the battery reading the supply filter takes (``stabilizer.c:211-213``; sheet 4.3).
SUPPLY_FILTER = 0.01


def supply_filter(trace: np.ndarray, step: float) -> np.ndarray:
    """The firmware's filtered supply voltage [V] at the samples of a battery trace [V] spaced ``step`` [s].

    ``V_s += 0.01 (V_bat - V_s)`` every 1 ms tick on the linearly interpolated trace, from its first sample.
    """
    trace = np.asarray(trace, dtype=float)
    ticks = int(round((trace.size - 1) * step / TICK))
    vb = np.interp(np.arange(ticks + 1) * TICK, np.arange(trace.size) * step, trace)
    from scipy.signal import lfilter

    a = SUPPLY_FILTER  # V_s[k] = (1 - a) V_s[k-1] + a V_bat[k], V_s[0] = V_bat[0]
    vs = vb[0] + lfilter([a], [1.0, a - 1.0], vb - vb[0])
    vs[0] = vb[0]
    return np.interp(np.arange(trace.size) * step, np.arange(ticks + 1) * TICK, vs)


def lowpass_coefficients(cutoff: float, rate: float) -> tuple[float, float, float, float, float]:
    """Second-order Butterworth by the bilinear transform: ``(b0, b1, b2, a1, a2)`` (``filter.c:74-101``; sheet 2.1).

    ``cutoff`` and ``rate`` in Hz; ``cutoff = 0`` gives the identity (b0 = 1).
    """
    if cutoff <= 0.0:
        return 1.0, 0.0, 0.0, 0.0, 0.0
    w = math.tan(math.pi * cutoff / rate)
    c = 1.0 + math.sqrt(2.0) * w + w * w
    b0 = w * w / c
    return b0, 2.0 * b0, b0, 2.0 * (w * w - 1.0) / c, (1.0 - math.sqrt(2.0) * w + w * w) / c


@jit_helper
def biquad(v, w1, w2, b0, b1, b2, a1, a2):
    """One step of a direct-form-II biquad: ``(output, w1', w2')``."""
    w0 = v - a1 * w1 - a2 * w2
    return b0 * w0 + b1 * w1 + b2 * w2, w0, w1


@jit_helper
def trunc(v):
    """``v`` rounded toward zero (a C cast to an integer type)."""
    return math.floor(v) if v >= 0.0 else math.ceil(v)


@jit_helper
def held_int(v):
    """A held integer-valued state read back exactly (the engine's ``xc + h dxc`` may be off by an ulp)."""
    return math.floor(v + 0.5)


@jit_helper
def held_outputs(xc, k, t_hover):
    """The held firmware outputs ``(thrust count, roll, pitch, yaw)``: ``xc[k]`` (the thrust as an offset from
    ``t_hover``) and the three torques after it."""
    return t_hover + held_int(xc[k]), held_int(xc[k + 1]), held_int(xc[k + 2]), held_int(xc[k + 3])


@jit_helper
def phase(t, g, o):
    """``(tick, attitude, position)`` of a call at ``t`` [s], each 1.0 or 0.0: whether it is a firmware
    tick, an attitude/rate (500 Hz) update, a position/velocity (100 Hz) update."""
    q = g[o + H.calls_per_tick]
    c = math.floor(t / g[o + H.period] + 0.5)
    k = math.floor(c / q)
    tick = 0.0
    att = 0.0
    pos = 0.0
    if c - q * k == 0.0:
        tick = 1.0
        if k - ATT_DIVIDER * math.floor(k / ATT_DIVIDER) == 0.0:
            att = 1.0
        if k - POS_DIVIDER * math.floor(k / POS_DIVIDER) == 0.0:
            pos = 1.0
    return tick, att, pos


@jit_helper
def body_rates(x):
    """Body rates ``(p, q, r)`` [rad/s] of the eq. 7 state (ZYX kinematics), what the gyro reads."""
    sphi, cphi = sincos(x[PHI])
    sth, cth = sincos(x[THETA])
    p = x[DPHI] - x[DPSI] * sth
    q = x[DTHETA] * cphi + x[DPSI] * sphi * cth
    r = -x[DTHETA] * sphi + x[DPSI] * cphi * cth
    return p, q, r


@jit_helper
def gyro_filter(x, xc, dxc, k, tick, g, o):
    """The filtered gyro ``(p, q, r)`` [rad/s]; its biquad states are ``xc[k:k+6]`` (w1, w2 per axis).

    Advanced on firmware ticks only (``dxc`` holds the step); with the filter off, the raw rates.
    """
    w = body_rates(x)
    h = g[o + H.period]
    out0 = w[0]
    out1 = w[1]
    out2 = w[2]
    for i in range(3):
        dxc[k + 2 * i] = 0.0
        dxc[k + 2 * i + 1] = 0.0
    if g[o + H.gyro_on] > 0.0:
        b0 = g[o + H.gb0]
        b1 = g[o + H.gb1]
        b2 = g[o + H.gb2]
        a1 = g[o + H.ga1]
        a2 = g[o + H.ga2]
        y0, n10, n20 = biquad(w[0], xc[k], xc[k + 1], b0, b1, b2, a1, a2)
        y1, n11, n21 = biquad(w[1], xc[k + 2], xc[k + 3], b0, b1, b2, a1, a2)
        y2, n12, n22 = biquad(w[2], xc[k + 4], xc[k + 5], b0, b1, b2, a1, a2)
        if tick > 0.0:  # between ticks nothing reads the gyro (every output is held)
            out0 = y0
            out1 = y1
            out2 = y2
            dxc[k] = (n10 - xc[k]) / h
            dxc[k + 1] = (n20 - xc[k + 1]) / h
            dxc[k + 2] = (n11 - xc[k + 2]) / h
            dxc[k + 3] = (n21 - xc[k + 3]) / h
            dxc[k + 4] = (n12 - xc[k + 4]) / h
            dxc[k + 5] = (n22 - xc[k + 5]) / h
    return out0, out1, out2


@jit_helper
def battery(t, g, o):
    """``(V_bat, V_s)`` [V] at time ``t`` [s]: the battery and the firmware's filtered supply voltage.

    Constant ``H.vbat`` without a trace; else both series (after the hardware block: ``n`` battery
    samples, then ``n`` supply samples) interpolated linearly, held beyond their ends.
    """
    n = g[o + H.bat_n]
    if n < 2.0:
        return g[o + H.vbat], g[o + H.vbat]
    s = t / g[o + H.bat_step]
    if s < 0.0:
        s = 0.0
    if s > n - 1.0:
        s = n - 1.0
    k = math.floor(s)
    if k > n - 2.0:
        k = n - 2.0
    a = s - k
    i = o + H.size + int(k)
    j = i + int(n)
    return g[i] + a * (g[i + 1] - g[i]), g[j] + a * (g[j + 1] - g[j])


@jit_helper
def motor_pwm(c1, c2, c3, c4, g, o, vs):
    """The four PWM ratios the motors see for four mixer commands (compensation at the filtered supply
    voltage ``vs`` [V], cap, floor, resolution)."""
    if g[o + H.comp] > 0.0:
        f = o + H.fw
        lo = g[o + H.fw_min]
        hi = g[o + H.fw_max]
        p1 = compensated_pwm(c1, vs, g[f], g[f + 1], g[f + 2], g[f + 3], lo, hi)
        p2 = compensated_pwm(c2, vs, g[f], g[f + 1], g[f + 2], g[f + 3], lo, hi)
        p3 = compensated_pwm(c3, vs, g[f], g[f + 1], g[f + 2], g[f + 3], lo, hi)
        p4 = compensated_pwm(c4, vs, g[f], g[f + 1], g[f + 2], g[f + 3], lo, hi)
    else:
        p1 = c1
        p2 = c2
        p3 = c3
        p4 = c4
    top = p1
    if p2 > top:
        top = p2
    if p3 > top:
        top = p3
    if p4 > top:
        top = p4
    if top > PWM_MAX:
        ex = top - PWM_MAX
        p1 -= ex
        p2 -= ex
        p3 -= ex
        p4 -= ex
    step = g[o + H.pwm_step]
    p1 = step * math.floor(clamp(p1, 0.0, PWM_MAX) / step)
    p2 = step * math.floor(clamp(p2, 0.0, PWM_MAX) / step)
    p3 = step * math.floor(clamp(p3, 0.0, PWM_MAX) / step)
    p4 = step * math.floor(clamp(p4, 0.0, PWM_MAX) / step)
    return p1, p2, p3, p4


@jit_helper
def motor_forces(thrust, roll, pitch, yaw, g, o, t):
    """The four motor forces [N] of the reference vehicle for the held firmware outputs at time ``t`` [s].

    ``thrust`` is the integer part of control.thrust, ``roll``, ``pitch``, ``yaw`` the int16
    control torques (legacy signs), all in PWM units; the battery at ``t`` (:func:`battery`),
    the map scaled by ``1 + beta (V_bat - v_ref)`` and by each motor's gain.
    """
    r = trunc(0.5 * roll)
    p = trunc(0.5 * pitch)
    vb, vs = battery(t, g, o)
    p1, p2, p3, p4 = motor_pwm(thrust - r + p + yaw, thrust - r - p - yaw, thrust + r - p + yaw,
                               thrust + r + p - yaw, g, o, vs)
    m = o + H.map
    k = 1.0 + g[o + H.beta] * (vb - g[o + H.v_ref])
    q = o + H.gains
    return (g[q] * (k * motor_thrust(p1, vb, g[m], g[m + 1], g[m + 2], g[m + 3])),
            g[q + 1] * (k * motor_thrust(p2, vb, g[m], g[m + 1], g[m + 2], g[m + 3])),
            g[q + 2] * (k * motor_thrust(p3, vb, g[m], g[m + 1], g[m + 2], g[m + 3])),
            g[q + 3] * (k * motor_thrust(p4, vb, g[m], g[m + 1], g[m + 2], g[m + 3])))


@jit_helper
def firmware_inputs(thrust, roll, pitch, yaw, g, o, moment_gain, u, t):
    """The eq. 5 inputs ``u`` (4,) of the flown vehicle for the held firmware outputs at ``t`` [s] (module docstring)."""
    f1, f2, f3, f4 = motor_forces(thrust, roll, pitch, yaw, g, o, t)
    u[0] = g[o + H.mg] + g[o + H.s_f] * ((f1 + f2 + f3 + f4) - g[o + H.f_hover])
    d = g[o + H.d]
    u[1] = g[o + H.s_x] * d * ((f3 + f4) - (f1 + f2)) / moment_gain
    u[2] = g[o + H.s_y] * d * ((f2 + f3) - (f1 + f4)) / moment_gain
    u[3] = g[o + H.s_z] * g[o + H.kappa] * ((f2 + f4) - (f1 + f3)) / moment_gain


def _forces_py(hw: CrazyflieHardware, v: np.ndarray, count: float) -> float:
    """Total force [N] of the reference vehicle with all four motors at ``count`` (for the hover count)."""
    f = motor_forces(float(count), 0.0, 0.0, 0.0, v, 0, 0.0)
    return float(sum(f))


def hover_count(hw: CrazyflieHardware, v: np.ndarray) -> float:
    """The integer mixer command whose four motor forces come nearest the reference vehicle's weight.

    Raises
    ------
    InputError
        The motors at full command cannot lift the reference vehicle.
    """
    weight = hw.mass * GRAVITY
    lo, hi = 0.0, 2.0 * PWM_MAX
    if _forces_py(hw, v, hi) < weight:
        raise InputError(f"controller: the thrust map gives {_forces_py(hw, v, hi):.4g} N at full command, "
                         f"less than the reference vehicle's weight {weight:.4g} N")
    while hi - lo > 1.0:  # the forces increase with the command
        mid = math.floor(0.5 * (lo + hi))
        if _forces_py(hw, v, mid) < weight:
            lo = mid
        else:
            hi = mid
    return lo if weight - _forces_py(hw, v, lo) < _forces_py(hw, v, hi) - weight else hi


def hardware_vector(hw: CrazyflieHardware, vehicle, period: float) -> np.ndarray:
    """The derived block :data:`H` for ``vehicle`` (the controller's nominal model) and the call period [s]."""
    v = np.zeros(H.size)
    v[H.period] = period
    v[H.calls_per_tick] = float(round(TICK / period))
    b = lowpass_coefficients(hw.gyro_cutoff, 1.0 / TICK)
    v[H.gyro_on] = 1.0 if hw.gyro_cutoff > 0.0 else 0.0
    v[H.gb0], v[H.gb1], v[H.gb2], v[H.ga1], v[H.ga2] = b
    fw = FIRMWARE_MAPS[hw.propellers]
    v[H.comp] = 1.0 if hw.battery_compensation else 0.0
    v[H.fw:H.fw + 4] = fw.coefficients()
    v[H.fw_min] = fw.thrust_min
    v[H.fw_max] = fw.thrust_max
    v[H.map:H.map + 4] = hw.thrust_map.coefficients()
    v[H.vbat] = hw.battery_voltage
    v[H.pwm_step] = float(2 ** (16 - hw.pwm_bits))
    v[H.s_f] = vehicle.m / hw.mass
    v[H.s_x] = vehicle.Jx / hw.Jx
    v[H.s_y] = vehicle.Jy / hw.Jy
    v[H.s_z] = vehicle.Jz / hw.Jz
    v[H.d] = hw.arm / math.sqrt(2.0)
    v[H.kappa] = hw.thrust_map.torque_ratio
    v[H.mg] = vehicle.m * vehicle.g
    v[H.beta] = hw.battery_coefficient
    v[H.v_ref] = hw.battery_v_ref
    v[H.gains:H.gains + 4] = hw.motor_gains
    trace = np.asarray(hw.battery_trace, dtype=float)
    if trace.size == 1:
        v[H.vbat] = trace[0]
    elif trace.size > 1:  # the series after the block (:func:`battery`); H.vbat its first sample
        v[H.bat_n] = float(trace.size)
        v[H.bat_step] = hw.battery_step
        v[H.vbat] = trace[0]
        v = np.concatenate([v, trace, supply_filter(trace, hw.battery_step)])
    v[H.t_hover] = hover_count(hw, v)  # at t = 0
    h1, h2, h3, h4 = motor_forces(v[H.t_hover], 0.0, 0.0, 0.0, v, 0, 0.0)  # compiled: what the kernel computes
    v[H.f_hover] = h1 + h2 + h3 + h4
    return v


def gain(default, low, high, log=True, limit=False):
    """A non-negative gains field with its search range (``tunable``)."""
    return Field(default, ge=0, allow_inf_nan=False, json_schema_extra=tunable(low, high, log=log, limit=limit))


class FirmwareController(KernelController):
    """What ``cf-pid`` and ``cf-mellinger`` share: gains, hardware, the call period, the initial state.

    Parameters
    ----------
    gains : the law's gains model, optional
        Defaults are the firmware's.
    hardware : CrazyflieHardware, optional
        Thrust map, battery, firmware build options and the reference vehicle (default: the
        stock vehicle, the ``crazyflie`` preset as reference).
    period : float
        Call period [s]: the firmware's 1 ms tick or a whole fraction of it.
    initial : dict of str to float, optional
        Initial values of named state entries (``state_names``), in the firmware's units, set after
        the standard initialisation (:meth:`initial_state`): the integrators of a flight that
        starts mid-air from a log.
    """


    def __init__(self, gains=None, hardware: CrazyflieHardware | None = None, period: float = TICK,
                 initial: dict[str, float] | None = None):
        self.gains = self.make_gains(gains)
        self.hardware = hardware if hardware is not None else CrazyflieHardware()
        self._period = check_period(self.name, period)
        self.initial = check_initial(self.name, self.state_names, initial)

    @property
    def period(self) -> float:
        """The call period [s] (contract rule 6)."""
        return self._period

    def with_period(self, period: float) -> "FirmwareController":
        """This controller called every ``period`` [s] (a whole fraction of the 1 ms tick)."""
        return self if float(period) == self._period else type(self)(self.gains, self.hardware, period, self.initial)

    def preload(self, name: str, vehicle) -> float:
        """The constant a state entry is stored relative to (0; an integral kept as an offset from its hover
        value overrides it), in the entry's units."""
        return 0.0

    def initial_state(self, x0, r0, vehicle):
        """The state after one firmware step from the hovering zero state: previous measurements on
        the first ones, held outputs at the first outputs; then the entries named in ``initial`` set
        to their values (the firmware's quantity: a full integral, its preload taken off; a flight
        started mid-air from a log). The C export's recipe is in :mod:`fxtquad.codegen.recipes`."""
        xc = np.zeros(self.state_size)
        _, dxc, _ = self.compute(0.0, x0, xc, r0, vehicle)
        for i in range(self.state_size):
            xc[i] += self._period * dxc[i]
        for name, value in self.initial.items():
            xc[self.state_names.index(name)] = value - self.preload(name, vehicle)
        return xc


def check_initial(name: str, names, initial) -> dict[str, float]:
    """``initial`` as a dict of finite floats keyed by state names, else InputError."""
    out = {}
    for k, v in dict(initial or {}).items():
        if k not in names:
            raise InputError(f"controller {name!r}: initial: no state entry {k!r} (one of {', '.join(names)})")
        if not math.isfinite(float(v)):
            raise InputError(f"controller {name!r}: initial: {k} must be finite (got {v})")
        out[str(k)] = float(v)
    return out


def check_period(name: str, period: float) -> float:
    """``period`` [s] if the firmware's 1 kHz tick is a whole number of calls, else InputError."""
    q = TICK / period
    if not (q >= 1.0 - 1e-9 and abs(q - round(q)) <= 1e-6 * q):
        raise InputError(f"controller {name!r}: runs on the firmware's 1 kHz tick: the controller rate must be "
                         f"a whole multiple of 1000 Hz (got {1.0 / period:g} Hz)")
    return float(period)


__all__ = ["ATT_DIVIDER", "CrazyflieHardware", "FirmwareController", "GRAVITY", "gain", "H", "INT16_MAX", "POS_DIVIDER", "TICK", "battery", "biquad",
           "body_rates", "check_period", "clamp", "firmware_inputs", "gyro_filter", "hardware_vector", "held_int",
           "held_outputs", "hover_count", "lowpass_coefficients", "motor_forces", "motor_pwm", "phase", "supply_filter", "trunc"]
