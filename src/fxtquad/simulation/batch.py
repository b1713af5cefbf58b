"""Many flights per compiled call, with their metrics accumulated online.

:func:`fly_batch` is what a campaign flies: a list of ``(scenario, controller)`` jobs, each
exactly what :func:`~fxtquad.simulation.simulate` would fly, returned as status, message
and the metrics dict of :func:`fxtquad.metrics.compute_metrics` -- without ever holding a
time series. Flights whose blocks have the same kernels and the same array shapes (in a
campaign: the same controller and grid point) are stacked into one call of the compiled
:func:`_batch`, which flies them one after the other through the engine's own loop in its
metrics mode (:data:`~.engine.MODE_METRICS`): the very same step arithmetic, so every
state is bit for bit the state ``simulate()`` reaches, and the metrics agree with
``compute_metrics`` to 1e-12 relative (:mod:`fxtquad.metrics.online` says why not to the
bit) and bit for bit with ``simulate(..., online_metrics=True)``. At most
:data:`MAX_BATCH` flights are prepared and stacked at once. A flight the accumulator cannot represent exactly (a value beyond the range where
``compute_metrics`` rescales, or non-finite) and a controller that is not compiled are
flown by ``simulate()`` instead, so the answer never depends on which path took it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import types

from ..blocks import (ACTUATOR_FN, CONTROLLER_FN, DISCRETE_FN, MEASURE_FN, OPTIONS, OUTPUT_FN, PLANT_FN,
                      PROJECT_FN, REFERENCE_FN, kernel)
from ..metrics import disturbance_events
from ..metrics.online import ACC_SIZE, finish, metric_params, needs_exact, new_accumulator
from . import engine
from .engine import (_ACTUATOR_AT, _CONTROLLER_AT, _DISCRETE_AT, _MEASURE_AT, _OUTPUT_AT, _PLANT_AT, _PROJECT_AT,
                     _REFERENCE_AT, CMD_SIZE, MODE_LAST, MODE_LOG, MODE_METRICS, N_KERNELS, Y_SIZE, run_loop,
                     event_targets, flight_arrays, log_widths, targeted_size, work_size)
from .result import Status

_vec = types.float64[::1]
_ivec = types.int64[::1]
_mat = types.float64[:, ::1]
_cube = types.float64[:, :, ::1]
#: Columns of the compiled batch's outcome matrix: status, steps, fail index, fail value,
#: then the last logged command u (4) and eq. 7 state y (12).
_OUT_U = 4
_OUT_Y = _OUT_U + CMD_SIZE
OUT_SIZE = _OUT_Y + Y_SIZE
_BATCH_SIG = types.void(
    PLANT_FN, OUTPUT_FN, PROJECT_FN, MEASURE_FN, ACTUATOR_FN, DISCRETE_FN, DISCRETE_FN, DISCRETE_FN, CONTROLLER_FN,
    REFERENCE_FN, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _cube, _ivec,
    types.float64, types.int64, types.int64, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _mat, _ivec, _ivec, _ivec, _mat)


def _batch(plant, output, project, measure, actuator, update, environment, sensor, ctrl, ref,
           PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED, flags, dt, n_steps, log_every,
           T, X, R, U, XC, A, S, XP, MP, EV, ACC, OUT, MODES, K0, KP, WS):
    """Fly flight b of the stacked rows for b = 0 .. B-1; metrics into ``ACC[b]``, outcome into ``OUT[b]``.

    The log arrays have one row (the last logged row is kept there, for the status message).
    Flight b flies in mode ``MODES[b]`` (a campaign: log the last row and fold the metrics)
    from step ``K0[b]``, pausing at step ``KP[b]`` with workspace ``WS[b]`` where its mode
    says so (:data:`~.engine.MODE_PAUSE`); a negative mode skips the flight.
    """
    # one working vector for every flight (they have the same shapes; the largest copies their events need)
    n_evp = 0
    for b in range(X0.shape[0]):
        n_evp = max(n_evp, targeted_size(event_targets(SCHED[b]), PP[b], PA[b]))
    work = np.empty(work_size(X0.shape[1], XA0.shape[1], XC0.shape[1], SE0.shape[1], SS0.shape[1], SA0.shape[1],
                              R.shape[1], A.shape[1], S.shape[1], n_evp, flags))
    for b in range(X0.shape[0]):
        if MODES[b] < 0:
            continue
        status, k, fail_index, fail_value, rows = run_loop(
            plant, output, project, measure, actuator, update, environment, sensor, ctrl, ref,
            PP[b], PA[b], PE[b], PS[b], PC[b], PR[b], X0[b], XA0[b], XC0[b], SE0[b], SS0[b], SA0[b], U0[b], BOUNDS[b],
            SCHED[b], flags, dt, n_steps, log_every, T, X, R, U, XC, A, S, XP, MODES[b], MP[b], EV[b], ACC[b], K0[b], KP[b], WS[b], work)
        OUT[b, 0] = status
        OUT[b, 1] = k
        OUT[b, 2] = fail_index
        OUT[b, 3] = fail_value
        for i in range(CMD_SIZE):
            OUT[b, _OUT_U + i] = U[0, i]
        for i in range(Y_SIZE):
            OUT[b, _OUT_Y + i] = X[0, i]


run_batch = kernel(_batch, _BATCH_SIG, **OPTIONS)


def _batch_at(fns, PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED, flags, dt, n_steps,
              log_every, T, X, R, U, XC, A, S, XP, MP, EV, ACC, OUT, MODES, K0, KP, WS):
    """:func:`_batch` with its kernels given as :func:`~.engine.kernel_addresses` ``fns``."""
    run_batch(_PLANT_AT(fns[0], fns[1]), _OUTPUT_AT(fns[2], fns[3]), _PROJECT_AT(fns[4], fns[5]),
              _MEASURE_AT(fns[6], fns[7]), _ACTUATOR_AT(fns[8], fns[9]), _DISCRETE_AT(fns[10], fns[11]),
              _DISCRETE_AT(fns[12], fns[13]), _DISCRETE_AT(fns[14], fns[15]), _CONTROLLER_AT(fns[16], fns[17]),
              _REFERENCE_AT(fns[18], fns[19]), PP, PA, PE, PS, PC, PR, X0, XA0, XC0, SE0, SS0, SA0, U0, BOUNDS, SCHED,
              flags, dt, n_steps, log_every, T, X, R, U, XC, A, S, XP, MP, EV, ACC, OUT, MODES, K0, KP, WS)


#: :data:`run_batch` with the kernels as one address vector, for callers that fly short segments
#: often (a vectorised learning environment): no per-call address look-up of its kernels.
run_batch_at = kernel(_batch_at, types.void(_ivec, *_BATCH_SIG.args[N_KERNELS:]), **OPTIONS)

#: Most flights prepared and stacked at once (one compiled call or fewer): bounds the memory
#: of a batch, since a 100-s flight with Dryden wind and sensors carries ~6 MB of pre-drawn noise.
MAX_BATCH = 32


@dataclass(frozen=True)
class BatchResult:
    """One flight of a batch: what a campaign stores of it.

    Attributes
    ----------
    status : Status
    message : str
        As :class:`~fxtquad.simulation.SimulationResult` would say it.
    metrics : dict
        :func:`fxtquad.metrics.compute_metrics` of the flight.
    steps : int
        Steps flown.
    path : str
        ``"batch"`` (compiled, metrics online) or ``"simulate"`` (flown by ``simulate()``:
        a Python controller, or metrics the accumulator cannot represent exactly).
    wall_time : float
        Seconds spent on this flight (its share of its batch's compiled call, plus its own
        preparation) [s].
    """

    status: Status
    message: str
    metrics: dict
    steps: int
    path: str
    wall_time: float


class _Out(NamedTuple):  # what describe() reads of a loop's outcome
    status: int
    steps: int
    fail_index: int
    fail_value: float
    U: np.ndarray
    X: np.ndarray


def _key(flight, n_steps, log_every):
    """Flights that may share one compiled call: same kernels, same array shapes, same clock."""
    f = flight
    return (tuple(id(k) for k in f.block_kernels()), tuple(a.shape for a in flight_arrays(f)), tuple(f.flags), f.dt, n_steps,
            log_every, f.aux_size, f.ref_size, len(f.signal_names), f.plant.state_is_output)


def _stack(arrays):
    return np.ascontiguousarray(np.stack([np.asarray(a, dtype=float) for a in arrays]), dtype=float)


def fly_batch(jobs) -> list[BatchResult]:
    """Fly ``(scenario, controller)`` jobs and return their statuses and metrics, in order.

    Each job is what :func:`~fxtquad.simulation.simulate` takes (a scenario name, path or
    :class:`~fxtquad.scenario.Scenario`, and a controller name or object); its result
    equals ``simulate(scenario, controller)``'s status, message and metrics (to 1e-12
    relative; module docstring).

    Raises
    ------
    InputError
        A job that ``simulate()`` would refuse.
    """
    jobs = list(jobs)
    out: list = []
    for start in range(0, len(jobs), MAX_BATCH):  # prepared flights live one slice at a time
        out += _fly_slice(jobs[start:start + MAX_BATCH])
    return out


def _fly_slice(jobs) -> list[BatchResult]:
    from .simulate import prepare

    prepared, groups = [], {}
    for i, (scenario, controller) in enumerate(jobs):
        t0 = time.perf_counter()
        sc, ctrl, flight, python = prepare(scenario, controller)
        prepared.append((sc, ctrl, flight, python, time.perf_counter() - t0))
        if not python and flight.callback is None:  # a Python law: simulate() (its exception, if any, raised)
            groups.setdefault(_key(flight, sc.n_steps, sc.output.log_every), []).append(i)
    results: list = [None] * len(prepared)
    for members in groups.values():
        for i, res in zip(members, _fly_group([prepared[i] for i in members])):
            results[i] = res
    for i, (sc, ctrl, flight, python, prep) in enumerate(prepared):
        if results[i] is None:
            results[i] = _by_simulate(sc, ctrl, prep)
    return results


def _by_simulate(sc, ctrl, prep) -> BatchResult:
    from .simulate import simulate

    t0 = time.perf_counter()
    res = simulate(sc, ctrl, online_metrics=True)
    m = res.metrics
    steps = round(float(res.t[-1]) / res.dt) if len(res.t) else 0
    return BatchResult(res.status, res.message, m, steps, "simulate", prep + time.perf_counter() - t0)


def _fly_group(members) -> list[BatchResult]:
    from .simulate import describe

    sc0, _, f0, _, _ = members[0]
    n_steps, log_every = sc0.n_steps, sc0.output.log_every
    flights = [m[2] for m in members]
    mps, evs = [], []
    for sc, _, f, _, _ in members:
        mp, ev = metric_params(f.vehicle, f.actuator.signals, disturbance_events(sc))
        mps.append(mp)
        evs.append(ev)
    n_ev = max(1, max(len(e) for e in evs))
    EV = np.full((len(members), n_ev), np.inf)
    for b, ev in enumerate(evs):
        EV[b, :len(ev)] = ev
    MP = _stack(mps)
    ACC = new_accumulator(len(members))
    OUT = np.zeros((len(members), OUT_SIZE))
    logs = [np.zeros((1, w)) for w in log_widths(f0)]
    stacked = [_stack(column) for column in zip(*(flight_arrays(f) for f in flights))]
    t0 = time.perf_counter()
    B = len(members)
    modes = np.full(B, MODE_LOG | MODE_LAST | MODE_METRICS, dtype=np.int64)
    run_batch(*f0.kernels(loop=run_batch), *stacked, f0.flags, f0.dt, n_steps, log_every, *logs, MP, EV, ACC, OUT,
              modes, np.zeros(B, dtype=np.int64), np.full(B, -1, dtype=np.int64), np.zeros((B, 0)))
    share = (time.perf_counter() - t0) / len(members)
    out = []
    for b, (sc, ctrl, f, _, prep) in enumerate(members):
        o = OUT[b]
        loop = _Out(int(o[0]), int(o[1]), int(o[2]), float(o[3]), o[None, _OUT_U:_OUT_Y], o[None, _OUT_Y:])
        if needs_exact(ACC[b]):
            out.append(_by_simulate(sc, ctrl, prep + share))
            continue
        status, message, _ = describe(loop, f)
        m = finish(ACC[b], loop.status == engine.STATUS_COMPLETED, MP[b])
        out.append(BatchResult(status, message, m, loop.steps, "batch", prep + share))
    return out


__all__ = ["BatchResult", "fly_batch", "run_batch", "run_batch_at", "OUT_SIZE"]
