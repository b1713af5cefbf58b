"""Beyond the paper, with a disturbance observer (issue 13): what the ``-do`` laws remove.

Reads the "Beyond the paper" conditions (:mod:`.beyond`, where ``fxt-ibs-do`` and
``fxt-ibs-sat-do`` fly beside every other controller) and adds:

* the **wind target** -- on ``wind-limited`` (preset ``paper-limited``, 3 m/s mean wind,
  moderate Dryden turbulence, drag): is ``fxt-ibs-sat-do``'s position RMS after the transient
  at least :data:`WIND_RATIO` times lower than ``fxt-ibs-sat``'s and lower than every other
  controller's? Measured on the median over seeds; stated met or not with the numbers;
* the **estimate against truth** under wind: the observer's force estimate ``dhat_*`` against
  the aerodynamic force the plant applied (its drag model evaluated on the logged states
  and wind, :func:`fxtquad.plant.quadrotor.drag_force`, plus any external force ``fd_*``);
* for every condition, the ``-do`` law's position RMS against its base law's (the share of
  the error the observer removes).
"""

from __future__ import annotations

import math

import numpy as np

from ..plant.quadrotor import drag_force

#: The condition of the wind target and of the estimate-vs-truth figure.
WIND_CONDITION = "wind-limited"
#: The law with the observer, its base law, and the required improvement factor.
DO_LAW, BASE_LAW = "fxt-ibs-sat-do", "fxt-ibs-sat"
WIND_RATIO = 2.0
#: -do law -> base law.
PAIRS = {"fxt-ibs-do": "fxt-ibs", "fxt-ibs-sat-do": "fxt-ibs-sat"}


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
    """The issue-13 wind target on :data:`WIND_CONDITION`, measured (see module docstring)."""
    rows = beyond["rows"]
    do, do_fail = _median(rows, WIND_CONDITION, DO_LAW)
    base, _ = _median(rows, WIND_CONDITION, BASE_LAW)
    if do is None or base is None:
        return {"condition": WIND_CONDITION, "met": None, "reason": "not flown"}
    others = {r["controller"]: r["median"]["position_rms_after"] for r in rows
              if r["condition"] == WIND_CONDITION and r["controller"] != DO_LAW}
    ratio = base / do if do > 0 else math.inf
    beats_all = all(not (v <= do) for v in others.values())  # nan (failed) counts as beaten
    met = bool(do_fail == 0 and ratio >= WIND_RATIO and beats_all)
    best_other = min((v for v in others.values() if not math.isnan(v)), default=math.nan)
    why = []
    if ratio < WIND_RATIO:
        why.append(f"{BASE_LAW}/{DO_LAW} = {ratio:.2f} < {WIND_RATIO:g}")
    if not beats_all:
        why.append("another controller is lower")
    return {"condition": WIND_CONDITION, "do": DO_LAW, "base": BASE_LAW, "rms_do": do, "rms_base": base,
            "ratio": ratio, "required_ratio": WIND_RATIO, "beats_every_other": bool(beats_all),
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
    return {"wind_target": wind_target(beyond), "pairs": pairs, "estimates": estimates}


def observer_md(res: dict, table) -> str:
    """The observer's part of "Beyond the paper" as markdown."""
    wt = res["wind_target"]
    out = ["### With a disturbance observer (issue 13)"]
    if wt.get("met") is None:
        out.append("The wind target was not flown.")
    else:
        verdict = "**met**" if wt["met"] else f"**not met** ({wt['why_not']})"
        out.append(f"Wind target on `{wt['condition']}` (median position RMS after the transient, seeds as in the "
                   f"table): {wt['do']} {wt['rms_do']:.4g} m, {wt['base']} {wt['rms_base']:.4g} m "
                   f"(ratio {wt['ratio']:.2f}, required {wt['required_ratio']:g}); best other controller "
                   f"{wt['best_other_rms']:.4g} m: {verdict}.")
    rows = [[p["condition"], p["do"], f"{p['rms_do']:.4g}", p["base"], f"{p['rms_base']:.4g}", f"{p['ratio']:.2f}"]
            for p in res["pairs"]]
    out.append(table(["condition", "with observer", "RMS after [m]", "base law", "RMS after [m]", "base / with"],
                     rows))
    est = [[k, *(f"{e:.3g} / {t:.3g}" for e, t in zip(v["error_rms"], v["truth_rms"]))]
           for k, v in res["estimates"].items()]
    if est:
        out.append("Force estimate against the force the plant applied (drag + external), RMS after 1 s, "
                   "error / truth [N]:")
        out.append(table(["condition / law", "x", "y", "z"], est))
    return "\n\n".join(out)
