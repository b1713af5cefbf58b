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
from ..plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
from ..reference.base import ACC, JERK, POS, SNAP, VEL, YAW, YAW_ACC, YAW_RATE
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
ADAPT = True


def _tun(low, high, log=True):
    from ..params import tunable

    return tunable(low, high, log=log)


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
    q_att: float = Field(2.0, **_F, json_schema_extra=_tun(0.01, 100.0))  # 1/rad^2
    q_yaw: float = Field(10.0, **_F, json_schema_extra=_tun(0.01, 1e3))  # 1/rad^2
    q_rate: float = Field(0.1, **_F, json_schema_extra=_tun(1e-3, 10.0))  # s^2/rad^2
    r_force: float = Field(0.5, **_F, json_schema_extra=_tun(1e-3, 100.0))  # 1
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra={"tune": {"low": 0.17, "high": 1.2, "log": False, "limit": True}})  # rad
    q_tilt_slack: float = Field(1e4, **_F)  # 1/rad^2
    max_iter: int = Field(200, ge=1, le=100_000)
    tolerance: float = Field(1e-3, gt=0, le=1.0, allow_inf_nan=False)
    rho: float = Field(0.1, gt=0, le=1e6, allow_inf_nan=False)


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
    d = np.asarray(forces, float) - fh
    u1, u2, u3, u4 = mix4(d[0], d[1], d[2], d[3], vehicle.l)
    return np.array([vehicle.m * vehicle.g + u1, u2, u3, u4])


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
    tau = np.asarray(taus, float)[:, None]
    d = [r[POS], r[VEL], r[ACC], r[JERK], r[SNAP]]
    out = {}
    for name, start in (("pos", 0), ("vel", 1), ("acc", 2), ("jerk", 3), ("snap", 4)):
        v = np.zeros((len(tau), 3))
        fact = 1.0
        for j in range(PREVIEW_ORDER + 1 - start):
            if j:
                fact *= j
            v = v + d[start + j] * (tau ** j / fact)
        out[name] = v
    t1 = tau[:, 0]
    out["yaw"] = r[YAW] + r[YAW_RATE] * t1 + 0.5 * r[YAW_ACC] * t1 * t1
    out["yaw_rate"] = r[YAW_RATE] + r[YAW_ACC] * t1
    out["yaw_acc"] = np.full(len(t1), r[YAW_ACC])
    return out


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
    c, s = math.cos(x[PSI]), math.sin(x[PSI])
    ax, ay = r[ACC][0], r[ACC][1]
    return np.array([-(-s * ax + c * ay) / g, (c * ax + s * ay) / g])


def _wrap(a):
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


def _turn(v, c, s):
    """Horizontal components of (n, 3) world vectors turned by ``-psi`` (``c, s = cos, sin psi``)."""
    out = np.array(v, float, copy=True)
    out[..., 0] = c * v[..., 0] + s * v[..., 1]
    out[..., 1] = -s * v[..., 0] + c * v[..., 1]
    return out


class _HeldPlan:
    """What both MPC laws share: the declared state (the plan of motor forces and the motor-force
    estimate), the solve times, the hold in between, the first solve's motor tie, and one solver per
    vehicle (built by :meth:`_make_solver`, never pickled: a worker builds its own)."""

    def __init__(self, gains=None, period: float = 1e-3):
        self.gains = self.make_gains(gains)
        self._period = float(period)
        self.sample_time = snap_sample_time(self.gains.sample_time, self._period)
        self.state_names = self._layout(self.gains.horizon)
        self._solvers = {}

    def __getstate__(self):
        return {**self.__dict__, "_solvers": {}}

    @property
    def period(self) -> float:
        """The controller period [s] the held plan counts in (contract rule 6)."""
        return self._period

    def with_period(self, period: float):
        """This law for an update every ``period`` [s] (itself if it already is)."""
        return self if float(period) == self._period else type(self)(self.gains, period)

    def initial_state(self, x0, r0, vehicle):
        """Hover forces: the plan and the motor estimate."""
        return np.full(4 * self.gains.horizon + 4, hover_force(vehicle))

    def solver(self, vehicle):
        """The solver of ``vehicle`` (set up on first use, then reused)."""
        s = self._solvers.get(vehicle)
        if s is None:
            s = self._solvers[vehicle] = self._make_solver(vehicle)
        return s

    @staticmethod
    def _layout(horizon: int) -> tuple:
        names = tuple(f"plan_F{j + 1}_{k}" for k in range(horizon) for j in range(4))
        return names + tuple(f"motor_F{j + 1}" for j in range(4))

    def law(self, t, x, xc, r, vehicle):
        n = 4 * self.gains.horizon
        plan, est = xc[:n], xc[n:n + 4]
        dxc = np.zeros(n + 4)
        if solve_due(t, self._period, self.sample_time):
            first = t <= 0.0
            new = self.solver(vehicle).solve(x, plan, est, r, first)
            dxc[:n] = (new - plan) / self._period
            forces = new[:4]
            if first:  # the motors start at the first command (actuator_block): so does the estimate
                dxc[n:] = (forces - est) / self._period
                return command(forces, vehicle), dxc, desired_tilt(x, r, vehicle.g)
        else:
            lo, hi = bounds_of(vehicle)
            forces = np.clip(plan[:4], lo, hi)
        tau = vehicle.actuators.time_constant
        dxc[n:] = (forces - est) / tau if tau > 0 else 0.0
        return command(forces, vehicle), dxc, desired_tilt(x, r, vehicle.g)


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
                          adaptive_rho=ADAPT, adaptive_rho_interval=25, polishing=False, warm_starting=True, check_termination=5,
                          )
        self.y0 = np.zeros(len(self.l))
        self.rho = gains.rho
        self.taus = ts * np.arange(N + 1)
        from osqp import SolverStatus

        self.usable = (SolverStatus.OSQP_SOLVED, SolverStatus.OSQP_SOLVED_INACCURATE, SolverStatus.OSQP_MAX_ITER_REACHED)

    def reference(self, x, r):
        """``(x0 in model coordinates (nx,), x_r (N+1, nx), F_r (N+1, 4))`` for the measured state ``x``."""
        veh = self.vehicle
        g = veh.g
        psi = x[PSI]
        c, s = math.cos(psi), math.sin(psi)
        pv = preview(r, self.taus)
        n = len(self.taus)
        xr = np.zeros((n, self.nx))
        xr[:, LIN_POS:LIN_POS + 3] = _turn(pv["pos"] - r[POS], c, s)
        xr[:, LIN_VEL:LIN_VEL + 3] = _turn(pv["vel"], c, s)
        acc = _turn(pv["acc"], c, s)
        jerk = _turn(pv["jerk"], c, s)
        snap = _turn(pv["snap"], c, s)
        xr[:, LIN_ANG] = -acc[:, 1] / g
        xr[:, LIN_ANG + 1] = acc[:, 0] / g
        xr[:, LIN_ANG + 2] = _wrap(r[YAW] - psi) + (pv["yaw"] - r[YAW])
        xr[:, LIN_RATE] = -jerk[:, 1] / g
        xr[:, LIN_RATE + 1] = jerk[:, 0] / g
        xr[:, LIN_RATE + 2] = pv["yaw_rate"]
        ang_acc = np.stack([-snap[:, 1] / g, snap[:, 0] / g, pv["yaw_acc"]], axis=1)
        fr = reference_forces(acc[:, 2], ang_acc, veh)
        if self.lag:
            xr[:, LIN_FORCE:] = fr - self.fh
        x0 = np.zeros(self.nx)
        x0[LIN_POS:LIN_POS + 3] = _turn(np.array([x[X] - r[0], x[Y] - r[1], x[Z] - r[2]]), c, s)
        x0[LIN_VEL:LIN_VEL + 3] = _turn(np.array([x[DX], x[DY], x[DZ]]), c, s)
        x0[LIN_ANG:LIN_ANG + 3] = (x[PHI], x[THETA], 0.0)
        x0[LIN_RATE:LIN_RATE + 3] = (x[DPHI], x[DTHETA], x[DPSI])
        return x0, xr, fr

    def solve(self, x, plan, estimate, r, first: bool = False) -> np.ndarray:
        """The new plan (4 N,) of absolute motor forces [N] (NaN when OSQP fails: the flight stops).

        ``first``: the first solve of a flight, whose motors start at its first command (the
        motor-force states of step 0 are tied to the first input instead of the estimate).
        """
        N, nx = self.N, self.nx
        x0, xr, fr = self.reference(x, r)
        if self.lag:
            x0[LIN_FORCE:] = estimate - self.fh
        dx0 = x0 - xr[0]
        fh = self.fh
        ubar = (fr - fh) / fh  # reference inputs as deviations from hover [F_h]
        d = _defects(self.A, self.B, xr, ubar)
        self.l[:nx] = -dx0
        self.l[nx:self.n_eq] = -d.ravel()
        self.u[:self.n_eq] = self.l[:self.n_eq]
        self.l[self.n_eq:self.n_box] = ((self.lo - fr[:-1]) / fh).ravel()
        self.u[self.n_eq:self.n_box] = ((self.hi - fr[:-1]) / fh).ravel()
        ang = xr[1:, LIN_ANG:LIN_ANG + 2].ravel()
        self.l[self.n_box:self.n_tie] = -self.tilt - ang
        self.u[self.n_box:self.n_tie] = self.tilt - ang
        if self.lag:
            free = np.inf if first else 0.0  # the initial motor forces: the estimate, or tied to u_0
            self.l[LIN_FORCE:nx] -= free
            self.u[LIN_FORCE:nx] += free
            self.l[self.n_tie:] = 0.0 if first else -np.inf
            self.u[self.n_tie:] = 0.0 if first else np.inf
        # warm start: the last plan shifted by one step, rolled out through the model
        shifted = (np.concatenate([plan[4:], plan[-4:]]) - fr[:-1].ravel()) / fh
        dX = _roll_out(self.A, self.B, dx0, shifted.reshape(N, 4), d)
        self.solver.update(l=self.l, u=self.u)
        self.solver.update_settings(rho=self.rho)  # the last solve may have adapted it: no memory
        slack = np.zeros(2 * N)
        self.solver.warm_start(x=np.concatenate([dX, shifted, slack]), y=self.y0)
        res = self.solver.solve(raise_error=False)
        if res.info.status_val not in self.usable or not np.all(np.isfinite(res.x)):
            return np.full(4 * N, np.nan)
        du = res.x[(N + 1) * nx:(N + 1) * nx + 4 * N]
        return np.clip(fr[:-1].ravel() + du * fh, self.lo, self.hi)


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
