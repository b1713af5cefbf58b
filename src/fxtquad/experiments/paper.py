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

from .._jit import end_async
from .._parallel import fork_map
from ..control import REGISTRY, builtin_names, make_controller
from ..control.fxt import settling_bound
from ..control.paper import PaperIntended, PaperLiteral
from ..metrics import settling_time, tracking_errors
from ..reporting.format import num
from ..scenario import load_scenario
from ..simulation import simulate
from . import paper_values as paper
from .base import Claim, Verdict
from .timing import call_overhead

#: Controllers of Table 2, in report order: every built-in, in registration order (plugins are not the paper's),
#: but the laws that solve an optimisation problem online (``mpc``, ``nmpc``: milliseconds per step; the
#: real-motor table flies them, benchmarks/bench_controllers.py times them).
CONTROLLERS = tuple(n for n in builtin_names() if not REGISTRY[n].solves_online)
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
def _compile_ahead(names):
    """Start compiling the laws ``names`` fly (and the engine's loop) on every core, in flight order.

    One after the other, each flight would compile its law alone, on one core, before it flies:
    Table 2, which six sections wait for, was one core's compilation of 17 laws on a fresh install.
    Compiled ahead, a flight waits only for its own law (:func:`fxtquad._jit.warm_async`); nothing
    is started when every law is cached. Returns the background compilation (or None).
    """
    from .._jit import Kernel, warm_async
    from ..simulation.engine import run_loop

    laws = [k for k in (getattr(make_controller(n), "kernel", None) for n in names) if isinstance(k, Kernel)]
    return warm_async(laws + [run_loop], first=laws[:1] + [run_loop] + laws[1:])


def run_table2(progress, plant: str | None = None) -> tuple[dict, list]:
    """Table 2: the 100-s spiral with every registered controller (on ``[plant] model = plant``; None: the default)."""
    names = available(CONTROLLERS)
    rows, runs = [], []
    sc = "spiral" if plant is None else load_scenario("spiral").with_changes(plant={"model": plant})
    bg = _compile_ahead(names)
    try:
        with progress.task("Table 2: spiral, 100 s" + (f" ({plant})" if plant else ""), len(names)) as step:
            for name in names:
                r = simulate(sc, name)
                rows.append({"controller": name, "status": r.status.value, "message": r.message,
                             "fail_time": r.fail_time, "metrics": r.metrics})
                runs.append(r)
                step()
    except BaseException:
        end_async(bg, wait=False)
        raise
    end_async(bg)
    return {"scenario": "spiral", "paper": paper.TABLE2, "paper_row_for": paper.PAPER_ROW_FOR, "rows": rows,
            "interpretation": interpret_table2(rows)}, runs


def interpret_table2(rows) -> str:
    """Which statistic the paper's Table 2 most plausibly reports, from the paper's own text
    (:data:`.paper_values.TEXT_BOUNDS` against :data:`.paper_values.TABLE2`)."""
    t, b = paper.TABLE2, paper.TEXT_BOUNDS
    return (
        "The paper gives no statistic or unit for Table 2. Its own text bounds the errors: for the "
        f"proposed method 'x within {num(b['fxt-ibs']['x'], '.2f')} m, y within {num(b['fxt-ibs']['y'], '.2f')} m' (Fig. 5) against "
        f"{num(t['fxt-ibs']['x'], 'g')} and {num(t['fxt-ibs']['y'], 'g')} in the table; for sliding mode 'within {num(b['smc']['x'], '.2f')} m' "
        f"against {num(t['smc']['x'], 'g')} and {num(t['smc']['y'], 'g')}. A table value well below "
        "the stated bound is an average over the run, not a maximum, so the position columns are most "
        "plausibly the RMS (or mean-absolute) error over the whole 100 s, in m; we compare them with "
        "our whole-run RMS. The yaw column matches the text's yaw figures in degrees (sliding mode "
        f"'around {num(b['smc']['yaw_deg'], 'g')} deg', table {num(t['smc']['yaw'], 'g')}), so it is read as degrees. The PID row is "
        f"inconsistent with its own text: {num(t['pid']['x'], '.2f')} and {num(t['pid']['y'], '.2f')} exceed the stated bound "
        f"'within {num(b['pid']['x'], '.2f')} m', which no average can do.")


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
#: Interleaved rounds of the per-controller timings, and of the two pairs the 51.6 % claim compares.
TABLE3_ROUNDS, PAIR_ROUNDS = 7, 21
#: The pairs of Table 3's claim, with / without the integral terms: ours, and the paper's law.
TABLE3_PAIRS = {"fxt-ibs/fxt-bs": ("fxt-ibs", "fxt-bs"),
                "paper-intended": ("paper-intended", "paper-intended-no-integral")}


def run_table3(spiral_runs, progress) -> dict:
    """Table 3: per-step compute time of every controller, compiled (interleaved rounds, median and a
    95 % interval) and pure Python [us]; the ratio with/without integral terms of each pair of
    :data:`TABLE3_PAIRS` from :data:`PAIR_ROUNDS` interleaved rounds, with its interval."""
    from .timing import median_interval, python_time, ratio_interval, time_interleaved

    by_name = {r.controller: r for r in spiral_runs}
    # the paper's "without integral" law flies the intended law's states (same layout minus integrals)
    extra = [(PaperIntended(integral=False), None)]
    targets = []
    for ctrl, flight in [(make_controller(n), n) for n in available(CONTROLLERS)] + extra:
        run = by_name.get(flight) or by_name.get(ctrl.name)
        if run is None or len(run.t) < 10 or run.controller_states.shape[1] != ctrl.state_size:
            run = simulate("hover", ctrl)
        targets.append((ctrl.name, ctrl, run))
    with progress.task("Table 3: per-step compute time", len(targets) + 3) as step:
        compiled = time_interleaved(targets, rounds=TABLE3_ROUNDS)
        step()
        paired = [t for t in targets if any(t[0] in p for p in TABLE3_PAIRS.values())]
        pair_times = time_interleaved(paired, rounds=PAIR_ROUNDS)
        pairs = {k: ratio_interval(pair_times[a], pair_times[b]) | {"with": a, "without": b}
                 for k, (a, b) in TABLE3_PAIRS.items() if a in pair_times and b in pair_times}
        step()
        rows = []
        for name, ctrl, run in targets:
            med, lo, hi = median_interval(compiled[name])
            rows.append({"controller": name, "compiled_us": med, "compiled_us_low": lo, "compiled_us_high": hi,
                         "compiled_us_min": min(compiled[name]), "python_us": python_time(ctrl, run, run.vehicle)})
            step()
        overhead = call_overhead(spiral_runs[0])
        step()
    nan = {"ratio": float("nan")}
    return {"paper": paper.TABLE3, "rows": rows, "call_overhead_us": overhead, "rounds": TABLE3_ROUNDS,
            "pairs": pairs, "load": _load(),
            "ratio_with_without": pairs.get("fxt-ibs/fxt-bs", nan)["ratio"],
            "ratio_with_without_paper_law": pairs.get("paper-intended", nan)["ratio"]}


def _load() -> float | None:
    """The machine's 1-minute load average (None where the OS does not say)."""
    import os

    try:
        return float(os.getloadavg()[0])
    except (AttributeError, OSError):
        return None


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
#: Where the paper's Table 2 prints 0 (two decimals in its yaw column): below this, a yaw RMS is "nearly zero" [deg].
YAW_NEARLY_ZERO_DEG = 0.005
#: Roll errors [rad] of the smoothness probe (above the sqrt(eps) = 1e-3 of the paper law's regularisation, E8),
#: and the half-width [rad] of the step across zero at which a jump of the command is measured.
PROBE_ERRORS, PROBE_JUMP = (1e-1, 1e-2, 1e-3), 1e-9
#: A command that grows by more than this per decade of error toward zero is unbounded there (1/e: 10).
PROBE_GROWTH = 2.0
#: A jump across zero error of more than this share of the command at 0.1 rad is a discontinuity.
PROBE_STEP = 1e-3
#: The laws the smoothness probe evaluates: the paper's two readings, then ours.
PROBE_LAWS = ("paper-literal", "paper-intended", "fxt-ibs", "fxt-bs")
SPIRAL = "the 100-s spiral (eq. 79), preset paper (Table 1, ideal motors), dt = 1 ms, whole-run RMS"
PAPER_LAWS = ("paper-literal", "paper-intended")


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


def _pct(v, spec=".1f") -> str:
    return "n/a" if v is None else f"{num(100 * v, spec)} %"


def _reduction_claim_text(base, axis, claimed) -> str:
    return f"{axis}-error {num(claimed, '.0%')} lower than {base.upper()} (abstract, conclusion)"


def paper_table_claims() -> list[Claim]:
    """Each percentage of the abstract and conclusion against the paper's own tables (errata E24, E21).

    A reduction "X % lower" holds by the table when the table's ``1 - proposed/baseline`` is at
    least X; the scope says where text and table disagree (beyond the rounding of the text's figure).
    """
    t2, claims = paper.TABLE2, []
    for (base, axis), claimed in paper.CLAIMED_REDUCTION.items():
        implied = 1.0 - t2["fxt-ibs"][axis] / t2[base][axis]
        agree = abs(implied - claimed) < 0.005  # the text gives whole percent
        claims.append(Claim(
            _reduction_claim_text(base, axis, claimed),
            f"Table 2: proposed {num(t2['fxt-ibs'][axis], 'g')}, {base.upper()} {num(t2[base][axis], 'g')}: {_pct(implied)} lower",
            Verdict.HOLDS if implied >= claimed else Verdict.DOES_NOT_HOLD,
            (f"read as 'at least {num(claimed, '.0%')}': the paper's own Table 2 gives {_pct(implied)}"
             + ("" if agree else "; text and table disagree (errata E24)")),
            scope="" if agree else f"by the paper's Table 2, which gives {_pct(implied)} (text and table disagree)",
            judged=f"the paper's own Table 2 (its proposed-method and {base.upper()} rows), as printed",
            numbers={"claimed": claimed, "table2_implied": implied, "proposed": t2["fxt-ibs"][axis],
                     "baseline": t2[base][axis]}))
    t3 = paper.TABLE3
    implied = 1.0 - t3["with_integral_ms"] / t3["without_integral_ms"]
    claimed = paper.CLAIMED_STEP_TIME_REDUCTION
    agree = abs(implied - claimed) < 0.0005  # the text gives 0.1 %
    claims.append(Claim(
        _step_claim_text(),
        f"Table 3: {num(t3['with_integral_ms'], 'g')} vs {num(t3['without_integral_ms'], 'g')} ms: {_pct(implied)} less",
        Verdict.HOLDS if agree else Verdict.DOES_NOT_HOLD,
        "the abstract's percentage is the table's arithmetic" if agree else "the table gives another percentage",
        judged="the paper's own Table 3, as printed",
        numbers={"claimed": claimed, "table3_implied": implied}))
    return claims


def _step_claim_text() -> str:
    return (f"integral terms reduce the per-step time by {num(paper.CLAIMED_STEP_TIME_REDUCTION, '.1%')} "
            f"(Table 3: {num(paper.TABLE3['with_integral_ms'], 'g')} vs {num(paper.TABLE3['without_integral_ms'], 'g')} ms)")


def _paper_fate(res) -> tuple[str, bool]:
    """How the paper's law ends on the spiral (words), and whether every reading of it completed."""
    t2 = res["table2"]
    rows = {n: _row(t2, n) for n in PAPER_LAWS}
    fate = ", ".join(f"{n} {r['status']} at {num(r['fail_time'] * 1e3, '.0f')} ms" if r.get("fail_time") is not None
                     else f"{n} {r['status']}" for n, r in rows.items() if r)
    sens = (res.get("paper_sensitivity") or {}).get("rows", [])
    if sens:
        n_div = sum(r["status"] != "completed" for r in sens)
        taus = res["paper_sensitivity"]["taus"]
        fate += f"; {n_div} of {len(sens)} flights with alpha' filters of {min(taus)}-{max(taus)} s diverge"
    flies = all(r is not None and r["status"] == "completed" for r in rows.values())
    return fate, flies


def _paper_law_reduction_claims(res) -> list[Claim]:
    """The four reductions judged on the paper's law: not testable when it cannot fly the spiral."""
    t2 = res["table2"]
    fate, flies = _paper_fate(res)
    law_fate = "the paper's law flies too" if flies else "the paper's law cannot fly"
    claims = []
    for (base, axis), claimed in paper.CLAIMED_REDUCTION.items():
        judged = f"{' and '.join(PAPER_LAWS)} (the paper's law as printed, as intended), its gains, vs {base} " \
                 f"default gains; {SPIRAL}"
        if _row(t2, base) is None or any(_row(t2, n) is None for n in PAPER_LAWS):
            claims.append(Claim(_reduction_claim_text(base, axis, claimed), "a law of the comparison was not flown",
                                Verdict.NOT_TESTABLE, "a law of the comparison is missing", judged=judged))
            continue
        reds = {n: _reduction(t2, n, base, axis) for n in PAPER_LAWS}
        if not flies:
            verdict, why = Verdict.NOT_TESTABLE, "the paper's law cannot fly the spiral, so there is no error to compare"
        else:
            ok = all(v is not None and v >= claimed for v in reds.values())
            verdict = Verdict.HOLDS if ok else Verdict.DOES_NOT_HOLD
            why = ", ".join(f"{n} {_pct(v)} lower" for n, v in reds.items())
        claims.append(Claim(
            _reduction_claim_text(base, axis, claimed), f"the paper's law: {fate}", verdict,
            why + "; the ratio also depends on how the baseline is tuned, which the paper does not give "
                  "(our fxt-ibs against it, default and tuned gains: the equal-budget tuning chapter)",
            judged=judged, numbers={"claimed": claimed, **{f"reduction_{n}": v for n, v in reds.items()},
                                    **{f"completed_{n}": _row(t2, n)["status"] == "completed" for n in PAPER_LAWS}}))
    return claims


def _yaw_claim(res) -> Claim:
    """'Yaw error nearly zero': below what Table 2 prints as 0, and whether the baselines are too."""
    t2 = res["table2"]
    yaw = {r["controller"]: math.degrees(r["metrics"]["yaw_rms"]) for r in t2["rows"] if r["status"] == "completed"}
    law = yaw.get("fxt-ibs")
    others = {n: yaw.get(n) for n in ("pid", "smc")}
    small = [n for n, v in yaw.items() if v < YAW_NEARLY_ZERO_DEG]
    moved = {n: v for n, v in yaw.items() if v >= YAW_NEARLY_ZERO_DEG}
    if law is None:
        verdict = Verdict.NOT_TESTABLE
    elif law >= YAW_NEARLY_ZERO_DEG:
        verdict = Verdict.DOES_NOT_HOLD
    elif all(v is not None and v < YAW_NEARLY_ZERO_DEG for v in others.values()):
        verdict = Verdict.HOLDS_TRIVIALLY  # the baselines' yaw is as small: it does not distinguish the method
    else:
        verdict = Verdict.HOLDS
    fate, flies = _paper_fate(res)
    law_fate = "the paper's law flies too" if flies else "the paper's law cannot fly"
    return Claim(
        "yaw error nearly zero under the proposed controller (abstract, conclusion)",
        "whole-run yaw RMS [deg]: " + ", ".join(f"{k} {num(v, '.1e')}" for k, v in yaw.items()) + f"; the paper's law: {fate}",
        verdict,
        (f"'nearly zero' read as below {num(YAW_NEARLY_ZERO_DEG, 'g')} deg (what Table 2's two decimals print as 0); with "
         "Jx = Jy (Table 1) and psi_d = 0 the coupling term (Jx - Jy) dphi dtheta is zero, so a law that commands no "
         f"yaw moment of its own leaves yaw unexcited: below it {', '.join(small) or 'none'}"
         + (f"; above it {', '.join(moved)} (at most {num(max(moved.values()), '.2g')} deg)" if moved else "")
         + ("; pid and smc are below it too, so it does not distinguish the proposed method"
            if verdict is Verdict.HOLDS_TRIVIALLY else "")),
        judged=(f"fxt-ibs ({law_fate}) against pid and smc, default gains; {SPIRAL}"),
        numbers={"threshold_deg": YAW_NEARLY_ZERO_DEG, **{f"yaw_rms_deg_{k}": v for k, v in yaw.items()}})


def step_time_verdict(low: float, high: float, claimed_ratio: float) -> tuple[Verdict, str]:
    """The verdict on "integral terms reduce the per-step time" from an interval of the ratio with/without.

    ``not measurable`` when the interval contains 1 (equal times not excluded); ``does not hold``
    when it lies above 1 (slower with them), or below 1 but above ``claimed_ratio`` (faster, by
    less than claimed); ``holds`` when it reaches ``claimed_ratio`` or below.
    """
    if not (math.isfinite(low) and math.isfinite(high)):
        return Verdict.NOT_MEASURABLE, "no interval"
    if low <= 1.0 <= high:
        return Verdict.NOT_MEASURABLE, "the interval contains 1: equal times are not excluded"
    if low > 1.0:
        return Verdict.DOES_NOT_HOLD, "slower with the integral terms"
    if low <= claimed_ratio:
        return Verdict.HOLDS, "as much faster as claimed, or more"
    return Verdict.DOES_NOT_HOLD, "faster with the integral terms, but by less than claimed"


def _step_time_claim(res) -> Claim:
    t3 = res["table3"]
    pairs = t3.get("pairs") or {}
    claimed_ratio = paper.TABLE3["with_integral_ms"] / paper.TABLE3["without_integral_ms"]
    ours = pairs.get("fxt-ibs/fxt-bs") or {"ratio": t3.get("ratio_with_without", math.nan), "low": math.nan,
                                           "high": math.nan, "rounds": 0}
    verdict, why = step_time_verdict(ours["low"], ours["high"], claimed_ratio)

    def said(p):
        return (f"{num(p['ratio'], '.3f')}x (95 % interval {num(p['low'], '.3f')}-{num(p['high'], '.3f')}, "
                f"{p.get('rounds', 0)} interleaved rounds)")

    load = t3.get("load")
    measured = ("time with / without integral terms: fxt-ibs/fxt-bs " + said(ours)
                + "".join(f"; {k} ({p['with']} / {p['without']}) {said(p)}" for k, p in pairs.items()
                          if k != "fxt-ibs/fxt-bs")
                + (f"; machine load {num(load, '.1f')}" if load is not None else ""))
    return Claim(
        _step_claim_text(), measured, verdict,
        (f"claimed ratio {num(claimed_ratio, '.3f')}; measured: {why}. The integral terms add states and arithmetic to the "
         "same law; removing work cannot make a step slower, so the printed ratio cannot come from the printed "
         "equations (errata E21)"),
        judged=("fxt-ibs against fxt-bs (the well-posed law with and without its integral stage), compiled kernels on "
                "their own spiral states, default gains; timed on the machine that ran the reproduction"),
        numbers={"claimed_ratio": claimed_ratio, "ratio": ours["ratio"], "low": ours["low"], "high": ours["high"]},
        timed=True)


def _fixed_time_claim(res) -> Claim:
    """The fixed-time claim, judged by the check that can fail (:mod:`.fixed_time`): growth per decade,
    at the step where the settling times have converged."""
    from .fixed_time import Verdict as FT
    from .fixed_time import position_verdicts

    fa = res.get("fixed_time_attitude") or {}
    att = fa.get("verdicts", {})
    pos = position_verdicts(res["fixed_time"])
    fixed = [n for n, v in att.items() if v["verdict"] == FT.FIXED_TIME.value]
    grows = [n for n, v in att.items() if v["verdict"] == FT.GROWS.value]
    paper_v = {n: att.get(n, {}).get("verdict") for n in PAPER_LAWS}
    paper_flew = {n: all(r["status"] == "completed" for r in fa.get("rows", []) if r["controller"] == n)
                  for n in PAPER_LAWS}
    if any(v == FT.FIXED_TIME.value for v in paper_v.values()):
        verdict = Verdict.HOLDS
    elif att and not any(paper_flew.values()):
        verdict = Verdict.NOT_TESTABLE  # a law that cannot fly cannot be timed
    else:
        verdict = Verdict.DOES_NOT_HOLD
    dt = fa.get("dt", 1e-3)
    measured = (f"attitude loop, yaw-rate errors {num(min(fa.get('e0', [0])), 'g')}-{num(max(fa.get('e0', [0])), 'g')} "
                f"rad/s at dt = {num(dt, 'g')} s: " + (", ".join(
                    f"{n} last decade {num(att[n]['last_decade'], '+.3f')} s" for n in att if n in fixed + grows)
                    or "not flown")
                + "; position loop 0.1-100 m: " + ", ".join(
                    f"{n} {v['verdict']}" + (f" ({num(v['last_decade'], '+.2f')} s per decade)"
                                             if v['last_decade'] is not None else "") for n, v in pos.items()))
    what = {Verdict.NOT_TESTABLE: "the paper's law diverges before any settling can be measured",
            Verdict.DOES_NOT_HOLD: "the paper's law flies but its settling time is not bounded",
            Verdict.HOLDS: "the paper's law is fixed-time in the tested range"}[verdict]
    scope = ""
    if fixed and verdict is not Verdict.HOLDS:
        scope = (f"for the paper's law; it holds, within the tested range, for {', '.join(fixed)} on the attitude "
                 "loop, and for no law on the position loop (tilt and thrust limits)")
    return Claim(
        "convergence within a predefined (fixed) time, independent of the initial state (abstract)",
        measured, verdict,
        (f"{what}. The check judges the growth of the settling time per decade of initial error, which tells a "
         "fixed-time law from an exponential one (those whose time grows: "
         f"{', '.join(grows) or 'none'}), at a step where the settling times have converged; with a tilt limit "
         "and no thrust reversal every law's position settling grows once the limits bind"),
        scope=scope,
        judged=(f"every law of Table 2 with default gains: attitude (yaw) loop at dt = {num(dt, 'g')} s "
                f"(converged step), position loop at dt = 1 ms; the paper's law as {' and '.join(PAPER_LAWS)}"),
        numbers={"dt": dt, **{f"verdict_{n}": v["verdict"] for n, v in att.items()},
                 **{f"last_decade_{n}": v["last_decade"] for n, v in att.items()}})


def smoothness_probe(names=PROBE_LAWS) -> dict:
    """Each law's moment command near zero roll error, at hover on Table 1's vehicle.

    Returns
    -------
    dict
        Per law: ``errors`` [rad] (:data:`PROBE_ERRORS`), ``u`` (the largest moment command at each),
        ``u_zero`` (at zero error), ``growth`` (the largest ratio of the command from one decade of
        error to the next smaller) and ``jump`` (the change of the command across zero, from
        ``-PROBE_JUMP`` to ``+PROBE_JUMP`` rad, over the command at 0.1 rad).
    """
    from ..plant.quadrotor import PHI
    from ..plant.vehicle import PRESETS
    from ..reference.base import REF_SIZE

    vehicle = PRESETS["paper"]

    def moment(ctrl, e):
        x, r = np.zeros(12), np.zeros(REF_SIZE)
        x[PHI] = -e  # e = phi_d - phi, phi_d = 0 at hover
        xc = np.asarray(ctrl.initial_state(x.copy(), r.copy(), vehicle), float)
        u, _, _ = ctrl.compute(0.0, x, xc, r, vehicle)
        return u[1:]

    out = {}
    for n in available(names):
        c = make_controller(n)
        u = [float(np.max(np.abs(moment(c, e)))) for e in PROBE_ERRORS]
        zero = moment(c, 0.0)
        jump = float(np.max(np.abs(moment(c, PROBE_JUMP) - moment(c, -PROBE_JUMP))))
        out[n] = {"errors": list(PROBE_ERRORS), "u": u, "u_zero_finite": bool(np.all(np.isfinite(zero))),
                  "growth": max(b / a if a > 0 else math.inf for a, b in zip(u, u[1:])),
                  "jump": jump / u[0] if u[0] > 0 else math.inf}
    return out


def _smooth(p) -> tuple[bool, str]:
    """Whether a probed law is smooth near zero error, and why not."""
    why = []
    if not p["u_zero_finite"]:
        why.append("non-finite at zero error")
    if p["growth"] > PROBE_GROWTH:
        why.append(f"command x{num(p['growth'], '.3g')} per decade of error toward zero (unbounded)")
    if p["jump"] > PROBE_STEP:
        why.append(f"jumps by {num(100 * p['jump'], '.3g')} % of its 0.1-rad value across zero error (discontinuous)")
    return not why, "; ".join(why)


def _smoothness_claim(res) -> Claim:
    probe = res.get("smoothness") or {}
    judged = (f"{', '.join(probe) or 'no law'}: moment command at hover on Table 1's vehicle, roll errors "
              f"{', '.join(num(e, 'g') for e in PROBE_ERRORS)} rad and +-{num(PROBE_JUMP, 'g')} rad, default gains")
    if not all(n in probe for n in PAPER_LAWS):
        return Claim("the control law is smooth and free of singularities (contribution 2)", "not probed",
                     Verdict.NOT_TESTABLE, "the paper's law was not probed", judged=judged)
    verdicts = {n: _smooth(p) for n, p in probe.items()}
    paper_ok = all(verdicts[n][0] for n in PAPER_LAWS)
    ours = [n for n in probe if n not in PAPER_LAWS and verdicts[n][0]]
    return Claim(
        "the control law is smooth and free of singularities (contribution 2)",
        "; ".join(f"{n}: |u| {', '.join(num(v, '.3g') for v in p['u'])} at those errors, jump {num(p['jump'], '.2g')}"
                  for n, p in probe.items()),
        Verdict.HOLDS if paper_ok else Verdict.DOES_NOT_HOLD,
        ("; ".join(f"{n}: {verdicts[n][1]}" for n in PAPER_LAWS if not verdicts[n][0]) or "the paper's law is smooth"
         + " on this probe")
        + (". As printed (E8, E9) sgn(e)/e is unbounded at e = 0; the intended reading keeps sgn(e). "
           f"Smooth on this probe: {', '.join(ours) or 'none'}; fxt-ibs divides by no error and has no sgn, but "
           "its conditional-integration switch is discontinuous and its tilt and thrust clamps are not "
           "differentiable where they bind (docs/fxt-ibs.md)"),
        scope=(f"for the paper's law; {', '.join(ours)} {'is' if len(ours) == 1 else 'are'} smooth on the same probe"
               if ours and not paper_ok else ""),
        judged=judged,
        numbers={f"{k}_{n}": p[k] for n, p in probe.items() for k in ("growth", "jump")})


def _fig13_claim(res) -> Claim | None:
    f13 = {r["controller"]: r for r in res["fig13"]["rows"]}
    if "fxt-ibs" not in f13 or "fxt-bs" not in f13:
        return None
    own = {k: v for k, v in f13.items() if k.startswith("paper")}
    settled = {k: v["settling_time"] for k, v in own.items()
               if v["status"] == "completed" and math.isfinite(v["settling_time"])}
    diverged = [k for k, v in own.items() if v["status"] != "completed"]
    unsettled = [k for k, v in own.items() if v["status"] == "completed" and k not in settled]
    if len(settled) < len(own):
        verdict = Verdict.NOT_TESTABLE  # the law cannot fly (or settle on) the step: no time to compare
    else:
        within = all(abs(v["settling_time"] - v["paper_settling_time"]) <= 0.1 * v["paper_settling_time"]
                     for v in own.values())
        verdict = Verdict.HOLDS if within else Verdict.DOES_NOT_HOLD
    fate = "; ".join(part for part in (
        f"{', '.join(diverged)} diverge{'s' if len(diverged) == 1 else ''} on the step" if diverged else "",
        f"{', '.join(unsettled)} complete{'s' if len(unsettled) == 1 else ''} without settling" if unsettled else "")
        if part) or "its own law settles"
    return Claim(
        f"Fig. 13: with integral terms the 1 m step converges in {num(paper.FIG13['with_integral'], 'g')} s, without in "
        f"{num(paper.FIG13['without_integral'], 'g')} s",
        (f"fxt-ibs {num(f13['fxt-ibs']['settling_time'], '.2f')} s, "
         f"fxt-bs {num(f13['fxt-bs']['settling_time'], '.2f')} s; "
         + ", ".join(f"{k}: {v['status']}" + ("" if v["status"] != "completed" else
                                              f", settling {num(v['settling_time'], '.2f')} s"
                                              if math.isfinite(v["settling_time"]) else ", never settles")
                     for k, v in own.items())),
        verdict,
        (f"the paper gives neither gains nor tolerance for 'convergence time' (E22; here {num(STEP_TOL, 'g')} m, and a time "
         f"within 10 % of the paper's holds); of its own law, {fate}; the times of a well-posed law are set by its "
         "gains (fxt-ibs and fxt-bs keep the order: with the integral stage slower)"),
        judged=(f"{', '.join(own)} (the paper's law with and without integral terms), its gains; the 1 m x step "
                f"(step-x), settling to {num(STEP_TOL, 'g')} m"),
        numbers={f"settling_{k}": v["settling_time"] for k, v in f13.items()})


def audit_claims(res) -> list[Claim]:
    """One :class:`~.base.Claim` per quantitative claim of the abstract and conclusion, each verdict
    computed from the numbers it cites and naming what it judges (``judged``).

    ``res`` maps ``table2``, ``table3``, ``fixed_time``, ``fig13`` and (optionally) ``fixed_time_attitude``,
    ``paper_sensitivity``, ``smoothness`` (:func:`smoothness_probe`) to those results. The four
    error reductions are judged on the paper's own Table 2 and on the paper's law; our fxt-ibs
    with default and with tuned gains is the equal-budget tuning chapter's audit.
    """
    table, law = paper_table_claims(), _paper_law_reduction_claims(res)
    claims = [c for pair in zip(table, law) for c in pair] + [_yaw_claim(res)]
    claims += [table[4], _step_time_claim(res), _fixed_time_claim(res), _smoothness_claim(res)]
    f13 = _fig13_claim(res)
    return claims + ([f13] if f13 else [])
