""""Beyond the paper": every controller on the paper's spiral under one realistic condition at a time.

Each condition changes one thing of the Table 2 flight (preset ``paper``, ideal motors,
no wind, true state, exact model), so its effect is not mixed with another's:

====================  ====================================================================
condition             what changes
====================  ====================================================================
``motors``            preset ``paper-limited``: l once, motors 0..2x hover (1.30 N), 50 ms lag
``wind``              3 m/s mean wind + moderate Dryden turbulence (MIL-F-8785C, h = 10 m),
                      quadratic drag [0.01, 0.01, 0.02] N/(m/s)^2 (without drag, wind has
                      no way to act on a point-mass translational model)
``sensors``           a motion-capture-like sensor: 200 Hz, 5 ms delay, 1 mm / 0.01 m/s /
                      2 mrad / 0.01 rad/s noise
``model-error``       the controller's model: mass +20 %, inertia -20 %
``force-step``        a 0.3 N force along x from t = 5 s (11 % of the weight)
``wind-limited``      the ``wind`` condition on preset ``paper-limited`` (where a
                      disturbance observer has to work inside the motors' limits)
====================  ====================================================================

The disturbance-observer laws (``fxt-ibs-do``, ``fxt-ibs-sat-do``, ``fxt-ibs-fxo``, ``fxt-ibs-sat-fxo``) fly
every condition with the other controllers; :mod:`.observer` reads their estimates and the wind target, and the
section "with a disturbance observer" (:func:`run_observer`) reports them.

Random conditions fly :data:`SEEDS` seeds; the table gives the median over seeds and
the failures as a count. Defaults of every block are the blocks' own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..metrics import FAIL_DISTANCE
from ..metrics.core import TRANSIENT
from ..reporting import figures as F
from ..reporting.claims import Verdict, observer_claims
from ..reporting.document import Heading, Markdown, slug
from ..reporting.format import MISSING, Table, num
from ..scenario import load_scenario
from ..simulation import simulate
from . import observer
from .base import FigureJob, Outcome

#: Seeds flown for the conditions that draw random numbers.
SEEDS = (0, 1, 2)
#: Motion-capture-like sensor. Orders of magnitude for a Vicon-class system: sub-mm static
#: and about 1 mm dynamic position error (Merriaux et al., Sensors 17(7):1591, 2017);
#: velocity and rates by differentiation at 200 Hz.
MOCAP = {"rate": 200.0, "delay": 0.005, "position_noise": 0.001, "velocity_noise": 0.01,
         "attitude_noise": 0.002, "rate_noise": 0.01}
#: name -> (title, scenario changes, random?)
CONDITIONS = {
    "motors": ("paper-limited actuators (0..2x hover, 50 ms lag, l once)",
               {"vehicle": {"preset": "paper-limited"}}, False),
    "wind": ("3 m/s mean wind + moderate Dryden turbulence, with drag",
             {"wind": {"mean": [3.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "moderate", "altitude": 10.0},
              "aero": {"drag": [0.01, 0.01, 0.02]}}, True),
    "sensors": ("motion-capture noise, 200 Hz, 5 ms delay", {"sensors": MOCAP}, True),
    "model-error": ("model error: mass +20 %, inertia -20 %",
                    {"model": {"mass_scale": 1.2, "inertia_scale": 0.8}}, False),
    "force-step": ("a 0.3 N step force along x at t = 5 s",
                   {"disturbance": {"force": {"kind": "step", "start": 5.0, "value": [0.3, 0.0, 0.0]}}}, False),
}
CONDITIONS["wind-limited"] = ("paper-limited + 3 m/s mean wind + moderate Dryden turbulence, with drag",
                              {"vehicle": {"preset": "paper-limited"}, **CONDITIONS["wind"][1]}, True)
#: Metrics kept per flight.
KEYS = ("position_rms", "position_rms_after", "x_rms", "x_rms_after", "max_tilt", "saturation_share",
        "recovery_time", "control_effort", "failed", "max_position_error")


def condition_scenario(name: str, seed: int = 0):
    """The spiral scenario of one condition (see :data:`CONDITIONS`)."""
    _, changes, _ = CONDITIONS[name]
    sc = load_scenario("spiral").with_changes(**changes)
    return sc.with_changes(scenario={"name": f"spiral-{name}", "seed": seed})


def run_beyond(controllers, progress) -> tuple[dict, dict]:
    """Fly every controller under every condition.

    Returns
    -------
    results : dict
        ``conditions`` (name -> title, changes, seeds) and ``rows`` (one per condition and
        controller: median metrics over seeds, failures, statuses).
    runs : dict
        condition -> list of the seed-0 flights (for the figures).
    """
    from .._parallel import Background

    rows, runs = [], {}
    total = sum(len(controllers) * (len(SEEDS) if rnd else 1) for _, _, rnd in CONDITIONS.values())
    # the seed-0 flights are kept whole (figures, the observer section) and flown here; the other
    # seeds, of which only the metrics are kept, are flown meanwhile by workers on every core
    others = [(c, ctrl, seed) for c, (_, _, rnd) in CONDITIONS.items() if rnd for ctrl in controllers
              for seed in SEEDS[1:]]
    with progress.task("Beyond the paper: realistic conditions", total) as step, \
            Background(_summary_flight, others) as pool:
        first = {}
        for cname in CONDITIONS:
            for ctrl in controllers:
                first[cname, ctrl] = simulate(condition_scenario(cname, 0), ctrl)
                step()
        more: dict = {}
        for (cname, ctrl, _), r in zip(others, pool.results()):
            more.setdefault((cname, ctrl), []).append(r)
            step()
        for cname in CONDITIONS:
            runs[cname] = []
            for ctrl in controllers:
                flights = [first[cname, ctrl], *more.get((cname, ctrl), [])]
                runs[cname].append(flights[0])
                ms = [f.metrics for f in flights]
                med = {k: _median([m[k] for m in ms]) for k in KEYS if k != "failed"}
                rows.append({"condition": cname, "controller": flights[0].controller, "seeds": len(flights),
                             "failures": int(sum(bool(m["failed"]) for m in ms)),
                             "statuses": [f.status.value for f in flights],
                             "fail_times": [f.fail_time for f in flights], "median": med})
    conds = {n: {"title": t, "changes": c, "seeds": list(SEEDS) if rnd else [0]}
             for n, (t, c, rnd) in CONDITIONS.items()}
    return {"conditions": conds, "rows": rows, "survivors": survivors(rows)}, runs


@dataclass(frozen=True)
class _Summary:
    """What a section row reads of a flight (a worker sends this back, not the time series)."""

    controller: str
    status: object
    fail_time: object
    metrics: dict


def _summary_flight(job) -> _Summary:
    cname, ctrl, seed = job
    r = simulate(condition_scenario(cname, seed), ctrl)
    return _Summary(r.controller, r.status, r.fail_time, r.metrics)


def _median(values):
    vals = [float(v) for v in values]
    if any(math.isnan(v) for v in vals):
        return float("nan")
    return float(np.median(vals))


def survivors(rows) -> dict:
    """condition -> controllers that completed every seed without failing."""
    out: dict = {}
    for r in rows:
        out.setdefault(r["condition"], [])
        if r["failures"] == 0:
            out[r["condition"]].append(r["controller"])
    return out


def summarize_beyond(res: dict, table2: dict) -> str:
    """What the conditions change about the Table 2 verdict, in numbers (one paragraph)."""
    ideal = {r["controller"]: r["metrics"] for r in table2["rows"] if r["status"] == "completed"}
    rank_ideal = sorted(ideal, key=lambda c: ideal[c]["position_rms"])
    vals = ", ".join(f"{num(ideal[c]['position_rms'], '.3g')} m" for c in rank_ideal)
    out = [f"Ideal Table 2 ranking by position RMS: {', '.join(rank_ideal)} ({vals})."]
    for cname, cond in res["conditions"].items():
        rows = [r for r in res["rows"] if r["condition"] == cname]
        alive = [r for r in rows if r["failures"] == 0]
        if not alive:
            out.append(f"**{cname}**: no controller survives ({cond['title']}).")
            continue
        alive.sort(key=lambda r: r["median"]["position_rms"])
        dead = [r["controller"] for r in rows if r["failures"] > 0]
        best = alive[0]
        txt = (f"**{cname}**: {len(alive)}/{len(rows)} survive; best {best['controller']} "
               f"({num(best['median']['position_rms'], '.3g')} m)")
        if dead:
            txt += f"; failed: {', '.join(dead)}"
        order = [r["controller"] for r in alive]
        in_t2 = [c for c in order if c in ideal]  # the ranking of Table 2's controllers (not the -do laws)
        same = [c for c in rank_ideal if c in in_t2] == in_t2
        txt += "; ranking " + ("as in Table 2" if same else "changes: " + ", ".join(order)) + "."
        out.append(txt)
    return " ".join(out)


# --------------------------------------------------------------------- the report section
def run_section(inputs) -> Outcome:
    """The ``beyond_the_paper`` section: every condition, and what it changes about Table 2."""
    from .paper import CONTROLLERS, available

    res, runs = run_beyond(available(CONTROLLERS), inputs.progress)
    res["summary"] = summarize_beyond(res, inputs.result("table2"))
    return Outcome(res, runs)


#: Columns of the per-condition table; the number format of each statistic.
TABLE_HEADER = ["controller", "survived", "position RMS [m]", f"after {num(TRANSIENT, 'g')} s [m]", "peak tilt [deg]", "saturated [%]",
                "recovery [s]"]


def condition_heading(cname: str, cond: dict) -> str:
    """``"wind: <title> (median of 3 seeds)"``."""
    seeds = "" if len(cond["seeds"]) == 1 else f" (median of {len(cond['seeds'])} seeds)"
    return f"{cname}: {cond['title']}{seeds}"


def condition_table(res: dict, cname: str) -> Table:
    """One condition's table; statistics of a controller that failed any seed are a dash, the
    recovery time only for the force step."""
    rows = []
    for r in (r for r in res["rows"] if r["condition"] == cname):
        m = r["median"]
        ok = r["failures"] == 0
        rows.append([r["controller"], f"{r['seeds'] - r['failures']}/{r['seeds']}",
                     num(m["position_rms"]) if ok else MISSING, num(m["position_rms_after"]) if ok else MISSING,
                     num(math.degrees(m["max_tilt"]), ".1f") if ok else MISSING,
                     num(100 * m["saturation_share"], ".1f"),
                     num(m["recovery_time"], ".2f") if cname == "force-step" else ""])
    return Table(TABLE_HEADER, rows)


def content(res: dict, results: dict) -> list:
    """The summary, one table per condition, and who survived."""
    blocks = [Markdown(res["summary"])] if res.get("summary") else []
    for c, cond in res["conditions"].items():
        blocks += [Heading(condition_heading(c, cond)), condition_table(res, c)]
    surv = res["survivors"]
    blocks.append(Markdown(
        f"Survivors (completed every seed, position error never above {num(FAIL_DISTANCE, 'g')} m): " + "; ".join(
            f"**{c}**: {', '.join(v) if v else 'none'}" for c, v in surv.items())
        + f". Statistics of failed flights are not shown ({MISSING}); the recovery time is the force step's "
          f"({num(math.inf)}: not recovered)."))
    return blocks


def figures(inputs) -> list:
    """Per condition: the position-error norm and tilt of every controller (seed 0)."""
    conds = inputs.result()["conditions"]
    return [FigureJob(f"beyond_{slug(c)}", F.fig_condition, (runs, f"Spiral, {c}: " + conds[c]["title"]),
                      f"Beyond the paper, {c}: position-error norm and tilt of every controller")
            for c, runs in (inputs.flights() or {}).items()]


# --------------------------------------------------------------------- with a disturbance observer
def run_observer(inputs) -> Outcome:
    """The observer's section (:func:`.observer.observer_results` on this section's flights)."""
    return Outcome(observer.observer_results(inputs.result("beyond_the_paper"), inputs.flights("beyond_the_paper")))


def observer_content(res: dict, results: dict) -> list:
    """The wind target, each ``-do`` law against its base law, and the estimate against the truth."""
    wt = res["wind_target"]
    if wt.get("met") is None:
        blocks = [Markdown("The wind target was not flown.")]
    else:
        fails = {r["controller"]: (r["failures"], r["seeds"]) for r in (results.get("beyond_the_paper") or {}).get("rows", [])
                 if r["condition"] == wt["condition"]}

        def law(name, rms):
            f, n = fails.get(name, (0, 0))
            return f"{name} {num(rms)} m" + (f" (fails {f} of {n} seeds)" if f else "")

        (claim,) = observer_claims(wt)  # the one verdict the docs show too, recomputed from the medians
        verdict = "**met**" if claim.verdict is Verdict.HOLDS else f"**not met** ({claim.reason.rstrip('.')})"
        others = {n: v for n, v in wt.get("others", {}).items() if n != wt["base"]}
        flying = {n: v for n, v in others.items() if fails.get(n, (0, 0))[0] == 0}
        if wt.get("every_other_fails"):
            other = "every other controller fails"
        elif flying:
            best = min(flying, key=flying.get)
            other = f"best other controller that flies every seed: {law(best, flying[best])}"
        elif others:
            best = min(others, key=lambda n: others[n] if not math.isnan(others[n]) else math.inf)
            other = (f"every other controller fails at least one seed too (lowest median: {law(best, others[best])})")
        else:
            other = f"best other controller {num(wt['best_other_rms'])} m"
        failed = any(fails.get(n, (0, 0))[0] for n in (wt["do"], wt["base"]))
        caveat = (f"; a ratio of medians that include failed flights, position error above {num(FAIL_DISTANCE, 'g')} m"
                  if failed else "")
        blocks = [Markdown(
            f"Wind target on `{wt['condition']}` (median position RMS after the transient, seeds as in the "
            f"table): {law(wt['do'], wt['rms_do'])}, {law(wt['base'], wt['rms_base'])} (ratio "
            f"{num(wt['ratio'], '.2f')}, required {num(wt['required_ratio'], 'g')}{caveat}); {other}: {verdict}.")]

    def ratio(p):  # a ratio of two medians means something only when neither law failed a seed
        fd, fb = p.get("failures_do") or 0, p.get("failures_base") or 0
        return num(p["ratio"], ".2f") if fd == fb == 0 else f"{MISSING} (failed seeds: {fd} / {fb})"

    blocks.append(Table(["condition", "with observer", "RMS after [m]", "base law", "RMS after [m]", "base / with"],
                        [[p["condition"], p["do"], num(p["rms_do"]), p["base"], num(p["rms_base"]), ratio(p)]
                         for p in res["pairs"]]))
    est = [[k, *(f"{num(e, '.3g')} / {num(t, '.3g')}" for e, t in zip(v["error_rms"], v["truth_rms"]))]
           for k, v in res["estimates"].items()]
    if est:
        blocks += [Markdown("Force estimate against the force the plant applied (drag + external), RMS after "
                            "1 s, error / truth [N]:"), Table(["condition / law", "x", "y", "z"], est)]
    if "gust_windows" in res:
        blocks += observer.gust_blocks(res["gust_windows"])
    if "settling" in res:
        blocks += observer.settling_blocks(res["settling"])
    return blocks


#: (condition, controller) of the estimate-vs-truth figure.
OBSERVER_FIGURE = (observer.WIND_CONDITION, observer.DO_LAW)


def observer_figures(inputs) -> list:
    """The observer's force estimate against the applied force, on the wind-limited condition (seed 0)."""
    cond, law = OBSERVER_FIGURE
    return [FigureJob("beyond_observer_wind", F.fig_estimate_vs_truth,
                      (run, f"{run.controller} on {cond}: force estimate vs applied force (seed 0)"),
                      "Disturbance observer under 3 m/s mean wind + moderate Dryden turbulence on paper-limited: "
                      "force estimate dhat_x, dhat_y, dhat_z against the force the plant applied (drag + "
                      "external) [N]")
            for run in (inputs.flights("beyond_the_paper") or {}).get(cond, [])
            if run.controller == law and F.has_estimate(run)]
