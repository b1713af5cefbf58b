"""Wiring: a scenario and a controller become a :class:`Flight`, the data the engine flies.

The composition is data, not code: which block fills each slot of the diagram
(reference -> sensor -> controller -> actuator -> plant, environment -> plant) is
decided here from the scenario's tables, each block built by its own module, each
default taken from where it is defined. The engine (:mod:`.engine`) then only
advances time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._jit import compiled as compiled_kernel
from .._jit import warm_missing
from ..actuators.registry import actuator_block_of
from ..control.base import Controller, KernelController
from ..environment.registry import DEFAULT_ENVIRONMENT, environment_block_of
from ..errors import InputError
from ..plant.quadrotor import PLANT_INPUT_SIZE, STATE_NAMES
from ..plant.registry import plant_block
from ..reference.base import REF_SIZE
from ..sensors import SENSORS
from . import engine
from ..blocks import Block, PlantBlock, null_block, null_discrete
from .pycall import GuardedLaw, PythonCall, law_message, python_call_kernel
from .random import streams


@dataclass(frozen=True)
class Flight:
    """A wired flight: every block with its parameters and initial state.

    Attributes
    ----------
    plant : PlantBlock
    actuator, environment, sensor : Block
        ``environment`` and ``sensor`` are null blocks when the scenario has none.
    controller : Controller
    controller_kernel : callable
        Compiled kernel, or a Python function of the kernel signature.
    controller_params : (n,) ndarray
    vehicle : Vehicle
        The flown vehicle (the plant's parameters).
    model : Vehicle
        The controller's nominal model.
    reference : Reference
    x0, xc0 : ndarray
        Initial plant and controller states (the plant's own state, built by the plant's
        block from the scenario's eq. 7 initial state).
    bounds : ndarray
        One bound per plant state, per actuator state, then the controller-state bound.
    flags : (N_FLAGS,) int64 ndarray
        See :data:`fxtquad.simulation.engine.F_OUTPUT` and following.
    dt : float
        Step [s].
    u0 : (4,) ndarray
        The command held before the first step: the controller's first command (what
        lagged motors start at, and the input of the plant's measurements at t = 0).
    callback : PythonCall, GuardedLaw or None
        For a controller written in Python flown by the compiled loop: what its kernel calls
        back (:mod:`.pycall`); held here as long as the flight. On the uncompiled path: the
        law's guard. Either keeps the law's failure for :meth:`~.pycall.LawErrors.outcome`.
    """

    plant: PlantBlock
    actuator: Block
    environment: Block
    sensor: Block
    controller: Controller
    controller_kernel: object
    controller_params: np.ndarray
    vehicle: object
    model: object
    reference: object
    x0: np.ndarray
    xc0: np.ndarray
    bounds: np.ndarray
    flags: np.ndarray
    dt: float
    u0: np.ndarray
    callback: object = None

    @property
    def ref_size(self) -> int:
        """Length of the reference vector."""
        return REF_SIZE

    @property
    def aux_size(self) -> int:
        """Length of the controller's auxiliary output."""
        return self.controller.aux_size

    @property
    def signal_names(self) -> tuple:
        """Names of the logged block signals, in the engine's order."""
        names = self.actuator.signals
        if self.flags[engine.F_ENV]:
            names += self.environment.signals
        names += tuple(self.plant.measurements[:self.flags[engine.F_MEAS]])
        if self.flags[engine.F_SENSOR]:
            names += self.sensor.signals
        return names

    @property
    def state_names(self) -> tuple:
        """Names of plant, actuator and controller states (for divergence messages)."""
        return (tuple(self.plant.state_names) + tuple(self.actuator.state_names)
                + tuple(f"controller.{s}" for s in self.controller.state_names))

    def block_kernels(self) -> tuple:
        """``(plant, output, project, measure, actuator, actuator update, environment, sensor, controller,
        reference)``, as wired (the null update for an actuator without one)."""
        update = self.actuator.update if self.actuator.update is not None else null_discrete
        return (self.plant.kernel, self.plant.output, self.plant.project, self.measure_kernel, self.actuator.kernel,
                update, self.environment.kernel, self.sensor.kernel, self.controller_kernel, self.reference.kernel)

    @property
    def measure_kernel(self):
        """The plant's measurement map, or the null one when the flight reads no measurement."""
        from ..blocks import null_measure

        return self.plant.measure if self.flags[engine.F_MEAS] else null_measure

    def kernels(self, compiled: bool = True, loop=None) -> tuple:
        """The block kernels for the loop: compiled dispatchers, or (``compiled=False``) their Python twins.

        Compiled, those not compiled yet in this process (and ``loop``, the compiled function
        that will fly them) are compiled first, on every core when several are missing
        (:func:`fxtquad._jit.warm_missing`).
        """
        ks = self.block_kernels()
        if compiled:
            warm_missing(ks + ((loop,) if loop is not None else ()))
            return tuple(compiled_kernel(k) for k in ks)
        return tuple(getattr(k, "py_func", k) for k in ks)


def wire(sc, ctrl: Controller, model=None, python: bool = False) -> Flight:
    """Build the :class:`Flight` of a resolved scenario and a controller.

    Each block is the one its table names in its slot's registry: ``[plant] model`` in
    :data:`fxtquad.plant.registry.PLANTS`, ``[actuators] model`` in
    :data:`fxtquad.actuators.registry.ACTUATORS`, ``[environment] model`` in
    :data:`fxtquad.environment.registry.ENVIRONMENTS`, ``[sensors] model`` in
    :data:`fxtquad.sensors.SENSORS`, ``[reference] kind`` in :data:`fxtquad.reference.REFERENCES`.

    Parameters
    ----------
    sc : Scenario
        Resolved (explicit initial state).
    ctrl : Controller
    model : Vehicle, optional
        The controller's nominal model; default: the scenario's ``[model]`` applied
        to the plant's vehicle.
    python : bool
        Wire the controller for the uncompiled loop (a Python function). Otherwise a
        controller that is not a kernel is called back from the compiled loop (:mod:`.pycall`).
    """
    ctrl = ctrl.with_period(sc.controller_every() * sc.scenario.dt)  # contract rule 6 (itself if prepared)
    vehicle = sc.build_vehicle()
    model = model if model is not None else sc.build_model(vehicle)
    return assemble(sc, ctrl, vehicle, model, sc.build_reference(), sc.initial_state(), sc.scenario.seed, python)


def assemble(sc, ctrl: Controller, vehicle, model, ref, x0, seed: int, python: bool = False) -> Flight:
    """The blocks of a flight of ``sc`` from the initial eq. 7 state ``x0`` and the scenario seed ``seed``.

    :func:`wire` with the vehicle, the model and the reference already built: what a learning
    environment does again at every episode (a new initial state and seed, the same tables),
    without validating the scenario again. ``assemble(sc, ctrl, vehicle, model, ref, x0, seed)``
    is ``wire(sc', ctrl)`` for ``sc'`` = ``sc`` with that initial state and seed (tested).

    Parameters
    ----------
    sc : Scenario
    ctrl : Controller
        Prepared for the scenario's controller period (``ctrl.with_period(...)``, as :func:`wire` does).
    vehicle, model : Vehicle
        ``sc.build_vehicle()`` and the controller's nominal model.
    ref : Reference
        ``sc.build_reference()``.
    x0 : (12,) ndarray
        Initial eq. 7 state (rad, rad/s, m, m/s).
    seed : int
        Root of the flight's random blocks (:func:`~.random.streams`).
    python : bool
        As :func:`wire`'s.
    """
    dt = sc.scenario.dt
    x0 = np.array(x0, dtype=float)
    r0 = ref.evaluate(0.0)
    env_on = environment_on(sc)
    plant = plant_block(sc.plant.model, vehicle, x0, sc.aero.drag, env_on, dt, payload=sc.build_payload(vehicle))
    n_meas = len(ctrl.measured)
    if tuple(ctrl.measured) != tuple(plant.measurements[:n_meas]):
        raise InputError(f"controller {ctrl.name!r}: reads the measurements {', '.join(ctrl.measured)}, which the "
                         f"{sc.plant.model!r} plant does not provide ({', '.join(plant.measurements) or 'none'})")
    # what the law sees before the flight: the eq. 7 state and, if it reads them, the plant's
    # measurements under the hover thrust (the measurements of the flight itself start from
    # its first command, in the engine)
    xin0 = x0 if not n_meas else np.concatenate(
        [x0, _measurement(plant, np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]))[:n_meas]])
    try:
        xc0 = np.ascontiguousarray(ctrl.initial_state(xin0, r0, model), dtype=float)
    except Exception as err:  # noqa: BLE001 - a user's law: one line, not a traceback
        raise InputError(f"controller {ctrl.name!r}: initial_state() raised {law_message(err)}") from None
    if xc0.shape != (ctrl.state_size,):
        raise InputError(f"controller {ctrl.name!r}: initial_state has shape {xc0.shape}, "
                         f"expected ({ctrl.state_size},)")
    u0 = _check_outputs(ctrl, xin0, xc0, r0, model)
    actuator = actuator_block_of(sc.actuators.model, vehicle.actuators, vehicle.l, u0, dt, sc.faults)
    environment, sensor = environment_and_sensor(sc, x0, seed, plant, actuator, u0, n_meas)
    lim = sc.limits
    group_bound = {"position": lim.position, "velocity": lim.velocity, "angle": lim.angle, "rate": lim.rate}
    bounds = np.array([group_bound[g] for g in plant.groups] + [1e12] * actuator.state.size
                      + [lim.controller_state])
    flags = np.zeros(engine.N_FLAGS, dtype=np.int64)
    flags[engine.F_OUTPUT] = 0 if plant.state_is_output else 1
    flags[engine.F_PROJECT] = 1 if plant.needs_project else 0
    flags[engine.F_ENV] = 1 if env_on else 0
    flags[engine.F_SENSOR] = 1 if sc.sensors is not None else 0
    flags[engine.F_CTRL_EVERY] = sc.controller_every()
    flags[engine.F_MEAS] = n_meas
    flags[engine.F_UPDATE] = 1 if actuator.update is not None else 0
    call = None
    if python:
        call = GuardedLaw(ctrl, model)
        kernel, params = call.fn, np.zeros(0)
    elif not isinstance(ctrl, KernelController):
        call = PythonCall(ctrl, model, ctrl.state_size, ctrl.aux_size, REF_SIZE, ctrl.input_size)
        kernel, params = python_call_kernel, call.params
    else:
        kernel, params = ctrl.kernel, ctrl.params(model)
    return Flight(plant, actuator, environment, sensor, ctrl, kernel, params, vehicle, model, ref, plant.state, xc0,
                  bounds, flags, dt, np.ascontiguousarray(u0, dtype=float), call)


def environment_on(sc) -> bool:
    """Whether the flight of ``sc`` has an environment block (wind, drag, an external force or torque, or an
    ``[environment] model`` of its own)."""
    own = sc.environment is not None and sc.environment.model != DEFAULT_ENVIRONMENT
    return sc.wind.active or sc.aero.active or sc.disturbance.active or own


def environment_and_sensor(sc, x0, seed: int, plant=None, actuator=None, u0=None, n_meas: int = 0):
    """The environment and sensor blocks of a flight of ``sc`` (null blocks where it has none).

    The blocks that draw random numbers, from the streams of ``seed``; the sensor's delay line
    starts at the initial eq. 7 state ``x0`` (12,). ``plant``, ``actuator`` and the first command
    ``u0`` are read only when the controller reads ``n_meas`` > 0 plant measurements.
    """
    if not environment_on(sc) and sc.sensors is None:
        return null_block("environment"), null_block("sensors")
    dt, n = sc.scenario.dt, sc.n_steps
    rng = streams(seed)
    model = sc.environment.model if sc.environment is not None else None
    environment = (environment_block_of(model, sc.wind, sc.disturbance, dt, n, rng) if environment_on(sc)
                   else null_block("environment"))
    sensor = (_sensor(sc, dt, n, x0, rng["sensors"], plant, actuator, u0, n_meas) if sc.sensors is not None
              else null_block("sensors"))
    return environment, sensor


def _sensor(sc, dt, n, x0, rng, plant, actuator, u0, n_meas) -> Block:
    """The scenario's sensor block; given the true specific force at t = 0 when the controller reads it."""
    build = SENSORS.get(sc.sensors.model)
    if not n_meas:
        return build(sc.sensors, dt, n, x0, rng)
    if not SENSORS.can(sc.sensors.model, "specific_force"):  # a sensor model without an accelerometer
        raise InputError(f"sensors.model: {sc.sensors.model!r} does not measure the specific force the controller "
                         "reads")
    return build(sc.sensors, dt, n, x0, rng, specific_force=_measurement(plant, _applied(actuator, u0))[:n_meas])


def _applied(actuator: Block, u) -> np.ndarray:
    """The eq. 5 inputs the actuator applies from its initial state under the command ``u`` (4,)."""
    uin = np.zeros(PLANT_INPUT_SIZE)
    # at step 0 a delay line gives u itself (it starts full of the first command); the step's events applied
    actuator.kernel(0.0, actuator.state.copy(), np.ascontiguousarray(u, dtype=float), actuator.params_at(0, 1.0), uin,
                    np.zeros(actuator.state.size), np.zeros(len(actuator.signals)))
    return uin[:4]


def _measurement(plant: PlantBlock, applied) -> np.ndarray:
    """The plant's measurements at its initial state under the applied inputs ``applied`` (4,), no environment."""
    uin = np.zeros(PLANT_INPUT_SIZE)
    uin[:4] = applied
    dx = np.zeros(plant.state.size)
    p = plant.params_at(0, 1.0)  # at t = 0: the changes scheduled at time 0 (a payload carried from the start)
    plant.kernel(0.0, plant.state.copy(), uin, p, dx)
    m = np.zeros(len(plant.measurements))
    plant.measure(plant.state.copy(), dx, p, m)
    return m


def _check_outputs(ctrl, x0, xc0, r0, model) -> np.ndarray:
    """One call before the run: a law returning the wrong shapes is an input error, not a crash.

    Returns the first command u (4,).
    """
    try:
        out = ctrl.compute(0.0, x0.copy(), xc0.copy(), r0.copy(), model)
    except Exception as err:  # noqa: BLE001 - a user's law: one line, not a traceback
        raise InputError(f"controller {ctrl.name!r}: compute() raised {law_message(err)} at its first call "
                         "(t = 0 s)") from None
    try:
        u, dxc, aux = (np.asarray(v, dtype=float) for v in out)
    except (TypeError, ValueError) as err:
        raise InputError(f"controller {ctrl.name!r}: compute() must return (u, dxc[, aux]) arrays: {err}") from None
    for what, arr, shape in (("u", u, (4,)), ("dxc", dxc, (ctrl.state_size,)), ("aux", aux, (ctrl.aux_size,))):
        if arr.shape != shape:
            raise InputError(f"controller {ctrl.name!r}: {what} has shape {arr.shape}, expected {shape}")
    return u


def state_label(flight: Flight, index: int) -> str:
    """Name of entry ``index`` of the engine's state numbering (plant, actuator, controller)."""
    names = flight.state_names
    return names[index] if 0 <= index < len(names) else f"state[{index}]"


__all__ = ["Flight", "assemble", "environment_and_sensor", "environment_on", "wire", "state_label", "STATE_NAMES"]
