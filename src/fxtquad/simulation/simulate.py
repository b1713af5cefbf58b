"""``simulate(scenario, controller)``: the one entry point, same in a notebook as on the CLI."""

from __future__ import annotations

import numpy as np

from ..control.base import Controller, KernelController
from ..errors import InputError
from ..plant.quadrotor import STATE_NAMES, quadrotor_rhs
from ..reference.base import REF_SIZE
from ..scenario.config import Scenario, load_scenario
from . import engine
from .result import SimulationResult, Status


def resolve_controller(controller) -> Controller:
    """A controller from a registry name or an existing object."""
    if isinstance(controller, Controller):
        return controller
    from ..control import make_controller

    return make_controller(str(controller))


def simulate(scenario: str | Scenario, controller: str | Controller = "pid", *,
             model=None, python: bool | None = None) -> SimulationResult:
    """Fly one scenario with one controller.

    Parameters
    ----------
    scenario : str, path or Scenario
        Shipped name (``"spiral"``), TOML path, or a :class:`Scenario`.
    controller : str or Controller
        Registry name (``"pid"``, ...) or a controller object.
    model : Vehicle, optional
        The controller's nominal vehicle model; defaults to the plant's own
        (pass a different one to study model error, e.g. a wrong mass).
    python : bool, optional
        Force the pure-Python engine path (default: compiled when the controller is).

    Returns
    -------
    SimulationResult
        Ends with a status; a diverged run is a result, not an exception.

    Raises
    ------
    InputError
        Unknown scenario or controller, or an invalid scenario.
    """
    from ..plant.vehicle import Vehicle

    sc = load_scenario(scenario).resolved()
    ctrl = resolve_controller(controller)
    vehicle = sc.build_vehicle()
    if model is not None and not isinstance(model, Vehicle):
        raise InputError(f"model: expected a fxtquad.plant.Vehicle, got {type(model).__name__}")
    model = model or vehicle
    ref = sc.build_reference()
    x0 = sc.initial_state()
    r0 = ref.evaluate(0.0)
    xc0 = np.ascontiguousarray(ctrl.initial_state(x0, r0, model), dtype=float)
    if xc0.shape != (ctrl.state_size,):
        raise InputError(f"controller {ctrl.name!r}: initial_state has shape {xc0.shape}, "
                         f"expected ({ctrl.state_size},)")
    _check_outputs(ctrl, x0, xc0, r0, model)
    dt = sc.scenario.dt
    n = sc.n_steps
    pp = vehicle.pack()
    bounds = sc.limits.vector()
    use_python = python if python is not None else not ctrl.compiled
    if not use_python and isinstance(ctrl, KernelController):
        out = engine.run(quadrotor_rhs, ctrl.kernel, ref.kernel, pp, ctrl.params(model),
                         ref.params, x0, xc0, dt, n, sc.output.log_every, bounds, REF_SIZE)
    else:
        out = _run_python(ctrl, model, ref, pp, x0, xc0, dt, n, sc.output.log_every, bounds)
    status, message, fail_time = _describe(out.status, out.steps, dt, out.fail_index, out.fail_value,
                                           ctrl, out.U[-1])
    return SimulationResult(
        t=out.T, states=out.X, references=out.R, inputs=out.U, motor_forces=out.F,
        desired_attitude=out.A, controller_states=out.XC, status=status, message=message, dt=dt,
        controller=ctrl.name, scenario=sc, vehicle=vehicle,
        controller_state_names=tuple(ctrl.state_names), fail_time=fail_time)


def _check_outputs(ctrl, x0, xc0, r0, model) -> None:
    """One call before the run: a law returning the wrong shapes is an input error, not a crash."""
    try:
        out = ctrl.compute(0.0, x0.copy(), xc0.copy(), r0.copy(), model)
        u, dxc, aux = (np.asarray(v, dtype=float) for v in out)
    except (TypeError, ValueError) as err:
        raise InputError(f"controller {ctrl.name!r}: compute() must return (u, dxc[, aux]) arrays: {err}") from None
    for what, arr, shape in (("u", u, (4,)), ("dxc", dxc, (ctrl.state_size,)), ("aux", aux, (2,))):
        if arr.shape != shape:
            raise InputError(f"controller {ctrl.name!r}: {what} has shape {arr.shape}, expected {shape}")


def _run_python(ctrl, model, ref, pp, x0, xc0, dt, n, log_every, bounds):
    """The same loop, uncompiled, with the controller called through Python."""

    def ctrl_fn(t, x, xc, r, g, u, dxc, aux):
        uu, dd, aa = ctrl.compute(t, x, xc, r, model)
        u[:] = uu
        dxc[:] = dd
        aux[:] = aa

    return engine.run(quadrotor_rhs.py_func, ctrl_fn, ref.kernel.py_func, pp, np.zeros(0),
                      ref.params, x0, xc0, dt, n, log_every, bounds, REF_SIZE, compiled=False)


def _describe(code, k, dt, idx, value, ctrl, u_last):
    if code == engine.STATUS_COMPLETED:
        return Status.COMPLETED, f"completed {k} steps ({k * dt:.6g} s)", None
    t = k * dt
    if code == engine.STATUS_CONTROL_NON_FINITE:
        return (Status.CONTROL_NON_FINITE,
                f"controller returned a non-finite input at t = {t:.6g} s: u = {list(map(float, u_last))}", t)
    names = list(STATE_NAMES) + [f"controller.{s}" for s in ctrl.state_names]
    name = names[idx] if 0 <= idx < len(names) else f"state[{idx}]"
    what = "non-finite" if not np.isfinite(value) else "out of bounds"
    return Status.DIVERGED, f"diverged at t = {t:.6g} s: {name} went {what} ({value:.6g})", t
