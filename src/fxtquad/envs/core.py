"""The engine side of the environments: a configuration resolved once, and N flights stacked for the batch engine.

:class:`Setup` turns an :class:`~.config.EnvConfig` into the scenario, controller block and
vehicle every episode shares, and builds episode ``(root, K)``: initial offsets from
``SeedSequence(root, spawn_key=(K, 0))`` and the scenario seed (every random block: turbulence,
noise) ``flight_seed(root, K)`` -- the rules of campaign flight K (:mod:`fxtquad.campaign.spec`),
so an episode is a campaign flight, replayable alone by ``simulate(setup.episode_scenario(root, K),
PolicyController(...))``.

:class:`Fleet` holds N flights as stacked rows and moves them in one compiled call of
:func:`fxtquad.simulation.batch.run_batch_at`: each flight flies the substeps of one control
period and pauses at the next control step (or starts a new episode and pauses at its step 0);
the actions are written into the command rows and the observations, rewards and terminations
read from the pause workspaces by compiled kernels (:func:`command_kernel`,
:func:`observe_kernel`). The Python side does a fixed number of array operations per call,
whatever N is, and nothing per substep. A flight's numbers never depend on its neighbours
(each row is flown by the same loop, alone), so an episode is the same in a vector of any size.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from .._jit import OPTIONS, kernel
from ..actuators.motors import lag_state, mix4
from ..actuators.registry import DEFAULT_ACTUATOR, actuator_block_of
from ..campaign.spec import flight_seed
from ..control._common import wrap
from ..control.external import ExternalCommand
from ..control.rate_loop import RL, RateLoop
from ..errors import InputError
from ..params import field_layout, numeric_fields, pack_fields, segments
from ..plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
from ..scenario.config import Scenario, load_scenario, parse_scenario
from ..simulation import engine
from ..simulation.engine import CONTROLLER_ADDRESS, controller_at, flight_arrays, log_widths
from ..plant.registry import plant_block
from ..simulation.batch import OUT_SIZE, run_batch_at
from ..simulation.flight import assemble, environment_and_sensor, environment_on
from .config import DEFAULT_CONTROL_RATE, TASKS, EnvConfig, Reward

#: The observation (float32), in this order (docs/gym.md): the measured state relative to the
#: reference, then the reference. Units: m, m/s, rad, rad/s, m/s^2.
OBS = segments("ObservationLayout", [
    ("position_error", 3),    # measured position - reference position, x y z [m]
    ("velocity_error", 3),    # measured velocity - reference velocity [m/s]
    ("attitude", 3),          # measured roll, pitch [rad], wrap(yaw - reference yaw) [rad]
    ("rates", 3),             # measured Euler-angle rates dphi, dtheta, dpsi [rad/s]
    ("ref_velocity", 3),      # [m/s]
    ("ref_acceleration", 3),  # [m/s^2]
    ("ref_position", 3),      # [m]
    ("ref_yaw", 1),           # [rad]
])
OBS_SIZE = OBS.size
#: Names of the observation entries, in order.
OBS_NAMES = tuple(f"{part}[{i}]" if n > 1 else part for part, n in (
    ("position_error", 3), ("velocity_error", 3), ("attitude", 3), ("rates", 3), ("ref_velocity", 3),
    ("ref_acceleration", 3), ("ref_position", 3), ("ref_yaw", 1)) for i in range(n))

#: The environment's parameter vector read by the compiled kernels.
EP = segments("EnvLayout", [("motors", 1), ("f_lo", 1), ("f_hi", 1), ("arm", 1), ("command_at", 1), ("max_rates", 3),
                            ("a_hover", 4), ("reward", len(numeric_fields(Reward))), ("max_distance", 1),
                            ("cos_max_tilt", 1)])
RW = field_layout(Reward, EP.reward)

#: What a row does in a call (:func:`observe_kernel`): nothing, start an episode, fly a control period.
SKIP, RESET, STEP = 0, 1, 2

_f2 = types.float64[:, ::1]
_f1 = types.float64[::1]
_i1 = types.int64[::1]
_b1 = types.boolean[::1]


def _command(what, raw, act, pc, ep):
    """Rows about to fly (``what == STEP``): clip ``raw`` into ``act`` and write the command into ``pc``.

    ``motors``: a_i in [-1, 1] -> force f_lo + (a_i + 1)/2 (f_hi - f_lo) [N] of motor i, mixed by eq. 5
    with the model's arm into ``pc[0:4]`` (an :class:`~fxtquad.control.external.ExternalCommand`).
    ``thrust-rates``: a_0 -> collective thrust 4 (f_lo + (a_0 + 1)/2 (f_hi - f_lo)) [N], a_1..3 ->
    body rates a_i max_rates_i [rad/s], into the rate loop's set-point ``pc[command_at:]``.
    """
    lo = ep[EP.f_lo]
    span = ep[EP.f_hi] - lo
    at = int(ep[EP.command_at])
    for b in range(what.shape[0]):
        if what[b] != STEP:
            continue
        for i in range(4):
            a = raw[b, i]
            if a < -1.0:
                a = -1.0
            elif a > 1.0:
                a = 1.0
            act[b, i] = a  # nan stays nan: the engine ends the flight with a non-finite command
        if ep[EP.motors] != 0.0:
            f1 = lo + (act[b, 0] + 1.0) * 0.5 * span
            f2 = lo + (act[b, 1] + 1.0) * 0.5 * span
            f3 = lo + (act[b, 2] + 1.0) * 0.5 * span
            f4 = lo + (act[b, 3] + 1.0) * 0.5 * span
            pc[b, at], pc[b, at + 1], pc[b, at + 2], pc[b, at + 3] = mix4(f1, f2, f3, f4, ep[EP.arm])
        else:
            pc[b, at] = 4.0 * (lo + (act[b, 0] + 1.0) * 0.5 * span)
            for i in range(3):
                pc[b, at + 1 + i] = act[b, 1 + i] * ep[EP.max_rates + i]


command_kernel = kernel(_command, types.void(_i1, _f2, _f2, _f2, _f1), **OPTIONS)


def _observe(what, truth, t_at, meas, m_at, ws, r_at, out, n_steps, act, ep, obs, rew, term, trunc):
    """Observation, reward, terminated and truncated of each active row after a call (docs/gym.md).

    ``truth[b, t_at:t_at + 12]`` is the true eq. 7 state at the pause, ``meas[b, m_at:m_at + 12]`` what
    the sensors deliver, ``ws[b, r_at:r_at + 18]`` the reference, ``out[b]`` the loop's outcome
    (status, step). A row whose flight ended in the engine (diverged, non-finite) keeps its last
    observation and gets ``-crash_penalty``. ``RESET`` rows get their first observation, reward 0.
    """
    for b in range(what.shape[0]):
        w = what[b]
        if w == SKIP:
            continue
        status = out[b, 0]
        if w == STEP:
            rew[b] = 0.0
            term[b] = False
            trunc[b] = False
            if status != engine.STATUS_PAUSED:
                rew[b] = -ep[RW.crash_penalty]
                term[b] = True
                continue
        y = truth[b]
        m = meas[b]
        o = obs[b]
        ro = r_at
        for i in range(3):
            o[OBS.position_error + i] = m[m_at + (X, Y, Z)[i]] - ws[b, ro + i]
            o[OBS.velocity_error + i] = m[m_at + (DX, DY, DZ)[i]] - ws[b, ro + 3 + i]
            o[OBS.rates + i] = m[m_at + (DPHI, DTHETA, DPSI)[i]]
            o[OBS.ref_velocity + i] = ws[b, ro + 3 + i]
            o[OBS.ref_acceleration + i] = ws[b, ro + 6 + i]
            o[OBS.ref_position + i] = ws[b, ro + i]
        o[OBS.attitude] = m[m_at + PHI]
        o[OBS.attitude + 1] = m[m_at + THETA]
        o[OBS.attitude + 2] = wrap(m[m_at + PSI] - ws[b, ro + 15])
        o[OBS.ref_yaw] = ws[b, ro + 15]
        if w != STEP:
            rew[b] = 0.0
            term[b] = False
            trunc[b] = False
            continue
        ex = y[t_at + X] - ws[b, ro]
        ey = y[t_at + Y] - ws[b, ro + 1]
        ez = y[t_at + Z] - ws[b, ro + 2]
        dist = math.sqrt(ex * ex + ey * ey + ez * ez)
        vx = y[t_at + DX] - ws[b, ro + 3]
        vy = y[t_at + DY] - ws[b, ro + 4]
        vz = y[t_at + DZ] - ws[b, ro + 5]
        wx = y[t_at + DPHI]
        wy = y[t_at + DTHETA]
        wz = y[t_at + DPSI]
        da = 0.0
        for i in range(4):
            d = act[b, i] - ep[EP.a_hover + i]
            da += d * d
        cost = (ep[RW.position] * dist + ep[RW.velocity] * math.sqrt(vx * vx + vy * vy + vz * vz)
                + ep[RW.yaw] * abs(wrap(y[t_at + PSI] - ws[b, ro + 15]))
                + ep[RW.rates] * math.sqrt(wx * wx + wy * wy + wz * wz) + ep[RW.action] * da)
        r = math.exp(-cost)
        cos_tilt = math.cos(y[t_at + PHI]) * math.cos(y[t_at + THETA])
        if not (dist <= ep[EP.max_distance] and cos_tilt >= ep[EP.cos_max_tilt]):  # nan terminates too
            term[b] = True
            r -= ep[RW.crash_penalty]
        elif out[b, 1] >= n_steps:
            trunc[b] = True
        rew[b] = r


observe_kernel = kernel(_observe, types.void(_i1, _f2, types.int64, _f2, types.int64, _f2, types.int64, _f2,
                                             types.int64, _f2, _f1, types.float32[:, ::1], _f1, _b1, _b1), **OPTIONS)


def _half_widths(spread) -> np.ndarray:
    """(12,) half-widths in eq. 7 order from an :class:`~.config.InitialSpread`."""
    w = np.zeros(12)
    for idx, vals in (((X, Y, Z), spread.position), ((DX, DY, DZ), spread.velocity),
                      ((PHI, THETA, PSI), spread.attitude), ((DPHI, DTHETA, DPSI), spread.rates)):
        w[list(idx)] = vals
    return w


def _base_scenario(config: EnvConfig) -> Scenario:
    if config.task not in TASKS:
        raise InputError(f"task: unknown task {config.task!r}; choose one of {', '.join(TASKS)}")
    src = config.scenario if config.scenario is not None else TASKS[config.task].tables
    sc = parse_scenario(src) if isinstance(src, dict) else load_scenario(src)
    return sc.with_changes(**config.changes) if config.changes else sc


class Setup:
    """An :class:`~.config.EnvConfig` resolved once (module docstring).

    Attributes
    ----------
    config : EnvConfig
    scenario : Scenario
        The episodes' scenario before their initial offsets and seeds: duration = episode
        length, initial state = its ``[initial]`` table (default: the reference's start at rest),
        ``[controller] rate`` = the
        rate the controller block runs at (the policy's for ``motors``, every step for
        ``thrust-rates``: the rate loop).
    controller : Controller
        :class:`~fxtquad.control.external.ExternalCommand` (``motors``) or
        :class:`~fxtquad.control.rate_loop.RateLoop` (``thrust-rates``).
    vehicle, model : Vehicle
        The flown vehicle and the controller's nominal model (which the actions are normalised to).
    every : int
        Engine steps per control period (policy decision).
    n_steps : int
        Engine steps per episode.
    params : ndarray
        The kernels' parameter vector (:data:`EP`).
    """

    def __init__(self, config: EnvConfig):
        self.config = config
        task = TASKS.get(config.task)
        sc = _base_scenario(config)
        dt = sc.scenario.dt
        rate = config.control_rate or sc.controller.rate or DEFAULT_CONTROL_RATE
        length = config.episode_length or task.episode_length
        motors = config.action == "motors"
        table = {"name": None, "gains": {}, "rate": rate}
        try:
            self.every = sc.with_changes(controller=table).controller_every()
        except ValueError as err:
            raise InputError(f"control_rate: {err}") from None
        n = length / dt
        if abs(n - round(n)) > 1e-6 or round(n) % self.every:
            raise InputError(f"episode_length: {length} s is not a whole number of control periods "
                             f"({self.every * dt:g} s)")
        self.n_steps = int(round(n))
        if not motors:
            table["rate"] = None  # the rate loop runs at every engine step
        self.scenario = sc.with_changes(scenario={"duration": length}, controller=table).resolved()
        self.vehicle = self.scenario.build_vehicle()
        self.model = self.scenario.build_model(self.vehicle)
        self.reference = self.scenario.build_reference()
        self.controller = (ExternalCommand() if motors else RateLoop(config.rate_loop, period=dt, hold=self.every)
                           ).with_period(self.scenario.controller_every() * dt)  # as wire() prepares a law
        self.y_start = self.scenario.initial_state()
        self.half_widths = _half_widths(config.initial or task.initial)
        self.params = self.params_for(self.model)
        self.template, _ = self.episode(0, 0)
        self._r0 = self.reference.evaluate(0.0)
        self._random = environment_on(self.scenario) or self.scenario.sensors is not None

    def params_for(self, model) -> np.ndarray:
        """The kernels' parameter vector (:data:`EP`) for a nominal model (``self.params``: the scenario's)."""
        c, m = self.config, model
        motors = c.action == "motors"
        p = np.zeros(EP.size)
        lo, hi = m.force_floor, m.force_limit
        p[EP.motors] = 1.0 if motors else 0.0
        p[EP.f_lo], p[EP.f_hi], p[EP.arm] = lo, hi, m.l
        p[EP.command_at] = 0 if motors else RL.setpoint
        p[EP.max_rates:EP.max_rates + 3] = c.max_rates
        a_h = 2.0 * (m.m * m.g / 4.0 - lo) / (hi - lo) - 1.0  # the action of each motor (or thrust) at hover
        p[EP.a_hover:EP.a_hover + 4] = [a_h] * 4 if motors else [a_h, 0.0, 0.0, 0.0]
        p[EP.reward:EP.reward + len(RW)] = pack_fields(c.reward)
        p[EP.max_distance] = c.termination.max_distance
        p[EP.cos_max_tilt] = math.cos(c.termination.max_tilt)
        return p

    @property
    def hover_action(self) -> np.ndarray:
        """(4,) the action that holds the nominal model's weight (motors: each at ``m g / 4``)."""
        return self.params[EP.a_hover:EP.a_hover + 4].astype(np.float32)

    def initial_state(self, root: int, k: int) -> np.ndarray:
        """(12,) the initial eq. 7 state of episode ``(root, K)``: the scenario's plus uniform offsets.

        The offsets are 12 draws ``uniform(-1, 1)``, in eq. 7 order, from
        ``SeedSequence(root, spawn_key=(K, 0))``, times the half-widths.
        """
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(root, spawn_key=(k, 0))))
        return self.y_start + (-1.0 + 2.0 * rng.random(12)) * self.half_widths  # = rng.uniform(-1, 1, 12), bit for bit

    def episode(self, root: int, k: int):
        """The :class:`~fxtquad.simulation.flight.Flight` of episode ``(root, K)`` and its initial eq. 7 state."""
        y0 = self.initial_state(root, k)
        f = assemble(self.scenario, self.controller, self.vehicle, self.model, self.reference, y0,
                     flight_seed(root, k))
        return f, y0

    def start(self, root: int, k: int, rows, b: int) -> np.ndarray:
        """Write episode ``(root, K)`` into row ``b`` of the stacked arrays ``rows`` (:func:`~fxtquad.simulation.engine.flight_arrays` order).

        Only what an episode changes is computed again: the plant state, the controller's state and
        command, and the environment and sensor blocks when the scenario has them (they draw their
        random numbers from the episode's seed); the rows are then those of
        ``assemble(..., initial_state(root, K), flight_seed(root, K))`` (tested), except the
        motor-lag state, the first command and the actuator's discrete state (an input delay
        line), which the first command sets (:meth:`Fleet.run`).
        Returns the initial eq. 7 state (12,).
        """
        PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED = rows
        sc, f = self.scenario, self.template
        y0 = self.initial_state(root, k)
        X0[b] = y0 if f.plant.state_is_output else plant_block(
            sc.plant.model, self.vehicle, y0, sc.aero.drag, environment_on(sc), sc.scenario.dt,
            payload=sc.build_payload(self.vehicle)).state
        XC0[b] = self.controller.initial_state(y0, self._r0, self.model)
        PC[b] = f.controller_params
        if self._random:
            environment, sensor = environment_and_sensor(sc, y0, flight_seed(root, k))
            PE[b], SE0[b], PS[b], SS0[b] = environment.params, environment.state, sensor.params, sensor.state
        return y0

    def episode_scenario(self, root: int, k: int) -> Scenario:
        """The scenario of episode ``(root, K)``: fly it with a :class:`~.policy.PolicyController` to replay it."""
        y = self.initial_state(root, k)
        initial = {"position": [float(y[i]) for i in (X, Y, Z)], "velocity": [float(y[i]) for i in (DX, DY, DZ)],
                   "attitude": [float(y[i]) for i in (PHI, THETA, PSI)],
                   "rates": [float(y[i]) for i in (DPHI, DTHETA, DPSI)]}
        return self.scenario.with_changes(initial=initial, scenario={"seed": flight_seed(root, k)})


def _run(fns, what, raw, act, command, ep, every, n_steps, k,
         PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED, flags, dt,
         T, X, R, U, XC, A, S, XP, none, OUT, MODES, K0, KP, WS,
         truth_in_ws, t_at, meas_in_ws, m_at, r_at, obs, rew, term, trunc):
    """One call of a :class:`Fleet`: commands, one batch call, then observations (:meth:`Fleet.run`)."""
    if command:
        command_kernel(what, raw, act, PC, ep)
    for b in range(what.shape[0]):
        K0[b] = k[b]
        if what[b] == STEP:
            MODES[b] = engine.MODE_PAUSE | engine.MODE_RESUME
            KP[b] = k[b] + every
        elif what[b] == RESET:
            MODES[b] = engine.MODE_PAUSE
            KP[b] = 0
        else:
            MODES[b] = -1
    run_batch_at(fns, PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED, flags, dt, n_steps, n_steps,
                 T, X, R, U, XC, A, S, XP, none, none, none, OUT, MODES, K0, KP, WS)
    for b in range(what.shape[0]):
        if what[b] != SKIP:
            k[b] = int(OUT[b, 1])
    truth = WS if truth_in_ws else X0
    meas = WS if meas_in_ws else truth
    observe_kernel(what, truth, t_at, meas, m_at, WS, r_at, OUT, n_steps, act, ep, obs, rew, term, trunc)
    for b in range(what.shape[0]):
        what[b] = SKIP


_i8 = types.int64
run_kernel = kernel(_run, types.void(
    _i1, _i1, _f2, _f2, types.boolean, _f1, _i8, _i8, _i1,
    _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, types.float64[:, :, ::1], _i1,
    types.float64,
    _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _f2, _i1, _i1, _i1, _f2,
    types.boolean, _i8, types.boolean, _i8, _i8, types.float32[:, ::1], _f1, _b1, _b1), **OPTIONS)


def _first(rows, fns, Y0, XC0, WS, r_at, PC, n_aux, U):
    """``U[j]``: the controller block's command at t = 0 on row ``rows[j]``'s true initial state (:meth:`Fleet.run`)."""
    ctrl = controller_at(fns[CONTROLLER_ADDRESS], fns[CONTROLLER_ADDRESS + 1])
    dxc = np.zeros(XC0.shape[1])
    aux = np.zeros(n_aux)
    for j in range(rows.shape[0]):
        b = rows[j]
        ctrl(0.0, Y0[b].copy(), XC0[b].copy(), WS[b, r_at:r_at + 18].copy(), PC[b].copy(), U[j], dxc, aux)


first_kernel = kernel(_first, types.void(_i1, _i1, _f2, _f2, _f2, _i8, _f2, _i8, _f2), **OPTIONS)


def _entry(k):
    """The compiled entry point of a kernel (no per-call type dispatch of its arguments)."""
    return k.dispatcher.overloads[k.signature.args].entry_point


class Fleet:
    """N flights of one :class:`Setup`, stacked (module docstring).

    Attributes
    ----------
    obs : (N, OBS_SIZE) float32 ndarray
    reward : (N,) ndarray
    terminated, truncated : (N,) bool ndarrays
        Of the last call, for the rows it moved.
    k : (N,) int64 ndarray
        Each flight's current engine step.
    """

    def __init__(self, setup: Setup, n: int):
        self.setup = setup
        self.n = int(n)
        f = setup.template  # shapes: every episode's arrays have the same
        self._kernels = f.kernels(True, loop=run_kernel)  # keeps the dispatchers alive
        self._fns = engine.kernel_addresses(self._kernels)
        self._run = _entry(run_kernel)
        self._command = _entry(command_kernel)
        self._first = _entry(first_kernel)
        self._rows = [np.repeat(np.asarray(a, dtype=float)[None], self.n, axis=0) for a in flight_arrays(f)]
        (self.PP, self.PA, self.PE, self.PS, self.PC, self.PR, self.X0, self.XA0, self.XC0, self.SE0, self.SS0,
         self.SA0, self.U0, self.BOUNDS, self.SCHED) = self._rows
        widths = log_widths(f)
        lay = engine.workspace_layout(f.ref_size, int(f.flags[engine.F_MEAS]))
        self.k = np.zeros(self.n, dtype=np.int64)
        self.Y0 = np.zeros((self.n, 12))
        self.what = np.zeros(self.n, dtype=np.int64)
        self.obs = np.zeros((self.n, OBS_SIZE), dtype=np.float32)
        self.reward = np.zeros(self.n)
        self.terminated = np.zeros(self.n, dtype=bool)
        self.truncated = np.zeros(self.n, dtype=bool)
        self.action = np.zeros((self.n, 4))
        self.raw = np.zeros((self.n, 4))
        self.WS = np.zeros((self.n, lay["size"]))
        self.OUT = np.zeros((self.n, OUT_SIZE))
        # where the kernels read the truth and the measurement: the plant state itself, or the pause workspace
        truth_in_ws = not f.plant.state_is_output
        t_at = lay["y"][0] if truth_in_ws else 0
        meas_in_ws = bool(f.flags[engine.F_SENSOR]) or truth_in_ws
        m_at = lay["ym"][0] if f.flags[engine.F_SENSOR] else t_at
        self._truth = self.WS if truth_in_ws else self.X0
        self._t_at = t_at
        self._r_at = lay["r"][0]
        self._args = (
            self._fns, self.what, self.raw, self.action, True, setup.params, setup.every, setup.n_steps, self.k,
            *self._rows, f.flags, f.dt, *[np.zeros((1, w)) for w in widths], np.zeros((self.n, 0)), self.OUT,
            np.zeros(self.n, dtype=np.int64), np.zeros(self.n, dtype=np.int64), np.zeros(self.n, dtype=np.int64),
            self.WS, truth_in_ws, t_at, meas_in_ws, m_at, self._r_at, self.obs, self.reward, self.terminated,
            self.truncated)
        # the actuator's states (a lag, a delay line) start from the first command
        act = setup.vehicle.actuators
        self._plain_lag = (act.delay == 0.0 and setup.scenario.faults is None
                           and setup.scenario.actuators.model in (None, DEFAULT_ACTUATOR))
        self._lagged = self.XA0.shape[1] > 0 or not self._plain_lag
        self._fresh = np.zeros(self.n, dtype=bool)  # started, first command not given yet

    def start(self, rows, episodes) -> None:
        """Set rows up for new episodes ``(root, K)`` (flown, to their step 0, by the next :meth:`run`)."""
        for b, (root, k) in zip(rows, episodes):
            self.Y0[b] = self.setup.start(root, k, self._rows, b)
            self.k[b] = 0
            self.what[b] = RESET
            self._fresh[b] = True

    def act(self, rows, actions) -> None:
        """Give rows their actions (N_rows, 4) for the next :meth:`run` (one control period each)."""
        self.raw[rows] = actions
        self.what[rows] = STEP

    def run(self) -> None:
        """One compiled call: every row marked by :meth:`start` or :meth:`act` moves; then the kernels read them."""
        args = self._args
        if self._lagged and self._fresh.any():
            first = self._fresh & (self.what == STEP)
            if first.any():
                self._command(*args[1:4], self.PC, self.setup.params)
                self._first_commands(np.flatnonzero(first))
                args = args[:4] + (False,) + args[5:]
        self._run(*args)

    def _first_commands(self, rows) -> None:
        """Lagged motors start at the forces of the episode's first command, clipped (as in ``wire()``).

        The first command is the controller block's output at t = 0 on the true initial state.
        """
        s = self.setup
        u = np.zeros((rows.size, 4))
        self._first(rows, self._fns, self.Y0, self.XC0, self.WS, self._r_at, self.PC, s.controller.aux_size, u)
        act = s.vehicle.actuators
        if self._plain_lag:  # the rule of actuator_block, for every row at once
            self.XA0[rows] = lag_state(act, s.vehicle.l, u)
        else:
            for j, b in enumerate(rows):
                block = actuator_block_of(s.scenario.actuators.model, act, s.vehicle.l, u[j], s.scenario.scenario.dt,
                                          s.scenario.faults)
                self.PA[b], self.XA0[b], self.SA0[b] = block.params, block.state, block.discrete
        self.U0[rows] = u
        self._fresh[rows] = False


__all__ = ["EP", "OBS", "OBS_NAMES", "OBS_SIZE", "Fleet", "Setup", "command_kernel", "first_kernel", "observe_kernel",
           "run_kernel"]
