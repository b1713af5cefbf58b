"""Vehicle parameters (Table 1 and real vehicles) as frozen, validated objects.

Every default lives here once; the scenario loader, the CLI, the tests and the
report read them from :data:`PRESETS`. Sources of every number: docs/vehicles.md.
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ..actuators.motors import Actuators
from ..errors import InputError, validation_message

# Physical ranges (docs/scenarios.md): from a 0.1 g micro-drone to a 10 t air taxi, from
# micro-gravity to 100 g; wide enough for any quadrotor, narrow enough that the dynamics
# and the metrics cannot overflow float64 (g = 1e308 did).
MASS_RANGE = (1e-4, 1e4)  # kg
INERTIA_RANGE = (1e-9, 1e4)  # kg m^2
ARM_RANGE = (1e-4, 100.0)  # m
GRAVITY_RANGE = (1e-3, 1e3)  # m/s^2
FORCE_MAX_RANGE = (1e-6, 1e8)  # N


def _in(lo_hi, default=...):
    return Field(default, ge=lo_hi[0], le=lo_hi[1], allow_inf_nan=False)



class Vehicle(BaseModel):
    """Rigid-body quadrotor parameters, SI units.

    Parameters
    ----------
    m : float
        Mass [kg], within :data:`MASS_RANGE`.
    Jx, Jy, Jz : float
        Principal moments of inertia [kg m^2], within :data:`INERTIA_RANGE`.
    l : float
        Rotor arm length [m] (eq. 5), within :data:`ARM_RANGE`.
    g : float
        Gravitational acceleration [m/s^2], within :data:`GRAVITY_RANGE`.
    moment_model : {"paper-eq6", "physical"}
        How u2..u4 enter the rotational dynamics. ``"paper-eq6"`` is eq. 6 as
        printed, ``Jx*phi_dd = l*u2 + ...`` although eq. 5 already multiplies by l
        (erratum E3 in docs/paper-errata.md); ``"physical"`` is ``Jx*phi_dd = u2 + ...``.
    motor_force_max : float or None
        Upper motor-force limit [N] used by the feasibility metrics when the motors
        themselves are unlimited (within :data:`FORCE_MAX_RANGE`); ``None`` means twice the
        hover force, ``m*g/2``.
    torque_ratio : float or None
        Rotor drag-torque-to-thrust ratio kappa [m] (RotorPy's ``k_m / k_eta``), used by
        the rigid-body plant only: yaw torque ``kappa (F2 + F4 - F1 - F3)``. ``None``
        means ``l``, which gives the yaw authority eq. 6 assumes (docs/rigid-body.md).
    rotor_inertia : float
        Moment of inertia of one rotor about its spin axis [kg m^2], for the rigid-body
        plant's rotor-gyroscopic torque; 0 (the default) turns that term off.
    thrust_coefficient : float or None
        Rotor thrust coefficient k_f [N s^2/rad^2], ``F_i = k_f Omega_i^2``; gives the
        rotor speeds of the gyroscopic term, so it is required when ``rotor_inertia > 0``.
    actuators : Actuators
        The motors' force limits and lag (default: ideal, as in the paper).
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    m: float = _in(MASS_RANGE)
    Jx: float = _in(INERTIA_RANGE)
    Jy: float = _in(INERTIA_RANGE)
    Jz: float = _in(INERTIA_RANGE)
    l: float = _in(ARM_RANGE)
    g: float = _in(GRAVITY_RANGE)
    moment_model: Literal["paper-eq6", "physical"] = "paper-eq6"
    motor_force_max: float | None = _in(FORCE_MAX_RANGE, default=None)
    # rigid-body plant only (docs/rigid-body.md); the defaults leave eq. 6 unchanged
    torque_ratio: float | None = Field(default=None, gt=0, allow_inf_nan=False)
    rotor_inertia: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    thrust_coefficient: float | None = Field(default=None, gt=0, allow_inf_nan=False, validate_default=True)
    actuators: Actuators = Actuators()

    @field_validator("thrust_coefficient")
    @classmethod
    def _gyro_needs_rotor_speeds(cls, v, info):
        if v is None and info.data.get("rotor_inertia", 0.0) > 0:
            raise ValueError("required when rotor_inertia > 0 (rotor speeds from F_i = k_f Omega_i^2)")
        return v

    @property
    def hover_force(self) -> float:
        """Per-motor force at hover, ``m*g/4`` [N]."""
        return self.m * self.g / 4.0

    @property
    def force_limit(self) -> float:
        """Motor-force upper limit [N]: the motors' own, else ``motor_force_max``, else twice the hover force."""
        if self.actuators.force_max is not None:
            return self.actuators.force_max
        return self.motor_force_max if self.motor_force_max is not None else 2.0 * self.hover_force

    @property
    def force_floor(self) -> float:
        """Motor-force lower limit [N] of the feasibility metrics: the motors' own, else 0."""
        return self.actuators.force_min if self.actuators.force_min is not None else 0.0

    @property
    def moment_gain(self) -> float:
        """Factor multiplying u2..u4 in eq. 6: ``l`` for the printed model, 1 otherwise [m or 1]."""
        return self.l if self.moment_model == "paper-eq6" else 1.0

    @property
    def yaw_torque_ratio(self) -> float:
        """Drag-torque-to-thrust ratio kappa [m]: ``torque_ratio``, or ``l`` when unset."""
        return self.torque_ratio if self.torque_ratio is not None else self.l

    def pack(self) -> np.ndarray:
        """The eq. 6 plant's parameters for this vehicle, environment off (see ``plant_params``)."""
        from .quadrotor import plant_params

        return plant_params(self)

    def with_actuators(self, **changes) -> "Vehicle":
        """A validated copy whose actuators have some fields changed (``None`` values are ignored)."""
        upd = {k: v for k, v in changes.items() if v is not None}
        if not upd:
            return self
        return self.model_copy(update={"actuators": Actuators(**(self.actuators.model_dump() | upd))})


#: Table 1 of the paper exactly as printed, with g = 9.81 m/s^2.
PAPER = Vehicle(m=0.265, Jx=0.0104, Jy=0.0104, Jz=0.0208, l=0.0103, g=9.81)
_PAPER_HOVER = PAPER.m * PAPER.g / 4.0

PRESETS: dict[str, Vehicle] = {
    "paper": PAPER,
    # Same numbers, but l enters once (eq. 5 only): see erratum E3.
    "paper-physical": PAPER.model_copy(update={"moment_model": "physical"}),
    # paper-physical on real motors: 0..2x hover force each, 50 ms first-order lag.
    "paper-limited": PAPER.model_copy(update={
        "moment_model": "physical",
        "actuators": Actuators(force_min=0.0, force_max=2.0 * _PAPER_HOVER, time_constant=0.05)}),
    # Crazyflie 2.x class (RotorPy, rotorpy/vehicles/crazyflie_params.py; docs/vehicles.md):
    # 30 g, rotors 43 mm from the centre, 0.144 N per motor (2.3e-8 N/(rad/s)^2 at 2500 rad/s), 72 ms lag.
    "crazyflie": Vehicle(m=0.030, Jx=1.43e-5, Jy=1.43e-5, Jz=2.89e-5, l=0.043, g=9.81, moment_model="physical",
                         actuators=Actuators(force_min=0.0, force_max=2.3e-8 * 2500.0 ** 2, time_constant=0.072)),
    # The Crazyflie 2.1 of the shipped NanoBench flights, identified from them (fxtquad identify;
    # provenance in realdata/data/crazyflie-nb.json, docs/validation.md): mass with markers and deck
    # at the firmware thrust map's scale, the firmware's inertia scaled by mass, arm and torque ratio;
    # full-PWM thrust at 3.7 V (0.193 N per motor, the metrics' limit: the
    # firmware controllers cap their PWM themselves) and the PWM-to-thrust delay its closed loop flies
    # with, 15 ms, chosen on the train flights (the simulated motor activity nearest the real one; the
    # open loop's 40 ms, where the logged moments best match the gyro, includes the logging offset
    # between the streams, and flown as a delay it drives the firmware's attitude loop into a limit
    # cycle the real vehicle does not show: docs/validation.md).
    "crazyflie-nb": Vehicle(m=0.04774, Jx=2.728e-5, Jy=2.742e-5, Jz=4.817e-5, l=0.046, g=9.81,
                            moment_model="physical", torque_ratio=0.0069928948992470565, motor_force_max=0.1931,
                            actuators=Actuators(delay=0.015)),
    # AscTec Hummingbird class, 0.5 kg (RotorPy, rotorpy/vehicles/hummingbird_params.py; docs/vehicles.md);
    # motors capped at 2x hover (the RotorPy rotor-speed limit would allow 12.5 N each, ~10x hover).
    "hummingbird": Vehicle(m=0.500, Jx=3.65e-3, Jy=3.68e-3, Jz=7.03e-3, l=0.17, g=9.81, moment_model="physical",
                           actuators=Actuators(force_min=0.0, force_max=2.0 * 0.5 * 9.81 / 4.0,
                                               time_constant=0.005)),
}


def get_vehicle(preset: str = "paper", **overrides) -> Vehicle:
    """Return a preset with optional parameter overrides, validated.

    Raises
    ------
    InputError
        Unknown preset or an invalid override; the message names the field.
    """
    if preset not in PRESETS:
        raise InputError(f"vehicle.preset: unknown preset {preset!r}; choose one of {sorted(PRESETS)}")

    data = PRESETS[preset].model_dump()
    data.update(overrides)
    try:
        return Vehicle(**data)
    except ValidationError as err:
        raise InputError(validation_message(err, prefix="vehicle")) from None
