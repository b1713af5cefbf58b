"""Scenarios: validated TOML descriptions of one flight.

Tables and keys (SI units, angles in rad)::

    [scenario]   name, duration (s, a whole number of steps), dt (s), seed
    [vehicle]    preset = "paper", and any Vehicle field: m, Jx, Jy, Jz, l, g,
                 moment_model, motor_force_max, torque_ratio, rotor_inertia,
                 thrust_coefficient (the last three: rigid-body plant only)
    [plant]      model = "paper-eq6" (default, the paper's eq. 6) | "rigid-body"
    [reference]  kind = "spiral" | "figure-eight" | "step-x" | "hover" | "waypoints", plus its options
    [initial]    position = [x, y, z], velocity = [...], attitude = [roll, pitch, yaw],
                 rates = [...]          (all optional; see below)
    [output]     log_every = N         (steps between logged rows)
    [limits]     position, velocity, angle, rate, controller_state: the box whose
                 exit ends a run as "diverged"
    [actuators]  force_min, force_max (N), time_constant (s): override the preset's motors;
                 delay (s, whole steps): input latency between controller and motors;
                 model = "motors" (default) or an installed actuator model
    [faults]     motors (1-based), efficiency, start (s): motors that lose effectiveness
    [payload]    mass (kg, < 0 releases), offset (m, body frame), start (s): a point mass
    [environment] model = "standard" (default: [wind] and [disturbance]) or an installed model
    [wind]       mean, turbulence, intensity, altitude, airspeed, gusts
    [aero]       drag (N/(m/s)^2, body axes)
    [disturbance] force, torque: {kind = constant|step|sine|noise, ...}
    [sensors]    rate, delay, *_noise, *_bias, accel_noise, accel_bias (omitted: the controller
                 sees the true state, and the true specific force if it reads one)
    [model]      the controller's nominal model: mass_scale, inertia_scale, m, Jx, Jy, Jz,
                 l, force_min, force_max (omitted: the plant's own)
    [controller] name, rate (Hz), gains (validated against the controller's gains class)

Every table is described, with units and defaults, in docs/scenarios.md.

Omitted initial entries default to the reference's initial point at rest: position
= reference position at t = 0, attitude = [0, 0, reference yaw], zero velocity and
rates (the paper does not state its initial state; see docs/scenarios.md).
"""

from __future__ import annotations

import math
import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Literal, Union

import numpy as np
from annotated_types import Len
from pydantic import (BaseModel, ConfigDict, Field, PrivateAttr, StringConstraints, ValidationError, field_validator,
                      model_serializer, model_validator)
from pydantic.fields import FieldInfo

from ..actuators.motors import MAX_DELAY, Actuators, Faults
from ..actuators.registry import ACTUATORS
from ..environment.registry import ENVIRONMENTS
from ..environment.wind import DISTURBANCE_TAGS, Aero, Disturbance, Wind
from ..errors import InputError, validation_message
from ..plant.payload import Payload
from ..plant.registry import DEFAULT_PLANT, PLANTS
from ..sensors.state import Sensors
from ..reference import REFERENCES
from ..reference.waypoints import WaypointsSpec
from ..validation import (MAX_SCENARIO_BYTES, Positive, Vec3Angle, Vec3Length, Vec3Rate, Vec3Speed, bounded_float,
                          bounded_int, looks_like_path, read_text_file)

#: Largest seed (numpy's SeedSequence takes any non-negative integer; this keeps TOML's int64).
MAX_SEED = 2**63 - 1
#: Most random numbers a flight may draw (turbulence, noise), ~160 MB.
MAX_RANDOM_DRAWS = 20_000_000
Bound = bounded_float(gt=0, le=1e15)  # a [limits] entry

_STRICT = ConfigDict(strict=True, extra="forbid", frozen=True)
#: Largest number of logged rows a run may hold in memory (~400 B each).
MAX_LOG_ROWS = 5_000_000
#: Largest number of integration steps of one run.
MAX_STEPS = 50_000_000


class ScenarioSection(BaseModel):
    """Run name, duration [s] and integration step [s]."""

    model_config = _STRICT
    name: str = "custom"
    duration: bounded_float(gt=0, le=1e7) = 10.0  # s
    dt: bounded_float(ge=1e-9, le=1.0) = 1e-3  # s
    seed: bounded_int(0, MAX_SEED) = 0  # root of every random block (numpy SeedSequence)

    @model_validator(mode="after")
    def _dt_fits(self):
        if self.dt > self.duration:
            raise ValueError(f"dt ({self.dt} s) must not exceed duration ({self.duration} s)")
        n = self.duration / self.dt
        if n > MAX_STEPS:
            raise ValueError(f"duration/dt = {n:.3g} steps is more than the {MAX_STEPS:.0e} allowed")
        # the engine flies round(duration/dt) steps: anything else would silently fly
        # a different duration than the one asked for (1 s at dt = 0.6 flew 1.2 s)
        if abs(n - round(n)) > 1e-6:  # in steps; float error in n is ~1e-16 n
            raise ValueError(f"duration ({self.duration} s) must be a whole number of steps of dt ({self.dt} s)")
        return self


class VehicleSection(BaseModel):
    """Preset name and parameter overrides (validated again by :class:`Vehicle`)."""

    model_config = _STRICT
    preset: str = "paper"
    m: Positive | None = None
    Jx: Positive | None = None
    Jy: Positive | None = None
    Jz: Positive | None = None
    l: Positive | None = None
    g: Positive | None = None
    moment_model: Literal["paper-eq6", "physical"] | None = None
    motor_force_max: Positive | None = None
    torque_ratio: Positive | None = None  # [m]; rigid-body plant only (None: l)
    rotor_inertia: Annotated[float, Field(ge=0, le=1e6, allow_inf_nan=False)] | None = None  # [kg m^2]
    thrust_coefficient: Positive | None = None  # [N s^2/rad^2]


class PlantSection(BaseModel):
    """Which plant flies: ``"paper-eq6"`` (the paper's design model) or ``"rigid-body"`` (docs/rigid-body.md)."""

    model_config = _STRICT
    model: str = DEFAULT_PLANT  # a name of plant.registry.PLANTS

    @field_validator("model")
    @classmethod
    def _known(cls, v):
        return PLANTS.known(v)


def _reference_union(kinds) -> object:
    """The ``[reference]`` table type: one of the kinds' table models, told apart by ``kind``."""
    return Annotated[Union[tuple(k.spec for k in kinds)], Field(discriminator="kind")]


#: The ``[reference]`` table: one of the registered kinds (fxtquad.reference.REFERENCES), by ``kind``
#: (the built-ins'; :func:`parse_scenario` widens it to the kinds registered or installed since).
ReferenceSpec = _reference_union(REFERENCES.values())


class InitialSection(BaseModel):
    """Initial plant state; ``None`` entries are filled from the reference."""

    model_config = _STRICT
    position: Vec3Length | None = None
    velocity: Vec3Speed = [0.0, 0.0, 0.0]
    attitude: Vec3Angle | None = None
    rates: Vec3Rate = [0.0, 0.0, 0.0]


class OutputSection(BaseModel):
    """Logging: one row every ``log_every`` steps (the last step is always logged)."""

    model_config = _STRICT
    log_every: bounded_int(1, MAX_STEPS) = 1


class LimitsSection(BaseModel):
    """The finite box a run must stay in; leaving it ends the run as ``diverged``."""

    model_config = _STRICT
    position: Bound = 1e6  # m
    velocity: Bound = 1e5  # m/s
    angle: Bound = 1e4  # rad
    rate: Bound = 1e5  # rad/s
    controller_state: Bound = 1e12  # units of the state

    def vector(self) -> np.ndarray:
        """Bounds as the engine reads them."""
        return np.array([self.position, self.velocity, self.angle, self.rate, self.controller_state])


MotorForce = bounded_float(-1e8, 1e8)  # N


class ActuatorsSection(BaseModel):
    """Overrides of the preset's motors (``None``: the preset's value; see :class:`Actuators`)."""

    model_config = _STRICT
    force_min: MotorForce | None = None
    force_max: MotorForce | None = None
    time_constant: Annotated[float, Field(ge=0, le=10.0, allow_inf_nan=False)] | None = None
    delay: Annotated[float, Field(ge=0, le=MAX_DELAY, allow_inf_nan=False)] | None = None  # s
    model: str | None = None  # a name of actuators.registry.ACTUATORS; None: its DEFAULT_ACTUATOR

    @field_validator("model")
    @classmethod
    def _known(cls, v):
        return v if v is None else ACTUATORS.known(v)

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        return _without_unset(handler(self), ("model",))


class EnvironmentSection(BaseModel):
    """Which environment block flies (``[environment]``; absent: the standard one of ``[wind]`` and
    ``[disturbance]``, :mod:`fxtquad.environment.registry`)."""

    model_config = _STRICT
    model: str  # a name of environment.registry.ENVIRONMENTS

    @field_validator("model")
    @classmethod
    def _known(cls, v):
        return ENVIRONMENTS.known(v)


def _without_unset(data, keys):
    """``data`` (a dump) without the ``keys`` whose value is None.

    Slots that became choosable later (``[actuators] model``, ``[environment]``) are left out of a
    scenario's dump while unset, so the dump, and every hash of it (a campaign's, a tuning
    objective's), stays what it was for every scenario that does not choose them.
    """
    if isinstance(data, dict):
        for key in keys:
            if key in data and data[key] is None:
                del data[key]
    return data


class ModelSection(BaseModel):
    """The controller's nominal model: the plant's vehicle, scaled and/or overridden.

    ``mass_scale`` multiplies m, ``inertia_scale`` Jx, Jy and Jz (after any absolute
    override); ``force_min``/``force_max`` [N] are the motor limits the controller
    assumes (default: the plant's own).
    """

    model_config = _STRICT
    mass_scale: Annotated[float, Field(gt=0, le=100.0, allow_inf_nan=False)] = 1.0
    inertia_scale: Annotated[float, Field(gt=0, le=100.0, allow_inf_nan=False)] = 1.0
    m: Positive | None = None
    Jx: Positive | None = None
    Jy: Positive | None = None
    Jz: Positive | None = None
    l: Positive | None = None
    force_min: MotorForce | None = None
    force_max: MotorForce | None = None

    @property
    def is_plant(self) -> bool:
        """True when the model is the plant's own (nothing changed)."""
        return self.mass_scale == 1.0 and self.inertia_scale == 1.0 and all(
            getattr(self, k) is None for k in ("m", "Jx", "Jy", "Jz", "l", "force_min", "force_max"))

    def build(self, vehicle):
        """The nominal :class:`~fxtquad.plant.Vehicle` for a plant ``vehicle``."""
        if self.is_plant:
            return vehicle
        data = vehicle.model_dump()
        for key in ("m", "Jx", "Jy", "Jz", "l"):
            if getattr(self, key) is not None:
                data[key] = getattr(self, key)
        data["m"] *= self.mass_scale
        for key in ("Jx", "Jy", "Jz"):
            data[key] *= self.inertia_scale
        act = data["actuators"]
        for key in ("force_min", "force_max"):
            if getattr(self, key) is not None:
                act[key] = getattr(self, key)
        from ..plant.vehicle import Vehicle

        try:
            return Vehicle(**data)
        except ValidationError as err:
            raise InputError(validation_message(err, prefix="model")) from None


#: ``[controller] gains = "tuned"`` (or ``"tuned:OBJECTIVE"``): the shipped tuned set (fxtquad.control.tuned).
TunedRef = Annotated[str, StringConstraints(pattern=r"^tuned(:[A-Za-z0-9._-]+)?$")]


class ControllerSection(BaseModel):
    """Which controller flies, at what rate [Hz] (default 1/dt), with which gains (a table, or
    ``"tuned"``: the shipped tuned set for the flight's vehicle, docs/tuning.md)."""

    model_config = _STRICT
    name: str | None = None
    rate: Annotated[float, Field(gt=0, le=1e7, allow_inf_nan=False)] | None = None
    gains: Union[dict[str, Union[bool, int, float]], TunedRef] = Field(default_factory=dict, max_length=256)


class Scenario(BaseModel):
    """One flight: vehicle, actuators, environment, sensors, model, controller, reference, step, logging."""

    model_config = _STRICT
    scenario: ScenarioSection = ScenarioSection()
    vehicle: VehicleSection = VehicleSection()
    plant: PlantSection = PlantSection()
    reference: ReferenceSpec
    initial: InitialSection = InitialSection()
    output: OutputSection = OutputSection()
    limits: LimitsSection = LimitsSection()
    actuators: ActuatorsSection = ActuatorsSection()
    environment: EnvironmentSection | None = None
    wind: Wind = Wind()
    aero: Aero = Aero()
    disturbance: Disturbance = Disturbance()
    sensors: Sensors | None = None
    faults: Faults | None = None
    payload: Payload | None = None
    model: ModelSection = ModelSection()
    controller: ControllerSection = ControllerSection()
    # Directory that relative paths (waypoint files) are resolved against: set by
    # parse_scenario from where the file was read, never by a key of the file.
    _base_dir: str = PrivateAttr(default=".")

    @property
    def base_dir(self) -> str:
        """Directory that relative paths (waypoint files) are resolved against."""
        return self._base_dir

    @model_serializer(mode="wrap")
    def _dump(self, handler):
        return _without_unset(handler(self), ("environment",))

    @model_validator(mode="after")
    def _log_fits(self):
        rows = self.n_steps // self.output.log_every + 1
        if rows > MAX_LOG_ROWS:
            raise ValueError(f"the run would log {rows:.3g} rows (about {rows * 400 / 2**30:.1f} GiB), more than "
                             f"the {MAX_LOG_ROWS:.0e} allowed: raise output.log_every or shorten the run")
        from ..environment.wind import noise_size

        draws = noise_size(self.wind, self.disturbance, self.n_steps)
        if self.sensors is not None:  # with the accelerometer's, should the controller read it
            draws += self.sensors.draws(self.n_steps, accelerometer=True)
        if draws > MAX_RANDOM_DRAWS:
            raise ValueError(f"the run would draw {draws:.3g} random numbers (turbulence, noise), more than the "
                             f"{MAX_RANDOM_DRAWS:.0e} allowed: shorten the run or raise dt")
        return self

    @model_validator(mode="after")
    def _rates_fit(self):
        dt = self.scenario.dt
        if self.sensors is not None:
            try:
                self.sensors.check_steps(dt)
            except ValueError as err:
                raise ValueError(f"sensors.{err}") from None
        self.controller_every()
        if self.actuators.delay is not None:
            try:
                Actuators(delay=self.actuators.delay).delay_steps(dt)
            except ValueError as err:
                raise ValueError(f"actuators.{err}") from None
        return self

    def controller_every(self) -> int:
        """Steps per controller update (``[controller] rate``; 1 when unset)."""
        rate = self.controller.rate
        if rate is None:
            return 1
        period = rate * self.scenario.dt
        n = 1.0 / period if period > 0.0 else math.inf
        if not n <= 1e15:  # also inf: rate * dt underflows (round() of it cannot be an int)
            raise ValueError(f"controller.rate: {rate} Hz is too low (one update every {n:g} steps of dt)")
        if n < 1.0 - 1e-9:
            raise ValueError(f"controller.rate: {rate} Hz is above the simulation rate 1/dt "
                             f"({1.0 / self.scenario.dt:g} Hz)")
        if abs(n - round(n)) > 1e-6:
            raise ValueError(f"controller.rate: {rate} Hz must divide 1/dt ({1.0 / self.scenario.dt:g} Hz)")
        return int(round(n))

    # -- building the objects ------------------------------------------------
    def build_vehicle(self):
        """The validated :class:`~fxtquad.plant.Vehicle` (preset + overrides + ``[actuators]``)."""
        from ..plant.vehicle import get_vehicle

        over = self.vehicle.model_dump(exclude={"preset"}, exclude_none=True)
        v = get_vehicle(self.vehicle.preset, **over)
        try:
            return v.with_actuators(**self.actuators.model_dump(exclude={"model"}))
        except ValidationError as err:
            raise InputError(validation_message(err, prefix="actuators")) from None

    def build_payload(self, vehicle=None):
        """The checked ``[payload]`` (None without one): the vehicle's mass and inertia stay positive.

        Raises
        ------
        InputError
            A payload whose negative mass (a release) exceeds the vehicle's.
        """
        if self.payload is None:
            return None
        try:
            self.payload.check(vehicle if vehicle is not None else self.build_vehicle())
        except ValueError as err:
            raise InputError(f"payload.{err}") from None
        return self.payload

    def build_model(self, vehicle=None):
        """The controller's nominal :class:`~fxtquad.plant.Vehicle` (``[model]`` applied to the plant's)."""
        return self.model.build(vehicle if vehicle is not None else self.build_vehicle())

    def build_reference(self):
        """The :class:`~fxtquad.reference.Reference` this scenario flies (its kind's registered builder)."""
        return REFERENCES.get(self.reference.kind).build(self.reference, self.base_dir)

    def resolved(self) -> "Scenario":
        """A copy with every initial entry explicit, so the run repeats exactly (self if it already is)."""
        init = self.initial
        waypoint_relative = isinstance(self.reference, WaypointsSpec) and not Path(self.reference.file).is_absolute()
        if init.position is not None and init.attitude is not None and not waypoint_relative:
            return self
        r = self.build_reference()
        pos = init.position if init.position is not None else [float(v) for v in r.initial_position()]
        att = init.attitude if init.attitude is not None else [0.0, 0.0, r.initial_yaw()]
        data = self.model_dump()
        data["initial"] = {"position": pos, "velocity": list(init.velocity), "attitude": att,
                           "rates": list(init.rates)}
        if isinstance(self.reference, WaypointsSpec):
            p = Path(self.reference.file)
            data["reference"]["file"] = str(p if p.is_absolute() else (Path(self.base_dir) / p).resolve())
        return _with_base(Scenario.model_validate(data), self.base_dir)

    def initial_state(self) -> np.ndarray:
        """Initial plant state in eq. 7 order, shape (12,)."""
        from ..plant.quadrotor import state_vector

        s = self.resolved().initial
        return state_vector(s.position, s.velocity, s.attitude, s.rates)

    @property
    def n_steps(self) -> int:
        """Number of integration steps, round(duration / dt)."""
        return int(round(self.scenario.duration / self.scenario.dt))

    def with_controller(self, ctrl) -> "Scenario":
        """A copy whose ``[controller]`` names ``ctrl``, its rate and all of its gains (for the written scenario)."""
        gains = ctrl.gains.model_dump() if getattr(ctrl, "gains", None) is not None else {}
        rate = self.controller.rate if self.controller.rate is not None else 1.0 / self.scenario.dt
        name = getattr(ctrl, "spec", None) or ctrl.name  # its "module:attr" if named so: the file flies again
        sec = ControllerSection(name=name, rate=rate, gains=gains)
        if sec == self.controller:
            return self
        return self.model_copy(update={"controller": sec})

    def to_toml(self) -> str:
        """The resolved scenario as TOML text."""
        import tomli_w

        return tomli_w.dumps(self.resolved().model_dump(exclude_none=True))

    def with_changes(self, **sections) -> "Scenario":
        """A validated copy with some tables replaced or updated, e.g. ``initial={...}``."""
        data = self.model_dump()
        for key, val in sections.items():
            if isinstance(val, dict) and isinstance(data.get(key), dict):
                data[key] = data[key] | val
            else:
                data[key] = val
        return parse_scenario(data, base_dir=self.base_dir)


#: The reference kinds the scenario's ``[reference]`` union was last built from.
_REFERENCE_KINDS = tuple(REFERENCES.names())


def _follow_references() -> None:
    """Widen ``Scenario.reference`` to the reference kinds registered now (plugins included), if they changed.

    The table is a discriminated union of the kinds' models (one error per bad field, at its
    path); a kind registered after this module was imported, or an installed package's, enters
    it here, before a scenario is validated.
    """
    global _REFERENCE_KINDS
    kinds = tuple(REFERENCES.names())
    if kinds == _REFERENCE_KINDS:
        return
    Scenario.model_fields["reference"] = FieldInfo.from_annotation(_reference_union(REFERENCES.values()))
    Scenario.model_rebuild(force=True)
    _REFERENCE_KINDS = kinds


def _spec_tags() -> dict:
    """Tagged unions of a scenario and their tags (left out of error locations)."""
    return {"reference": set(_REFERENCE_KINDS), "force": DISTURBANCE_TAGS, "torque": DISTURBANCE_TAGS}


def parse_scenario(data: dict, base_dir: str | Path = ".") -> Scenario:
    """Validate a scenario mapping (as read from TOML).

    Raises
    ------
    InputError
        One line naming the first bad field.
    """
    if not isinstance(data, dict) or not data:
        raise InputError("scenario: empty scenario")
    _follow_references()
    try:
        sc = _with_base(Scenario.model_validate(data), base_dir)
        vehicle = sc.build_vehicle()
        sc.build_model(vehicle)
        sc.build_payload(vehicle)
        sc.build_reference()
    except ValidationError as err:
        raise InputError(validation_message(err, tags=_spec_tags())) from None
    return sc


def _with_base(sc: Scenario, base_dir) -> Scenario:
    sc._base_dir = str(base_dir)
    return sc


def shipped_scenarios() -> list[str]:
    """Names of the scenarios that ship with the package."""
    return sorted(p.name[:-5] for p in resources.files(__package__).joinpath("data").iterdir()
                  if p.name.endswith(".toml"))


def load_scenario(name_or_path: str | Path | Scenario) -> Scenario:
    """A scenario from a shipped name, a TOML path or an existing object.

    A shipped name (``"hover"``) means the shipped scenario unless the argument looks like a
    path (contains a separator or ends in ``.toml``), even if a file or directory of that name
    exists in the current directory. Files must be regular files of at most
    :data:`~fxtquad.validation.MAX_SCENARIO_BYTES` bytes.

    Raises
    ------
    InputError
        Unknown name, not a regular file, too large, unreadable, empty or invalid TOML, or an
        invalid field.
    """
    if isinstance(name_or_path, Scenario):
        return name_or_path
    text = str(name_or_path)
    if text in shipped_scenarios() and not looks_like_path(text):  # a shipped name wins over ./hover
        src = resources.files(__package__).joinpath("data", text + ".toml")
        return _parse_text(src.read_text(encoding="utf-8"), f"scenario {text!r}", base_dir=".")
    try:
        exists = os.path.lexists(text)
    except (OSError, ValueError) as err:  # a name too long for the file system, a NUL byte, ...
        raise InputError(f"scenario: {text[:60]!r}...: not a usable path ({err})") from None
    if not exists:
        raise InputError(f"scenario: {text!r} is neither a shipped scenario ({', '.join(shipped_scenarios())}) "
                         "nor an existing file")
    raw = read_text_file(text, "scenario", MAX_SCENARIO_BYTES)  # TOML is UTF-8 whatever the locale
    return _parse_text(raw, text, base_dir=Path(text).parent)


def _parse_text(raw: str, where: str, base_dir) -> Scenario:
    raw = raw.removeprefix("\ufeff")  # a UTF-8 byte-order mark, as some editors write
    if not raw.strip():
        raise InputError(f"scenario: {where} is empty")
    try:
        data = tomllib.loads(raw)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"scenario: {where} is not valid TOML: {err}") from None
    except RecursionError:
        raise InputError(f"scenario: {where} is not valid TOML: nested too deeply") from None
    return parse_scenario(data, base_dir=base_dir)


def read_gains_file(path) -> dict:
    """The table of a gains TOML file (top-level keys), for ``run --gains`` and ``export-c --gains``.

    Raises
    ------
    InputError
        Not a regular file, larger than :data:`~fxtquad.validation.MAX_SCENARIO_BYTES`,
        unreadable, or not valid TOML (one line).
    """
    text = str(path)
    raw = read_text_file(text, "--gains", MAX_SCENARIO_BYTES)
    try:
        return tomllib.loads(raw.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"--gains: {text} is not valid TOML: {err}") from None
    except RecursionError:
        raise InputError(f"--gains: {text} is not valid TOML: nested too deeply") from None


def with_gains_file(sc: Scenario, path, controller: str | None = None) -> Scenario:
    """``sc`` with ``[controller] gains`` replaced by a gains TOML file (top-level keys), or by
    ``"tuned"`` / ``"tuned:OBJECTIVE"`` (the shipped tuned set) when no such file exists.

    ``controller`` (the CLI's ``--controller``) becomes ``[controller] name`` so that the
    gains are checked against that controller's gains class.

    Raises
    ------
    InputError
        Unreadable or invalid file, or a table where a gain value is expected.
    """
    from ..control.tuned import is_tuned_ref

    data = str(path)
    if not (is_tuned_ref(data) and not os.path.lexists(data)):  # --gains tuned: the shipped tuned set
        data = read_gains_file(path)
    ctrl = sc.controller.model_dump()
    ctrl["gains"] = data
    if controller is not None:
        ctrl["name"] = controller
    return sc.with_changes(controller=ctrl)
