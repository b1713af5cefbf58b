"""Beyond the paper, with a disturbance observer: what the ``-do`` laws remove, and how fast observers settle.

Reads the "Beyond the paper" conditions (:mod:`.beyond`, where the observer laws ``fxt-ibs-do``,
``fxt-ibs-sat-do``, ``fxt-ibs-fxo`` and ``fxt-ibs-sat-fxo`` fly beside every other controller) and adds:

* the **settling time against the initial estimation error** over six decades, for the
  smooth ESO (:mod:`fxtquad.control.observer`) and the fixed-time observer
  (:mod:`fxtquad.control.fxo`), each channel fed with the exact rate of a constant
  disturbance on the engine's step (:func:`open_loop_errors`, :func:`settling_table`);

* the **wind target** -- on ``wind-limited`` (preset ``paper-limited``, 3 m/s mean wind,
  moderate Dryden turbulence, drag): is ``fxt-ibs-sat-do``'s position RMS after the transient
  at least :data:`WIND_RATIO` times lower than ``fxt-ibs-sat``'s and lower than every other
  controller's? Measured on the median over seeds; stated met or not with the numbers;
* the **estimate against truth** under wind: the observer's force estimate ``dhat_*`` against
  the aerodynamic force the plant applied (its drag model evaluated on the logged states
  and wind, :func:`fxtquad.plant.quadrotor.drag_force`, plus any external force ``fd_*``);
* for every condition, the ``-do`` law's position RMS against its base law's (the share of
  the error the observer removes);
* the wind ratio outside the gusts as a **curve over the window** left out after each gust
  (:func:`gust_window_curve`), instead of one window chosen after the fact.
"""

from __future__ import annotations

import math

import numpy as np

from ..control.fxo import FD, FxoGains, fxo_channel, fxo_vector
from ..control.fxo import settling_bound as fxo_bound
from ..control.observer import OD, ObserverGains, eso_channel, observer_vector
from ..control.observer import settling_bound as eso_bound
from ..metrics.core import TRANSIENT
from ..plant.quadrotor import drag_force
from ..plant.vehicle import PRESETS
from ..reporting.format import num

#: Initial estimation errors of the settling table: disturbance errors [m/s^2] (a step of
#: that size met on the measurement) and rate errors [m/s] (the disturbance known).
SETTLING_ERRORS = (1e-2, 1e-1, 1.0, 1e1, 1e2, 1e3, 1e4)
#: Settled: ``|d - d_hat|`` below this for good [m/s^2] (under every initial error of the table).
SETTLING_TOL = 1e-4
#: Length of each open-loop run [s] and the engine's step [s].
SETTLING_DURATION = 3.0
SETTLING_DT = 1e-3
#: Past this error [m/s^2 or m/s] (or non-finite) an open-loop run counts as diverged.
DIVERGED = 1e12
#: Windows left out after each gust for the wind ratio [s].
GUST_WINDOWS = (0.0, 0.5, 1.0, 2.0, 3.0, 5.0, 10.0)


def _v(t):
    """The model acceleration of the open-loop runs [m/s^2] (any known signal: the observer subtracts it)."""
    return 0.3 * math.sin(3.0 * t)


def open_loop_errors(observer: str, disturbance, rate_error: float = 0.0, dhat0: float = 0.0, *,
                     dt: float = SETTLING_DT, duration: float = SETTLING_DURATION, gains=None, vehicle=None,
                     channel: str = "pos"):
    """``d - d_hat`` [m/s^2] of one channel of one observer, fed with the exact rate.

    The channel ``w' = v + d`` is integrated exactly: ``v_k = 0.3 sin(3 t_k)`` m/s^2, known
    to the observer, is held over each step (as the engine holds the input), ``d`` enters
    through its integral. The observer takes steps of ``dt`` exactly as the engine
    advances it (``xc += dt * dxc``), the fixed-time one's implicit step built for ``dt``.

    Parameters
    ----------
    observer : {"eso", "fxo"}
        The smooth ESO (:mod:`fxtquad.control.observer`) or the fixed-time observer
        (:mod:`fxtquad.control.fxo`).
    disturbance : float or callable
        ``d`` [m/s^2], or ``(d(t), w_d(t))``: a function of t returning the disturbance
        and its integral from 0 (the rate it adds).
    rate_error : float
        Initial ``w - w_hat`` [m/s].
    dhat0 : float
        Initial estimate [m/s^2].
    dt, duration : float
        Step and length [s].
    gains : ObserverGains or FxoGains, optional
    vehicle : Vehicle, optional
        Nominal model (its mass or roll inertia scales the estimate; default ``paper``).
    channel : {"pos", "att"}
        The x channel (position gains, m/s and m/s^2) or the roll channel (attitude
        gains, rad/s and rad/s^2).

    Returns
    -------
    t, err : (N,) arrays
        Time [s] and ``d - d_hat`` at each step (the estimate the law would use).
    """
    veh = vehicle or PRESETS["paper"]
    mass = veh.m if channel == "pos" else veh.Jx
    if callable(disturbance):
        dist = disturbance
    else:
        d_const = float(disturbance)
        dist = lambda t: (d_const, d_const * t)  # noqa: E731
    n = int(round(duration / dt))
    ts = np.arange(n) * dt
    err = np.empty(n)
    held = np.concatenate([[0.0], np.cumsum([dt * _v(t) for t in ts[:-1]])])  # the held inputs' share of w
    w_of = lambda k: held[k] + dist(ts[k])[1]  # noqa: E731
    if observer == "fxo":
        gn = (gains or FxoGains()).model_copy(update={"fxo_period": dt})
        g = fxo_vector(gn, veh)
        b = FD.pos_a1 if channel == "pos" else FD.att_a1
        chan = fxo_channel.py_func
        p, q = w_of(0) - rate_error, dhat0 * mass
        for k in range(n):
            t = ts[k]
            dh, dp, dq = chan(w_of(k), p, q, mass, 1.0 / mass, g, b)
            err[k] = dist(t)[0] - dh / mass
            p, q = p + dt * (dp + _v(t)), q + dt * dq
            if not abs(err[k]) < DIVERGED:
                err[k:] = math.inf
                break
    elif observer == "eso":
        g = observer_vector(gains or ObserverGains(), veh)
        b = OD.pos_l1 if channel == "pos" else OD.att_l1
        chan = eso_channel.py_func
        wh, dh, dr = w_of(0) - rate_error, dhat0 * mass, 0.0
        for k in range(n):
            t = ts[k]
            err[k] = dist(t)[0] - dh / mass
            if not (abs(err[k]) < DIVERGED and abs(wh) < DIVERGED):
                err[k:] = math.inf
                break
            a, bdot, c = chan(w_of(k) - wh, _v(t), dh, dr, mass, 1.0 / mass, g, b)
            wh, dh, dr = wh + dt * a, dh + dt * bdot, dr + dt * c
    else:
        raise ValueError(f"observer must be 'eso' or 'fxo', got {observer!r}")
    return ts, err


def settled_after(ts, err, tol: float, dt: float = SETTLING_DT) -> float:
    """Time [s] after which ``|err| <= tol`` for good: 0 if always, ``inf`` if not by the end."""
    out = ~(np.abs(err) <= tol)
    if not out.any():
        return 0.0
    last = int(np.nonzero(out)[0][-1])
    return math.inf if last == len(err) - 1 else float(ts[last] + dt)


def settling_table(errors=SETTLING_ERRORS, tol: float = SETTLING_TOL) -> dict:
    """Settling time of each observer against the initial error (see :data:`SETTLING_ERRORS`).

    Returns
    -------
    dict
        ``rows``: per initial error and kind (``disturbance``: ``d = e0``, the observer on the
        measurement with ``d_hat = 0``; ``rate``: ``w - w_hat = e0``, ``d = d_hat = 1``) the
        settling time [s] of ``eso`` and ``fxo`` (``inf``: not settled in
        :data:`SETTLING_DURATION`; ``nan`` with ``diverged``: the explicit step blew up);
        ``bounds``: the fixed-time observer's bound and the ESO's own bound for each row.
    """
    rows = []
    for kind in ("disturbance", "rate"):
        for e0 in errors:
            d, e1 = (e0, 0.0) if kind == "disturbance" else (1.0, e0)
            dhat0 = 0.0 if kind == "disturbance" else 1.0
            row = {"kind": kind, "e0": e0, "eso_bound": eso_bound(rate_error=e1, disturbance_error=abs(d - dhat0),
                                                                  tolerance=tol)}
            for obs in ("eso", "fxo"):
                ts, err = open_loop_errors(obs, d, e1, dhat0)
                diverged = not np.isfinite(err[-1])
                row[obs] = math.nan if diverged else settled_after(ts, err, tol)
                row[obs + "_diverged"] = bool(diverged)
            rows.append(row)
    return {"tolerance": tol, "dt": SETTLING_DT, "duration": SETTLING_DURATION, "fxo_bound": fxo_bound(),
            "rows": rows}


def gust_window_curve(do_run, base_run, authority: float, skip: float = TRANSIENT, windows=GUST_WINDOWS) -> dict:
    """Position RMS of two flights outside the ``W`` seconds after each gust, for each window ``W``.

    A gust sample is one where the horizontal force the plant felt (drag + external,
    :func:`true_force`) exceeds ``authority`` [N] in either flight; both flights are
    measured on the same samples (after ``skip`` s). Returns ``windows`` [s], the share of
    the samples kept, each flight's RMS [m], their ratio ``base / do``, and whether each
    flight failed (its ``failed`` metric: did not complete, or the position error exceeded
    ``FAIL_DISTANCE``).
    """
    t = do_run.t
    gust = np.zeros(len(t), dtype=bool)
    for run in (do_run, base_run):
        f = true_force(run)
        gust |= np.hypot(f[:, 0], f[:, 1]) > authority
    last_gust = np.full(len(t), -math.inf)
    idx = np.nonzero(gust)[0]
    if len(idx):
        marks = np.full(len(t), -math.inf)
        marks[idx] = t[idx]
        last_gust = np.maximum.accumulate(marks)
    after = t >= skip
    out = {"windows": list(windows), "kept": [], "rms_do": [], "rms_base": [], "ratio": [], "authority": authority,
           "gust_share": float(np.mean(gust[after])) if after.any() else math.nan,
           "failed_do": bool(do_run.metrics["failed"]), "failed_base": bool(base_run.metrics["failed"])}
    e_do = np.linalg.norm(do_run.position - do_run.references[:, :3], axis=1)
    e_base = np.linalg.norm(base_run.position - base_run.references[:, :3], axis=1)
    for w in windows:
        keep = after & (t - last_gust > w) & ~gust
        a = float(np.sqrt(np.mean(e_do[keep] ** 2))) if keep.any() else math.nan
        b = float(np.sqrt(np.mean(e_base[keep] ** 2))) if keep.any() else math.nan
        out["kept"].append(float(np.mean(keep[after])) if after.any() else math.nan)
        out["rms_do"].append(a)
        out["rms_base"].append(b)
        out["ratio"].append(b / a if a > 0 else math.nan)
    return out

#: The condition of the wind target and of the estimate-vs-truth figure.
WIND_CONDITION = "wind-limited"
#: The law with the observer, its base law, and the required improvement factor.
DO_LAW, BASE_LAW = "fxt-ibs-sat-do", "fxt-ibs-sat"
WIND_RATIO = 2.0
#: law with an observer -> base law.
PAIRS = {"fxt-ibs-do": "fxt-ibs", "fxt-ibs-sat-do": "fxt-ibs-sat", "fxt-ibs-fxo": "fxt-ibs",
         "fxt-ibs-sat-fxo": "fxt-ibs-sat"}


def true_force(run) -> np.ndarray:
    """(N, 3) the external force the plant felt, world frame [N]: drag (if ``[aero]``) + ``fd_*``."""
    drag = run.scenario.aero.drag if run.scenario.aero.active else (0.0, 0.0, 0.0)
    return drag_force(run.states, run.wind, drag) + run.external_force


def estimate_error(run, skip: float = 1.0) -> dict:
    """RMS of ``dhat - truth`` per axis [N] after ``skip`` seconds, with the RMS of the truth."""
    est = run.disturbance_estimate
    if est is None:
        raise ValueError(f"{run.controller}: no disturbance estimate logged")
    w = run.t >= skip
    truth = true_force(run)[w]
    err = est[w, :3] - truth
    return {"axes": ["x", "y", "z"], "error_rms": np.sqrt(np.mean(err ** 2, axis=0)).tolist(),
            "truth_rms": np.sqrt(np.mean(truth ** 2, axis=0)).tolist(), "skip": skip}


def _median(rows, cond, name, key="position_rms_after"):
    for r in rows:
        if r["condition"] == cond and r["controller"] == name:
            return r["median"][key], r["failures"]
    return None, None


def wind_target(beyond: dict) -> dict:
    """The wind target on :data:`WIND_CONDITION`, measured (see module docstring)."""
    rows = beyond["rows"]
    do, do_fail = _median(rows, WIND_CONDITION, DO_LAW)
    base, _ = _median(rows, WIND_CONDITION, BASE_LAW)
    if do is None or base is None:
        return {"condition": WIND_CONDITION, "met": None, "reason": "not flown"}
    others = {r["controller"]: r["median"]["position_rms_after"] for r in rows
              if r["condition"] == WIND_CONDITION and r["controller"] != DO_LAW}
    ratio = base / do if do > 0 else math.inf
    flying = [v for v in others.values() if not math.isnan(v)]
    # only a law that flies every seed can beat the others; a failed other (nan) counts as beaten
    beats_all = do_fail == 0 and all(not (v <= do) for v in others.values())
    met = bool(do_fail == 0 and ratio >= WIND_RATIO and beats_all)
    best_other = min(flying, default=math.nan)
    why = []
    if do_fail:
        why.append(f"{DO_LAW} fails {do_fail} seed(s)")
    if ratio < WIND_RATIO:
        why.append(f"{BASE_LAW}/{DO_LAW} = {num(ratio, '.2f')} < {num(WIND_RATIO, 'g')}")
    if do_fail == 0 and not beats_all:
        why.append("another controller is lower")
    return {"condition": WIND_CONDITION, "do": DO_LAW, "base": BASE_LAW, "rms_do": do, "rms_base": base,
            "failures_do": do_fail, "ratio": ratio, "required_ratio": WIND_RATIO,
            "beats_every_other": bool(beats_all), "every_other_fails": not flying,
            "best_other_rms": best_other, "others": others, "met": met, "why_not": "; ".join(why)}


def observer_results(beyond: dict, condition_runs: dict) -> dict:
    """The ``beyond_the_paper.observer`` results: wind target, estimate vs truth, -do vs base per condition."""
    rows = beyond["rows"]
    pairs = []
    for cond in beyond["conditions"]:
        for do, base in PAIRS.items():
            a, fa = _median(rows, cond, do)
            b, fb = _median(rows, cond, base)
            if a is None or b is None:
                continue
            pairs.append({"condition": cond, "do": do, "base": base, "rms_do": a, "rms_base": b,
                          "failures_do": fa, "failures_base": fb,
                          "ratio": (b / a) if (a and a > 0 and not math.isnan(b)) else math.nan})
    estimates = {}
    for cond, runs in (condition_runs or {}).items():
        for run in runs:
            if run.controller in PAIRS and run.disturbance_estimate is not None and run.status.value == "completed":
                estimates[f"{cond}/{run.controller}"] = estimate_error(run)
    out = {"wind_target": wind_target(beyond), "pairs": pairs, "estimates": estimates,
           "settling": settling_table()}
    flights = {r.controller: r for r in (condition_runs or {}).get(WIND_CONDITION, [])}
    if DO_LAW in flights and BASE_LAW in flights:
        out["gust_windows"] = gust_window_curve(flights[DO_LAW], flights[BASE_LAW], horizontal_authority())
        out["gust_windows"]["seed"] = 0
    return out


def horizontal_authority(preset: str = "paper-limited") -> float:
    """The largest horizontal force [N] ``fxt-ibs-sat`` commands on ``preset``: ``m g tan(tilt bound)``."""
    from ..control.fxt_sat import FxtSatGains, derived_gains

    veh = PRESETS[preset]
    return veh.m * veh.g * math.tan(derived_gains(FxtSatGains(), veh)["tilt_max"])


def _seconds(v: float) -> str:
    # a diverged run is NaN (null once stored in results.json)
    return "diverged" if v is None or math.isnan(v) else num(v, ".3f")


def settling_blocks(st: dict) -> list:
    """The settling table (:func:`settling_table`) as report blocks (a note and a table)."""
    from ..reporting.document import Markdown
    from ..reporting.format import Table, num

    head = (f"Settling time [s] of the estimate against the initial estimation error: the x channel fed with the "
            f"exact rate of a constant disturbance, steps of {num(st['dt'] * 1e3, 'g')} ms as the engine takes them, "
            f"settled when |d - d_hat| <= {num(st['tolerance'], 'g')} m/s^2 for good ({num(st['duration'], 'g')}-s "
            f"runs). Fixed-time observer (`-fxo`): bound {num(st['fxo_bound'], '.3f')} s from any initial error. "
            "Smooth ESO (`-do`): its own bound grows with ln(error / tolerance).")
    rows = [[r["kind"], num(r["e0"], "g"), _seconds(r["fxo"]), _seconds(r["eso"]), num(r["eso_bound"], ".3f")]
            for r in st["rows"]]
    return [Markdown(head), Table(["initial error", "size [m/s^2 or m/s]", "fixed-time observer", "smooth ESO",
                                   "ESO bound"], rows)]


def gust_blocks(gw: dict) -> list:
    """The wind ratio outside the gusts as a function of the window (:func:`gust_window_curve`), as report blocks."""
    from ..reporting.document import Markdown
    from ..reporting.format import Table, num

    head = (f"Position RMS outside the W seconds after each gust (horizontal force above {num(gw['authority'], '.2f')} "
            f"N, the tilt authority of {BASE_LAW}; {num(gw['gust_share'], '.0f', 100.0)} % of the samples after the "
            f"transient), seed {gw.get('seed', 0)}, {WIND_CONDITION}: the ratio depends on W, so no single window "
            "is quoted as the result.")
    dead = [n for n, k in ((DO_LAW, "failed_do"), (BASE_LAW, "failed_base")) if gw.get(k)]
    if dead:
        from ..metrics import FAIL_DISTANCE

        head += (f" In this seed {' and '.join(dead)} {'fail' if len(dead) > 1 else 'fails'} (position error above "
                 f"{num(FAIL_DISTANCE, 'g')} m): the curve compares {'two failed flights' if len(dead) > 1 else 'a failed flight with one that flies'}"
                 " away from the gusts.")
    rows = [[num(w, "g"), f"{num(k, '.0f', 100.0)} %", num(a, ".3g"), num(b, ".3g"),
             num(b / a, ".2f") if a > 0 else num(None)]
            for w, k, a, b in zip(gw["windows"], gw["kept"], gw["rms_do"], gw["rms_base"])]
    return [Markdown(head), Table(["W [s]", "samples kept", f"{DO_LAW} [m]", f"{BASE_LAW} [m]", "ratio"], rows)]
