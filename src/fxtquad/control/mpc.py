"""``mpc``: linear model predictive control on the motor forces, a sparse QP solved by OSQP.

The model is eq. 6 linearised about hover (erratum E1 corrected, the moment gain of the
controller's model), written in the frame turned by the measured yaw ``psi_m`` so that it does
not depend on yaw (``x', y'`` are the world's ``x, y`` turned by ``-psi_m``); its inputs are the
four motor-force commands, its states (``n_x = 12``, or 16 with a motor lag ``tau > 0``)::

    p' = v,  v_x' = g theta,  v_y' = -g phi,  v_z' = sum(f) / m
    (phi, theta, psi)' = omega,  omega' = k l (f4 - f2, f3 - f1, f4 + f2 - f1 - f3) / (Jx, Jy, Jz)
    f' = (F - f) / tau        (f: the motor forces; f = F without a lag)

(``k`` the moment gain, ``l`` the arm; deviations from hover ``F_h = m g / 4``). It is
discretised exactly (zero-order hold, ``expm``) at the MPC sample time ``Ts``. Every ``Ts`` the
law solves, over ``N`` steps::

    min  sum_k (dx_k' Q dx_k + du_k' R du_k) + dx_N' P dx_N
    s.t. dx_0 = x(t) - x_r(0),   dx_{k+1} = A dx_k + B du_k + d_k
         force_floor <= F_r,k + du_k <= force_limit              (every motor, every step)

in deviations ``dx = x - x_r``, ``du = F - F_r`` from a reference trajectory ``x_r, F_r`` that the
flat outputs give (the reference's position, its derivatives up to snap and the yaw, Taylor-
extended over the horizon: ``theta_r = a_x'/g``, ``phi_r = -a_y'/g``, their rates from the jerk,
``F_r`` from eq. 5 inverted for the thrust ``m (g + a_z)`` and the moments of the snap);
``d_k = A x_r,k + B F_r,k - x_r,k+1`` is what the model says the reference misses. ``P`` is the
discrete Riccati solution (the unconstrained infinite tail). The cost is constant, so the QP's
matrices (and OSQP's factorisation) are set up once per vehicle; each solve only changes the
vectors ``l = u`` (the initial deviation and ``d_k``) and the force bounds.

The first force of the plan is applied and held until the next solve (zero-order hold, what the
model assumes; no inner loop). The motor bounds are the nominal model's (``force_floor``,
``force_limit``: the motors' own, else ``0 .. 2 m g / 4``), hard constraints of the QP; OSQP meets
them to its tolerance, so the applied forces are projected on the box (a change of at most that
tolerance, never a clip of a law that ignores its bounds).

Declared state (contract rule 2): the plan ``F_0 .. F_{N-1}`` [N] of the last solve (``F_0`` is
the held command; the next solve warm-starts from the plan shifted by one step, its states
rolled out through the model) and the controller's estimate of the four motor forces (its model
of the lag, driven by its own commands). OSQP's own iterate is overwritten by that warm start at
every solve (duals zero, a fixed ``rho``), so a solve is a function of its inputs only: the same
flight gives the same numbers bit for bit, paused or not, alone or in a batch. A solve that
ends neither solved nor at its iteration limit (a non-finite input) commands NaN: the flight
ends with the status ``control-non-finite``, never an exception.

References: OSQP, Stellato, Banjac, Goulart, Bemporad & Boyd, "OSQP: an operator splitting
solver for quadratic programs", Math. Prog. Comp. 12 (2020); the sparse MPC form is OSQP's
documented example (osqp.org, "Model predictive control").
"""

from __future__ import annotations

import math

import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..actuators.motors import mix4, motor_forces4
from ..errors import InputError
from ..layout import REF
from ..plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
from ..reference.base import YAW, YAW_ACC, YAW_RATE
from .base import PythonController

#: Index of each quantity in the linear model's state (module docstring): the world-frame
#: position and velocity turned by ``-psi_m``, roll, pitch, yaw relative to ``psi_m``, the three
#: Euler rates, then (with a lag) the four motor forces.
LIN_POS, LIN_VEL, LIN_ANG, LIN_RATE, LIN_FORCE = 0, 3, 6, 9, 12
#: Taylor order of the reference preview (snap is the reference's last derivative).
PREVIEW_ORDER = 4
#: Projection slack on "is this a solve time" [share of Ts]: t / Ts within this of an integer.
SOLVE_SLACK = 1e-6
_F = dict(gt=0, allow_inf_nan=False)
#: OSQP's infinity (a bound at or beyond it is none).
OSQP_INFTY = 1e30


def _tun(low, high, log=True, limit=False):
    from ..params import tunable

    return tunable(low, high, log=log, limit=limit)


class MPCGains(BaseModel):
    """Gains of ``mpc`` (defaults defined here only); weights on the errors in SI units.

    Parameters
    ----------
    horizon : int
        Prediction steps N.
    sample_time : float
        MPC sample time Ts [s] (a solve every Ts; rounded to a whole number of controller periods).
    q_xy, q_z : float
        Horizontal and vertical position weights [1/m^2].
    q_vel : float
        Velocity weight [s^2/m^2].
    q_att : float
        Roll and pitch weight [1/rad^2].
    q_yaw : float
        Yaw weight [1/rad^2].
    q_rate : float
        Euler-rate weight [s^2/rad^2].
    r_force : float
        Weight on each motor force's deviation from the reference, relative to hover [1]
        (``R = r_force / F_h^2``).
    tilt_max : float
        Bound on the predicted roll and pitch [rad] (soft: a slack with weight ``q_tilt_slack``
        [1/rad^2], so that the QP is feasible from every state); keeps the plan where the
        linearisation holds.
    max_iter : int
        OSQP iterations per solve (the last iterate is used when it does not converge).
    tolerance : float
        OSQP's absolute and relative tolerance [1].
    rho : float
        OSQP's ADMM step size (fixed: no adaptation, so a solve has no memory) [1].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    horizon: int = Field(20, ge=2, le=200, json_schema_extra=_tun(5, 60))
    sample_time: float = Field(0.04, gt=0, le=1.0, allow_inf_nan=False, json_schema_extra=_tun(0.005, 0.1))  # s
    q_xy: float = Field(5.0, **_F, json_schema_extra=_tun(0.1, 1e3))  # 1/m^2
    q_z: float = Field(10.0, **_F, json_schema_extra=_tun(0.1, 1e3))  # 1/m^2
    q_vel: float = Field(2.0, **_F, json_schema_extra=_tun(0.01, 100.0))  # s^2/m^2
    q_att: float = Field(20.0, **_F, json_schema_extra=_tun(0.01, 100.0))  # 1/rad^2
    q_yaw: float = Field(10.0, **_F, json_schema_extra=_tun(0.01, 1e3))  # 1/rad^2
    q_rate: float = Field(2.0, **_F, json_schema_extra=_tun(1e-3, 10.0))  # s^2/rad^2
    r_force: float = Field(0.5, **_F, json_schema_extra=_tun(1e-3, 100.0))  # 1
    tilt_max: float = Field(0.25, gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra={"tune": {"low": 0.17, "high": 1.2, "log": False, "limit": True}})  # rad
    q_tilt_slack: float = Field(1e4, **_F, json_schema_extra=_tun(1e2, 1e6))  # 1/rad^2
    # the solver's own numbers: declared ranges, searched only when an objective names them (as limits are)
    max_iter: int = Field(200, ge=1, le=100_000, json_schema_extra=_tun(20, 2000, limit=True))
    tolerance: float = Field(1e-3, gt=0, le=1.0, allow_inf_nan=False,
                             json_schema_extra=_tun(1e-5, 1e-1, limit=True))
    rho: float = Field(10.0, gt=0, le=1e6, allow_inf_nan=False, json_schema_extra=_tun(1e-3, 10.0, limit=True))


def bounds_of(vehicle) -> tuple[float, float]:
    """The motor-force box ``(force_floor, force_limit)`` [N] of the controller's nominal model."""
    lo, hi = float(vehicle.force_floor), float(vehicle.force_limit)
    if not lo < hi:
        raise InputError(f"controller: the motor-force box [{lo:g}, {hi:g}] N is empty")
    return lo, hi


def hover_force(vehicle) -> float:
    """Per-motor hover force [N], by the arithmetic of eq. 5 inverted (so that hover is exact)."""
    return motor_forces4(vehicle.m * vehicle.g, 0.0, 0.0, 0.0, vehicle.l)[0]


def mixer_matrix(l: float) -> np.ndarray:
    """(4, 4) eq. 5: ``(u1, u2, u3, u4) = M @ (F1, F2, F3, F4)`` [N, N m]."""
    return np.array([[1.0, 1.0, 1.0, 1.0], [0.0, -l, 0.0, l], [-l, 0.0, l, 0.0], [-l, l, -l, l]])


def command(forces, vehicle) -> np.ndarray:
    """The eq. 5 inputs (4,) of four motor forces [N]: hover's ``(m g, 0, 0, 0)`` plus the mix of the
    deviations from the hover force (equal to eq. 5 of the forces; exact at hover)."""
    fh = hover_force(vehicle)
    u = np.empty(4)
    _command(np.asarray(forces, float), fh, vehicle.m * vehicle.g, vehicle.l, u)
    return u


@numba.njit(cache=True, error_model="numpy")
def _command(f, fh, mg, l, u):
    """:func:`command` into ``u`` (4,) (``fh`` the hover force [N], ``mg`` the weight [N], ``l`` the arm [m])."""
    u1, u2, u3, u4 = mix4(f[0] - fh, f[1] - fh, f[2] - fh, f[3] - fh, l)
    u[0], u[1], u[2], u[3] = mg + u1, u2, u3, u4


def solve_due(t: float, period: float, sample_time: float) -> bool:
    """Whether a multiple of ``sample_time`` [s] lies in ``(t - period, t]`` (a solve at t = 0 first)."""
    k_now = math.floor(t / sample_time + SOLVE_SLACK)
    k_before = math.floor((t - period) / sample_time + SOLVE_SLACK)
    return k_now > k_before


def snap_sample_time(sample_time: float, period: float) -> float:
    """``sample_time`` [s] rounded to a whole number (>= 1) of controller periods ``period`` [s]."""
    return period * max(1, round(sample_time / period))


def preview(r, taus) -> dict:
    """The reference over the horizon: its Taylor extension from the flat outputs at t.

    Parameters
    ----------
    r : (18,) ndarray
        The reference at t (position, velocity, acceleration, jerk, snap, yaw and its rates).
    taus : (n,) ndarray
        Times ahead [s].

    Returns
    -------
    dict
        ``pos, vel, acc, jerk, snap`` (n, 3) [m, m/s, m/s^2, m/s^3, m/s^4] and ``yaw, yaw_rate,
        yaw_acc`` (n,) [rad, rad/s, rad/s^2] at ``t + taus``.
    """
    d, yaw = _preview(np.asarray(r, float), np.asarray(taus, float))
    out = {name: d[i] for i, name in enumerate(("pos", "vel", "acc", "jerk", "snap"))}
    out["yaw"], out["yaw_rate"], out["yaw_acc"] = yaw[0], yaw[1], yaw[2]
    return out


@numba.njit(cache=True, error_model="numpy")
def _preview(r, taus):
    """:func:`preview` as arrays: ``(5, n, 3)`` position .. snap and ``(3, n)`` yaw, its rate and acceleration."""
    n = taus.shape[0]
    d = np.zeros((5, n, 3))
    yaw = np.empty((3, n))
    for i in range(n):
        tau = taus[i]
        for start in range(PREVIEW_ORDER + 1):
            fact = 1.0
            for j in range(PREVIEW_ORDER + 1 - start):
                if j:
                    fact *= j
                c = tau ** j / fact
                for a in range(3):
                    d[start, i, a] += r[REF.x + 3 * (start + j) + a] * c
        yaw[0, i] = r[YAW] + r[YAW_RATE] * tau + 0.5 * r[YAW_ACC] * tau * tau
        yaw[1, i] = r[YAW_RATE] + r[YAW_ACC] * tau
        yaw[2, i] = r[YAW_ACC]
    return d, yaw


def inverse_mixer(l: float) -> np.ndarray:
    """(4, 4) eq. 5 inverted: ``F = W @ (u1, u2, u3, u4)`` (:func:`~fxtquad.actuators.motors.motor_forces4`'s map)."""
    a, b, c = 0.25, 0.5 / l, 0.25 / l
    return np.array([[a, 0.0, -b, -c], [a, -b, 0.0, c], [a, 0.0, b, -c], [a, b, 0.0, c]])


def reference_forces(acc_z, ang_acc, vehicle) -> np.ndarray:
    """(n, 4) motor forces [N] of the thrust ``m (g + a_z)`` and the moments of the Euler accelerations
    ``ang_acc`` (n, 3) [rad/s^2] (eq. 6 linearised about hover, eq. 5 inverted)."""
    k = vehicle.moment_gain
    u = np.empty((len(acc_z), 4))
    u[:, 0] = vehicle.m * (vehicle.g + np.asarray(acc_z, float))
    u[:, 1] = vehicle.Jx * ang_acc[:, 0] / k
    u[:, 2] = vehicle.Jy * ang_acc[:, 1] / k
    u[:, 3] = vehicle.Jz * ang_acc[:, 2] / k
    return u @ inverse_mixer(vehicle.l).T


def desired_tilt(x, r, g: float) -> np.ndarray:
    """(2,) the roll and pitch [rad] of the reference acceleration about hover (``phi_r = -a_y'/g``,
    ``theta_r = a_x'/g`` in the frame of the measured yaw): what the laws log as their desired attitude."""
    aux = np.empty(2)
    _tilt(np.asarray(x, float), np.asarray(r, float), g, aux)
    return aux


@numba.njit(cache=True, error_model="numpy")
def _tilt(x, r, g, aux):
    """:func:`desired_tilt` into ``aux`` (2,)."""
    c, s = math.cos(x[PSI]), math.sin(x[PSI])
    ax, ay = r[REF.ax], r[REF.ay]
    aux[0] = -(-s * ax + c * ay) / g
    aux[1] = (c * ax + s * ay) / g


class _HeldPlan:
    """What both MPC laws share: the declared state (the plan of motor forces, the motor-force
    estimate and the command held before the last solve), the solve times, the hold in between, the
    first solve's motor tie, the actuator delay, and one solver per vehicle (built by
    :meth:`_make_solver`, never pickled: a worker builds its own).

    The nominal model's input delay ``d`` (``actuators.delay``) is known: a command reaches the motors
    ``d`` after it is issued. The estimate is of the forces the motors make now, driven by the command
    that reaches them (the held one once ``d`` has passed since the last solve, the one held before
    until then), and a solve plans from the state predicted over ``d`` under the commands already in
    flight (the held one) by the solver's own model: its first force is what the motors make from
    ``t + d`` on. Commands issued before the last solve but one are not kept: a delay beyond ``Ts``
    is predicted with the held command throughout (exact for ``d <= Ts``).
    """

    def __init__(self, gains=None, period: float = 1e-3):
        self.gains = self.make_gains(gains)
        self._period = float(period)
        self.sample_time = snap_sample_time(self.gains.sample_time, self._period)
        self.state_names = self._layout(self.gains.horizon)
        self._solvers = {}
        self._vehicle_numbers = {}
        self._last = None

    def __getstate__(self):
        return {**self.__dict__, "_solvers": {}, "_vehicle_numbers": {}, "_last": None}

    @property
    def period(self) -> float:
        """The controller period [s] the held plan counts in (contract rule 6)."""
        return self._period

    def with_period(self, period: float):
        """This law for an update every ``period`` [s] (itself if it already is)."""
        return self if float(period) == self._period else type(self)(self.gains, period)

    def initial_state(self, x0, r0, vehicle):
        """Hover forces: the plan, the motor estimate and the command held before."""
        return np.full(4 * self.gains.horizon + 8, hover_force(vehicle))

    def solver(self, vehicle):
        """The solver of ``vehicle`` (set up on first use, then reused)."""
        return self._of(vehicle)[1]

    def _of(self, vehicle) -> tuple:
        """``(vehicle, solver, numbers)`` of ``vehicle``; the last one by identity (hashing a model is ~10 us)."""
        last = self._last
        if last is not None and last[0] is vehicle:
            return last
        s = self._solvers.get(vehicle)
        if s is None:
            s = self._solvers[vehicle] = self._make_solver(vehicle)
        v = self._vehicle_numbers.get(vehicle)
        if v is None:
            lo, hi = bounds_of(vehicle)
            v = self._vehicle_numbers[vehicle] = np.array([hover_force(vehicle), vehicle.m * vehicle.g, vehicle.l,
                                                           vehicle.g, lo, hi, vehicle.actuators.time_constant,
                                                           vehicle.actuators.delay, self.sample_time])
        self._last = (vehicle, s, v)
        return self._last

    @staticmethod
    def _layout(horizon: int) -> tuple:
        names = tuple(f"plan_F{j + 1}_{k}" for k in range(horizon) for j in range(4))
        return names + tuple(f"motor_F{j + 1}" for j in range(4)) + tuple(f"held_before_F{j + 1}" for j in range(4))

    def _numbers(self, vehicle) -> np.ndarray:
        """``F_h, m g, l, g, force_floor, force_limit, tau, delay, Ts`` of ``vehicle`` (computed once per vehicle)."""
        return self._of(vehicle)[2]

    def law(self, t, x, xc, r, vehicle):
        n = 4 * self.gains.horizon
        dxc = np.zeros(n + 8)
        u, aux = np.empty(4), np.empty(2)
        last = self._last
        nums = last[2] if last is not None and last[0] is vehicle else self._of(vehicle)[2]
        if _held_step(t, xc, n, x, r, nums, self._period, u, dxc, aux):  # a held step: all done, compiled
            return u, dxc, aux
        first = t <= 0.0
        new = self._last[1].solve(x, xc[:n], xc[n:n + 4], r, first)
        dxc[:n] = (new - xc[:n]) / self._period
        # the command held before this solve (in flight for d more); the first solve's is its own
        dxc[n + 4:] = ((new[:4] if first else xc[:4]) - xc[n + 4:]) / self._period
        _outputs(t, new, xc[n:n + 4], new[:4] if first else xc[:4], x, r, nums, self._period, first, False, u,
                 dxc[n:n + 4], aux)
        return u, dxc, aux


@numba.njit(cache=True, error_model="numpy")
def _held_step(t, xc, n, x, r, vp, period, u, dxc, aux):
    """False at a solve time (:func:`solve_due` with ``Ts = vp[8]``); else the held step's outputs, in place
    (:func:`_outputs` of the declared plan ``xc[:n]``, estimate ``xc[n:n+4]``, command before ``xc[n+4:]``)."""
    ts = vp[8]
    if math.floor(t / ts + SOLVE_SLACK) > math.floor((t - period) / ts + SOLVE_SLACK):
        return False
    _outputs(t, xc[:4], xc[n:n + 4], xc[n + 4:n + 8], x, r, vp, period, False, True, u, dxc[n:n + 4], aux)
    return True


@numba.njit(cache=True, error_model="numpy")
def _outputs(t, plan, est, before, x, r, vp, period, first, hold, u, dest, aux):
    """The command ``u`` (4,) of the plan's first forces (held: projected on the box), the motor estimate's
    derivative ``dest`` (4,) and the desired tilt ``aux`` (2,) (:func:`command`, :func:`desired_tilt`).

    The first solve sets the estimate to its command in one period (the motors start there:
    actuator_block); else the estimate follows, through the lag ``tau`` (none: stays), the command
    that reaches the motors: the plan's first force once the delay has passed since the last solve,
    ``before`` (the one held before it) until then.
    """
    fh, mg, l, g, lo, hi, tau, delay, ts = vp[0], vp[1], vp[2], vp[3], vp[4], vp[5], vp[6], vp[7], vp[8]
    since = t - ts * math.floor(t / ts + SOLVE_SLACK)  # time since the last solve [s]
    arrived = since >= delay - SOLVE_SLACK * ts
    f = np.empty(4)
    for j in range(4):
        f[j] = min(max(plan[j], lo), hi) if hold else plan[j]
        a = f[j] if arrived else min(max(before[j], lo), hi)
        if first:
            dest[j] = (f[j] - est[j]) / period
        elif tau > 0:
            dest[j] = (a - est[j]) / tau
        else:
            dest[j] = 0.0
    _command(f, fh, mg, l, u)
    _tilt(x, r, g, aux)


class MPC(_HeldPlan, PythonController):
    """Linear MPC on the motor forces, solved by OSQP (module docstring).

    Parameters
    ----------
    gains : MPCGains or mapping, optional
    period : float
        The controller period it is called at [s] (contract rule 6; the scenario's dt by default).
    """

    name = "mpc"
    gains_class = MPCGains
    solves_online = True

    def _make_solver(self, vehicle) -> "_LinearQP":
        return _LinearQP(self.gains, self.sample_time, vehicle)

    def qp(self, vehicle) -> "_LinearQP":
        """The QP of ``vehicle`` (set up on first use, then reused)."""
        return self.solver(vehicle)


class _LinearQP:
    """The sparse QP of :class:`MPC` for one vehicle: matrices and OSQP's factorisation, set up once."""

    def __init__(self, gains: MPCGains, ts: float, vehicle):
        import osqp
        import scipy.linalg as sla
        from scipy import sparse

        self.vehicle = vehicle
        self.N = N = gains.horizon
        self.ts = ts
        self.lag = vehicle.actuators.time_constant > 0
        self.nx = nx = 16 if self.lag else 12
        nu = 4
        self.lo, self.hi = bounds_of(vehicle)
        self.fh = hover_force(vehicle)
        m, g, l, k = vehicle.m, vehicle.g, vehicle.l, vehicle.moment_gain
        mix = mixer_matrix(l)
        Ac = np.zeros((nx, nx))
        Bc = np.zeros((nx, nu))
        for i in range(3):
            Ac[LIN_POS + i, LIN_VEL + i] = 1.0
            Ac[LIN_ANG + i, LIN_RATE + i] = 1.0
        Ac[LIN_VEL, LIN_ANG + 1] = g  # v_x' = g theta
        Ac[LIN_VEL + 1, LIN_ANG] = -g  # v_y' = -g phi
        force_map = np.zeros((4, 4))  # (v_z', omega') per unit force
        force_map[0] = mix[0] / m
        force_map[1] = k * mix[1] / vehicle.Jx
        force_map[2] = k * mix[2] / vehicle.Jy
        force_map[3] = k * mix[3] / vehicle.Jz
        rows = [LIN_VEL + 2, LIN_RATE, LIN_RATE + 1, LIN_RATE + 2]
        if self.lag:
            tau = vehicle.actuators.time_constant
            Ac[np.ix_(rows, range(LIN_FORCE, LIN_FORCE + 4))] = force_map
            Ac[LIN_FORCE:, LIN_FORCE:] = -np.eye(4) / tau
            Bc[LIN_FORCE:, :] = np.eye(4) / tau
        else:
            Bc[rows, :] = force_map
        big = np.zeros((nx + nu, nx + nu))
        big[:nx, :nx] = Ac
        big[:nx, nx:] = Bc
        e = sla.expm(big * ts)
        self.A = A = e[:nx, :nx]
        self.B = B = e[:nx, nx:] * self.fh  # the QP's inputs are force deviations in units of F_h
        self.delay = float(vehicle.actuators.delay)
        ed = sla.expm(big * self.delay)  # the prediction over the input delay (identity without one)
        self.Ad, self.Bd = ed[:nx, :nx], ed[:nx, nx:] * self.fh
        qd = np.zeros(nx)
        qd[LIN_POS:LIN_POS + 2] = gains.q_xy
        qd[LIN_POS + 2] = gains.q_z
        qd[LIN_VEL:LIN_VEL + 3] = gains.q_vel
        qd[LIN_ANG:LIN_ANG + 2] = gains.q_att
        qd[LIN_ANG + 2] = gains.q_yaw
        qd[LIN_RATE:LIN_RATE + 3] = gains.q_rate
        if self.lag:
            qd[LIN_FORCE:] = 1e-6 * gains.r_force / self.fh ** 2  # regularises the Riccati equation
        Q = np.diag(qd)
        R = np.eye(nu) * gains.r_force
        P = sla.solve_discrete_are(A, B, Q, R)
        P = 0.5 * (P + P.T)
        ns = 2 * N  # tilt slacks: roll and pitch at steps 1..N
        self.n_var = (N + 1) * nx + N * nu + ns
        Pq = sparse.block_diag([sparse.kron(sparse.eye(N), Q), P, sparse.kron(sparse.eye(N), R),
                                gains.q_tilt_slack * sparse.eye(ns)], format="csc")
        Ax = sparse.kron(sparse.eye(N + 1), -sparse.eye(nx)) + sparse.kron(sparse.eye(N + 1, k=-1), A)
        Bu = sparse.kron(sparse.vstack([sparse.csc_matrix((1, N)), sparse.eye(N)]), B)
        Aeq = sparse.hstack([Ax, Bu, sparse.csc_matrix(((N + 1) * nx, ns))])
        Aineq = sparse.hstack([sparse.csc_matrix((N * nu, (N + 1) * nx)), sparse.eye(N * nu),
                               sparse.csc_matrix((N * nu, ns))])
        pick = np.zeros((2, nx))
        pick[0, LIN_ANG] = pick[1, LIN_ANG + 1] = 1.0
        tilt_x = sparse.hstack([sparse.csc_matrix((ns, nx)), sparse.kron(sparse.eye(N), pick)])
        Atilt = sparse.hstack([tilt_x, sparse.csc_matrix((ns, N * nu)), -sparse.eye(ns)])
        blocks = [Aeq, Aineq, Atilt]
        if self.lag:  # the first solve of a flight: the motors start at its first command (actuator_block)
            tie = sparse.lil_matrix((4, self.n_var))
            for j in range(4):
                tie[j, LIN_FORCE + j] = 1.0
                tie[j, (N + 1) * nx + j] = -self.fh
            blocks.append(tie.tocsc())
        Acon = sparse.vstack(blocks, format="csc")
        self.n_eq = (N + 1) * nx
        self.n_box = self.n_eq + N * nu
        self.n_tie = self.n_box + ns
        self.tilt = gains.tilt_max
        self.l = np.zeros(self.n_tie + (4 if self.lag else 0))
        self.u = np.zeros(self.n_tie + (4 if self.lag else 0))
        self.l[self.n_eq:self.n_box] = (self.lo - self.fh) / self.fh
        self.u[self.n_eq:self.n_box] = (self.hi - self.fh) / self.fh
        self.l[self.n_box:self.n_tie] = -self.tilt
        self.u[self.n_box:self.n_tie] = self.tilt
        self.solver = osqp.OSQP()
        self.solver.setup(Pq, np.zeros(self.n_var), Acon, self.l.copy(), self.u.copy(), verbose=False,
                          eps_abs=gains.tolerance, eps_rel=gains.tolerance, max_iter=gains.max_iter, rho=gains.rho,
                          adaptive_rho=True, adaptive_rho_interval=25, polishing=False, warm_starting=True,
                          check_termination=5)
        self.ext = self.solver._solver  # OSQP's compiled solver: solve() of the wrapper builds a namespace per call
        self.y0 = np.zeros(len(self.l))
        self.warm = np.zeros(self.n_var)
        self.rho = gains.rho
        self.taus = ts * np.arange(N + 1)
        self.taus_delayed = self.delay + self.taus  # the plan starts when its first force reaches the motors
        self.W = inverse_mixer(l)
        self.par = np.array([g, self.fh, self.lo, self.hi, self.tilt, m, vehicle.Jx / k, vehicle.Jy / k,
                             vehicle.Jz / k])
        from osqp import SolverStatus

        self.usable = (SolverStatus.OSQP_SOLVED, SolverStatus.OSQP_SOLVED_INACCURATE, SolverStatus.OSQP_MAX_ITER_REACHED)

    def solve(self, x, plan, estimate, r, first: bool = False) -> np.ndarray:
        """The new plan (4 N,) of absolute motor forces [N] (NaN when OSQP fails: the flight stops).

        ``first``: the first solve of a flight, whose motors start at its first command (the
        motor-force states of step 0 are tied to the first input instead of the estimate; with a
        delay, the motors' delay line holds that command too, so nothing is in flight). Otherwise,
        with an input delay ``d``, the initial state is the model's prediction ``A_d dx + B_d du``
        over ``d`` under the held command ``plan[:4]`` (in flight), and the reference starts at ``t + d``.
        """
        N, nx = self.N, self.nx
        predict = self.delay > 0.0 and not first
        fr = _qp_vectors(x, r, plan, estimate, first, self.lag, self.A, self.B, self.taus_delayed if predict else
                         self.taus, self.W, self.par, self.l, self.u, self.warm, predict, self.Ad, self.Bd)
        ext = self.ext
        ext.update_data_vec(q=None, l=self.l, u=self.u)
        ext.warm_start(self.warm, self.y0)
        ext.solve()
        info = ext.info
        if info.rho_updates:  # OSQP adapted rho in this solve: back to the set-up one (no memory)
            ext.update_rho(self.rho)
        du = ext.solution.x[(N + 1) * nx:(N + 1) * nx + 4 * N]
        if info.status_val not in self.usable or not np.all(np.isfinite(du)):
            return np.full(4 * N, np.nan)
        return np.clip(fr + du * self.fh, self.lo, self.hi)


@numba.njit(cache=True, error_model="numpy")
def _wrap_angle(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@numba.njit(cache=True, error_model="numpy")
def _qp_vectors(x, r, plan, est, first, lag, A, B, taus, W, par, lo_v, up_v, warm, predict, Ad, Bd):
    """The solve's data, compiled: the QP's bounds ``l, u`` and OSQP's warm start, in place; returns ``F_r``
    (4 N,) [N] of steps 0 .. N-1.

    The reference over the horizon in the frame of the measured yaw (module docstring: ``x_r`` from
    the flat outputs, ``F_r`` by eq. 5 inverted), the initial deviation, the defects ``d_k``, the
    motor box and the tilt bounds, and the warm start: the last plan shifted by one step, rolled out
    through the model. ``par``: ``g, F_h, force_floor, force_limit, tilt_max, m, Jx/k, Jy/k, Jz/k``;
    ``W`` the inverse mixer (:func:`inverse_mixer`). ``predict``: the initial state is the model's
    over the input delay (``Ad``, ``Bd``) under the held command ``plan[:4]``, ``taus`` from ``t + d``.
    """
    g, fh, lo, hi, tilt, m = par[0], par[1], par[2], par[3], par[4], par[5]
    nx = A.shape[0]
    n = taus.shape[0]
    N = n - 1
    psi = x[PSI]
    c, s = math.cos(psi), math.sin(psi)
    d, yaw = _preview(r, taus)
    xr = np.zeros((n, nx))
    fr = np.empty((n, 4))
    sag = np.empty(n)
    ud = np.empty(4)
    yaw0 = _wrap_angle(r[YAW] - psi)
    for k in range(n):
        for q in range(2):  # position, velocity: turned by -psi
            vx, vy = d[q, k, 0], d[q, k, 1]
            if q == 0:
                vx, vy = vx - r[REF.x], vy - r[REF.y]
            xr[k, 3 * q] = c * vx + s * vy
            xr[k, 3 * q + 1] = -s * vx + c * vy
            xr[k, 3 * q + 2] = d[q, k, 2] - (r[REF.z] if q == 0 else 0.0)
        ax, ay = c * d[2, k, 0] + s * d[2, k, 1], -s * d[2, k, 0] + c * d[2, k, 1]
        jx, jy = c * d[3, k, 0] + s * d[3, k, 1], -s * d[3, k, 0] + c * d[3, k, 1]
        sx, sy = c * d[4, k, 0] + s * d[4, k, 1], -s * d[4, k, 0] + c * d[4, k, 1]
        xr[k, LIN_ANG] = -ay / g
        xr[k, LIN_ANG + 1] = ax / g
        xr[k, LIN_ANG + 2] = yaw0 + (yaw[0, k] - r[YAW])
        xr[k, LIN_RATE] = -jy / g
        xr[k, LIN_RATE + 1] = jx / g
        xr[k, LIN_RATE + 2] = yaw[1, k]
        # the thrust along the reference's tilted axis, |a_r + g e3| (the vertical share of the hover
        # model's thrust is whole: sag[k] is the vertical acceleration it then misses, a known defect)
        thrust = math.sqrt(d[2, k, 0] ** 2 + d[2, k, 1] ** 2 + (g + d[2, k, 2]) ** 2)
        sag[k] = thrust - (g + d[2, k, 2])
        ud[0] = m * thrust
        ud[1] = par[6] * (-sy / g)
        ud[2] = par[7] * (sx / g)
        ud[3] = par[8] * yaw[2, k]
        for j in range(4):
            acc = 0.0
            for i in range(4):
                acc += W[j, i] * ud[i]
            fr[k, j] = acc
            if lag:
                xr[k, LIN_FORCE + j] = acc - fh
    dx0 = np.zeros(nx)
    ex, ey = x[X] - r[REF.x], x[Y] - r[REF.y]
    vx, vy = x[DX], x[DY]
    dx0[LIN_POS], dx0[LIN_POS + 1], dx0[LIN_POS + 2] = c * ex + s * ey, -s * ex + c * ey, x[Z] - r[REF.z]
    dx0[LIN_VEL], dx0[LIN_VEL + 1], dx0[LIN_VEL + 2] = c * vx + s * vy, -s * vx + c * vy, x[DZ]
    dx0[LIN_ANG], dx0[LIN_ANG + 1] = x[PHI], x[THETA]
    dx0[LIN_RATE], dx0[LIN_RATE + 1], dx0[LIN_RATE + 2] = x[DPHI], x[DTHETA], x[DPSI]
    if lag:
        for j in range(4):
            dx0[LIN_FORCE + j] = est[j] - fh
    if predict:  # the state when the plan's first force reaches the motors (the held one in flight)
        held = np.empty((1, 4))
        for j in range(4):
            held[0, j] = (min(max(plan[j], lo), hi) - fh) / fh
        dx0 = _roll_out(Ad, Bd, dx0, held, np.zeros((1, nx)))[nx:]
    for i in range(nx):
        dx0[i] -= xr[0, i]
    ub = (fr - fh) / fh
    dk = _defects(A, B, xr, ub)
    ts = taus[1] - taus[0]
    for k in range(N):  # the plant's tilted thrust rises sag[k] less than the model's over the step
        dk[k, LIN_POS + 2] -= 0.5 * sag[k] * ts * ts
        dk[k, LIN_VEL + 2] -= sag[k] * ts
    n_eq = n * nx
    n_box = n_eq + 4 * N
    n_tie = n_box + 2 * N
    for i in range(nx):
        lo_v[i] = up_v[i] = -dx0[i]
    for k in range(N):
        for i in range(nx):
            lo_v[(k + 1) * nx + i] = up_v[(k + 1) * nx + i] = -dk[k, i]
        for j in range(4):
            lo_v[n_eq + 4 * k + j] = (lo - fr[k, j]) / fh
            up_v[n_eq + 4 * k + j] = (hi - fr[k, j]) / fh
        for i in range(2):
            lo_v[n_box + 2 * k + i] = -tilt - xr[k + 1, LIN_ANG + i]
            up_v[n_box + 2 * k + i] = tilt - xr[k + 1, LIN_ANG + i]
    if lag:  # the initial motor forces: the estimate, or (first solve) free and tied to u_0
        for j in range(4):
            if first:
                lo_v[LIN_FORCE + j], up_v[LIN_FORCE + j] = -OSQP_INFTY, OSQP_INFTY
                lo_v[n_tie + j] = up_v[n_tie + j] = 0.0
            else:
                lo_v[n_tie + j], up_v[n_tie + j] = -OSQP_INFTY, OSQP_INFTY
    shifted = np.empty((N, 4))
    for k in range(N):
        src = k + 1 if k + 1 < N else N - 1
        for j in range(4):
            shifted[k, j] = (plan[4 * src + j] - fr[k, j]) / fh
    dX = _roll_out(A, B, dx0, shifted, dk)
    warm[:n_eq] = dX
    warm[n_eq:n_eq + 4 * N] = shifted.ravel()
    warm[n_eq + 4 * N:] = 0.0
    return fr[:N].ravel()


@numba.njit(cache=True, error_model="numpy")
def _defects(A, B, xr, ub):
    """``d_k = A x_r,k + B u_r,k - x_r,k+1`` (N, nx) (compiled: no BLAS threads on small products)."""
    N = xr.shape[0] - 1
    nx, nu = B.shape
    d = np.empty((N, nx))
    for k in range(N):
        for i in range(nx):
            acc = -xr[k + 1, i]
            for j in range(nx):
                acc += A[i, j] * xr[k, j]
            for j in range(nu):
                acc += B[i, j] * ub[k, j]
            d[k, i] = acc
    return d


@numba.njit(cache=True, error_model="numpy")
def _roll_out(A, B, dx0, du, d):
    """``dx_0 .. dx_N`` flattened ((N+1) nx,): the model driven by ``du`` (N, nu) from ``dx0``, defects ``d``."""
    N = du.shape[0]
    nx, nu = B.shape
    out = np.empty((N + 1) * nx)
    out[:nx] = dx0
    for k in range(N):
        for i in range(nx):
            acc = d[k, i]
            for j in range(nx):
                acc += A[i, j] * out[k * nx + j]
            for j in range(nu):
                acc += B[i, j] * du[k, j]
            out[(k + 1) * nx + i] = acc
    return out


__all__ = ["MPC", "MPCGains", "bounds_of", "command", "hover_force", "preview", "solve_due"]
