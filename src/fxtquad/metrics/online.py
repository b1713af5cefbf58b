"""The standard metrics accumulated online, row by row, inside the compiled loop.

A campaign flies thousands of flights and keeps only their metrics; holding each
flight's time series to compute them afterwards (:func:`~.core.compute_metrics`) costs
memory and time. The engine instead folds every row it would have logged into a small
accumulator (:func:`accumulate`, called at exactly the rows ``log_every`` selects, the
last row and the failing row included), and :func:`finish` turns it into the same
dict :func:`~.core.compute_metrics` returns for the logged result.

The two agree to float64 rounding, not bit for bit: sums are compensated (Knuth's TwoSum)
where numpy sums pairwise (tilts are bit for bit: both take the C library's cos and acos).
tests/test_batch.py holds them to 1e-12 relative on completed, diverged,
disturbed and motor-limited flights. Where :func:`~.core.compute_metrics` rescales to
avoid overflow (magnitudes beyond 1e140 or below 1e-140) or sees a non-finite value,
the accumulator raises its ``exact`` flag instead of imitating it, and the caller
recomputes that flight from its time series (:func:`fxtquad.simulation.batch.fly_batch`
does), so every stored number is the reference definition's.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from numba import types

from ..layout import PHI, PSI, REF, THETA, X, Y, Z
from .._jit import OPTIONS, f8, jit_helper, kernel, vec
from .core import AXES, COMMAND_GRACE, FAIL_DISTANCE, RECOVERY_TOL, SETTLING_TOL, TRANSIENT, _SAFE

#: Metric parameters (the ``mp`` vector): transient window [s], settling and recovery bands
#: [m], motor-force limit [N], command limits [N] and whether they apply, the index of the
#: actual forces f1..f4 and of the commands f1_cmd..f4_cmd in the actuator's signals, the
#: number of disturbance events (their times are the ``ev`` vector), and the start [s] of the
#: window of ``infeasible_command_share``.
PARAM_FIELDS = ("transient", "tol", "recovery_tol", "force_limit", "sat_on", "sat_lo", "sat_hi", "f1", "fc", "n_ev",
                "command_grace")
P = namedtuple("MetricParams", PARAM_FIELDS)(*range(len(PARAM_FIELDS)))


def _acc_fields():
    names = ["rows", "rows_after", "t_first", "t_last", "exact"]
    for ax in AXES:  # e^2 and |e| sums (value, compensation) before / after the transient, max |e|
        names += [f"{ax}_{w}" for w in ("sq", "sqc", "sq_a", "sqc_a", "ab", "abc", "ab_a", "abc_a", "mx", "mx_a")]
    for ax in AXES + ("position",):  # settling: pending (last row outside the band), settling time
        names += [f"pend_{ax}", f"settle_{ax}"]
    names += ["cos_tilt", "cos_tilt_a", "cos_ctilt", "cos_ctilt_a", "thrust_min", "thrust_max",
              "f_min", "f_max", "f_min_a", "f_max_a", "infeasible", "infeasible_a",
              "effort", "effortc", "g_prev", "t_prev", "saturated", "dist_max", "f_mx", "cmd_rows", "cmd_infeasible", "t_out"]
    names += [f"u{i}_{w}" for i in range(4) for w in ("sq", "sqc", "mx")]
    # recovery: window index (events passed), its first row time, pending, settling time, rows seen, worst
    names += ["w_index", "w_t0", "w_pend", "w_settle", "w_rows", "worst"]
    return tuple(names)


ACC_FIELDS = _acc_fields()
A = namedtuple("Accumulator", ACC_FIELDS)(*range(len(ACC_FIELDS)))
ACC_SIZE = len(ACC_FIELDS)
_AX0 = A.y_sq - A.x_sq  # stride between the axes' blocks
_LO, _HI = _SAFE


def new_accumulator(n: int = 1) -> np.ndarray:
    """``n`` empty accumulators, shape (n, ACC_SIZE)."""
    acc = np.zeros((n, ACC_SIZE))
    for name in ("cos_tilt", "cos_tilt_a", "cos_ctilt", "cos_ctilt_a", "thrust_min", "f_min", "f_min_a", "t_out"):
        acc[:, getattr(A, name)] = np.inf
    for name in ("thrust_max", "f_max", "f_max_a", "dist_max", "f_mx"):
        acc[:, getattr(A, name)] = -np.inf
    for ax in AXES:
        acc[:, getattr(A, f"{ax}_mx")] = -np.inf
        acc[:, getattr(A, f"{ax}_mx_a")] = -np.inf
    for i in range(4):
        acc[:, getattr(A, f"u{i}_mx")] = -np.inf
    return acc


def metric_params(vehicle, actuator_signals, events, transient: float = TRANSIENT, tol: float = SETTLING_TOL):
    """``(mp, ev)`` for a flight: the metric parameters and the event times [s].

    Parameters
    ----------
    vehicle : Vehicle
        The flown vehicle (its motor-force limit and actuator limits).
    actuator_signals : tuple of str
        The actuator block's signal names (``f1..f4`` and, for real motors, ``f1_cmd..``).
    events : sequence of float
        Gust starts and disturbance steps [s] (:func:`~.core.disturbance_events`).
    """
    mp = np.zeros(len(PARAM_FIELDS))
    mp[P.transient] = transient
    mp[P.tol] = tol
    mp[P.recovery_tol] = RECOVERY_TOL
    mp[P.force_limit] = vehicle.force_limit
    act = getattr(vehicle, "actuators", None)
    if act is not None and act.limited:
        mp[P.sat_on] = 1.0
        mp[P.sat_lo] = -np.inf if act.force_min is None else act.force_min
        mp[P.sat_hi] = np.inf if act.force_max is None else act.force_max
    names = tuple(actuator_signals)
    mp[P.f1] = names.index("f1")
    mp[P.fc] = names.index("f1_cmd") if "f1_cmd" in names else names.index("f1")
    ev = np.array(sorted(set(float(e) for e in events)), dtype=float)
    mp[P.n_ev] = len(ev)
    mp[P.command_grace] = COMMAND_GRACE
    return mp, ev


@jit_helper
def _add(acc, i, v):
    """Compensated ``acc[i] += v``: Knuth's branch-free TwoSum, the rounding error gathered in ``acc[i + 1]``."""
    s = acc[i]
    t = s + v
    bp = t - s
    acc[i + 1] += (s - (t - bp)) + (v - bp)
    acc[i] = t


#: Margin [-] on the cheap lower bound of cos(a) cos(b) below which the exact product is formed.
_COS_MARGIN = 1e-9


@jit_helper
def _cos_min(m, a, b):
    """``min(m, clip(cos a cos b, -1, 1))`` (NaN if the product is not finite), forming the cosines
    only when the row can lower the minimum: (1 - a^2/2)(1 - b^2/2) <= cos a cos b for |a|, |b| <=
    sqrt 2, so a row whose bound (less a margin far above its rounding) is not below m cannot."""
    if abs(a) <= 1.4 and abs(b) <= 1.4 and (1.0 - 0.5 * a * a) * (1.0 - 0.5 * b * b) - _COS_MARGIN >= m:
        return m
    c = min(max(math.cos(a) * math.cos(b), -1.0), 1.0)
    if not math.isfinite(c):
        return math.nan
    return c if c < m else m


_TWO_PI = 2.0 * math.pi


@jit_helper
def _wrapped(d):
    """``(d + pi) % (2 pi) - pi`` as compute_metrics writes it, without the modulo when d + pi is in [0, 2 pi)."""
    a = d + math.pi
    if 0.0 <= a < _TWO_PI:
        return a - math.pi
    return a % _TWO_PI - math.pi


@jit_helper
def _unsafe(v):
    """Whether squaring ``v`` leaves the range where compute_metrics does not rescale (or v is not finite)."""
    a = abs(v)
    return not a <= _HI


@jit_helper
def _settle(acc, ip, t, outside):
    """One row of a settling time: ``acc[ip]`` pending, ``acc[ip + 1]`` the time."""
    if acc[ip] != 0.0:
        acc[ip + 1] = t
    acc[ip] = 1.0 if outside else 0.0


@jit_helper
def _close_window(acc):
    if acc[A.w_index] > 0.0 and acc[A.w_rows] > 0.0:
        rec = math.inf if acc[A.w_pend] != 0.0 else acc[A.w_settle] - acc[A.w_t0]
        if rec > acc[A.worst]:
            acc[A.worst] = rec


def accumulate(t, y, r, u, aux, sig, mp, ev, acc):
    """Fold one logged row into ``acc`` (see :func:`finish` for what it becomes).

    Parameters
    ----------
    t : float
        Row time [s].
    y : (12,) ndarray
        The eq. 7 state.
    r : (18,) ndarray
        The reference.
    u : (4,) ndarray
        The controller's command.
    aux : ndarray
        The controller's auxiliary output (desired roll and pitch first) [rad].
    sig : ndarray
        The actuator's signals (motor forces and commands) [N].
    mp, ev : ndarray
        From :func:`metric_params`.
    acc : (ACC_SIZE,) ndarray
        Updated in place.
    """
    after = t >= mp[P.transient]
    if acc[A.rows] == 0.0:
        acc[A.t_first] = t
        for j in range(5):
            acc[A.settle_x + 2 * j] = t
    acc[A.rows] += 1.0
    if after:
        acc[A.rows_after] += 1.0
    tol = mp[P.tol]
    exact = False
    e0 = r[REF.x] - y[X]
    e1 = r[REF.y] - y[Y]
    e2 = r[REF.z] - y[Z]
    e3 = _wrapped(r[REF.yaw] - y[PSI])
    for j in range(4):
        e = e0 if j == 0 else (e1 if j == 1 else (e2 if j == 2 else e3))
        exact = exact or _unsafe(e)
        b = A.x_sq + j * _AX0
        a = abs(e)
        if after:
            _add(acc, b + 2, e * e)
            _add(acc, b + 6, a)
            if a > acc[b + 9]:
                acc[b + 9] = a
        else:
            _add(acc, b, e * e)
            _add(acc, b + 4, a)
            if a > acc[b + 8]:
                acc[b + 8] = a
        _settle(acc, A.pend_x + 2 * j, t, a > tol)
    # position-error norm (compute_metrics rescales a row whose largest entry is below 1e-140)
    rowmax = max(abs(e0), max(abs(e1), abs(e2)))
    if rowmax > 0.0 and rowmax < _LO:
        exact = True
    dist = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2)
    _settle(acc, A.pend_position, t, dist > tol)
    if dist > acc[A.dist_max]:
        acc[A.dist_max] = dist
    if dist > FAIL_DISTANCE and acc[A.t_out] == math.inf:  # the first row beyond the failure distance
        acc[A.t_out] = t
    # tilt of the thrust axis and of the commanded attitude: the largest is acos of the smallest cosine
    it = A.cos_tilt_a if after else A.cos_tilt
    ic = A.cos_ctilt_a if after else A.cos_ctilt
    ct = _cos_min(acc[it], y[PHI], y[THETA])
    cc = _cos_min(acc[ic], aux[0], aux[1])
    if not (math.isfinite(ct) and math.isfinite(cc)):
        exact = True
    acc[it] = ct
    acc[ic] = cc
    acc[A.thrust_min] = min(acc[A.thrust_min], u[0])
    acc[A.thrust_max] = max(acc[A.thrust_max], u[0])
    for i in range(4):
        ui = u[i]
        exact = exact or _unsafe(ui)
        _add(acc, A.u0_sq + 3 * i, ui * ui)
        if abs(ui) > acc[A.u0_mx + 3 * i]:
            acc[A.u0_mx + 3 * i] = abs(ui)
    # motor forces: extremes, feasibility, effort (trapezoid of sum F_i^2), commands outside the limits
    f1 = int(mp[P.f1])
    fc = int(mp[P.fc])
    lim = mp[P.force_limit]
    g = 0.0
    feasible = True
    cmd_feasible = True
    sat = False
    for i in range(4):
        f = sig[f1 + i]
        exact = exact or _unsafe(f)
        g += f * f
        if abs(f) > acc[A.f_mx]:
            acc[A.f_mx] = abs(f)
        if not (f >= 0.0 and f <= lim):
            feasible = False
        if after:
            acc[A.f_min_a] = min(acc[A.f_min_a], f)
            acc[A.f_max_a] = max(acc[A.f_max_a], f)
        else:
            acc[A.f_min] = min(acc[A.f_min], f)
            acc[A.f_max] = max(acc[A.f_max], f)
        c = sig[fc + i]
        if c < mp[P.sat_lo] or c > mp[P.sat_hi]:
            sat = True
        if not (c >= 0.0 and c <= lim):
            cmd_feasible = False
    if not feasible:
        acc[A.infeasible] += 1.0
        if after:
            acc[A.infeasible_a] += 1.0
    if t >= mp[P.command_grace]:
        acc[A.cmd_rows] += 1.0
        if not cmd_feasible:
            acc[A.cmd_infeasible] += 1.0
    if sat:
        acc[A.saturated] += 1.0
    if acc[A.rows] > 1.0:
        _add(acc, A.effort, (t - acc[A.t_prev]) * (g + acc[A.g_prev]) / 2.0)
    acc[A.g_prev] = g
    acc[A.t_prev] = t
    # recovery after events: windows [ev_i, ev_i+1), each a settling time to the recovery band
    n_ev = int(mp[P.n_ev])
    while int(acc[A.w_index]) < n_ev and ev[int(acc[A.w_index])] <= t:
        _close_window(acc)
        acc[A.w_index] += 1.0
        acc[A.w_rows] = 0.0
        acc[A.w_pend] = 0.0
    if acc[A.w_index] > 0.0:
        if acc[A.w_rows] == 0.0:
            acc[A.w_t0] = t
            acc[A.w_settle] = t
        acc[A.w_rows] += 1.0
        _settle(acc, A.w_pend, t, dist > mp[P.recovery_tol])
    acc[A.t_last] = t
    if exact:
        acc[A.exact] = 1.0


# compiled as its own function, not inlined into the loop: inlined, it costs the loop ~30 ns more
# per row (register pressure in the loop body; measured with benchmarks/bench_campaign.py)
accumulate = kernel(accumulate, types.void(f8, vec, vec, vec, vec, vec, vec, vec, vec), _nrt=False, **OPTIONS)


def needs_exact(acc: np.ndarray) -> bool:
    """Whether :func:`finish` would differ from compute_metrics (rescaling or non-finite values):
    the flight's metrics must then come from its time series."""
    if acc[A.exact] != 0.0:
        return True
    groups = [max(acc[A.x_mx + j * _AX0], acc[A.x_mx_a + j * _AX0]) for j in range(4)]
    groups += [acc[A.x_mx_a + j * _AX0] for j in range(4)]
    groups += [acc[A.u0_mx + 3 * i] for i in range(4)]
    groups.append(acc[A.f_mx])
    return any(0.0 < g < _LO for g in groups if math.isfinite(g))


def _total(acc, i):
    return (acc[i] + acc[i + 1])


def finish(acc: np.ndarray, completed: bool, mp: np.ndarray) -> dict:
    """The metrics dict of :func:`~.core.compute_metrics` from an accumulator.

    Parameters
    ----------
    acc : (ACC_SIZE,) ndarray
    completed : bool
        Whether the flight completed (settling and recovery times are inf otherwise).
    mp : ndarray
        The flight's metric parameters (:func:`metric_params`).
    """
    n = acc[A.rows]
    na = acc[A.rows_after]
    nan = math.nan
    m: dict = {"transient": float(mp[P.transient]), "settling_tol": float(mp[P.tol]),
               "duration": float(acc[A.t_last] - acc[A.t_first]) if n else 0.0}
    for j, ax in enumerate(AXES):
        b = A.x_sq + j * _AX0
        sq_b, sq_a = _total(acc, b), _total(acc, b + 2)
        ab_b, ab_a = _total(acc, b + 4), _total(acc, b + 6)
        mx_b, mx_a = acc[b + 8], acc[b + 9]
        if n:
            m[f"{ax}_rms"] = float(math.sqrt((sq_b + sq_a) / n))
            m[f"{ax}_mae"] = float((ab_b + ab_a) / n)
            m[f"{ax}_max"] = float(max(mx_b, mx_a))
        else:
            m[f"{ax}_rms"] = m[f"{ax}_mae"] = m[f"{ax}_max"] = nan
        if na:
            m[f"{ax}_rms_after"] = float(math.sqrt(sq_a / na))
            m[f"{ax}_mae_after"] = float(ab_a / na)
            m[f"{ax}_max_after"] = float(mx_a)
        else:
            m[f"{ax}_rms_after"] = m[f"{ax}_mae_after"] = m[f"{ax}_max_after"] = nan
        m[f"settling_time_{ax}"] = _settled(acc, A.pend_x + 2 * j) if completed else math.inf
    m["settling_time_position"] = _settled(acc, A.pend_position) if completed else math.inf
    m["position_rms"] = math.hypot(m["x_rms"], m["y_rms"], m["z_rms"])
    m["position_rms_after"] = math.hypot(m["x_rms_after"], m["y_rms_after"], m["z_rms_after"])

    def _acos(c):
        return math.acos(c) if math.isfinite(c) else nan

    m["max_tilt"] = _acos(min(acc[A.cos_tilt], acc[A.cos_tilt_a])) if n else nan
    m["max_tilt_after"] = _acos(acc[A.cos_tilt_a]) if na else nan
    m["max_commanded_tilt"] = _acos(min(acc[A.cos_ctilt], acc[A.cos_ctilt_a])) if n else nan
    m["max_commanded_tilt_after"] = _acos(acc[A.cos_ctilt_a]) if na else nan
    m["thrust_min"] = float(acc[A.thrust_min]) if n else nan
    m["thrust_max"] = float(acc[A.thrust_max]) if n else nan
    m["motor_force_min"] = float(min(acc[A.f_min], acc[A.f_min_a])) if n else nan
    m["motor_force_max"] = float(max(acc[A.f_max], acc[A.f_max_a])) if n else nan
    m["motor_force_min_after"] = float(acc[A.f_min_a]) if na else nan
    m["motor_force_max_after"] = float(acc[A.f_max_a]) if na else nan
    m["motor_force_limit"] = float(mp[P.force_limit])
    m["infeasible_share"] = float(acc[A.infeasible] / n) if n else nan
    m["infeasible_share_after"] = float(acc[A.infeasible_a] / na) if na else nan
    nc = acc[A.cmd_rows]
    m["infeasible_command_share"] = float(acc[A.cmd_infeasible] / nc) if nc else nan
    m["control_effort"] = float(_total(acc, A.effort)) if n >= 2 else 0.0
    for i in range(4):
        m[f"u{i + 1}_rms"] = float(math.sqrt(_total(acc, A.u0_sq + 3 * i) / n)) if n else nan
    m["saturation_share"] = (float(acc[A.saturated] / n) if n else nan) if mp[P.sat_on] else 0.0
    m["recovery_tol"] = RECOVERY_TOL
    if int(mp[P.n_ev]) == 0:
        m["recovery_time"] = nan
    elif not completed:
        m["recovery_time"] = math.inf
    else:
        last = acc.copy()
        _close_window.py_func(last)
        m["recovery_time"] = float(last[A.worst])
    m["max_position_error"] = float(acc[A.dist_max]) if n else nan
    m["failed"] = bool((not completed) or not (m["max_position_error"] <= FAIL_DISTANCE))
    m["survival_time"] = float(acc[A.t_out] - acc[A.t_first]) if acc[A.t_out] != math.inf else m["duration"]
    return m


def _settled(acc, ip) -> float:
    return math.inf if acc[ip] != 0.0 else float(acc[ip + 1])


__all__ = ["ACC_FIELDS", "ACC_SIZE", "PARAM_FIELDS", "accumulate", "finish", "metric_params", "needs_exact",
           "new_accumulator"]
