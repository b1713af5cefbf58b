"""Fly a wired flight in segments: pause at a control step, look, act, resume.

A learning environment, or a controller written in Python, needs the flight to stop at
each of its decisions, show what the sensors measured, and go on with a command it
chose. :class:`Stepper` does that with the engine's own compiled loop
(:data:`~.engine.MODE_PAUSE`, :data:`~.engine.MODE_RESUME`): between two pauses every
step (reference, environment, sensor, the wired controller, actuator, RK4) runs compiled,
and a flight flown in segments is bit for bit the flight flown in one call (tested).

A pause is always at a control step (a multiple of the scenario's controller period), after
the environment and the sensor were advanced for that step and before the controller is
called. To command the vehicle from Python, wire the flight with
:class:`fxtquad.control.external.ExternalCommand`, whose kernel applies what
:meth:`Stepper.command` holds.
"""

from __future__ import annotations

import numpy as np
from . import engine
from .engine import MODE_LOG, MODE_PAUSE, MODE_RESUME, STATUS_PAUSED, LoopOutput, Y_SIZE


class Stepper:
    """A flight flown segment by segment.

    Parameters
    ----------
    flight : Flight
        A wired flight (:func:`fxtquad.simulation.flight.wire`); its arrays are not modified.
    n_steps : int
        Steps of the whole flight (``duration / dt``).
    log_every : int
        Log every this many steps (as :func:`fxtquad.simulation.engine.run`).
    log : bool
        Keep the time series (False: only the states, e.g. a learning environment).
    metrics : tuple, optional
        ``(mp, ev, acc)``: also fold the logged rows into the online metric accumulator.

    Attributes
    ----------
    k : int
        The current step (the step the flight is paused at, or the last step flown).
    status : int
        :data:`~.engine.STATUS_PAUSED` while the flight goes on, else its final status
        (:data:`~.engine.STATUS_CONTROLLER_ERROR` when a controller written in Python raised).
    error : str
        That controller's exception as one line ("" otherwise).
    """

    def __init__(self, flight, n_steps: int, log_every: int = 1, log: bool = True, metrics=None):
        f = flight
        self.flight = f
        self.n_steps = int(n_steps)
        self.log_every = int(log_every)
        self.every = int(f.flags[engine.F_CTRL_EVERY])
        self.x = f.x0.copy()
        self.xa = f.actuator.state.copy()
        self.xc = f.xc0.copy()
        self.se = f.environment.state.copy()
        self.ss = f.sensor.state.copy()
        self.sa = f.actuator.discrete.copy()  # the actuator's discrete state (a delay line)
        self.controller_params = f.controller_params.copy()
        self._layout = engine.workspace_layout(f.ref_size, int(f.flags[engine.F_MEAS]))
        self.ws = np.zeros(self._layout["size"])
        widths = engine.log_widths(f)
        self._logs = (engine.allocate_log(self.n_steps, self.log_every, widths) if log
                      else [np.zeros((0, w)) for w in widths])
        # the loop's arguments, with this flight's own copies of what a segment writes
        self._args = engine.loop_args(
            f, self.n_steps, self.log_every, self._logs, metrics, mode=MODE_LOG if log else 0, ws=self.ws,
            arrays=(f.plant.params, f.actuator.params, f.environment.params, f.sensor.params,
                    self.controller_params, f.reference.params, self.x, self.xa, self.xc, self.se, self.ss, self.sa,
                    f.u0, f.bounds, engine.event_schedule(f)))
        self._mode = self._args.mode
        # the kernels' addresses are looked up once, here (engine.kernel_addresses), and the lean
        # entry is called through its compiled entry point: no per-call type dispatch of its arguments
        self._kernels = f.kernels(True, loop=engine.run_loop_at)  # keeps the dispatchers alive
        self._fns = engine.kernel_addresses(self._kernels)
        self._loop = engine.run_loop_at.dispatcher.overloads[engine.run_loop_at.signature.args].entry_point
        self._started = False
        self.k = 0
        self.status = STATUS_PAUSED
        self.fail_index = -1
        self.fail_value = float("nan")
        self.rows = 0
        self.error = ""

    @property
    def done(self) -> bool:
        """Whether the flight has ended (completed or with a failure status)."""
        return self.status != STATUS_PAUSED

    @property
    def t(self) -> float:
        """Time of the current step [s]."""
        return self.k * self.flight.dt

    def _view(self, name):
        a, b = self._layout[name]
        return self.ws[a:b]

    @property
    def reference(self) -> np.ndarray:
        """The reference at the pause step, (18,) (:mod:`fxtquad.reference.base` layout)."""
        return self._view("r")

    @property
    def output(self) -> np.ndarray:
        """The eq. 7 state at the pause step, (12,): the truth (rad, m, rad/s, m/s)."""
        return self._view("y")[:Y_SIZE] if not self.flight.plant.state_is_output else self.x[:Y_SIZE]

    @property
    def measurement(self) -> np.ndarray:
        """What the controller sees at the pause step, (12,): the sensor's output, or the truth without sensors
        (followed by the plant's measurements for a controller that reads them, ``flags[F_MEAS]`` more)."""
        if self.flight.flags[engine.F_SENSOR]:
            return self._view("ym")
        return self._view("y") if self.flight.flags[engine.F_MEAS] else self.output

    @property
    def environment(self) -> np.ndarray:
        """The environment's output at the pause step, (9,): wind [m/s], force [N], torque [N m]."""
        return self._view("env")

    @property
    def command(self) -> np.ndarray:
        """The controller's parameter vector, written in place before :meth:`advance`; with
        :class:`~fxtquad.control.external.ExternalCommand`: ``[u (4), dxc, aux]``."""
        return self.controller_params

    def advance(self, k_pause: int | None) -> int:
        """Fly to step ``k_pause`` (a control step after the current one) and pause there; None: to the end.

        Returns
        -------
        int
            The status: :data:`~.engine.STATUS_PAUSED` when paused at ``k_pause``, else the
            flight's final status (it ended earlier, or ``k_pause`` is None or beyond the end).

        Raises
        ------
        ValueError
            ``k_pause`` is not a control step, or not after the current step.
        """
        if self.done:
            return self.status
        kp = -1 if k_pause is None else int(k_pause)
        if kp >= 0 and (kp % self.every or (self._started and kp <= self.k) or kp < self.k):
            raise ValueError(f"pause step {kp}: must be a multiple of the controller period ({self.every} steps) "
                             f"after the current step {self.k}")
        mode = self._mode | MODE_PAUSE | (MODE_RESUME if self._started else 0)
        status, k, fi, fv, rows = self._loop(self._fns, *self._args._replace(mode=mode, k0=self.k, k_pause=kp))
        self._started = True
        error = self.flight.callback.outcome() if self.flight.callback is not None else ""
        if error:  # a controller written in Python raised: the flight ends with that status
            self.error, status = error, engine.STATUS_CONTROLLER_ERROR
        self.status, self.k, self.fail_index, self.fail_value, self.rows = int(status), int(k), int(fi), float(fv), int(rows)
        return self.status

    def result(self) -> LoopOutput:
        """What :func:`fxtquad.simulation.engine.run` returns for the flight flown so far (logged rows)."""
        t, x, r, u, xc, a, s, xp = (arr[:self.rows] for arr in self._logs)
        status = self.status if self.done else engine.STATUS_COMPLETED
        return LoopOutput(status, self.k, self.fail_index, self.fail_value, t[:, 0], x, r, u, xc, a, s, xp, self.error)


__all__ = ["Stepper"]
