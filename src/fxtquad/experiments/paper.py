"""The paper's own experiments (section 5), flown with every controller.

1. Table 2 -- the eq. 79 spiral for 100 s (:func:`run_table2`).
2. Fig. 13 -- the 1 m x step with and without integral terms (:func:`run_fig13`).
3. Table 3 -- per-step controller compute time (:func:`run_table3`, :mod:`.timing`).
4. Fixed-time check -- settling time from initial position errors of 0.1 m to 100 m in
   several directions against each fixed-time law's T_max, Lemma 1 (:func:`run_fixed_time`).
5. The paper's law against the alpha' filter that it leaves unspecified (:func:`run_paper_sensitivity`).
6. Claims audit -- each quantitative claim of the abstract and conclusion (:func:`audit_claims`).

Each is a section of the report (:data:`fxtquad.experiments.registry.SECTIONS`; their
tables are in :mod:`.report`). The "Beyond the paper" sections fly these same functions
on other plants and vehicles (:mod:`.rigid_body`, :mod:`.saturation`).
"""

from __future__ import annotations

import math

import numpy as np

from .._parallel import fork_map
from ..control import REGISTRY, builtin_names, make_controller
from ..control.fxt import settling_bound
from ..control.paper import PaperIntended, PaperLiteral
from ..metrics import settling_time, tracking_errors
from ..reporting.format import NOT_A_NUMBER, num
from ..scenario import load_scenario
from ..simulation import simulate
from . import paper_values as paper
from .base import Claim, Verdict
from .timing import call_overhead, time_controller

#: Controllers of Table 2, in report order: every built-in, in registration order (plugins are not the paper's).
CONTROLLERS = tuple(builtin_names())
#: Controllers of the fixed-time check (settling from 0.1-100 m initial errors): the laws that state a
#: settling-time bound or are the usual baselines for one.
FIXED_TIME_CONTROLLERS = ("fxt-ibs", "fxt-bs", "smc", "se3", "pid", "indi", "l1-se3")
FIXED_TIME_E0 = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0)
DIRECTIONS = {
    "x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z-up": (0.0, 0.0, 1.0), "z-down": (0.0, 0.0, -1.0),
    "xy": (2 ** -0.5, 2 ** -0.5, 0.0), "xyz": (3 ** -0.5,) * 3,
}
#: Settling tolerance of the fixed-time check [m]: the eps-ball of the fxt position chains.
FIXED_TIME_TOL = 0.05
#: Settling tolerance of Fig. 13 [m] (2 % of the step).
STEP_TOL = 0.02


def available(names) -> list[str]:
    """The names among ``names`` that are registered controllers."""
    return [n for n in names if n in REGISTRY]


def _deg(v):
    return v * 180.0 / math.pi


# --------------------------------------------------------------------- Table 2
def run_table2(progress, plant: str | None = None) -> tuple[dict, list]:
    """Table 2: the 100-s spiral with every registered controller (on ``[plant] model = plant``; None: the default)."""
    names = available(CONTROLLERS)
    rows, runs = [], []
    sc = "spiral" if plant is None else load_scenario("spiral").with_changes(plant={"model": plant})
    with progress.task("Table 2: spiral, 100 s" + (f" ({plant})" if plant else ""), len(names)) as step:
        for name in names:
            r = simulate(sc, name)
            rows.append({"controller": name, "status": r.status.value, "message": r.message,
                         "fail_time": r.fail_time, "metrics": r.metrics})
            runs.append(r)
            step()
    return {"scenario": "spiral", "paper": paper.TABLE2, "paper_row_for": paper.PAPER_ROW_FOR, "rows": rows,
            "interpretation": interpret_table2(rows)}, runs


def interpret_table2(rows) -> str:
    """Which statistic the paper's Table 2 most plausibly reports, from the paper's own text
    (:data:`.paper_values.TEXT_BOUNDS` against :data:`.paper_values.TABLE2`)."""
    t, b = paper.TABLE2, paper.TEXT_BOUNDS
    return (
        "The paper gives no statistic or unit for Table 2. Its own text bounds the errors: for the "
        f"proposed method 'x within {b['fxt-ibs']['x']:.2f} m, y within {b['fxt-ibs']['y']:.2f} m' (Fig. 5) against "
        f"{t['fxt-ibs']['x']:g} and {t['fxt-ibs']['y']:g} in the table; for sliding mode 'within {b['smc']['x']:.2f} m' "
        f"against {t['smc']['x']:g} and {t['smc']['y']:g}. A table value well below "
        "the stated bound is an average over the run, not a maximum, so the position columns are most "
        "plausibly the RMS (or mean-absolute) error over the whole 100 s, in m; we compare them with "
        "our whole-run RMS. The yaw column matches the text's yaw figures in degrees (sliding mode "
        f"'around {b['smc']['yaw_deg']:g} deg', table {t['smc']['yaw']:g}), so it is read as degrees. The PID row is "
        f"inconsistent with its own text: {t['pid']['x']:.2f} and {t['pid']['y']:.2f} exceed the stated bound "
        f"'within {b['pid']['x']:.2f} m', which no average can do.")


# --------------------------------------------------------------------- Fig. 13
def _fig13_controllers():
    out = []
    for name in ("fxt-ibs", "fxt-bs"):
        out.append((make_controller(name), paper.FIG13["with_integral" if name == "fxt-ibs" else "without_integral"]))
    for cls in (PaperIntended, PaperLiteral):
        out.append((cls(integral=True), paper.FIG13["with_integral"]))
        out.append((cls(integral=False), paper.FIG13["without_integral"]))
    return out


def run_fig13(progress) -> tuple[dict, list]:
    """Fig. 13: the 1 m x step, with and without integral terms (ours and the paper's law)."""
    rows, runs = [], []
    ctrls = _fig13_controllers()
    with progress.task("Fig. 13: 1 m x step", len(ctrls)) as step:
        for ctrl, paper_t in ctrls:
            r = simulate("step-x", ctrl)
            e = tracking_errors(r)
            ts = settling_time(r.t, e[:, 0], STEP_TOL) if r.status.value == "completed" else float("inf")
            overshoot = float(np.max(r.column("x")) - 1.0) if len(r.t) else float("nan")
            rows.append({"controller": ctrl.name, "status": r.status.value, "message": r.message,
                         "settling_time": ts, "paper_settling_time": paper_t, "overshoot": overshoot,
                         "integral": "no-integral" not in ctrl.name and ctrl.name != "fxt-bs"})
            runs.append(r)
            step()
    return {"tolerance": STEP_TOL, "rows": rows}, runs


# --------------------------------------------------------------------- paper-law sensitivity
#: Time constants [s] of the filter that supplies alpha' to the paper's law (E15).
PAPER_FILTER_TAUS = (0.005, 0.02, 0.1, 0.5, 2.0)


def run_paper_sensitivity(progress) -> dict:
    """Does the paper's law diverge only because of our alpha' filter? Fly it with several tau."""
    from ..control.paper import PaperGains

    rows = []
    variants = [(cls, integral) for cls in (PaperIntended, PaperLiteral) for integral in (True, False)]
    with progress.task("Paper law vs alpha' filter", len(variants) * len(PAPER_FILTER_TAUS)) as step:
        for cls, integral in variants:
            for tau in PAPER_FILTER_TAUS:
                ctrl = cls(PaperGains(filter_tau=tau), integral=integral)
                r = simulate("spiral", ctrl)
                rows.append({"controller": ctrl.name, "filter_tau": tau, "status": r.status.value,
                             "fail_time": r.fail_time, "message": r.message})
                step()
    return {"scenario": "spiral", "taus": list(PAPER_FILTER_TAUS), "rows": rows}


# --------------------------------------------------------------------- Table 3
def run_table3(spiral_runs, progress) -> dict:
    """Table 3: per-step compute time of every controller, compiled and pure Python [us]."""
    rows = []
    by_name = {r.controller: r for r in spiral_runs}
    # the paper's "without integral" law flies the intended law's states (same layout minus integrals)
    extra = [(PaperIntended(integral=False), None)]
    targets = [(make_controller(n), n) for n in available(CONTROLLERS)] + extra
    with progress.task("Table 3: per-step compute time", len(targets) + 1) as step:
        for ctrl, flight in targets:
            run = by_name.get(flight) or by_name.get(ctrl.name)
            if run is None or len(run.t) < 10 or run.controller_states.shape[1] != ctrl.state_size:
                run = simulate("hover", ctrl)
            t = time_controller(ctrl, run, run.vehicle)
            rows.append({"controller": ctrl.name, **t})
            step()
        overhead = call_overhead(spiral_runs[0])
        step()
    times = {r["controller"]: r["compiled_us"] for r in rows}
    ratio = times.get("fxt-ibs", float("nan")) / times.get("fxt-bs", float("nan"))
    ratio_paper = times.get("paper-intended", float("nan")) / times.get("paper-intended-no-integral", float("nan"))
    return {"paper": paper.TABLE3, "rows": rows, "call_overhead_us": overhead,
            "ratio_with_without": ratio, "ratio_with_without_paper_law": ratio_paper}


# --------------------------------------------------------------------- fixed time
def run_fixed_time(progress, names=None, vehicle: str | None = None, t_max: dict | None = None,
                   duration: float | None = None, label: str = "Fixed-time check", plant: str | None = None) -> dict:
    """Settling time to FIXED_TIME_TOL from every initial error and direction, with each T_max.

    Parameters
    ----------
    progress : progress reporter
    names : sequence of str, optional
        Controllers (default FIXED_TIME_CONTROLLERS, those registered).
    vehicle : str, optional
        Vehicle preset flown (default: the hover scenario's, Table 1 as printed).
    t_max : dict, optional
        Stated bound per controller [s] (default: Lemma 1 of the fxt laws).
    duration : float, optional
        Length of each run [s] (default: the largest bound + 10 s).
    label : str
        Progress label.
    plant : str, optional
        ``[plant] model`` flown (default: the scenario's, eq. 6).
    """
    names = available(names if names is not None else FIXED_TIME_CONTROLLERS)
    if t_max is None:
        t_max = {n: settling_bound(make_controller(n).gains)["position"] for n in names if n.startswith("fxt")}
    bounds = t_max
    if duration is None:
        duration = math.ceil(max(bounds.values(), default=50.0) + 10.0)
    base = load_scenario("hover").with_changes(scenario={"name": "fixed-time", "duration": float(duration)},
                                               output={"log_every": 10}, **({"plant": {"model": plant}} if plant else {}))
    if vehicle is not None:
        base = base.with_changes(vehicle={"preset": vehicle})
    ctrls = {name: make_controller(name) for name in names}

    def settle(job):
        name, dname, d, e0 = job
        r = simulate(base.with_changes(initial={"position": [float(-e0 * v) for v in d]}), ctrls[name])
        ts = settling_time(r.t, tracking_errors(r)[:, :3], FIXED_TIME_TOL)
        if r.status.value != "completed":
            ts = float("inf")
        return {"controller": name, "direction": dname, "e0": e0, "settling_time": ts,
                "status": r.status.value, "max_tilt_deg": _deg(r.metrics["max_tilt"])}

    jobs = [(name, dname, d, e0) for name in names for dname, d in DIRECTIONS.items() for e0 in FIXED_TIME_E0]
    with progress.task(label + (f" ({plant})" if plant else ""), len(jobs)) as step:
        rows = fork_map(settle, jobs, on_result=lambda _: step())  # independent flights, on every core
    return {"tolerance": FIXED_TIME_TOL, "duration": duration, "t_max": bounds, "rows": rows,
            "directions": {k: list(v) for k, v in DIRECTIONS.items()}}


# --------------------------------------------------------------------- claims
def _row(table2, name):
    for r in table2["rows"]:
        if r["controller"] == name:
            return r
    return None


def _reduction(table2, ours, base, axis):
    a, b = _row(table2, ours), _row(table2, base)
    if a is None or b is None or a["status"] != "completed" or b["status"] != "completed":
        return None
    return 1.0 - a["metrics"][f"{axis}_rms"] / b["metrics"][f"{axis}_rms"]


def _fixed_time_claim(res) -> Claim:
    """The fixed-time claim, judged by the check that can fail (:mod:`.fixed_time`): growth per decade."""
    from .fixed_time import Verdict as FT
    from .fixed_time import position_verdicts

    att = (res.get("fixed_time_attitude") or {}).get("verdicts", {})
    pos = position_verdicts(res["fixed_time"])
    fixed = [n for n, v in att.items() if v["verdict"] == FT.FIXED_TIME.value]
    grows = [n for n, v in att.items() if v["verdict"] == FT.GROWS.value]
    paper_ok = any(att.get(n, {}).get("verdict") == FT.FIXED_TIME.value for n in ("paper-literal", "paper-intended"))
    measured = ("attitude loop, yaw-rate errors 1e2-1e5 rad/s: " + (", ".join(
        f"{n} last decade {num(att[n]['last_decade'], '+.3f')} s" for n in att if n in fixed + grows) or "not flown")
                + "; position loop 0.1-100 m: " + ", ".join(
        f"{n} {v['verdict']}" + (f" ({num(v['last_decade'], '+.2f')} s per decade)" if v['last_decade'] is not None
                                 else "") for n, v in pos.items()))
    scope = ""
    if fixed and not paper_ok:
        scope = (f"for the paper's law; it holds, within the tested range, for {', '.join(fixed)} on the attitude "
                 "loop, and for no law on the position loop (tilt and thrust limits)")
    return Claim(
        "convergence within a predefined (fixed) time, independent of the initial state",
        measured,
        Verdict.HOLDS if paper_ok else Verdict.DOES_NOT_HOLD,
        ("the printed law diverges before any settling can be measured. The check judges the growth of the "
         "settling time per decade of initial error, which tells a fixed-time law from an exponential one "
         f"(those whose time grows: {', '.join(grows) or 'none'}); with a tilt limit and no thrust reversal "
         "every law's position settling grows once the limits bind"),
        scope=scope)


def audit_claims(res) -> list[Claim]:
    """One :class:`~.base.Claim` per quantitative claim of the abstract and conclusion.

    ``res`` maps ``table2``, ``table3``, ``fixed_time``, ``fig13`` and (optionally) ``fixed_time_attitude``,
    ``paper_sensitivity`` to those sections' results.
    """
    t2 = res["table2"]
    claims = []
    paper_rows = {n: _row(t2, n) for n in ("paper-literal", "paper-intended")}
    paper_fate = ", ".join(f"{n} {r['status']} at {r['fail_time'] * 1e3:.0f} ms" if r.get("fail_time") is not None
                           else f"{n} {r['status']}" for n, r in paper_rows.items() if r)
    sens = (res.get("paper_sensitivity") or {}).get("rows", [])
    if sens:
        n_div = sum(r["status"] != "completed" for r in sens)
        taus = res["paper_sensitivity"]["taus"]
        paper_fate += f"; {n_div} of {len(sens)} flights with alpha' filters of {min(taus)}-{max(taus)} s diverge"
    for (base, axis), claimed in paper.CLAIMED_REDUCTION.items():
        red = _reduction(t2, "fxt-ibs", base, axis)
        if _row(t2, base) is None:
            claims.append(Claim(f"{axis}-error {claimed:.0%} lower than {base.upper()}", f"{base} not available",
                                Verdict.NOT_TESTABLE, "baseline missing"))
            continue
        meas = (f"fxt-ibs vs {base}: whole-run RMS {axis} {red:.1%} lower" if red is not None else NOT_A_NUMBER)
        claims.append(Claim(
            f"{axis}-error {claimed:.0%} lower than {base.upper()} (abstract, conclusion)",
            meas + f"; the paper's own law: {paper_fate}",
            Verdict.DOES_NOT_HOLD,
            ("the printed law (and its evident reading) diverges, so it reduces nothing; "
             "the ratio also depends on how the baseline is tuned, which the paper does not give. "
             f"Our well-posed fxt-ibs reaches {red:.0%}" if red is not None else "the printed law diverges")))
    yaw = {r["controller"]: r["metrics"]["yaw_rms"] for r in t2["rows"] if r["status"] == "completed"}
    still = [k for k, v in yaw.items() if v == 0.0]
    moved = {k: v for k, v in yaw.items() if v != 0.0}
    claims.append(Claim(
        "yaw error nearly zero under the proposed controller",
        "whole-run yaw RMS [rad]: " + ", ".join(f"{k} {v:.1e}" for k, v in yaw.items()),
        Verdict.HOLDS_TRIVIALLY,
        ("with Jx = Jy (Table 1) and psi_d = 0 the coupling term (Jx - Jy) dphi dtheta is zero, so a law that "
         "commands no yaw moment of its own leaves the yaw axis unexcited: yaw RMS exactly 0 for "
         f"{', '.join(still) or 'none'}"
         + (f"; {', '.join(moved)} couple roll and pitch into yaw through their own attitude error (at most "
            f"{math.degrees(max(moved.values())):.2g} deg RMS)" if moved else "")
         + "; it does not distinguish the proposed method")))
    t3 = res["table3"]
    ratio = t3["ratio_with_without"]
    ratio_p = t3.get("ratio_with_without_paper_law", float("nan"))
    claims.append(Claim(
        f"integral terms reduce the per-step time by {paper.CLAIMED_STEP_TIME_REDUCTION:.1%} "
        f"(Table 3: {paper.TABLE3['with_integral_ms']:g} vs {paper.TABLE3['without_integral_ms']:g} ms)",
        f"with/without integral: fxt-ibs/fxt-bs {ratio:.2f}x, paper-intended {ratio_p:.2f}x",
        Verdict.DOES_NOT_HOLD if (ratio >= 0.9 and not math.isnan(ratio)) else Verdict.HOLDS,
        ("the integral terms add states and arithmetic to the same law; removing work cannot "
         "make a step slower, so the printed ratio cannot come from the printed equations")))
    claims.append(_fixed_time_claim(res))
    claims.append(Claim(
        "the control law is smooth and free of singularities (contribution 2)",
        ("printed law: sgn(e)/e terms (eqs. 14-77) are unbounded at e = 0; eq. 78 divides by "
         "sin(psi) = 0 on the whole run; the intended reading keeps sgn(e) (discontinuous) and "
         "divides the integral terms by e. fxt-ibs: finite output at e = 0 exactly (contract "
         "tests, 10,000 random states)"),
        Verdict.DOES_NOT_HOLD,
        ("singular and discontinuous as printed; a law free of its singularities needs the changes of fxt-ibs, "
         "whose fixed-time terms are smooth (no division by an error, no sgn) but whose conditional-integration "
         "switch is discontinuous and whose tilt and thrust clamps are not differentiable where they bind "
         "(docs/fxt-ibs.md)")))
    f13 = {r["controller"]: r for r in res["fig13"]["rows"]}
    if "fxt-ibs" in f13 and "fxt-bs" in f13:
        own = {k: v for k, v in f13.items() if k.startswith("paper")}
        diverged = [k for k, v in own.items() if v["status"] != "completed"]
        unsettled = [k for k, v in own.items() if v["status"] == "completed" and not math.isfinite(v["settling_time"])]
        fate = "; ".join(part for part in (
            f"{', '.join(diverged)} diverge{'s' if len(diverged) == 1 else ''} on the step" if diverged else "",
            f"{', '.join(unsettled)} complete{'s' if len(unsettled) == 1 else ''} without settling" if unsettled else "")
            if part) or "its own law settles"
        claims.append(Claim(
            f"Fig. 13: with integral terms the 1 m step converges in {paper.FIG13['with_integral']:g} s, without in "
            f"{paper.FIG13['without_integral']:g} s",
            (f"fxt-ibs {num(f13['fxt-ibs']['settling_time'], '.2f')} s, "
             f"fxt-bs {num(f13['fxt-bs']['settling_time'], '.2f')} s; "
             + ", ".join(f"{k}: {v['status']}" + ("" if v["status"] != "completed" else
                                                  f", settling {num(v['settling_time'], '.2f')} s"
                                                  if math.isfinite(v["settling_time"]) else ", never settles")
                         for k, v in own.items())),
            Verdict.NOT_TESTABLE,
            ("the paper gives neither gains nor tolerance for 'convergence time'; of its own law, "
             f"{fate}, and the times of a well-posed law are set by its gains")))
    return claims
