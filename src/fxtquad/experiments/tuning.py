"""Equal-budget tuning: the reproduction's tables with the default and the tuned gains side by side.

Every controller but the paper's two laws was tuned by the same procedure at the same budget
(``fxtquad tune``, docs/tuning.md; the shipped sets, :mod:`fxtquad.tuning.shipped`). This
section (results.json key ``equal_budget_tuning``) reads the shipped sets (it never tunes) and
flies:

1. Table 2 again -- the 100-s spiral on preset ``paper`` -- with each controller's
   ``track-ideal`` set, beside the default-gain row of Table 2 (which stays as it is);
2. the real-motor table again -- the 100-s spiral on ``paper-limited``, ``crazyflie`` and
   ``hummingbird`` -- with each controller's ``track-real`` set for that vehicle;
3. the claims audit judged on both gain sets: the paper's error reductions against PID and
   SMC, and "fixed-time integral backstepping beats PID and SMC" on real motors. Each claim's
   :class:`~.base.Verdict` is the one with the tuned gains (the fair comparison); its scope
   and ``verdict_default`` / ``verdict_tuned`` say both.

:func:`run_section` computes it, :func:`content` gives its chapter (one renderer, numbers
through :func:`fxtquad.reporting.format.num`).
"""

from __future__ import annotations

import math

from ..metrics.core import COMMAND_GRACE
from ..reporting.document import Heading, Markdown
from ..reporting.format import MISSING, Table, num
from . import paper_values as paper
from .base import Claim, Outcome, Verdict
from .report import claims_table, status_cell

RESULTS_KEY = "equal_budget_tuning"
TITLE = "Equal-budget tuning"
IDEAL_OBJECTIVE, REAL_OBJECTIVE = "track-ideal", "track-real"
#: The paper's law (ours) and the baselines of its claims.
LAW, REAL_LAWS, BASELINES = "fxt-ibs", ("fxt-ibs", "fxt-ibs-sat"), ("pid", "smc")
#: The sections whose results this one reads.
NEEDS = ("table2", "beyond_the_paper_motors")


def _fly(jobs) -> list[dict]:
    """Metrics of ``(scenario, controller)`` jobs, through the batch engine."""
    from ..simulation.batch import fly_batch

    return [{"status": r.status.value, "message": r.message, **r.metrics} for r in fly_batch(jobs)]


def _row(controller, m, constraint=None) -> dict:
    keys = ("x_rms", "y_rms", "z_rms", "position_rms", "max_tilt", "infeasible_command_share", "saturation_share",
            "failed")
    row = {"controller": controller, "status": m["status"], **{k: m.get(k) for k in keys}}
    if constraint is not None:
        name, limit = constraint
        v = m.get(name)
        row["meets_constraint"] = bool(m["status"] == "completed" and not m.get("failed")
                                       and v is not None and v <= limit)
    return row


def _costs(t) -> dict:
    p = t.provenance
    return {"train_default": p.get("train_default"), "train_tuned": p.get("train_tuned"),
            "test_default": p.get("test_default"), "test_tuned": p.get("test_tuned"), "budget": p.get("budget"),
            "seed": p.get("seed"), "n_params": p.get("n_params"), "best_trial": p.get("best_trial"),
            "objective_hash": p.get("objective_hash")}


def _constraint(objective: str):
    from ..tuning import load_objective

    obj = load_objective(objective)
    (name, limit), = obj.constraints.items()
    return obj, (name, limit)


def _ctrl(name, gains):
    from ..control import make_controller

    return make_controller(name, gains)


def run_ideal(progress, table2: dict) -> dict:
    """Table 2's spiral with every controller's ``track-ideal`` set beside its default row."""
    from ..scenario import load_scenario
    from ..tuning.shipped import tuned_sets

    sets = {t.controller: t for t in tuned_sets() if t.objective == IDEAL_OBJECTIVE and t.vehicle == "paper"}
    obj, cons = _constraint(IDEAL_OBJECTIVE)
    sc = load_scenario("spiral")
    names = [r["controller"] for r in table2["rows"] if r["controller"] in sets]
    with progress.task(f"{TITLE}: Table 2 with tuned gains", max(1, len(names))) as step:
        by_name = dict(zip(names, _fly([(sc, _ctrl(n, sets[n].gains)) for n in names])))
        step(max(1, len(names)))
    rows = []
    for r in table2["rows"]:
        n = r["controller"]
        entry = {"controller": n, "default": _row(n, {"status": r["status"], **r["metrics"]}, cons), "tuned": None,
                 "costs": None}
        if n in by_name:
            entry["tuned"] = _row(n, by_name[n], cons)
            entry["costs"] = _costs(sets[n])
        rows.append(entry)
    return {"objective": IDEAL_OBJECTIVE, "objective_hash": obj.hash(), "constraint": list(cons),
            "scenario": "spiral", "vehicle": "paper", "rows": rows}


def run_real(progress, motors: dict) -> dict:
    """The real-motor spiral table with every controller's ``track-real`` set for each vehicle."""
    from ..scenario import load_scenario
    from ..tuning.shipped import tuned_sets

    table = motors["motor_table"]
    presets = [p for p in table["presets"] if p != table["ideal"]]
    sets = {(t.vehicle, t.controller): t for t in tuned_sets() if t.objective == REAL_OBJECTIVE}
    obj, cons = _constraint(REAL_OBJECTIVE)
    base = load_scenario("spiral")
    jobs, keys = [], []
    for p in presets:
        sc = base.with_changes(vehicle={"preset": p})
        for n in table["controllers"]:
            if (p, n) in sets:
                jobs.append((sc, _ctrl(n, sets[(p, n)].gains)))
                keys.append((p, n))
    with progress.task(f"{TITLE}: real motors with tuned gains", max(1, len(jobs))) as step:
        flown = dict(zip(keys, _fly(jobs)))
        step(max(1, len(jobs)))
    rows = []
    for r in table["rows"]:
        p, n = r["vehicle"], r["controller"]
        if p not in presets:
            continue
        default = {k: r.get(k) for k in ("controller", "status", "x_rms", "y_rms", "z_rms", "max_tilt_deg", "flip",
                                         "ok", "saturation_share")}
        entry = {"vehicle": p, "controller": n, "default": default, "tuned": None, "costs": None}
        if (p, n) in flown:
            m = flown[(p, n)]
            t = _row(n, m, cons)
            t["max_tilt_deg"] = math.degrees(m["max_tilt"]) if m.get("max_tilt") is not None else math.nan
            t["flip"] = bool(not (t["max_tilt_deg"] < 60.0))
            t["ok"] = bool(m["status"] == "completed" and not t["flip"])
            entry["tuned"] = t
            entry["costs"] = _costs(sets[(p, n)])
        rows.append(entry)
    return {"objective": REAL_OBJECTIVE, "objective_hash": obj.hash(), "constraint": list(cons), "scenario": "spiral",
            "test": obj.test.describe(), "presets": presets, "rows": rows}


def _find(rows, controller, vehicle=None):
    return next((r for r in rows if r["controller"] == controller and (vehicle is None or r.get("vehicle") == vehicle)),
                None)


def _reduction(a, b, key):
    """1 - a/b of a metric, None when either is missing or did not complete."""
    if a is None or b is None or a["status"] != "completed" or b["status"] != "completed":
        return None
    va, vb = a.get(key), b.get(key)
    if va is None or vb is None or not vb > 0:
        return None
    return 1.0 - va / vb


def _lower(v) -> str:
    """A reduction as words: ``93 % lower`` or ``15 % higher`` (``n/a`` when not measured)."""
    if v is None or (isinstance(v, float) and math.isnan(v)):
        return num(None)
    return f"{num(100 * abs(v), '.0f')} % {'lower' if v >= 0 else 'higher'}"


def _verdict(holds: bool) -> Verdict:
    return Verdict.HOLDS if holds else Verdict.DOES_NOT_HOLD


def _reduction_claims(ideal: dict) -> list[Claim]:
    claims = []
    rows = ideal["rows"]
    law = _find(rows, LAW)
    cname, clim = ideal["constraint"]
    for (base, axis), claimed in paper.CLAIMED_REDUCTION.items():
        b = _find(rows, base)
        if law is None or b is None:
            continue
        red_d = _reduction(law["default"], b["default"], f"{axis}_rms")
        red_t = _reduction(law["tuned"], b["tuned"], f"{axis}_rms") if law["tuned"] and b["tuned"] else None
        test_t = None
        if law["costs"] and b["costs"]:
            test_t = 1.0 - law["costs"]["test_tuned"] / b["costs"]["test_tuned"]
        feasible = bool(law["tuned"] and b["tuned"] and law["tuned"]["meets_constraint"]
                        and b["tuned"]["meets_constraint"])
        holds_d = red_d is not None and red_d >= claimed
        spiral_t = red_t is not None and red_t >= claimed and feasible
        holds_t = spiral_t and test_t is not None and test_t > 0
        broken = [n for n, r in ((LAW, law), (base, b)) if not (r["tuned"] or {}).get("meets_constraint")]
        meas = (f"spiral {axis} RMS, {LAW} vs {base}: default gains {_lower(red_d)}, tuned gains {_lower(red_t)}"
                + (f" ({', '.join(broken)} break `{cname}` <= {num(clim, 'g')} on it)" if broken else "")
                + f"; {ideal['objective']} test cost (held-out spirals and steps), tuned gains: {_lower(test_t)}")
        default_text = f"default gains: {_verdict(holds_d).value}"
        if law["tuned"] is None or b["tuned"] is None:
            verdict, scope, why = Verdict.NOT_TESTABLE, f"with tuned gains (no set shipped); {default_text}", \
                "no tuned gain set shipped for one of the two laws"
        elif holds_t:
            verdict, scope, why = Verdict.HOLDS, f"with tuned gains; {default_text}", (
                "both laws tuned by the same procedure and budget: the reduction is as claimed on the spiral, "
                "within the motor-force bound, and on the held-out flights")
        elif spiral_t:
            verdict, scope = Verdict.HOLDS, f"with tuned gains on the spiral only; {default_text}"
            why = (f"on the spiral the tuned {LAW} is {_lower(red_t)} in {axis}, both within the motor-force bound; "
                   f"on the objective's held-out flights its tuned set costs {_lower(test_t)} than {base}'s")
        else:
            verdict, scope = Verdict.DOES_NOT_HOLD, f"with tuned gains; {default_text}"
            why = (f"{', '.join(broken)} cannot fly the spiral within the motor-force bound with the tuned set"
                   if broken else f"with both laws tuned, {LAW}'s spiral {axis} RMS is {_lower(red_t)} than "
                                  f"{base}'s (claimed: {num(100 * claimed, '.0f')} % lower)")
        claims.append(Claim(
            f"{axis}-error {num(100 * claimed, '.0f')} % lower than {base.upper()} (abstract, conclusion), judged on "
            f"{LAW} (ours) with default and with tuned gains", meas, verdict, why, scope,
            extra={"verdict_default": _verdict(holds_d).value, "verdict_tuned": verdict.value, "scope_tuned": scope,
                   "reduction_default": red_d, "reduction_tuned": red_t, "test_reduction_tuned": test_t},
            judged=(f"{LAW} against {base}, default gains and their {ideal['objective']} sets; the 100-s spiral "
                    f"(eq. 79), preset {ideal.get('vehicle', 'paper')} (ideal motors), whole-run {axis} RMS; the tuned "
                    f"verdict also needs `{cname}` <= {num(clim, 'g')} and the objective's held-out test cost"),
            numbers={"claimed": claimed, "reduction_default": red_d, "reduction_tuned": red_t,
                     "test_reduction_tuned": test_t}))
    return claims


def _test_flights(real: dict) -> str:
    """Which test flights the shipped sets' costs come from: the objective's test split when the sets were
    tuned under its current definition, else that they were not (their provenance keeps another hash)."""
    hashes = {r["costs"].get("objective_hash") for r in real["rows"] if r.get("costs")}
    t = real.get("test") or {}
    split = (f"{'the quick subset of ' if t.get('quick') else ''}the {t.get('suite')} suite's {t.get('split')} split"
             + (f" (tasks {', '.join(t['tasks'])})" if t.get("tasks") else "")) if t else "the objective's test split"
    if hashes and hashes != {real.get("objective_hash")}:
        return (f"the sets were tuned under an earlier definition of {real['objective']} (provenance objective hash "
                f"{', '.join(sorted(str(h)[:12] for h in hashes))}, now {str(real.get('objective_hash'))[:12]}: "
                f"{split}), so their costs are not on the current test flights")
    return f"the test flights: {split}"


def _real_claim(real: dict) -> list[Claim]:
    per, parts = {}, []
    for p in real["presets"]:
        cost = {n: (_find(real["rows"], n, p) or {}).get("costs") for n in REAL_LAWS + BASELINES}
        if not all(cost.values()):
            continue
        laws = {n: cost[n]["test_tuned"] for n in REAL_LAWS}
        best = min(laws, key=laws.get)
        margin = {b: 1.0 - laws[best] / cost[b]["test_tuned"] for b in BASELINES}
        margin_d = {b: 1.0 - min(cost[n]["test_default"] for n in REAL_LAWS) / cost[b]["test_default"]
                    for b in BASELINES}
        per[p] = {"best_law": best, "margin_tuned": margin, "margin_default": margin_d,
                  "holds_tuned": all(v > 0 for v in margin.values()),
                  "holds_default": all(v > 0 for v in margin_d.values())}
        parts.append(f"{p}: {best} vs pid {_lower(margin['pid'])}, vs smc {_lower(margin['smc'])} (default gains: "
                     f"{_lower(margin_d['pid'])}, {_lower(margin_d['smc'])})")
    if not per:
        return []
    holds_d = all(v["holds_default"] for v in per.values())
    some = [p for p, v in per.items() if v["holds_tuned"]]
    default_text = f"default gains: {_verdict(holds_d).value}"
    if len(some) == len(per):
        verdict, scope = Verdict.HOLDS, f"with tuned gains; {default_text}"
    elif some:
        verdict, scope = Verdict.HOLDS, f"with tuned gains on {', '.join(some)} only; {default_text}"
    else:
        verdict, scope = Verdict.DOES_NOT_HOLD, f"with tuned gains; {default_text}"
    return [Claim("the abstract's 'fixed-time integral backstepping beats PID and SMC', carried to real motors "
                  "(the paper flies ideal motors only), with default and with tuned gains",
                  f"{real['objective']} test cost (the benchmark suite's held-out flights) of the better of "
                  f"{' / '.join(REAL_LAWS)}: " + "; ".join(parts), verdict,
                  "every law tuned by the same procedure, budget and training flights; judged on flights none was "
                  "tuned on. A different measure from the real-motor spiral of the claims audit (whole-run RMS of "
                  "one spiral there, the mean test cost of the suite's flights here): the two verdicts may differ",
                  scope,
                  extra={"verdict_default": _verdict(holds_d).value, "verdict_tuned": verdict.value,
                         "scope_tuned": scope, "per_vehicle": per},
                  judged=(f"the better of {' / '.join(REAL_LAWS)} against {' and '.join(BASELINES)}, default gains and "
                          f"each vehicle's {real['objective']} set; the objective's test cost (mean position RMS, a "
                          f"failed flight costs 10) as each shipped set's provenance stores it, on {', '.join(per)}; "
                          + _test_flights(real)),
                  numbers={f"{p}/{k}/{b}": v for p, d in per.items() for k in ("margin_default", "margin_tuned")
                           for b, v in d[k].items()},
                  paper=False)]


def audit(ideal: dict, real: dict) -> list[dict]:
    """The claims audit on default and on tuned gains (module docstring, point 3), as results.json rows."""
    return [c.as_dict() for c in _reduction_claims(ideal) + _real_claim(real)]


def run_tuning(progress, table2: dict, motors: dict | None) -> dict:
    """The section's results: ideal and real tables with tuned gains, and the audit."""
    ideal = run_ideal(progress, table2)
    real = run_real(progress, motors) if motors else {"presets": [], "rows": [], "constraint": [None, None],
                                                      "objective": REAL_OBJECTIVE}
    return {"ideal": ideal, "real": real, "claims": audit(ideal, real),
            "tuned_controllers": sorted({r["controller"] for r in ideal["rows"] if r["tuned"]}
                                        | {r["controller"] for r in real["rows"] if r["tuned"]})}


def run_section(inputs) -> Outcome:
    """The section's run (:func:`run_tuning` on Table 2 and the real-motor table)."""
    return Outcome(run_tuning(inputs.progress, inputs.result("table2"), inputs.result("beyond_the_paper_motors")))


# --------------------------------------------------------------------- the chapter
def _cell(r, key, spec=".3g"):
    if r is None:
        return MISSING
    if r["status"] != "completed":
        return status_cell(r["status"])
    return num(r.get(key), spec)


def ideal_table(ideal: dict) -> Table:
    """Table 2 with default and tuned gains, and the objective's train and test costs."""
    cname, _ = ideal["constraint"]
    head = ["controller", "x RMS [m] default", "tuned", "y RMS default", "tuned", "z RMS default", "tuned",
            f"`{cname}` default", "tuned", "train cost default", "tuned", "test cost default", "tuned"]
    rows = []
    for r in ideal["rows"]:
        d, t, c = r["default"], r["tuned"], r["costs"] or {}
        cost = [num(c[k], ".3g") if c.get(k) is not None else MISSING
                for k in ("train_default", "train_tuned", "test_default", "test_tuned")]
        rows.append([r["controller"], _cell(d, "x_rms"), _cell(t, "x_rms"), _cell(d, "y_rms"), _cell(t, "y_rms"),
                     _cell(d, "z_rms"), _cell(t, "z_rms"), _cell(d, cname, ".2%"), _cell(t, cname, ".2%"), *cost])
    return Table(head, rows)


def _real_cell(r):
    if not r:
        return MISSING
    if not r.get("ok"):
        return f"flips ({num(r.get('max_tilt_deg'), '.0f')} deg)" if r.get("flip") else status_cell(r["status"])
    return f"{num(r['x_rms'], '.2g')} / {num(r['y_rms'], '.2g')}"


def real_table(real: dict) -> Table:
    """The real-motor spiral with default and tuned gains, and the test costs, per vehicle."""
    head = ["controller"]
    for p in real["presets"]:
        head += [f"{p} default x / y RMS [m]", "tuned", "test cost default", "tuned"]
    rows = []
    for n in dict.fromkeys(r["controller"] for r in real["rows"]):
        cells = [n]
        for p in real["presets"]:
            r = _find(real["rows"], n, p) or {}
            c = r.get("costs") or {}
            cells += [_real_cell(r.get("default")), _real_cell(r.get("tuned")),
                      num(c["test_default"], ".3g") if c.get("test_default") is not None else MISSING,
                      num(c["test_tuned"], ".3g") if c.get("test_tuned") is not None else MISSING]
        rows.append(cells)
    return Table(head, rows)


def _intro(res) -> str:
    ideal = res["ideal"]
    if not res["tuned_controllers"]:
        return ("No tuned gain sets are shipped in this installation: the section lists the default gains only "
                "(regenerate them with `python benchmarks/regenerate_tuned.py`, docs/tuning.md).")
    cname, lim = ideal["constraint"]
    return (f"Every controller but the paper's two laws tuned by the same procedure (seeded multivariate TPE, "
            f"equal budgets, the same training flights, trial 0 = the default gains; docs/tuning.md). Table 2's "
            f"rows stay as they are (default gains); here the same spiral flies each law's `{ideal['objective']}` "
            f"set (cost: whole-run position RMS of the paper's spiral and 1 m step, with `{cname}` <= {num(lim, 'g')}: the "
            f"motor commands within [0, 2 x hover] on 99 % of the steps after {num(COMMAND_GRACE, 'g')} s), and the "
            f"real-motor spiral each law's `{res['real']['objective']}` set for that vehicle (tuned on the "
            "benchmark suite's train split, judged on its test split). Train and test costs: the objective's, on "
            "its training and held-out flights.")


def content(res: dict, results: dict) -> list:
    """The chapter: Table 2 and the real-motor table with both gain sets, and the claims judged on both."""
    blocks = [Markdown(_intro(res)), Heading("Table 2 (preset `paper`, ideal motors): default and tuned gains"),
              ideal_table(res["ideal"])]
    if res["real"]["rows"]:
        blocks += [Heading("Real motors (100-s spiral, whole-run RMS): default and tuned gains"),
                   real_table(res["real"])]
    blocks += [Heading("Claims audit, default and tuned gains"), claims_table(res["claims"]),
               Markdown("Each verdict is the one with the tuned gains (every law tuned by the same procedure); "
                        "its scope says the verdict with the default gains.", css="small")]
    return blocks


__all__ = ["NEEDS", "RESULTS_KEY", "TITLE", "audit", "content", "run_section", "run_tuning"]
