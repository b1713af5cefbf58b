"""The simulation engine: fixed-step RK4 with a zero-order-held input.

One loop serves every plant, controller and reference: they enter as compiled
first-class functions (signatures in :mod:`fxtquad._jit`), so the loop is compiled
and cached on disk once. The very same loop body runs uncompiled
(``run_loop.py_func``) when any block is plain Python; that is the slow path, and it
gives the same numbers for the same law.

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

import numpy as np
from numba import njit, types

from .._jit import CONTROLLER_FN, OPTIONS, PLANT_FN, REFERENCE_FN
from ..plant.quadrotor import motor_forces

STATUS_COMPLETED = 0
STATUS_DIVERGED = 1
STATUS_CONTROL_NON_FINITE = 2

#: bounds vector layout: |position| m, |velocity| m/s, |angle| rad, |rate| rad/s, |controller state|
N_BOUNDS = 5

_vec = types.float64[::1]
_mat = types.float64[:, ::1]
_LOOP_SIG = types.Tuple((types.int64, types.int64, types.int64, types.int64, _vec,
                         _mat, _mat, _mat, _mat, _mat, _mat, _vec))(
    PLANT_FN, CONTROLLER_FN, REFERENCE_FN, _vec, _vec, _vec, _vec, _vec,
    types.float64, types.int64, types.int64, _vec, types.int64)

# state index -> bound slot (paper order: phi dphi theta dtheta psi dpsi z dz x dx y dy)
_BOUND_SLOT = np.array([2, 3, 2, 3, 2, 3, 0, 1, 0, 1, 0, 1], dtype=np.int64)


def _loop(plant, ctrl, ref, pp, pc, pr, x0, xc0, dt, n_steps, log_every, bounds, ref_size):
    nx = x0.shape[0]
    nc = xc0.shape[0]
    n_log = n_steps // log_every + 2
    T = np.empty(n_log)
    X = np.empty((n_log, nx))
    R = np.empty((n_log, ref_size))
    U = np.empty((n_log, 4))
    F = np.empty((n_log, 4))
    A = np.empty((n_log, 2))
    XC = np.empty((n_log, nc))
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
    fail = np.full(1, np.nan)
    larm = pp[4]
    status = 0
    fail_index = -1
    row = 0
    k = 0
    half = 0.5 * dt
    while True:
        t = k * dt
        ref(t, pr, r)
        ctrl(t, x, xc, r, pc, u, dxc, aux)
        finite_u = True
        for i in range(4):
            if not math.isfinite(u[i]):
                finite_u = False
        motor_forces(u, larm, f)
        if k % log_every == 0 or k == n_steps or not finite_u:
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
        for i in range(nx):
            xs[i] = x[i] + half * k1[i]
        plant(t + half, xs, u, pp, k2)
        for i in range(nx):
            xs[i] = x[i] + half * k2[i]
        plant(t + half, xs, u, pp, k3)
        for i in range(nx):
            xs[i] = x[i] + dt * k3[i]
        plant(t + dt, xs, u, pp, k4)
        for i in range(nx):
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for i in range(nc):
            xc[i] += dt * dxc[i]
        k += 1
        # divergence check: plant state first, then controller state
        for i in range(nx):
            v = x[i]
            if not math.isfinite(v) or abs(v) > bounds[_BOUND_SLOT[i]]:
                status = 1
                fail_index = i
                fail[0] = v
                break
        if status == 0:
            for i in range(nc):
                v = xc[i]
                if not math.isfinite(v) or abs(v) > bounds[4]:
                    status = 1
                    fail_index = nx + i
                    fail[0] = v
                    break
        if status != 0:
            break
    return status, k, fail_index, row, T, X, R, U, F, A, XC, fail


run_loop = njit(_LOOP_SIG, **OPTIONS)(_loop)
