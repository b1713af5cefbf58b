"""Per-step controller compute time, measured in-process (Table 3).

The compiled figure is the median over repeated batches of calls of the kernel from
a compiled loop, on states recorded from a real flight (so branches and magnitudes
are realistic); it includes the indirect-call overhead of the engine, which the
``call overhead`` row (a kernel that does nothing) measures on its own. The Python
figure calls the kernel's Python source (``py_func``) the same way from Python.
"""

from __future__ import annotations

import time

import numpy as np
from numba import types

from .._jit import CONTROLLER_FN, OPTIONS, jit_controller, kernel, pure_python


def _call_many(ctrl, X, XC, R, T, g, reps):
    n = X.shape[0]
    u = np.zeros(4)
    dxc = np.zeros(XC.shape[1])
    aux = np.zeros(2)
    acc = 0.0
    for _ in range(reps):
        for i in range(n):
            ctrl(T[i], X[i], XC[i], R[i], g, u, dxc, aux)
            acc += u[0]
    return acc


_call_many = kernel(_call_many, types.float64(CONTROLLER_FN, types.float64[:, ::1], types.float64[:, ::1],
                                              types.float64[:, ::1], types.float64[::1], types.float64[::1],
                                              types.int64), **OPTIONS)


@jit_controller
def noop_kernel(t, x, xc, r, g, u, dxc, aux):
    """A controller that does nothing: measures the call overhead alone."""
    u[0] = x[0]


def _samples(result, n, measured=()):
    """n logged rows of a flight: what the law read (the eq. 7 state, then its ``measured`` signals), xc, r, t."""
    from ..codegen.cortex_m4 import law_inputs

    t, x, xc, r = law_inputs(result, n, measured)
    return x, xc, r, t


def time_controller(controller, result, vehicle, n_states: int = 1000, reps: int = 50, repeats: int = 7,
                    python_calls: int = 300) -> dict:
    """Median per-call time of one controller [us], compiled and pure Python.

    Parameters
    ----------
    controller : KernelController
    result : SimulationResult
        A flight of this controller; its logged states are the inputs.
    vehicle : Vehicle
        Nominal model the parameters are packed for.
    """
    X, XC, R, T = _samples(result, n_states, controller.measured)
    g = controller.params(vehicle)
    _call_many(controller.kernel, X, XC, R, T, g, 1)
    batches = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _call_many(controller.kernel, X, XC, R, T, g, reps)
        batches.append((time.perf_counter() - t0) / (n_states * reps))
    py = pure_python(controller.kernel)  # the whole law uncompiled, helpers too
    u = np.zeros(4)
    dxc = np.zeros(XC.shape[1])
    aux = np.zeros(2)
    py_batches = []
    m = min(python_calls, n_states)
    for _ in range(3):
        t0 = time.perf_counter()
        for i in range(m):
            py(T[i], X[i], XC[i], R[i], g, u, dxc, aux)
        py_batches.append((time.perf_counter() - t0) / m)
    return {"compiled_us": float(np.median(batches) * 1e6), "compiled_us_min": float(np.min(batches) * 1e6),
            "python_us": float(np.median(py_batches) * 1e6)}


def call_overhead(result, n_states: int = 1000, reps: int = 50, repeats: int = 7) -> float:
    """Median per-call time of :func:`noop_kernel` [us] on the same harness."""
    X, XC, R, T = _samples(result, n_states)
    XC = np.zeros((len(X), 0))
    g = np.zeros(1)
    _call_many(noop_kernel, X, XC, R, T, g, 1)
    b = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _call_many(noop_kernel, X, XC, R, T, g, reps)
        b.append((time.perf_counter() - t0) / (n_states * reps))
    return float(np.median(b) * 1e6)
