"""Beyond the paper, against the strongest baselines: every controller on every real-motor vehicle
under a force step, a rotor fault, wind and model error (results key ``beyond_the_paper_baselines``).

Each vehicle preset with real motors (``paper-limited``, ``crazyflie``, ``hummingbird``) flies the
paper's spiral for :data:`DURATION` s under one condition at a time:

===============  =====================================================================
condition        what changes
===============  =====================================================================
``force-step``   a step force along x at t = 5 s of 5, 10, 20 and 30 % of the weight
``rotor-fault``  rotor 1 losing 10, 20, 30 and 40 % of its force at t = 5 s (see below)
``wind``         3 m/s mean wind + moderate Dryden turbulence + RotorPy's drag, 3 seeds
``model-error``  the controller's model: mass +20 %, inertia -20 %
===============  =====================================================================

A rotor fault, approximated by an external wrench (the section predates the ``[faults]`` block
and keeps its approximation so that its numbers stay comparable; the benchmark's ``rotor-fault``
condition uses ``[faults]``): rotor 1 delivering a
share ``1 - loss`` of its force at hover removes ``dF = loss * m g / 4`` from it, i.e. by eq. 5
the thrust ``-dF`` and the moment inputs ``+dF l`` (pitch) and ``+dF l`` (yaw): a constant
external force ``(0, 0, -dF)`` (world; the spiral's tilt is small) and torque
``(0, k l dF, k l dF)`` (body, k the moment gain) from t = 5 s. It is exact at hover and
ignores that the real loss grows with the command and lowers rotor 1's ceiling.

A flight succeeds when it completes, its position error never exceeds 2 m
(:data:`fxtquad.metrics.core.FAIL_DISTANCE`) and its tilt stays below 60 deg. For the two
ladders the *margin* is the largest magnitude up to which every rung succeeds.
"""

from __future__ import annotations

import math

import numpy as np

from .._parallel import fork_map
from ..control import REGISTRY
from ..metrics.core import TRANSIENT
from ..plant.vehicle import PRESETS
from ..scenario import load_scenario
from ..reporting.document import Heading, Markdown
from ..reporting.format import MISSING, Table, num
from .base import Claim, Outcome, Verdict
from .report import claims_table
from .saturation import DRAG, FLIP_DEG, REAL_PRESETS, WIND

#: Key of the section in results.json.
RESULTS_KEY = "beyond_the_paper_baselines"
#: Length of every flight [s] (the disturbances start at STEP_TIME).
DURATION = 30.0
STEP_TIME = 5.0
#: Force-step magnitudes, fraction of the vehicle's weight [1].
FORCE_STEPS = (0.05, 0.1, 0.2, 0.3)
#: Rotor-1 force losses [1].
ROTOR_LOSSES = (0.1, 0.2, 0.3, 0.4)
WIND_SEEDS = (0, 1, 2)
#: name -> (title, ladder or seeds, unit of the ladder)
CONDITIONS = {
    "force-step": ("step force along x at t = 5 s [share of the weight]", FORCE_STEPS),
    "rotor-fault": ("rotor 1 loses a share of its force at t = 5 s (approximated by the external force and torque "
                    "of that loss at hover)",
                    ROTOR_LOSSES),
    "wind": ("3 m/s mean wind + moderate Dryden turbulence, RotorPy drag [seed]", WIND_SEEDS),
    "model-error": ("model error: mass +20 %, inertia -20 %", (0,)),
}
#: The fixed-time integral backstepping family (claims-audit row) and the baselines it is measured against.
FXT_FAMILY = ("fxt-ibs", "fxt-bs", "fxt-ibs-sat", "fxt-bs-sat", "fxt-ibs-do", "fxt-ibs-sat-do")
RIVALS = ("indi", "l1-se3")


def condition_changes(preset: str, condition: str, value) -> dict:
    """The scenario changes of one flight (``value``: the rung of a ladder, or the wind seed)."""
    v = PRESETS[preset]
    ch = {"vehicle": {"preset": preset}, "scenario": {"duration": DURATION, "name": f"spiral-{preset}-{condition}"}}
    if condition == "force-step":
        ch["disturbance"] = {"force": {"kind": "step", "start": STEP_TIME, "value": [value * v.m * v.g, 0.0, 0.0]}}
    elif condition == "rotor-fault":
        df = value * v.hover_force
        arm = v.moment_gain * v.l * df
        ch["disturbance"] = {"force": {"kind": "step", "start": STEP_TIME, "value": [0.0, 0.0, -df]},
                             "torque": {"kind": "step", "start": STEP_TIME, "value": [0.0, arm, arm]}}
    elif condition == "wind":
        ch["wind"] = dict(WIND, mean=[3.0, 0.0, 0.0])
        ch["aero"] = {"drag": DRAG}
        ch["scenario"]["seed"] = int(value)
    elif condition == "model-error":
        ch["model"] = {"mass_scale": 1.2, "inertia_scale": 0.8}
    else:
        raise KeyError(condition)
    return ch


def _fly(chunk):
    """Fly a list of jobs ``(preset, condition, value, controller)`` through the batch engine (metrics online)."""
    from ..simulation.batch import fly_batch

    base = load_scenario("spiral")
    results = fly_batch([(base.with_changes(**condition_changes(p, c, v)), n) for p, c, v, n in chunk])
    rows = []
    for (preset, condition, value, name), r in zip(chunk, results):
        m = r.metrics
        tilt = float(m["max_tilt"]) * 180.0 / math.pi
        ok = bool(r.status.value == "completed" and not m["failed"] and tilt < FLIP_DEG)
        rows.append({"vehicle": preset, "condition": condition, "value": value, "controller": name,
                     "status": r.status.value, "ok": ok, "max_tilt_deg": tilt,
                     "position_rms_after": m["position_rms_after"], "max_position_error": m["max_position_error"],
                     "recovery_time": m["recovery_time"]})
    return rows


def summarize(rows) -> list[dict]:
    """Per vehicle, condition and controller: successes, margin (ladders) and median RMS after 10 s."""
    out = []
    keys = list(dict.fromkeys((r["vehicle"], r["condition"], r["controller"]) for r in rows))
    for veh, cond, name in keys:
        rs = [r for r in rows if (r["vehicle"], r["condition"], r["controller"]) == (veh, cond, name)]
        rs.sort(key=lambda r: r["value"])
        margin = 0.0
        for r in rs:
            if not r["ok"]:
                break
            margin = r["value"]
        ok = [r["position_rms_after"] for r in rs if r["ok"]]
        out.append({"vehicle": veh, "condition": cond, "controller": name, "flights": len(rs),
                    "successes": sum(r["ok"] for r in rs), "margin": margin if cond in ("force-step", "rotor-fault")
                    else None, "rms_after": float(np.median(ok)) if ok else float("nan")})
    return out


def _cell(summary, veh, cond, name):
    for s in summary:
        if (s["vehicle"], s["condition"], s["controller"]) == (veh, cond, name):
            return s
    return None


def _beats(a, b) -> bool:
    """a beats b: more successes, or as many (and some) with a lower median RMS after 10 s."""
    if a is None or a["successes"] == 0:
        return False
    if b is None or a["successes"] != b["successes"]:
        return b is None or a["successes"] > b["successes"]
    return a["rms_after"] < b["rms_after"]


def targets(summary, presets) -> dict:
    """INDI against PID (success and margin, per real vehicle and ladder)."""
    rows, met = [], True
    for veh in presets:
        for cond in ("force-step", "rotor-fault"):
            a, b = _cell(summary, veh, cond, "indi"), _cell(summary, veh, cond, "pid")
            if a is None or b is None:
                continue
            ok = a["successes"] >= b["successes"] and a["margin"] >= b["margin"]
            met &= ok
            rows.append({"vehicle": veh, "condition": cond, "indi": [a["successes"], a["margin"]],
                         "pid": [b["successes"], b["margin"]], "met": bool(ok)})
    return {"rows": rows, "met": bool(met and rows)}


def audit(summary, presets) -> dict:
    """Claims-audit row: does fixed-time integral backstepping beat INDI and L1-SE3 on real motors?"""
    per, wins, cases = {}, [], 0
    for veh in presets:
        for cond in ("wind", "rotor-fault", "model-error"):
            rivals = [_cell(summary, veh, cond, n) for n in RIVALS]
            if any(r is None for r in rivals):
                continue
            cases += 1
            winners = [n for n in FXT_FAMILY if all(_beats(_cell(summary, veh, cond, n), r) for r in rivals)]
            per[f"{veh}/{cond}"] = winners
            if winners:
                wins.append(f"{veh}/{cond} ({', '.join(winners)})")

    def fate(veh, cond, name):
        s = _cell(summary, veh, cond, name)
        if s is None:
            return f"{name} n/a"
        return f"{name} {s['successes']}/{s['flights']}" + (f", {num(s['rms_after'], '.3g')} m" if s["successes"] else "")

    measured = "; ".join(f"{veh}/{cond}: " + ", ".join(fate(veh, cond, n) for n in ("fxt-ibs-sat", "fxt-ibs-sat-do")
                                                                  + RIVALS)
                         for veh in presets for cond in ("wind", "rotor-fault", "model-error"))
    if cases and len(wins) == cases:
        verdict, scope = Verdict.HOLDS, ""
    elif wins:
        verdict, scope = Verdict.HOLDS, f"in {len(wins)} of {cases} cases only"
    else:
        verdict, scope = Verdict.DOES_NOT_HOLD, ""
    lost = [k for k, v in per.items() if not v]
    reason = ("A fixed-time law 'beats' a rival in a case (vehicle/condition) when it succeeds in more flights, or "
              f"in as many (at least one) with a lower median RMS after {num(TRANSIENT, 'g')} s; it must beat both INDI and L1-SE3. "
              + (f"Cases won: {'; '.join(wins)}." if wins else "No fixed-time variant beats both in any case.")
              + (f" Not won: {', '.join(lost)}." if lost else ""))
    return Claim("fixed-time integral backstepping (any variant) beats INDI and L1-SE3 under wind, faults and "
                 "model error on real motors",
                 f"successes / flights and median RMS after {num(TRANSIENT, 'g')} s [m] of the {num(DURATION, 'g')}-s spiral; " + measured,
                 verdict, reason, scope, extra={"per_case": per},
                 judged=(f"{', '.join(FXT_FAMILY)} against {' and '.join(RIVALS)}, default gains; the {num(DURATION, 'g')}-s "
                         f"spiral on {', '.join(presets)}, under wind ({len(WIND_SEEDS)} seeds), rotor-1 losses of "
                         f"{num(min(ROTOR_LOSSES), '.0%')}-{num(max(ROTOR_LOSSES), '.0%')} and model error (mass +20 %, inertia -20 %)"),
                 numbers={"cases": cases, "won": len(wins), **{f"winners_{k}": ", ".join(v) for k, v in per.items()}},
                 paper=False).as_dict()


def run_baselines(progress, names=None) -> dict:
    """Every controller, every real vehicle, every condition of :data:`CONDITIONS` (the section's dict)."""
    # the online-solving laws (mpc, nmpc) would add minutes: they fly the real-motor table instead
    names = list(names if names is not None else (n for n in REGISTRY if not REGISTRY[n].solves_online))
    presets = list(REAL_PRESETS)
    # one chunk per controller and vehicle: flights of one chunk share kernels and shapes (one compiled call each)
    chunks = [[(p, c, v, n) for c, (_, values) in CONDITIONS.items() for v in values] for n in names for p in presets]
    with progress.task("Beyond the paper: strongest baselines on real motors", len(chunks)) as step:
        rows = [row for part in fork_map(_fly, chunks, on_result=lambda _: step()) for row in part]
    summary = summarize(rows)
    return {"presets": presets, "controllers": names, "duration": DURATION,
            "conditions": {c: {"title": t, "values": list(v)} for c, (t, v) in CONDITIONS.items()},
            "rows": rows, "summary": summary, "targets": targets(summary, presets), "claim": audit(summary, presets)}


# --------------------------------------------------------------------- the report section
def run_section(inputs) -> Outcome:
    """The section's run: :func:`run_baselines` with every built-in controller."""
    return Outcome(run_baselines(inputs.progress))


def _summary_cell(s):
    if s is None:
        return MISSING
    txt = f"{s['successes']}/{s['flights']}"
    if s["margin"] is not None:
        txt += f", margin {num(s['margin'], 'g')}"
    if s["successes"]:
        txt += f", {num(s['rms_after'], '.3g')} m"
    return txt


def table(sec) -> Table:
    """Per controller, per vehicle and condition: successes, margin and median RMS after 10 s."""
    cols = [(p, c) for p in sec["presets"] for c in sec["conditions"]]
    return Table(["controller"] + [f"{p} {c}" for p, c in cols],
                 [[n] + [_summary_cell(_cell(sec["summary"], p, c, n)) for p, c in cols] for n in sec["controllers"]])


def _note(sec):
    conds = "; ".join(f"**{c}**: {d['title']} ({', '.join(num(v, 'g') for v in d['values'])})"
                      for c, d in sec["conditions"].items())
    t = sec["targets"]
    tgt = "; ".join(f"{r['vehicle']} {r['condition']}: indi {r['indi'][0]} (margin {num(r['indi'][1], 'g')}) vs pid "
                    f"{r['pid'][0]} (margin {num(r['pid'][1], 'g')}){'' if r['met'] else ' NOT MET'}" for r in t["rows"])
    return (f"Successes / flights, margin (largest rung up to which every rung succeeds) and median position RMS "
            f"after {num(TRANSIENT, 'g')} s of the successful flights, {num(sec['duration'], '.0f')}-s spiral. {conds}. "
            f"INDI against PID (target: at least PID's successes and margin): {tgt}.")


def content(sec: dict, results: dict) -> list:
    """The chapter: the table, what it shows, the claim against INDI and L1-SE3."""
    return [table(sec), Markdown(_note(sec)), Heading("Claims audit against INDI and L1-SE3"),
            claims_table([sec["claim"]])]


__all__ = ["CONDITIONS", "RESULTS_KEY", "audit", "content", "run_baselines", "run_section", "summarize", "table",
           "targets"]
