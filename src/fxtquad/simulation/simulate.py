"""``simulate(scenario, controller)``: the one entry point, same in a notebook as on the CLI."""

from __future__ import annotations

import numpy as np

from ..control.base import Controller
from ..errors import InputError
from ..scenario.config import Scenario, load_scenario
from . import engine
from .flight import state_label, wire
from ..scenario.late import late_events
from .result import SimulationResult, Status

#: The controller a scenario flies when neither it nor the caller names one.
DEFAULT_CONTROLLER = "pid"


def resolve_controller(controller, gains=None, *, vehicle: str = "paper") -> Controller:
    """A controller from a registry name (with optional gains; ``"tuned"`` means ``vehicle``'s shipped set)
    or an existing object."""
    if isinstance(controller, Controller):
        if gains:
            raise InputError(f"controller {controller.name!r}: gains are given twice (object and table)")
        return controller
    from ..control import make_controller

    return make_controller(str(controller), gains or None, vehicle=vehicle)


def prepare(scenario, controller=None, model=None, python: bool | None = None):
    """What :func:`simulate` flies: ``(scenario, controller, flight, python)``, resolved and wired.

    Arguments and errors as :func:`simulate`'s; ``python`` in the result says whether the
    flight takes the uncompiled path.
    """
    from ..plant.vehicle import Vehicle

    sc = load_scenario(scenario).resolved()
    if controller is None:
        controller = sc.controller.name or DEFAULT_CONTROLLER
    # the scenario's gains belong to the controller it names (or to any, if it names none)
    own = not isinstance(controller, Controller) and sc.controller.name in (None, str(controller))
    # "tuned" in the gains table: the shipped set for this controller and the flight's vehicle, if tuned for it
    gains = sc.controller.gains if own else None
    if isinstance(gains, str):
        from ..control.tuned import check_fits, is_tuned_ref

        if is_tuned_ref(gains):
            check_fits(gains, str(controller), sc)
    ctrl = resolve_controller(controller, gains, vehicle=sc.vehicle.preset)
    ctrl = ctrl.with_period(sc.controller_every() * sc.scenario.dt)  # contract rule 6: the engine's dtc
    if model is not None and not isinstance(model, Vehicle):
        raise InputError(f"model: expected a fxtquad.plant.Vehicle, got {type(model).__name__}")
    use_python = bool(python)  # a Python law flies in the compiled loop too, called back (simulation/pycall.py)
    if not use_python:
        _warm_early(sc, ctrl)
    return sc, ctrl, wire(sc, ctrl, model, python=use_python), use_python


def _warm_early(sc, ctrl) -> None:
    """Compile, on every core at once, what wiring calls (the law, the reference) and the engine's loop.

    Wiring calls the controller and the reference at the first step (the first command, the
    reference's start), which would compile them one after the other before the flight's other
    kernels and the loop (the longest compilation) start compiling in parallel. Cheap when all
    are compiled or cached.
    """
    from .._jit import warm_missing
    from .engine import run_loop

    warm_missing((getattr(ctrl, "kernel", None), getattr(sc.build_reference(), "kernel", None), run_loop))


def simulate(scenario: str | Scenario, controller: str | Controller | None = None, *,
             model=None, python: bool | None = None, online_metrics: bool = False) -> SimulationResult:
    """Fly one scenario with one controller.

    Parameters
    ----------
    scenario : str, path or Scenario
        Shipped name (``"spiral"``), TOML path, or a :class:`Scenario`.
    controller : str or Controller, optional
        Registry name (``"pid"``, ...) or a controller object; default: the scenario's
        ``[controller] name``, else ``"pid"``. A name takes the scenario's
        ``[controller] gains`` when it is the controller the scenario names (or the
        scenario names none); another controller flies with its default gains.
    model : Vehicle, optional
        The controller's nominal vehicle model; default: the scenario's ``[model]``
        applied to the plant's vehicle (the plant's own when ``[model]`` is absent).
    python : bool, optional
        Force the pure-Python engine path (the loop and every block uncompiled). By default
        the loop is compiled whatever the controller: a controller written in Python is
        called back from it at each control step (:mod:`fxtquad.simulation.pycall`), at the
        cost of the law plus about a microsecond.
    online_metrics : bool
        Compute the result's ``metrics`` online, in the loop, as campaigns do
        (:mod:`fxtquad.metrics.online`: equal to the default ones to 1e-12 relative, and
        bit for bit what a campaign stores for this flight) instead of from the time series.

    Returns
    -------
    SimulationResult
        Ends with a status; a diverged run is a result, not an exception, and so is a
        controller written in Python that raises (or returns an output of the wrong shape)
        during the flight: status ``controller-error``, the exception's type and one-line
        message in ``message``, the flight up to that step in the series. Its
        ``scenario`` is fully resolved (initial state, controller, gains, rate), so
        flying it again repeats the flight bit for bit. Its ``warnings`` name the events the
        flight is too short to see (a fault, payload, gust or step that starts after the
        end; a delay as long as the flight), one line each.

    Raises
    ------
    InputError
        Unknown scenario or controller, bad gains, or an invalid scenario; a controller
        whose ``initial_state`` or first call (at t = 0, while wiring) raises or returns
        the wrong shapes.
    KeyboardInterrupt
        A Ctrl-C, also one that arrives while a Python law runs.
    """
    sc, ctrl, flight, use_python = prepare(scenario, controller, model, python)
    online = None
    if online_metrics:
        from ..metrics import disturbance_events
        from ..metrics.online import metric_params, new_accumulator

        online = (*metric_params(flight.vehicle, flight.actuator.signals, disturbance_events(sc)),
                  new_accumulator(1)[0])
    out = engine.run(flight, sc.n_steps, sc.output.log_every, compiled=not use_python, metrics=online)
    status, message, fail_time = describe(out, flight)
    names = flight.signal_names
    f1 = names.index("f1")  # every actuator logs the actual forces f1..f4
    forces = out.S[:, f1:f1 + 4]
    signals = {n: out.S[:, i] for i, n in enumerate(names) if not f1 <= i < f1 + 4}
    signals.update({n: fn(out.T) for n, fn in flight.plant.time_signals})
    res = SimulationResult(
        t=out.T, states=out.X, references=out.R, inputs=out.U, motor_forces=forces,
        desired_attitude=out.A[:, :2], controller_states=out.XC, status=status, message=message, dt=flight.dt,
        controller=ctrl.name, scenario=sc.with_controller(ctrl), vehicle=flight.vehicle,
        controller_state_names=tuple(ctrl.state_names), fail_time=fail_time, signals=signals,
        plant=sc.plant.model, plant_states=out.XP if not flight.plant.state_is_output else out.X,
        plant_state_names=tuple(flight.plant.state_names), plant_columns=tuple(flight.plant.columns),
        warnings=tuple(late_events(sc, flight.vehicle)))
    if online is not None:
        from ..metrics.online import finish, needs_exact

        mp, _, acc = online
        if not needs_exact(acc):  # else the metrics come from the series, as the batch path does
            res.__dict__["metrics"] = finish(acc, status == Status.COMPLETED, mp)  # fills the cached property
    return res


def describe(out, flight):
    """``(Status, message, fail_time)`` of a finished loop (``out`` as :func:`engine.run` returns;
    only its status, steps, fail index and value and its last logged ``U`` and ``X`` rows are read)."""
    k, dt = out.steps, flight.dt
    if out.status == engine.STATUS_COMPLETED:
        return Status.COMPLETED, f"completed {k} steps ({k * dt:.6g} s)", None
    t = k * dt
    if out.status == engine.STATUS_CONTROLLER_ERROR:
        return Status.CONTROLLER_ERROR, f"controller failed at t = {t:.6g} s: {out.error}", t
    if out.status == engine.STATUS_CONTROL_NON_FINITE:
        return (Status.CONTROL_NON_FINITE,
                f"controller returned a non-finite input at t = {t:.6g} s: u = {list(map(float, out.U[-1]))}", t)
    if out.status == engine.STATUS_OUTPUT_NON_FINITE:
        from ..plant.quadrotor import STATE_NAMES, THETA

        name = STATE_NAMES[out.fail_index] if 0 <= out.fail_index < len(STATE_NAMES) else "output"
        why = flight.plant.singular or "e.g. Euler rates at pitch = +-90 deg"
        pitch = float(np.degrees(out.X[-1, THETA])) if len(out.X) else float("nan")
        return (Status.OUTPUT_NON_FINITE,
                f"the plant's eq. 7 output is undefined at t = {t:.6g} s ({name} = {out.fail_value:.6g}, "
                f"pitch = {pitch:.4f} deg): {why}", t)
    name = state_label(flight, out.fail_index)
    what = "non-finite" if not np.isfinite(out.fail_value) else "out of bounds"
    when = "at the start (t = 0 s)" if k == 0 else f"at t = {t:.6g} s"
    return Status.DIVERGED, f"diverged {when}: {name} went {what} ({out.fail_value:.6g})", t
