"""``nmpc``: nonlinear MPC in the formulation of Sun et al. (T-RO 2022), real-time iteration with CasADi.

Sun, Romero, Foehn, Kaufmann & Scaramuzza, "A Comparative Study of Nonlinear MPC and
Differential-Flatness-Based Control for Quadrotor Agile Flight", IEEE T-RO 38(6), 2022: the full
nonlinear rigid-body model with a quaternion attitude and the four motor thrusts as inputs,
bounded, solved by real-time iteration. Here (acados, which Sun et al. use, does not install from
the package registry; the derivatives come from CasADi: Andersson, Gillis, Horn, Rawlings & Diehl,
"CasADi: a software framework for nonlinear optimization and optimal control", Math. Prog. Comp.
11, 2019)::

    p' = v,   q' = q (x) (0, w) / 2,   v' = R(q) e3 (g + sum(f - F_h) / m) - g e3
    w' = J^-1 (k mix(f - F_h) - w x J w),   f' = (F - f) / tau      (f = F without a lag)

(``mix`` the moments of eq. 5, ``k`` the moment gain of the controller's model), integrated by one
RK4 step per sample time ``Ts`` over ``N`` steps. Every ``Ts`` one Gauss-Newton SQP step (the
real-time iteration): the cost::

    sum_k |p_k - p_r|^2_Qp + |v_k - v_r|^2_Qv + |vec(q_r^* (x) q_k)|^2_Qq + |w_k|^2_Qw
          + |(F_k - F_r,k) / F_h|^2_R

is linearised about the guess (the last plan shifted by one step, rolled out from the measured
state), condensed onto the inputs (``H = J^T J``, ``g = J^T r``: the Gauss-Newton Hessian of the
least-squares cost) and one box-constrained QP ``force_floor <= F <= force_limit`` is solved by
qpOASES (bundled with CasADi); the plan moves by its solution. The reference's attitude ``q_r``
comes from the flat outputs (thrust direction ``a_r + g e3`` and the yaw), previewed over the
horizon as :mod:`.mpc` does. The measured eq. 7 state gives the quaternion (ZYX Euler angles) and
the body rates (``p = dphi - dpsi sin(theta)``, ...).

The derivative functions are built once per vehicle and gains; with a C compiler on PATH they are
generated as C (``casadi.CodeGenerator``), compiled and cached on disk (``$FXTQUAD_CACHE_DIR``,
default ``~/.cache/fxtquad``, under ``nmpc/``, keyed by the code's hash: no network), else evaluated
by CasADi's virtual machine. The declared state, the hold between solves and the first solve's
motor tie are :mod:`.mpc`'s. ``pip install 'fxtquad[mpc]'`` installs CasADi; without it the name
is registered and asking for it says so in one line.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import subprocess
from pathlib import Path

import numba
import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..errors import InputError
from ..plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
from ..reference.base import POS
from .base import PythonController
from .mpc import _F, _HeldPlan, _tun, bounds_of, hover_force, preview

#: Where generated solvers are cached (``$FXTQUAD_CACHE_DIR`` overrides the parent directory).
CACHE_ENV = "FXTQUAD_CACHE_DIR"


class NMPCGains(BaseModel):
    """Gains of ``nmpc`` (defaults defined here only); weights in SI units.

    Parameters
    ----------
    horizon : int
        Prediction steps N.
    sample_time : float
        Sample time Ts [s] (rounded to a whole number of controller periods).
    q_xy, q_z : float
        Position weights [1/m^2].
    q_vel : float
        Velocity weight [s^2/m^2].
    q_att : float
        Weight on the vector part of the attitude error quaternion [1].
    q_rate : float
        Body-rate weight [s^2/rad^2].
    r_force : float
        Weight on each thrust's deviation from the reference, relative to hover [1].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    horizon: int = Field(25, ge=2, le=100, json_schema_extra=_tun(5, 40))
    sample_time: float = Field(0.05, gt=0, le=1.0, allow_inf_nan=False, json_schema_extra=_tun(0.01, 0.1))  # s
    q_xy: float = Field(5.0, **_F, json_schema_extra=_tun(0.1, 1e3))  # 1/m^2
    q_z: float = Field(10.0, **_F, json_schema_extra=_tun(0.1, 1e3))  # 1/m^2
    q_vel: float = Field(2.0, **_F, json_schema_extra=_tun(0.01, 100.0))  # s^2/m^2
    q_att: float = Field(8.0, **_F, json_schema_extra=_tun(0.01, 1e3))  # 1
    q_rate: float = Field(0.1, **_F, json_schema_extra=_tun(1e-3, 10.0))  # s^2/rad^2
    r_force: float = Field(0.5, **_F, json_schema_extra=_tun(1e-3, 100.0))  # 1


#: What asking for ``nmpc`` without CasADi says.
MISSING_CASADI = "controller 'nmpc': needs CasADi, which is not installed: pip install 'fxtquad[mpc]'"


def casadi_available() -> bool:
    """Whether CasADi is importable (without importing it)."""
    import importlib.util

    return importlib.util.find_spec("casadi") is not None


def _casadi():
    try:
        import casadi
    except ImportError:
        raise InputError(MISSING_CASADI) from None
    return casadi


def cache_dir() -> Path:
    """Directory of the generated solvers: ``$FXTQUAD_CACHE_DIR/nmpc`` or ``~/.cache/fxtquad/nmpc``."""
    root = os.environ.get(CACHE_ENV)
    return (Path(root) if root else Path.home() / ".cache" / "fxtquad") / "nmpc"


def _compiler():
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return shutil.which(cand)
    return None


def quaternion_of(phi, theta, psi) -> np.ndarray:
    """(4,) the unit quaternion ``(w, x, y, z)`` of ZYX Euler angles [rad] (eq. 7's attitude)."""
    cr, sr = math.cos(0.5 * phi), math.sin(0.5 * phi)
    cp, sp = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array([cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy])


def body_rates(x) -> np.ndarray:
    """(3,) body rates ``p, q, r`` [rad/s] of the eq. 7 state's Euler rates (ZYX kinematics)."""
    sphi, cphi = math.sin(x[PHI]), math.cos(x[PHI])
    sth, cth = math.sin(x[THETA]), math.cos(x[THETA])
    return np.array([x[DPHI] - x[DPSI] * sth, x[DTHETA] * cphi + x[DPSI] * sphi * cth,
                     -x[DTHETA] * sphi + x[DPSI] * cphi * cth])


def flat_attitude(acc, yaw, g: float) -> np.ndarray:
    """(n, 4) quaternions of the thrust direction ``acc + g e3`` (n, 3) [m/s^2] and yaw (n,) [rad]."""
    zb = acc + np.array([0.0, 0.0, g])
    zb = zb / np.linalg.norm(zb, axis=1, keepdims=True)
    xc = np.stack([np.cos(yaw), np.sin(yaw), np.zeros_like(yaw)], axis=1)
    yb = np.cross(zb, xc)
    yb = yb / np.linalg.norm(yb, axis=1, keepdims=True)
    xb = np.cross(yb, zb)
    out = np.empty((len(acc), 4))
    for i in range(len(acc)):
        R = np.stack([xb[i], yb[i], zb[i]], axis=1)
        out[i] = _quat_of_matrix(R)
    return out


def _quat_of_matrix(R) -> np.ndarray:
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        w = 0.5 * math.sqrt(1.0 + tr)
        return np.array([w, (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)])
    i = int(np.argmax([R[0, 0], R[1, 1], R[2, 2]]))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * math.sqrt(1.0 + R[i, i] - R[j, j] - R[k, k])
    q = np.zeros(4)
    q[0] = (R[k, j] - R[j, k]) / s
    q[1 + i] = 0.25 * s
    q[1 + j] = (R[j, i] + R[i, j]) / s
    q[1 + k] = (R[k, i] + R[i, k]) / s
    return q if q[0] >= 0 else -q


class NMPC(_HeldPlan, PythonController):
    """Nonlinear MPC, real-time iteration (module docstring).

    Parameters
    ----------
    gains : NMPCGains or mapping, optional
    period : float
        The controller period it is called at [s] (contract rule 6).
    """

    name = "nmpc"
    gains_class = NMPCGains
    solves_online = True

    def __init__(self, gains=None, period: float = 1e-3):
        _casadi()
        super().__init__(gains, period)

    def _make_solver(self, vehicle) -> "_RTI":
        return _RTI(self.gains, self.sample_time, vehicle)

    def rti(self, vehicle) -> "_RTI":
        """The real-time iteration of ``vehicle`` (built, or loaded from the cache, on first use)."""
        return self.solver(vehicle)


class _RTI:
    """The Gauss-Newton QP data of one vehicle (CasADi) and its box QP (qpOASES)."""

    def __init__(self, gains: NMPCGains, ts: float, vehicle):
        ca = _casadi()
        self.N = N = gains.horizon
        self.ts = ts
        self.vehicle = vehicle
        self.lag = vehicle.actuators.time_constant > 0
        self.lo, self.hi = bounds_of(vehicle)
        self.fh = fh = hover_force(vehicle)
        self.taus = ts * np.arange(N + 1)
        name = "fxtquad_nmpc_step"
        fn = self._build(ca, gains, ts, vehicle, name)
        self.step = _compiled(ca, fn, name) or fn
        self.gains = gains
        self.w = np.sqrt([gains.q_xy, gains.q_xy, gains.q_z, gains.q_vel, gains.q_att, gains.q_rate])
        self.qp = _BoxQP(4 * N)
        self.fh = fh

    def _build(self, ca, g, ts, veh, name):
        N = self.N
        m, grav, l, k = veh.m, veh.g, veh.l, veh.moment_gain
        J = np.array([veh.Jx, veh.Jy, veh.Jz])
        tau = veh.actuators.time_constant
        fh = self.fh
        nx = 17 if self.lag else 13

        def f(s, act):
            p, q, v, w = s[0:3], s[3:7], s[7:10], s[10:13]
            d = act - fh
            thrust = grav + (d[0] + d[1] + d[2] + d[3]) / m
            qw, qx, qy, qz = q[0], q[1], q[2], q[3]
            e3 = ca.vertcat(2 * (qx * qz + qw * qy), 2 * (qy * qz - qw * qx), 1 - 2 * (qx * qx + qy * qy))
            dv = e3 * thrust - ca.vertcat(0, 0, grav)
            tq = ca.vertcat(k * l * (d[3] - d[1]), k * l * (d[2] - d[0]), k * l * (d[3] + d[1] - d[0] - d[2]))
            Jw = ca.vertcat(J[0] * w[0], J[1] * w[1], J[2] * w[2])
            dw = (tq - ca.cross(w, Jw)) / ca.DM(J)
            dq = 0.5 * ca.vertcat(-qx * w[0] - qy * w[1] - qz * w[2], qw * w[0] + qy * w[2] - qz * w[1],
                                  qw * w[1] - qx * w[2] + qz * w[0], qw * w[2] + qx * w[1] - qy * w[0])
            return ca.vertcat(v, dq, dv, dw)

        def rk4(s, F):
            # the motor lag is integrated exactly (it may be far faster than Ts): f(h) = F + (f0 - F) e^(-h/tau)
            body = s[0:13]
            if self.lag:
                f0 = s[13:17]
                mid = F + (f0 - F) * math.exp(-0.5 * ts / tau)
                end = F + (f0 - F) * math.exp(-ts / tau)
            else:
                f0 = mid = end = F
            k1 = f(body, f0)
            k2 = f(body + 0.5 * ts * k1, mid)
            k3 = f(body + 0.5 * ts * k2, mid)
            k4 = f(body + ts * k3, end)
            nxt = body + ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            return ca.vertcat(nxt, end) if self.lag else nxt

        sv = ca.SX.sym("s", nx)
        Fv = ca.SX.sym("F", 4)
        nxt = rk4(sv, Fv)
        one = ca.Function("one", [sv, Fv], [nxt, ca.jacobian(nxt, sv), ca.jacobian(nxt, Fv)])
        self.nx = nx
        # the roll-out and its step Jacobians over the horizon (one generated step, folded N times)
        roll = one.mapaccum("roll", N, [0], [0])
        S0 = ca.MX.sym("s0", nx)
        Us = ca.MX.sym("U", 4, N)
        Xs, As, Bs = roll(S0, Us)
        return ca.Function(name, [S0, Us], [Xs, As, Bs])

    def reference(self, x, r):
        """``(p_r - p_r(t), v_r)`` (N+1, 6) [m, m/s], ``F_r`` (N, 4) [N] and ``q_r`` (N+1, 4) over the horizon."""
        veh = self.vehicle
        pv = preview(r, self.taus)
        qr = flat_attitude(pv["acc"], pv["yaw"], veh.g)
        from .mpc import reference_forces

        ang = np.zeros((len(self.taus), 3))  # the thrust of the reference acceleration; moments none
        fr = reference_forces(pv["acc"][:, 2], ang, veh)[:-1]
        return np.concatenate([pv["pos"] - r[POS], pv["vel"]], axis=1), fr, qr

    def solve(self, x, plan, estimate, r, first: bool = False) -> np.ndarray:
        """The new plan (4 N,) of motor forces [N] after one real-time iteration (NaN if it fails)."""
        N, nx, g = self.N, self.nx, self.gains
        ref, fr, qr = self.reference(x, r)
        guess = np.clip(np.concatenate([plan[4:], plan[-4:]]), self.lo, self.hi)
        s0 = np.concatenate([[x[X] - r[0], x[Y] - r[1], x[Z] - r[2]], quaternion_of(x[PHI], x[THETA], x[PSI]),
                             [x[DX], x[DY], x[DZ]], body_rates(x)])
        if self.lag:
            s0 = np.concatenate([s0, guess[:4] if first else estimate])
        H, gv = self.condensed(s0, guess, ref, qr, fr, first)
        dw = self.qp.solve(H, gv, (self.lo - guess) / self.fh, (self.hi - guess) / self.fh)
        if dw is None:
            return np.full(len(guess), np.nan)
        return np.clip(guess + dw * self.fh, self.lo, self.hi)


    def condensed(self, s0, guess, ref, qr, fr, first):
        """The Gauss-Newton QP ``(H (4N, 4N), g (4N,))`` about the roll-out of ``guess`` from ``s0``.

        ``S_k = d s_k / d U`` by the chain of step Jacobians; ``H = sum_k S_k' W_k S_k + R``, in units of F_h.
        """
        N, nx = self.N, self.nx
        Xs, As, Bs = self.step(s0, guess.reshape(N, 4).T)
        Xs = Xs.full().T.reshape(N, nx)  # s_1 .. s_N
        As = As.full().T.reshape(N, nx, nx).transpose(0, 2, 1)
        Bs = Bs.full().T.reshape(N, 4, nx).transpose(0, 2, 1) * self.fh
        S = np.zeros((nx, 4 * N))
        if self.lag and first:
            S[13:17, 0:4] = self.fh * np.eye(4)
        E = np.stack([_error_map(q) for q in qr[1:]])
        H, gv = _condense(S, As, Bs, Xs, ref[1:], E, self.w)
        wr = self.gains.r_force
        H[np.diag_indices(4 * N)] += wr
        gv += wr * (guess - fr.ravel()) / self.fh
        return H, gv


class _BoxQP:
    """``min 1/2 d' H d + g' d, lo <= d <= hi`` by OSQP, ``H`` dense: set up once, values updated per solve.

    Each solve starts from ``d = 0`` with zero duals and the initial ``rho`` (no memory between solves).
    """

    def __init__(self, n: int, rho: float = 0.1, tolerance: float = 1e-4, max_iter: int = 500):
        import osqp
        from osqp import SolverStatus
        from scipy import sparse

        self.n = n
        self.rho = rho
        upper = sparse.triu(np.ones((n, n)), format="csc")
        self.rows, self.cols = upper.nonzero()
        order = np.lexsort((self.rows, self.cols))  # CSC order: by column, then row
        self.rows, self.cols = self.rows[order], self.cols[order]
        self.solver = osqp.OSQP()
        self.solver.setup(upper + 1e-3 * sparse.eye(n, format="csc"), np.zeros(n), sparse.eye(n, format="csc"),
                          -np.ones(n), np.ones(n), verbose=False, eps_abs=tolerance, eps_rel=tolerance,
                          max_iter=max_iter, rho=rho, adaptive_rho=True, adaptive_rho_interval=25, polishing=False,
                          warm_starting=True, check_termination=5)
        self.zero = np.zeros(n)
        self.usable = (SolverStatus.OSQP_SOLVED, SolverStatus.OSQP_SOLVED_INACCURATE,
                       SolverStatus.OSQP_MAX_ITER_REACHED)

    def solve(self, H, g, lo, hi):
        """The minimiser (n,), or None when OSQP fails (a non-finite input)."""
        self.solver.update(Px=H[self.rows, self.cols], q=g, l=lo, u=hi)
        self.solver.update_settings(rho=self.rho)
        self.solver.warm_start(x=self.zero, y=self.zero)
        res = self.solver.solve(raise_error=False)
        if res.info.status_val not in self.usable or not np.all(np.isfinite(res.x)):
            return None
        return res.x


@numba.njit(cache=True, error_model="numpy")
def _condense(S, As, Bs, Xs, ref, E, w):
    """``H = sum_k J_k' J_k``, ``g = sum_k J_k' r_k`` over the nodes (compiled: no BLAS threads on small products).

    ``S`` (nx, 4N) the sensitivity of ``s_0``; ``As`` (N, nx, nx), ``Bs`` (N, nx, 4) the step Jacobians;
    ``Xs`` (N, nx) the roll-out; ``ref`` (N, 6) ``p_r, v_r``; ``E`` (N, 3, 4) the attitude-error maps;
    ``w`` (6,) the square roots of the weights.
    """
    N, nx = Xs.shape
    n = S.shape[1]
    H = np.zeros((n, n))
    g = np.zeros(n)
    J = np.zeros((12, n))
    res = np.zeros(12)
    T = np.empty_like(S)
    for k in range(N):
        c = 4 * k + 4
        for i in range(nx):
            for j in range(c):
                acc = 0.0
                for m in range(nx):
                    acc += As[k, i, m] * S[m, j]
                T[i, j] = acc
        for i in range(nx):
            for j in range(c):
                S[i, j] = T[i, j]
            for j in range(4):
                S[i, 4 * k + j] += Bs[k, i, j]
        sk = Xs[k]
        for i in range(3):
            res[i] = w[i] * (sk[i] - ref[k, i])
            res[3 + i] = w[3] * (sk[7 + i] - ref[k, 3 + i])
            res[9 + i] = w[5] * sk[10 + i]
            e = 0.0
            for m in range(4):
                e += E[k, i, m] * sk[3 + m]
            res[6 + i] = w[4] * e
            for j in range(c):
                J[i, j] = w[i] * S[i, j]
                J[3 + i, j] = w[3] * S[7 + i, j]
                J[9 + i, j] = w[5] * S[10 + i, j]
                e = 0.0
                for m in range(4):
                    e += E[k, i, m] * S[3 + m, j]
                J[6 + i, j] = w[4] * e
        for a in range(c):
            ga = 0.0
            for i in range(12):
                ga += J[i, a] * res[i]
            g[a] += ga
            for b in range(a, c):
                acc = 0.0
                for i in range(12):
                    acc += J[i, a] * J[i, b]
                H[a, b] += acc
    for a in range(n):
        for b in range(a):
            H[a, b] = H[b, a]
    return H, g


def _error_map(qr) -> np.ndarray:
    """(3, 4) the map ``q -> vec(q_r^* (x) q)`` (the attitude error's vector part, linear in q)."""
    w, x, y, z = qr
    return np.array([[-x, w, z, -y], [-y, -z, w, x], [-z, y, -x, w]])


def _compiled(ca, fn, name):
    """``fn`` generated as C, compiled and loaded (cached on disk by the code's hash); None without a compiler."""
    cc = _compiler()
    if cc is None:
        return None
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": False})
    cg.add(fn)
    code = cg.dump()
    digest = hashlib.sha256((code + ca.__version__).encode()).hexdigest()[:16]
    d = cache_dir()
    so = d / f"{name}_{digest}.so"
    if not so.exists():
        d.mkdir(parents=True, exist_ok=True)
        src = d / f"{name}_{digest}.c"
        src.write_text(code)
        tmp = so.with_suffix(f".{os.getpid()}.tmp")
        try:
            subprocess.run([cc, "-O3", "-fPIC", "-shared", str(src), "-o", str(tmp), "-lm"], check=True,
                           capture_output=True, timeout=600)
        except (subprocess.SubprocessError, OSError):
            return None
        os.replace(tmp, so)
    return ca.external(name, str(so))


__all__ = ["NMPC", "NMPCGains", "body_rates", "cache_dir", "flat_attitude", "quaternion_of"]
