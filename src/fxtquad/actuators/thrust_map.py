"""PWM thrust maps of brushed micro-quadrotor motors (the Crazyflie's), as data and compiled functions.

A thrust map gives the static thrust of one motor [N] from its PWM ratio and the battery
voltage, as a cubic in the motor voltage ``V_m = V_bat * pwm / 65535`` [V]::

    f(pwm, V_bat) = c0 + c1 V_m + c2 V_m^2 + c3 V_m^3,    floored at 0 N

which is the form the Crazyflie firmware publishes (bitcraze/crazyflie-firmware, tag 2025.12.1,
``src/platform/interface/platform_defaults_cf2.h:62-88``; the facts sheet
``crazyflie-firmware-2025.12.1.md``, section 4.4). The firmware uses the same cubic the other
way round for its battery compensation: from a desired thrust it solves the cubic for the motor
voltage and writes ``pwm = 65535 V_m / V_s`` (``src/drivers/src/motors.c:147-189``; sheet 4.3),
so that the thrust is linear in the command whatever the battery voltage:
:func:`compensated_pwm`.

The two uses are kept apart on purpose: the firmware compensates with its compiled-in map
(:data:`FIRMWARE_MAPS`, chosen by the propeller set it was built for), while the motors of the
vehicle produce the thrust of *their* map (:func:`motor_thrust`), which a vehicle identified from
flight data replaces (:class:`ThrustMap` with its own coefficients). Only the cubic form is
assumed; an identified map must be increasing in ``V_m`` over the range it is used in.
"""

from __future__ import annotations

import math

from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_helper

#: Full-scale PWM ratio (16 bits).
PWM_MAX = 65535.0
#: Below this filtered supply voltage [V] the firmware's compensation writes 0 (``motors.c:160-163``).
SUPPLY_CUTOFF = 2.0


class ThrustMap(BaseModel):
    """One motor's static thrust from its PWM ratio and the battery voltage (module docstring).

    Parameters
    ----------
    c0, c1, c2, c3 : float
        Cubic coefficients in the motor voltage [N, N/V, N/V^2, N/V^3].
    thrust_min : float
        Smallest desired thrust the firmware's compensation spins a motor for [N] (THRUST_MIN);
        below it the motor is off.
    thrust_max : float
        Desired thrust of a full-scale command [N] (THRUST_MAX): the compensation maps a command
        ``u`` to ``u / 65535 * thrust_max``.
    torque_ratio : float
        Rotor drag torque per newton of thrust [m] (THRUST2TORQUE).
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    c0: float = Field(allow_inf_nan=False)
    c1: float = Field(allow_inf_nan=False)
    c2: float = Field(allow_inf_nan=False)
    c3: float = Field(allow_inf_nan=False)
    thrust_min: float = Field(ge=0, le=1e3, allow_inf_nan=False)
    thrust_max: float = Field(gt=0, le=1e3, allow_inf_nan=False)
    torque_ratio: float = Field(gt=0, le=10.0, allow_inf_nan=False)

    def coefficients(self) -> tuple[float, float, float, float]:
        """``(c0, c1, c2, c3)``."""
        return (self.c0, self.c1, self.c2, self.c3)

    def thrust(self, pwm: float, battery_voltage: float) -> float:
        """Static thrust [N] at a PWM ratio (0-65535) and battery voltage [V] (:func:`motor_thrust`)."""
        return float(motor_thrust(float(pwm), float(battery_voltage), *self.coefficients()))


#: The firmware's three compiled-in sets (``platform_defaults_cf2.h:63-86``; sheet 4.4): the stock
#: 2.1+ propellers (the default of a cf2 build, ``Kconfig:99``), the thrust upgrade kit, and the
#: legacy propellers.
FIRMWARE_MAPS: dict[str, ThrustMap] = {
    "2.1+": ThrustMap(c0=-0.02476537915958403, c1=0.06523793527519485, c2=-0.026792504967750107,
                      c3=0.006776789303971145, thrust_min=0.012817578393224994, thrust_max=0.12,
                      torque_ratio=0.0069928948992470565),
    "upgrade": ThrustMap(c0=0.006728127583707208, c1=0.01011557616217668, c2=0.010263198062061085,
                         c3=0.0028358638322392503, thrust_min=0.01922636758983749, thrust_max=0.18,
                         torque_ratio=0.0051648627905205285),
    "legacy": ThrustMap(c0=-0.014830744918356092, c1=0.04724465241828281, c2=-0.01847364358025878,
                        c3=0.005960923942142, thrust_min=0.012817578393224994, thrust_max=0.12,
                        torque_ratio=0.007350862856566459),
}


@jit_helper
def motor_thrust(pwm, vbat, c0, c1, c2, c3):
    """Static thrust of one motor [N] at PWM ratio ``pwm`` (0-65535) and battery voltage ``vbat`` [V].

    ``f = c0 + c1 V + c2 V^2 + c3 V^3`` with ``V = vbat * pwm / 65535`` [V], floored at 0
    (a motor does not pull; the cubic is negative near zero voltage).
    """
    v = vbat * pwm / PWM_MAX
    f = c0 + v * (c1 + v * (c2 + v * c3))
    return f if f > 0.0 else 0.0


@jit_helper
def _cbrt(a):
    return math.copysign(math.fabs(a) ** (1.0 / 3.0), a)


@jit_helper
def motor_voltage(f, c0, c1, c2, c3):
    """The motor voltage [V] at which the cubic gives thrust ``f`` [N] (Cardano's real root).

    The cubic must be increasing (``c2^2 < 3 c1 c3``, true of the firmware's three sets), so
    that it has one real root; a negative discriminant is clamped to 0.
    """
    a = c2 / c3
    b = c1 / c3
    c = (c0 - f) / c3
    p = b - a * a / 3.0
    q = 2.0 * a * a * a / 27.0 - a * b / 3.0 + c
    d = 0.25 * q * q + p * p * p / 27.0
    s = math.sqrt(d) if d > 0.0 else 0.0
    return _cbrt(-0.5 * q + s) + _cbrt(-0.5 * q - s) - a / 3.0


@jit_helper
def compensated_pwm(cmd, vs, c0, c1, c2, c3, thrust_min, thrust_max):
    """The firmware's battery compensation of one motor command (``motors.c:147-189``; sheet 4.3).

    Parameters
    ----------
    cmd : float
        The mixer's command (PWM units, 65535 = ``thrust_max``).
    vs : float
        Filtered supply voltage [V].
    c0..c3, thrust_min, thrust_max : float
        The firmware's compiled-in map (:data:`FIRMWARE_MAPS`).

    Returns
    -------
    float
        The PWM ratio written (may exceed 65535; the cap comes after), truncated to an integer:
        0 below the supply cut-off or below ``thrust_min``.
    """
    if vs < SUPPLY_CUTOFF:
        return 0.0
    f = cmd / PWM_MAX * thrust_max
    if f < thrust_min:
        return 0.0
    return math.floor(PWM_MAX * motor_voltage(f, c0, c1, c2, c3) / vs)


__all__ = ["FIRMWARE_MAPS", "PWM_MAX", "SUPPLY_CUTOFF", "ThrustMap", "compensated_pwm", "motor_thrust",
           "motor_voltage"]
