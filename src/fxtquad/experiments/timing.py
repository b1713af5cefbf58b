"""Per-step controller compute time, measured in-process (Table 3).

The compiled figure is the median over repeated batches of calls of the kernel from
a compiled loop, on states recorded from a real flight (so branches and magnitudes
are realistic); it includes the indirect-call overhead of the engine, which the
``call overhead`` row (a kernel that does nothing) measures on its own. The Python
figure calls the kernel's Python source (``py_func``) the same way from Python.

On a shared machine one timing says little: :func:`time_interleaved` times several
controllers round after round, one batch each per round (so a change of load hits all of
them alike), and :func:`median_interval` gives a distribution-free interval for a median;
a ratio of two laws is the median of their per-round ratios (:func:`ratio_interval`).
"""

from __future__ import annotations

import math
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
    return {"compiled_us": float(np.median(batches) * 1e6), "compiled_us_min": float(np.min(batches) * 1e6),
            "python_us": python_time(controller, result, vehicle, min(python_calls, n_states))}


def python_time(controller, result, vehicle, calls: int = 300) -> float:
    """Median per-call time [us] of the law's Python source (every helper uncompiled), 3 batches of ``calls``."""
    X, XC, R, T = _samples(result, calls, controller.measured)
    g = controller.params(vehicle)
    py = pure_python(controller.kernel)  # the whole law uncompiled, helpers too
    u = np.zeros(4)
    dxc = np.zeros(XC.shape[1])
    aux = np.zeros(2)
    py_batches = []
    for _ in range(3):
        t0 = time.perf_counter()
        for i in range(calls):
            py(T[i], X[i], XC[i], R[i], g, u, dxc, aux)
        py_batches.append((time.perf_counter() - t0) / calls)
    return float(np.median(py_batches) * 1e6)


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


def median_interval(samples, confidence: float = 0.95) -> tuple[float, float, float]:
    """``(median, low, high)`` of ``samples``: the median and a distribution-free interval for it.

    The interval is the pair of order statistics ``(x_(k), x_(n+1-k))`` with the largest ``k``
    for which ``P(Binomial(n, 1/2) < k) <= (1 - confidence) / 2``: it covers the true median with
    at least ``confidence`` whatever the distribution (independent samples). With fewer than 6
    samples no such ``k`` exists at 95 %, and the interval is the samples' range.
    """
    x = sorted(float(v) for v in samples)
    n = len(x)
    if n == 0:
        return math.nan, math.nan, math.nan
    tail, k, below = (1.0 - confidence) / 2.0, 0, 0.0
    while k < n // 2:
        below += math.comb(n, k) / 2.0 ** n  # P(B < k + 1)
        if below > tail:
            break
        k += 1
    k = max(k, 1)
    return float(np.median(x)), x[k - 1], x[n - k]


def time_interleaved(targets, n_states: int = 1000, reps: int = 50, rounds: int = 7) -> dict[str, list[float]]:
    """Per-call compiled time [us] of several controllers, interleaved: one batch of each per round.

    Parameters
    ----------
    targets : sequence of (str, KernelController, SimulationResult)
        Label, controller and a flight of it (its logged states are the inputs).
    n_states, reps : int
        States per batch and passes over them (a batch is ``n_states * reps`` calls).
    rounds : int
        Batches per controller. Each round times every controller once, in an order rotated by
        one from the round before.

    Returns
    -------
    dict
        Label -> the per-call time of each round [us], in round order.
    """
    prepared = []
    for label, ctrl, run in targets:
        X, XC, R, T = _samples(run, n_states, ctrl.measured)
        g = ctrl.params(run.vehicle)
        _call_many(ctrl.kernel, X, XC, R, T, g, 1)  # compiled and warm
        prepared.append((label, ctrl.kernel, X, XC, R, T, g))
    out = {p[0]: [] for p in prepared}
    for k in range(rounds):
        order = prepared[k % len(prepared):] + prepared[:k % len(prepared)]
        for label, kern, X, XC, R, T, g in order:
            t0 = time.perf_counter()
            _call_many(kern, X, XC, R, T, g, reps)
            out[label].append((time.perf_counter() - t0) / (n_states * reps) * 1e6)
    return out


def ratio_interval(a, b, confidence: float = 0.95) -> dict:
    """The ratio of two interleaved timings (:func:`time_interleaved`, same rounds): per round
    ``a_k / b_k``, their median and :func:`median_interval` (``ratio``, ``low``, ``high``, ``rounds``)."""
    ratios = [x / y for x, y in zip(a, b)]
    med, lo, hi = median_interval(ratios, confidence)
    return {"ratio": med, "low": lo, "high": hi, "rounds": len(ratios), "confidence": confidence}
