"""The simulation engine: fixed-step RK4 with a zero-order-held input.

One loop serves every plant, controller and reference: they enter as compiled
first-class functions (signatures in :mod:`fxtquad._jit`), so the loop is compiled
and cached on disk once. The very same loop body runs uncompiled
(``run_loop.py_func``) when any block is plain Python; that is the slow path, and it
gives the same numbers for the same law. :func:`run` is the entry point for both: it
allocates the log arrays (one buffer, see :func:`allocate_log`) and calls either.

Step k (t_k = k dt)::

    r_k        = ref(t_k)
    u_k, dxc_k = ctrl(t_k, x_k, xc_k, r_k)          # sampled once, held over the step
    F_k        = eq. 5 inverted (motor forces)
    x_{k+1}    = RK4 of plant(t, x, u_k) over [t_k, t_k + dt]
    xc_{k+1}   = xc_k + dt * dxc_k                  # the controller's declared state

The loop stops early with a status when the input is non-finite or the state leaves
the finite box given by ``bounds`` (see :class:`~fxtquad.simulation.result.Status`).
Everything it needs is an array or a function, so batches of vehicles can later be
run by mapping it over parameter arrays, and disturbance, sensor and actuator
models slot in as plant or controller wrappers without touching controller code.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import types

from .._jit import CONTROLLER_FN, OPTIONS, PLANT_FN, REFERENCE_FN, compile_cached
from ..plant.quadrotor import motor_forces
from ..plant.vehicle import P_L

STATUS_COMPLETED = 0
STATUS_DIVERGED = 1
STATUS_CONTROL_NON_FINITE = 2

# bounds vector layout: |position| m, |velocity| m/s, |angle| rad, |rate| rad/s, |controller state|

_vec = types.float64[::1]
_mat = types.float64[:, ::1]
_LOOP_SIG = types.Tuple((types.int64, types.int64, types.int64, types.float64, types.int64))(
    PLANT_FN, CONTROLLER_FN, REFERENCE_FN, _vec, _vec, _vec, _vec, _vec,
    types.float64, types.int64, types.int64, _vec, _vec, _mat, _mat, _mat, _mat, _mat, _mat)

# state index -> bound slot (paper order: phi dphi theta dtheta psi dpsi z dz x dx y dy)
_BOUND_SLOT = np.array([2, 3, 2, 3, 2, 3, 0, 1, 0, 1, 0, 1], dtype=np.int64)

#: Largest plant state the loop accepts.
MAX_STATE_SIZE = 1024
# The RK4 stage sums read k1..k3 right after the plant wrote them with scalar stores.
# Left alone, LLVM vectorises those loops, and its 32-byte loads cannot be forwarded
# from the pending 8-byte stores: a stall of ~8% of a step. Indexing through this
# constant keeps the loops element by element (same arithmetic, same bits).
_ORDER = np.arange(MAX_STATE_SIZE, dtype=np.int64)


def _loop(plant, ctrl, ref, pp, pc, pr, x0, xc0, dt, n_steps, log_every, bounds, T, X, R, U, F, A, XC):
    """Fly the steps, logging into the given arrays (rows of ``n_steps // log_every + 2``).

    Returns ``(status, k, fail_index, fail_value, rows)``: steps flown, the state
    index and value that failed the divergence check (-1 and nan if none), and the
    number of logged rows.
    """
    nx = x0.shape[0]
    nc = xc0.shape[0]
    ref_size = R.shape[1]
    if nx > MAX_STATE_SIZE:
        raise ValueError("plant state larger than engine.MAX_STATE_SIZE")
    x = x0.copy()
    xc = xc0.copy()
    r = np.zeros(ref_size)
    u = np.zeros(4)
    dxc = np.zeros(nc)
    aux = np.zeros(2)
    f = np.zeros(4)
    k1 = np.empty(nx)
    k2 = np.empty(nx)
    k3 = np.empty(nx)
    k4 = np.empty(nx)
    xs = np.empty(nx)
    x_bound = np.empty(nx)
    for i in range(nx):
        x_bound[i] = bounds[_BOUND_SLOT[i]]
    xc_bound = bounds[4]
    larm = pp[P_L]  # eq. 5's arm for the motor-force inversion
    status = 0
    fail_index = -1
    fail_value = math.nan
    row = 0
    k = 0
    next_log = 0  # the next multiple of log_every (no integer division per step)
    half = 0.5 * dt
    sixth = dt / 6.0
    while True:
        t = k * dt
        ref(t, pr, r)
        ctrl(t, x, xc, r, pc, u, dxc, aux)
        finite_u = True
        for i in range(4):
            if not math.isfinite(u[i]):
                finite_u = False
        motor_forces(u, larm, f)
        if k == next_log or k == n_steps or not finite_u:
            if k == next_log:
                next_log += log_every
            T[row] = t
            for i in range(nx):
                X[row, i] = x[i]
            for i in range(ref_size):
                R[row, i] = r[i]
            for i in range(4):
                U[row, i] = u[i]
                F[row, i] = f[i]
            A[row, 0] = aux[0]
            A[row, 1] = aux[1]
            for i in range(nc):
                XC[row, i] = xc[i]
            row += 1
        if not finite_u:
            status = 2
            break
        if k == n_steps:
            break
        # RK4 with u held over the step
        plant(t, x, u, pp, k1)
        for j in range(nx):
            i = _ORDER[j]  # element by element on purpose (see _ORDER)
            xs[i] = x[i] + half * k1[i]
        plant(t + half, xs, u, pp, k2)
        for j in range(nx):
            i = _ORDER[j]
            xs[i] = x[i] + half * k2[i]
        plant(t + half, xs, u, pp, k3)
        for j in range(nx):
            i = _ORDER[j]
            xs[i] = x[i] + dt * k3[i]
        plant(t + dt, xs, u, pp, k4)
        k += 1
        # update, with the divergence check fused in: plant state first (the rest of x
        # is never used once a state failed), then controller state
        for i in range(nx):
            v = x[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
            x[i] = v
            if not math.isfinite(v) or abs(v) > x_bound[i]:
                status = 1
                fail_index = i
                fail_value = v
                break
        for i in range(nc):
            v = xc[i] + dt * dxc[i]
            xc[i] = v
            if status == 0 and (not math.isfinite(v) or abs(v) > xc_bound):
                status = 1
                fail_index = nx + i
                fail_value = v
        if status != 0:
            break
    return status, k, fail_index, fail_value, row


run_loop = compile_cached(_loop, _LOOP_SIG, **OPTIONS)


class LoopOutput(NamedTuple):
    """What :func:`run` returns; the arrays hold the logged rows only."""

    status: int
    steps: int
    fail_index: int
    fail_value: float
    T: np.ndarray
    X: np.ndarray
    R: np.ndarray
    U: np.ndarray
    F: np.ndarray
    A: np.ndarray
    XC: np.ndarray


def allocate_log(n_steps: int, log_every: int, nx: int, ref_size: int, nc: int):
    """Log arrays ``T, X, R, U, F, A, XC`` for a run, carved from one buffer.

    One large allocation lets the OS back it with huge pages (numpy asks for them),
    which halves the cost of first touching tens of megabytes of log.
    """
    n_log = n_steps // log_every + 2
    widths = (nx, ref_size, 4, 4, 2, nc)
    buf = np.empty(n_log * (1 + sum(widths)))
    out = [buf[:n_log]]
    start = n_log
    for w in widths:
        out.append(buf[start:start + n_log * w].reshape(n_log, w))
        start += n_log * w
    return out


def run(plant, ctrl, ref, pp, pc, pr, x0, xc0, dt, n_steps, log_every, bounds, ref_size,
        compiled: bool = True) -> LoopOutput:
    """Allocate the log and fly: :data:`run_loop` (compiled kernels) or :func:`_loop` (Python).

    ``compiled=False`` runs the very same loop body uncompiled, for blocks that are
    plain Python callables with the kernel signatures.
    """
    logs = allocate_log(n_steps, log_every, x0.shape[0], ref_size, xc0.shape[0])
    loop = run_loop if compiled else _loop
    status, k, fail_index, fail_value, rows = loop(plant, ctrl, ref, pp, pc, pr, x0, xc0, dt, n_steps,
                                                   log_every, bounds, *logs)
    return LoopOutput(int(status), int(k), int(fail_index), float(fail_value), *(a[:rows] for a in logs))
