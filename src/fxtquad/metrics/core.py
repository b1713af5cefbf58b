"""Metrics: pure functions of a :class:`~fxtquad.simulation.SimulationResult`.

Error convention: e = reference - actual, per axis x, y, z [m] and yaw [rad]
(yaw error wrapped to [-pi, pi)). Statistics are over the logged rows; with
``log_every = 1`` that is every step.

Overflow: squares are taken of values scaled by their largest magnitude, so an RMS of
errors near 1e200 is computed, not overflowed; a statistic that is truly beyond float64
(or of a run that went non-finite) is ``inf``/``NaN``, never a RuntimeWarning.
"""

from __future__ import annotations

import math

import numpy as np
from numba import types

from .._jit import OPTIONS, kernel, vec
from ..layout import PHI, PSI, THETA, X, Y, Z

AXES = ("x", "y", "z", "yaw")
#: Default transient window [s] excluded by the ``*_after`` statistics.
TRANSIENT = 10.0
#: Default settling tolerance on the position error [m] (2 % of the 1 m step of Fig. 13).
SETTLING_TOL = 0.02
#: Band [m] the position error must re-enter (and stay in) after a gust or disturbance step.
RECOVERY_TOL = 0.05
#: Position error [m] beyond which a flight counts as failed.
FAIL_DISTANCE = 2.0
#: Start [s] of the window of ``infeasible_command_share``: the first second (the start from rest) is left out.
COMMAND_GRACE = 1.0


def tracking_errors(result) -> np.ndarray:
    """(N, 4) errors e = ref - actual for x, y, z [m] and yaw [rad]."""
    s = result.states
    r = result.references
    with np.errstate(all="ignore"):  # inf - inf in the last row of a non-finite run is NaN
        e = np.column_stack([r[:, 0] - s[:, X], r[:, 1] - s[:, Y], r[:, 2] - s[:, Z], r[:, 15] - s[:, PSI]])
        e[:, 3] = (e[:, 3] + np.pi) % (2 * np.pi) - np.pi
    return e


#: Magnitudes whose squares and sums of squares cannot overflow or underflow: inside this range
#: no scaling is applied, so ordinary results keep their exact bits (Table 2 must not move).
_SAFE = (1e-140, 1e140)


def _scaled(a: np.ndarray, axis=None):
    """``(scale, a / scale)`` with scale = max |a| where squaring could overflow or underflow, else 1."""
    with np.errstate(all="ignore"):
        mx = np.max(np.abs(a), axis=axis, keepdims=axis is not None)
        safe = (mx >= _SAFE[0]) & (mx <= _SAFE[1])
        scale = np.where(np.isfinite(mx) & (mx > 0) & ~safe, mx, 1.0)
        return scale, a / scale


def rms(a: np.ndarray) -> float:
    """Root mean square of ``a`` without overflow (``a`` scaled by its largest magnitude first).

    Returns NaN for an empty array, ``inf`` if an entry is infinite, NaN if one is NaN.
    """
    a = np.asarray(a, dtype=float)
    if a.size == 0:
        return float("nan")
    scale, b = _scaled(a)
    with np.errstate(all="ignore"):
        return float(scale * np.sqrt(np.mean(b * b)))


def error_stats(e: np.ndarray) -> dict:
    """RMS, mean-absolute and max-absolute of a 1-D error signal (NaN if empty)."""
    if e.size == 0:
        return {"rms": float("nan"), "mae": float("nan"), "max": float("nan")}
    a = np.abs(e)
    with np.errstate(all="ignore"):  # a mean of values near 1e308 overflows to inf, silently
        return {"rms": rms(e), "mae": float(np.mean(a)), "max": float(np.max(a))}


def settling_time(t: np.ndarray, e: np.ndarray, tol: float) -> float:
    """Earliest time after which ``|e| <= tol`` for the rest of the signal [s].

    ``e`` may be (N,) or (N, k) (then the Euclidean norm over k is used). Returns
    ``t[0]`` if the signal never leaves the band and ``inf`` if it ends outside it.
    """
    if e.ndim == 1:
        mag = np.abs(e)
    else:  # a norm without overflow: hypot-style scaling by the row's largest entry
        scale, b = _scaled(e, axis=1)
        with np.errstate(all="ignore"):
            mag = scale[:, 0] * np.sqrt(np.sum(b * b, axis=1))
    outside = np.nonzero(mag > tol)[0]
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    if last == len(t) - 1:
        return float("inf")
    return float(t[last + 1])


def _tilt_kernel(a, b, out):
    for i in range(a.size):
        c = math.cos(a[i]) * math.cos(b[i])
        if c > 1.0:
            c = 1.0
        elif c < -1.0:
            c = -1.0
        out[i] = math.acos(c)  # NaN stays NaN (cos of a non-finite last row)


# The C library's cos and acos, as the compiled loop (and metrics.online) calls them, not numpy's
# ufuncs: numpy dispatches those by CPU (on AVX-512 machines to SIMD code whose last bit differs
# from libm's), which made max_tilt of the same flight differ by an ulp between machines.
_TILT = kernel(_tilt_kernel, types.void(vec, vec, vec), _nrt=False, **OPTIONS)


def tilt_angle(roll, pitch) -> np.ndarray:
    """acos(cos roll cos pitch) elementwise [rad]: the angle of the body z axis from vertical.

    The same on every machine (the C library's cos and acos, see above); NaN where an
    angle is not finite.
    """
    a = np.ascontiguousarray(roll, dtype=float)
    b = np.ascontiguousarray(pitch, dtype=float)
    if a.shape != b.shape:
        raise ValueError(f"tilt_angle: roll {a.shape} and pitch {b.shape} differ in shape")
    out = np.empty(a.shape)
    _TILT(a.reshape(-1), b.reshape(-1), out.reshape(-1))
    return out


def tilt(result) -> np.ndarray:
    """(N,) tilt of the thrust axis from vertical, acos(cos phi cos theta) [rad]."""
    return tilt_angle(result.states[:, PHI], result.states[:, THETA])


def commanded_tilt(result) -> np.ndarray:
    """(N,) tilt of the controller's desired attitude [rad]."""
    a = result.desired_attitude
    return tilt_angle(a[:, 0], a[:, 1])


def control_effort(result) -> float:
    """Integral of the summed squared motor forces, sum_i int F_i^2 dt [N^2 s]."""
    f = result.motor_forces
    if len(f) < 2:
        return 0.0
    scale, b = _scaled(f)  # F^2 of forces near 1e200 would overflow: integrate (F/s)^2, times s^2
    with np.errstate(all="ignore"):
        return float(scale * scale * np.trapezoid(np.sum(b * b, axis=1), result.t))


def infeasible_share(forces: np.ndarray, f_max: float) -> float:
    """Share of rows in which any motor force is below 0, above ``f_max`` or non-finite [0..1]."""
    if len(forces) == 0:
        return float("nan")
    # written as "not feasible" so that a NaN force (non-finite control) counts as infeasible
    bad = ~np.all((forces >= 0.0) & (forces <= f_max), axis=1)
    return float(np.mean(bad))


def saturation_share(commands: np.ndarray, f_min: float | None, f_max: float | None) -> float:
    """Share of rows in which any motor command lies outside ``[f_min, f_max]`` [0..1] (0 for unlimited motors)."""
    if len(commands) == 0:
        return float("nan")
    lo = -np.inf if f_min is None else f_min
    hi = np.inf if f_max is None else f_max
    return float(np.mean(np.any((commands < lo) | (commands > hi), axis=1)))


def disturbance_events(scenario) -> list[float]:
    """Times [s] of the scenario's gust starts, disturbance steps, rotor faults and payload changes, sorted."""
    events = [g.start for g in scenario.wind.gusts]
    for spec in (scenario.disturbance.force, scenario.disturbance.torque):
        if spec is not None and spec.kind == "step":
            events.append(spec.start)
    for table in (getattr(scenario, "faults", None), getattr(scenario, "payload", None)):
        if table is not None:
            events.append(table.start)
    return sorted(set(events))


def recovery_time(t: np.ndarray, e: np.ndarray, events, tol: float = RECOVERY_TOL) -> float:
    """Longest time [s] the position error needs to re-enter ``|e| <= tol`` for good after an event.

    For each event time t_e the window runs to the next event (or the end); the
    recovery is the settling time to ``tol`` within the window minus t_e (0 if the
    error never leaves the band, ``inf`` if it is outside at the window's end).
    ``nan`` without events; ``e`` is (N, 3).
    """
    if not events:
        return float("nan")
    worst = 0.0
    bounds = list(events) + [np.inf]
    for te, tn in zip(bounds[:-1], bounds[1:]):
        w = (t >= te) & (t < tn)
        if not np.any(w):
            continue
        worst = max(worst, settling_time(t[w], e[w], tol) - float(t[w][0]))
    return worst


def compute_metrics(result, transient: float = TRANSIENT, tol: float = SETTLING_TOL) -> dict:
    """All standard metrics as a flat, JSON-ready dict.

    Keys (SI units, rad): ``{axis}_{rms|mae|max}`` whole run and
    ``{axis}_{rms|mae|max}_after`` for t >= ``transient``; ``settling_time_{axis}`` and
    ``settling_time_position`` (norm of the x, y, z error) to ``tol`` (``inf`` for a run that
    did not complete); ``max_tilt``,
    ``max_tilt_after``, ``max_commanded_tilt_after``; ``thrust_min``/``thrust_max``
    [N]; ``motor_force_min``/``motor_force_max`` [N], ``motor_force_min_after``/
    ``motor_force_max_after``; ``infeasible_share`` and ``infeasible_share_after``
    (share of steps with a motor force < 0, > the vehicle's limit or non-finite);
    ``infeasible_command_share`` (the same for the motor *commands*, over the rows with
    t >= COMMAND_GRACE);
    ``control_effort`` [N^2 s] and ``u{i}_rms``; ``transient``, ``settling_tol``,
    ``motor_force_limit``, ``duration`` (flown time); ``saturation_share`` (share of steps
    with a motor command outside the motors' limits), ``recovery_time`` [s] (after gusts,
    disturbance steps, rotor faults and payload changes, to RECOVERY_TOL), ``max_position_error`` [m] and ``failed``
    (did not complete, or the position error exceeded FAIL_DISTANCE), ``position_rms`` and
    ``position_rms_after`` (RMS of the position-error norm) [m]; ``survival_time`` [s] (flown
    before the position error first exceeded FAIL_DISTANCE, or the whole run). Formulas:
    docs/metrics.md.
    """
    t = result.t
    e = tracking_errors(result)
    after = t >= transient
    # a run that did not complete never settled: its last logged rows precede the failure
    done = getattr(result.status, "value", result.status) == "completed"
    m: dict = {"transient": transient, "settling_tol": tol, "duration": float(t[-1] - t[0]) if len(t) else 0.0}
    for j, ax in enumerate(AXES):
        for key, val in error_stats(e[:, j]).items():
            m[f"{ax}_{key}"] = val
        for key, val in error_stats(e[after, j]).items():
            m[f"{ax}_{key}_after"] = val
        m[f"settling_time_{ax}"] = settling_time(t, e[:, j], tol) if done else float("inf")
    m["settling_time_position"] = settling_time(t, e[:, :3], tol) if done else float("inf")
    # RMS of the position-error norm, whole run and after the transient window [m]
    m["position_rms"] = math.hypot(m["x_rms"], m["y_rms"], m["z_rms"])
    m["position_rms_after"] = math.hypot(m["x_rms_after"], m["y_rms_after"], m["z_rms_after"])
    tl = tilt(result)
    ct = commanded_tilt(result)
    f = result.motor_forces
    lim = result.vehicle.force_limit

    def _max(a):
        return float(np.max(a)) if a.size else float("nan")

    def _min(a):
        return float(np.min(a)) if a.size else float("nan")

    m.update({
        "max_tilt": _max(tl), "max_tilt_after": _max(tl[after]),
        "max_commanded_tilt": _max(ct), "max_commanded_tilt_after": _max(ct[after]),
        "thrust_min": _min(result.inputs[:, 0]), "thrust_max": _max(result.inputs[:, 0]),
        "motor_force_min": _min(f), "motor_force_max": _max(f),
        "motor_force_min_after": _min(f[after]), "motor_force_max_after": _max(f[after]),
        "motor_force_limit": lim,
        "infeasible_share": infeasible_share(f, lim), "infeasible_share_after": infeasible_share(f[after], lim),
        "infeasible_command_share": infeasible_share(result.motor_commands[t >= COMMAND_GRACE], lim),
        "control_effort": control_effort(result),
    })
    for i in range(4):
        m[f"u{i + 1}_rms"] = rms(result.inputs[:, i])
    act = getattr(result.vehicle, "actuators", None)
    m["saturation_share"] = (saturation_share(result.motor_commands, act.force_min, act.force_max)
                             if act is not None and act.limited else 0.0)
    sc = result.scenario
    events = disturbance_events(sc) if hasattr(sc, "wind") else []
    m["recovery_tol"] = RECOVERY_TOL
    m["recovery_time"] = recovery_time(t, e[:, :3], events) if done else float("inf")
    if not events:
        m["recovery_time"] = float("nan")
    scale, b = _scaled(e[:, :3], axis=1)
    with np.errstate(all="ignore"):
        dist = scale[:, 0] * np.sqrt(np.sum(b * b, axis=1))
    m["max_position_error"] = _max(dist)
    m["failed"] = bool((not done) or not (m["max_position_error"] <= FAIL_DISTANCE))
    out = np.nonzero(dist > FAIL_DISTANCE)[0]
    m["survival_time"] = float(t[out[0]] - t[0]) if out.size else m["duration"]
    return m
