"""The paper's sections of the report: how each runs, its tables and its figures.

One function triple per section of :data:`fxtquad.experiments.registry.SECTIONS`:
``run_<key>(inputs) -> Outcome`` (the experiment of :mod:`.paper`), ``<key>_content(result,
results) -> blocks`` and ``<key>_figures(inputs) -> [FigureJob]``. Tables are built from
the results alone (:class:`~fxtquad.reporting.format.Table`; numbers through
:func:`~fxtquad.reporting.format.num`), so report.md and report.html show the same cells.
"""

from __future__ import annotations

import math

from ..reporting import figures as F
from ..reporting.document import Details, Heading, Markdown, slug
from ..reporting.format import MISSING, Cell, Table, num
from . import paper
from . import paper_values
from .base import Claim, FigureJob, Outcome

_DEG = 180.0 / math.pi


def status_cell(status, text: str | None = None) -> Cell:
    """A run's ending as a cell: green when it completed, red otherwise."""
    s = str(status or MISSING)
    return Cell(text or s, "ok" if s == "completed" else "bad")


def _after(rows) -> str:
    t = next((r["metrics"].get("transient") for r in rows if r.get("metrics")), None)
    return f"after {num(t, 'g')} s" if t is not None else "after the transient"


# --------------------------------------------------------------------- Table 2
def run_table2(inputs) -> Outcome:
    """Table 2: :func:`.paper.run_table2`; keeps the spiral flights (figures, Table 3) and ``controllers``."""
    t2, runs = paper.run_table2(inputs.progress)
    return Outcome(t2, runs, extra={"controllers": [r["controller"] for r in t2["rows"]]})


def table2_content(t2: dict, results: dict) -> list:
    """Ours beside the paper's column; every statistic; how each run ended; how to read the paper."""
    rows = t2["rows"]
    paper_of = t2.get("paper") or {}
    row_for = t2.get("paper_row_for") or {}

    def pv(p, k):
        return num(p[k]) if p else ""

    main = []
    for r in rows:
        m, p = r["metrics"], paper_of.get(row_for.get(r["controller"], ""))
        if r["status"] != "completed":
            main.append([r["controller"], status_cell(r["status"], f"{r['status']} at t = {num(r.get('fail_time'), '.3g')} s"),
                         MISSING, pv(p, "x"), MISSING, pv(p, "y"), MISSING, pv(p, "z"), MISSING, pv(p, "yaw")])
            continue
        main.append([r["controller"], status_cell(r["status"]), num(m["x_rms"]), pv(p, "x"), num(m["y_rms"]), pv(p, "y"),
                     num(m["z_rms"]), pv(p, "z"), num(m["yaw_rms"], scale=_DEG), pv(p, "yaw")])
    beside = {row_for.get(r["controller"]) for r in rows}
    for name, p in paper_of.items():  # a paper row that none of our controllers stands beside
        if name not in beside:
            main.append([name, Cell("not flown", "warn"), "", pv(p, "x"), "", pv(p, "y"), "", pv(p, "z"), "", pv(p, "yaw")])
    after = _after(rows)
    full = []
    for r in rows:
        m = r["metrics"]
        cells = [r["controller"]]
        for ax in ("x", "y", "z"):
            cells.append(" / ".join(num(m[f"{ax}_{s}"]) for s in ("rms", "mae", "max")))
            cells.append(" / ".join(num(m[f"{ax}_{s}_after"]) for s in ("rms", "mae", "max")))
        cells += [num(m["yaw_rms_after"], scale=_DEG), num(m["yaw_max"], scale=_DEG),
                  num(m["settling_time_position"], ".3g"), num(m["max_tilt"], ".3g", _DEG),
                  num(m["max_commanded_tilt_after"], ".3g", _DEG),
                  f"{num(m['motor_force_min'], '.3g')} .. {num(m['motor_force_max'], '.3g')}",
                  f"{num(m['motor_force_min_after'], '.3g')} .. {num(m['motor_force_max_after'], '.3g')}",
                  num(m["infeasible_share"], ".2f", 100) + " / " + num(m["infeasible_share_after"], ".2f", 100)]
        full.append(cells)
    blocks = [
        Markdown(f"Scenario `{t2.get('scenario', 'spiral')}`. Errors e = reference - actual; our columns are "
                 "the RMS over the whole run; yaw in degrees."),
        Table(["controller", "status", "x RMS [m]", "paper x", "y RMS [m]", "paper y", "z RMS [m]", "paper z",
               "yaw RMS [deg]", "paper yaw"], main),
        Markdown("Paper columns are Table 2 as printed (x, y, z in m; yaw in the paper's unit, which its text "
                 "gives in deg); the paper does not say which statistic it reports.", css="small"),
        Markdown(f"All statistics (m unless stated; \"{after}\" = from then to the end). Statistics of runs "
                 "that did not complete cover only the time flown before the divergence; the settling time "
                 "is to the settling tolerance on |e_xyz|."),
        Table(["controller", "x whole: RMS/MAE/max [m]", f"x {after}", "y whole", f"y {after}", "z whole",
               f"z {after}", f"yaw RMS {after} [deg]", "yaw max [deg]", "settling (pos.) [s]", "max tilt [deg]",
               f"cmd tilt {after} [deg]", "motor force [N]", f"{after} [N]",
               "infeasible steps [%] whole / after"], full),
        Markdown("Run endings:\n\n" + "\n".join(f"- **{r['controller']}**: {r['message']}" for r in rows)),
    ]
    if t2.get("interpretation"):
        blocks.append(Markdown("**How to read the paper's column.** " + t2["interpretation"]))
    return blocks


def per_controller_stems(label: str) -> dict[str, str]:
    """The per-controller figure stems of the report: kind -> stem."""
    s = slug(label)
    return {"3d": f"spiral_3d_{s}", "errors": f"spiral_errors_{s}", "tracking": f"spiral_tracking_{s}",
            "forces": f"motor_forces_{s}"}


#: Caption of each per-controller figure kind ({c}: the controller).
_PER_CONTROLLER = {
    "3d": (F.fig_spiral_3d, "3D tracking of the spiral (eq. 79), reference vs flown: {c} (cf. paper Figs. 4, 7, 10)"),
    "errors": (F.fig_spiral_errors, "Errors of x, y, z [m] and yaw [deg] over time: {c} (cf. paper Figs. 5, 8, 11)"),
    "tracking": (F.fig_spiral_tracking, "x, y, z [m] and roll, pitch, yaw [deg] with their references: {c} "
                                        "(cf. paper Figs. 6, 9, 12)"),
    "forces": (F.fig_motor_forces, "Motor forces F1..F4 [N] with the feasible band [0, limit] shaded: {c}"),
}


def table2_figures(inputs) -> list:
    """The interactive 3D view, every controller's errors overlaid, and four figures per controller."""
    from ..reporting.interactive import plotly_spiral_3d

    runs = list(inputs.flights() or [])
    if not runs:
        return []
    jobs = [FigureJob("view-3d", plotly_spiral_3d, (runs,), "Flown spirals and the reference, interactive "
                      "(drag to rotate)", interactive=True),
            FigureJob("errors_all", F.fig_errors_all, (runs,),
                      "All controllers' errors overlaid: position-error norm (log) and per axis")]
    for run in runs:
        label = F.run_label(run)
        for kind, stem in per_controller_stems(label).items():
            draw, caption = _PER_CONTROLLER[kind]
            jobs.append(FigureJob(stem, draw, (run,), caption.format(c=label)))
    return jobs


# --------------------------------------------------------------------- Fig. 13
def run_fig13(inputs) -> Outcome:
    """Fig. 13: :func:`.paper.run_fig13`; keeps the step flights for the figure."""
    f13, runs = paper.run_fig13(inputs.progress)
    return Outcome(f13, runs)


def fig13_content(f13: dict, results: dict) -> list:
    """Settling times of the x step beside the paper's 7.4 s and 3.4 s."""
    fig = paper_values.FIG13
    rows = [[r["controller"], status_cell(r["status"]), num(r["settling_time"], ".3g"), num(r["paper_settling_time"]),
             num(r.get("overshoot"), ".3g"), "" if r["status"] == "completed" else r.get("message", "")]
            for r in f13["rows"]]
    return [Markdown(f"Settling time of x to within {num(f13['tolerance'], 'g')} m of the 1 m step (paper: "
                     f"{num(fig['with_integral'], 'g')} s with the integral terms, {num(fig['without_integral'], 'g')} s without); "
                     f"{num(math.inf)} = not settled by the end of the run."),
            Table(["controller", "status", f"settling time to {num(f13['tolerance'], 'g')} m [s]", "paper [s]",
                   "overshoot [m]", "note"], rows)]


def fig13_figures(inputs) -> list:
    """The x step of every law, with and without the integral terms."""
    runs = list(inputs.flights() or [])
    if not runs:
        return []
    tol = inputs.result()["tolerance"]
    return [FigureJob("step_x_integral", F.fig_step_x, (runs, tol),
                      "The 1 m step in x, with and without the integral term (cf. paper Fig. 13)")]


# --------------------------------------------------------------------- Table 3
def run_table3(inputs) -> Outcome:
    """Table 3: :func:`.paper.run_table3`, timing each law on its own Table 2 flight."""
    return Outcome(paper.run_table3(inputs.flights("table2"), inputs.progress))


def table3_content(t3: dict, results: dict) -> list:
    """Per-step compute times (median of interleaved rounds and its interval) beside the paper's; the
    ratio with/without integral terms of each pair with its interval."""
    p = t3["paper"]

    def spread(r):
        if r.get("compiled_us_low") is None:
            return MISSING
        return f"{num(r['compiled_us_low'], '.3g')}-{num(r['compiled_us_high'], '.3g')}"

    rows = [[r["controller"], num(r["compiled_us"], ".3g"), spread(r), num(r["python_us"], ".3g"),
             num(1e3 * p["with_integral_ms"] / r["compiled_us"], ".0f")] for r in t3["rows"]]
    pairs = t3.get("pairs") or {}
    pair_rows = [[k, f"{v['with']} / {v['without']}", num(v["ratio"], ".3f"),
                  f"{num(v['low'], '.3f')}-{num(v['high'], '.3f')}", num(v["rounds"], ".0f")] for k, v in pairs.items()]
    load = t3.get("load")
    blocks = [Table(["controller", "compiled [us]", "95 % interval [us]", "pure Python [us]",
                     f"paper's {num(p['with_integral_ms'] * 1e3, '.2f')} us / ours"], rows),
              Markdown(f"Compiled: median of {t3.get('rounds', 'several')} interleaved rounds (one batch of every law "
                       "per round, so a change of load hits all alike) and a distribution-free 95 % interval for it"
                       + (f"; machine load {num(load, '.1f')} (1-minute average) when timed" if load is not None else "")
                       + f". Call overhead of the harness (a kernel that does nothing): "
                         f"{num(t3['call_overhead_us'], '.3g')} us. Paper (Table 3): with integral "
                         f"{num(p['with_integral_ms'] * 1e3, '.2f')} us, without {num(p['without_integral_ms'] * 1e3, '.2f')} us "
                         f"(ratio {num(p['with_integral_ms'] / p['without_integral_ms'], '.3f')}).")]
    if pair_rows:
        blocks += [Table(["pair", "with / without integral terms", "time ratio (median)", "95 % interval", "rounds"],
                         pair_rows),
                   Markdown("Each ratio is the median of the per-round ratios of the two laws timed back to back; an "
                            "interval that contains 1 does not tell the two apart (the claims audit then says "
                            "\"not measurable\").", css="small")]
    return blocks


def table3_figures(inputs) -> list:
    """Compute time per controller beside the paper's two values."""
    t3 = inputs.result()
    return [FigureJob("compute_time", F.fig_compute_time, (t3["rows"], t3.get("paper")),
                      "Per-step compute time per controller, compiled and pure Python (cf. paper Table 3)")]


# --------------------------------------------------------------------- fixed time
def run_fixed_time(inputs) -> Outcome:
    """The fixed-time check (:func:`.paper.run_fixed_time`) and the Lemma 1 bounds (``fxt_bounds``)."""
    from ..control import make_controller
    from ..control.fxt import settling_bound

    bounds = {n: settling_bound(make_controller(n).gains) for n in ("fxt-ibs", "fxt-bs")}
    return Outcome(paper.run_fixed_time(inputs.progress), extra={"fxt_bounds": bounds})


def worst_settling(rows, name, e0=None) -> float | None:
    """The largest settling time of ``name``'s runs (at initial error ``e0``, if given); None without runs."""
    return max((r["settling_time"] for r in rows if r["controller"] == name and (e0 is None or r["e0"] == e0)),
               default=None)


def fixed_time_content(ft: dict, results: dict) -> list:
    """Worst settling time per initial error and controller, each T_max, every run."""
    rows = ft["rows"]
    names = list(dict.fromkeys(r["controller"] for r in rows))
    e0s = sorted({r["e0"] for r in rows})
    table = []
    for n in names:
        bound = ft["t_max"].get(n)
        worst = worst_settling(rows, n)
        within = MISSING if bound is None else Cell(num(worst <= bound), "ok" if worst <= bound else "bad")
        table.append([n, num(bound, ".1f") if bound is not None else "none (asymptotic)"]
                     + [MISSING if (w := worst_settling(rows, n, e0)) is None else num(w, ".2f") for e0 in e0s]
                     + [within])
    per = len(rows) // max(len(names), 1)
    blocks = [
        Markdown(f"Settling to within {num(ft['tolerance'], 'g')} m from initial position errors of "
                 f"{num(e0s[0], 'g')} m to {num(e0s[-1], 'g')} m; a fixed-time law settles within its bound "
                 "T_max whatever the initial error."),
        Table(["controller", "T_max [s]"] + [f"{num(e, 'g')} m" for e in e0s] + ["within T_max"], table),
        Markdown(f"Worst settling time [s] over the directions {', '.join(ft['directions'])} to "
                 f"{ft['tolerance']} m ({per} runs per controller, each of {ft['duration']} s; {num(math.inf)} = "
                 "not settled by then)."),
    ]
    b = results.get("fxt_bounds") or {}
    if b:
        blocks.append(Markdown("Lemma 1 bounds of the fixed-time laws for their default gains:\n\n" + "\n".join(
            f"- {n}: " + ", ".join(f"{k} {num(v, '.2f')} s" for k, v in d.items()) for n, d in b.items())))
    tilt = any("max_tilt_deg" in r for r in rows)
    detail = [[r["controller"], r["direction"], num(r["e0"], "g"), num(r["settling_time"], ".4g"),
               status_cell(r["status"])] + ([num(r.get("max_tilt_deg"), ".4g")] if tilt else []) for r in rows]
    blocks.append(Details(f"All {len(rows)} runs", (Table(
        ["controller", "direction", "e0 [m]", "settling time [s]", "status"] + (["max tilt [deg]"] if tilt else []),
        detail),)))
    return blocks


def run_fixed_time_attitude(inputs) -> Outcome:
    """The attitude loop's fixed-time check (:func:`.fixed_time.run_attitude_check`), every controller of Table 2."""
    from .fixed_time import run_attitude_check

    return Outcome(run_attitude_check(inputs.progress, list(paper.CONTROLLERS)))


def _verdict_table(verdicts: dict) -> Table:
    from .fixed_time import Verdict as FT

    tone = {FT.FIXED_TIME.value: "ok", FT.GROWS.value: "warn", FT.EXCEEDS_BOUND.value: "bad", FT.FAILS.value: "bad"}
    rows = [[n, Cell(v["verdict"], tone.get(v["verdict"])), num(v.get("settles_up_to"), "g"), num(v["worst"], ".3g"),
             MISSING if v["bound"] is None else num(v["bound"], ".3g"), num(v["first_decade"], ".3f"),
             num(v["last_decade"], ".3f")] for n, v in verdicts.items()]
    return Table(["controller", "verdict", "settles up to", "worst [s]", "stated bound [s]", "first decade adds [s]",
                  "last decade adds [s]"], rows)


def _loop_table(res: dict) -> Table:
    """Per law: the verdict at the judged step, the convergence from the step before, and the sampled loop's."""
    rows = []
    for n, v in res["verdicts"].items():
        conv, loop = v.get("convergence") or {}, v.get("loop") or {}
        rows.append([n, v["verdict"], num(conv.get("max_change"), ".4f"),
                     num(conv.get("same_settling"), "") if conv else MISSING, loop.get("verdict", MISSING),
                     num(loop.get("settles_up_to"), "g"), num(loop.get("worst"), ".3g")])
    conv0 = next(iter(res["verdicts"].values()), {}).get("convergence") or {}
    step = f"dt {num(conv0.get('from'), 'g')} -> {num(conv0.get('to'), 'g')} s"
    return Table(["controller", f"verdict at dt = {num(res.get('dt'), 'g')} s", f"largest change, {step} [s]",
                  "same flights settle", f"sampled loop (dt = {num(res.get('loop_dt'), 'g')} s): verdict",
                  "settles up to [rad/s]", "worst [s]"], rows)


def fixed_time_attitude_content(res: dict, results: dict) -> list:
    """The verdict per controller at the converged step, its convergence, the sampled loop's limit, the
    settling time per initial rate, and the position loop's verdicts."""
    from .fixed_time import position_verdicts

    e0s = res["e0"]
    names = list(res["verdicts"])
    per = [[n] + [num(next(r["settling_time"] for r in res["rows"] if r["controller"] == n and r["e0"] == e), ".4f")
                  for e in e0s] for n in names]
    steps = res.get("steps") or [res.get("dt", 1e-3)]
    lengths = res.get("durations") or {}
    blocks = [
        Markdown("Settling under a bound from a few errors proves nothing: an exponentially stable law also "
                 "settles quickly from moderate ones. This check measures the settling time's **growth** with the "
                 "initial error over several decades: an exponential law's grows by a constant ln(10)/lambda "
                 "per decade for ever, a fixed-time law's increments shrink to zero. Attitude loop: the yaw "
                 f"channel (decoupled from the position loop on eq. 6, ideal motors), initial yaw-rate errors of "
                 f"{num(e0s[0], 'g')} to {num(e0s[-1], 'g')} rad/s, settled once |psi'| <= "
                 f"{num(res['ball'], 'g')} rad/s for good. Each law flies at the steps "
                 f"{', '.join(num(d, 'g') for d in steps)} s and is judged at {num(res.get('dt'), 'g')} s, where the "
                 "settling times have converged (benchmarks/bench_fixed_time_dt.py goes on to 1e-6 s); the sampled "
                 f"1-kHz loop's own limit is in the second table ({num(res['duration'], 'g')}-s flights at 1 ms"
                 + (f"; {num(min(lengths.values()), 'g')}-{num(max(lengths.values()), 'g')} s at the finer steps"
                    if lengths else "") + "). "
                 f"Verdict \"fixed-time\": every flight settles, within the law's stated bound (the Lemma 1 yaw "
                 f"bound for the fxt laws), and the last decade adds at most {num(100 * res['shrink'], 'g')} % of "
                 "what the first added (or at most one step)."),
        _verdict_table(res["verdicts"]),
    ]
    if any("loop" in v for v in res["verdicts"].values()):
        blocks.append(_loop_table(res))
    blocks.append(Details(f"Settling time [s] per initial yaw-rate error, dt = {num(res.get('dt', 1e-3), 'g')} s", (
        Table(["controller"] + [f"{num(e, 'g')} rad/s" for e in e0s], per),)))
    ft = results.get("fixed_time")
    if ft:
        blocks += [Markdown("Position loop (the check above, 0.1-100 m in six directions, worst direction, dt = "
                            "1 ms): with a tilt limit and no thrust reversal every law's settling time grows with the "
                            "error once the limits bind, so no verdict \"fixed-time\" is possible there, for any law:"),
                   _verdict_table(position_verdicts(ft))]
    return blocks


def fixed_time_attitude_figures(inputs) -> list:
    """Settling time against the initial yaw-rate error, with each stated bound."""
    res = inputs.result()
    return [FigureJob("fixed_time_attitude", F.fig_fixed_time_settling,
                      (res["rows"], res.get("t_max") or {}, "initial yaw-rate error [rad/s]",
                       "Attitude loop: settling time vs initial yaw-rate error"),
                      f"Attitude (yaw) loop: settling time into |psi'| <= {num(res['ball'], 'g')} rad/s vs the initial "
                      "rate error, with each fixed-time law's stated bound")]


def fixed_time_figures(inputs) -> list:
    """Settling time against initial error, with each T_max."""
    ft = inputs.result()
    return [FigureJob("fixed_time_settling", F.fig_fixed_time_settling, (ft["rows"], ft.get("t_max") or {}),
                      "Settling time vs initial error, with each controller's fixed-time bound T_max")]


# --------------------------------------------------------------------- alpha' filter
def run_paper_sensitivity(inputs) -> Outcome:
    """The paper's law with every alpha' filter (:func:`.paper.run_paper_sensitivity`)."""
    return Outcome(paper.run_paper_sensitivity(inputs.progress))


def sensitivity_content(ps: dict, results: dict) -> list:
    """The paper's law on the spiral for each alpha' filter time constant."""
    names = list(dict.fromkeys(r["controller"] for r in ps["rows"]))
    rows = []
    for n in names:
        cells = [n]
        for tau in ps["taus"]:
            r = next(r for r in ps["rows"] if r["controller"] == n and r["filter_tau"] == tau)
            cells.append(status_cell(r["status"], "completed" if r["status"] == "completed"
                                     else f"{r['status']} at {num(r['fail_time'], '.3g')} s"))
        rows.append(cells)
    n_div = sum(r["status"] != "completed" for r in ps["rows"])
    verdict = ("every one diverges: the divergence does not depend on that choice" if n_div == len(ps["rows"])
               else f"{n_div} of {len(ps['rows'])} diverge")
    detail = [[r["controller"], num(r["filter_tau"], "g"), status_cell(r["status"]), num(r.get("fail_time"), ".3g"),
               r.get("message", "")] for r in ps["rows"]]
    return [Markdown("The paper never says how the derivative alpha' of its virtual controls is obtained (E15); "
                     f"here its law flies the spiral with first-order filters of several time constants, and "
                     f"{verdict}."),
            Table(["law"] + [f"tau = {num(t, 'g')} s" for t in ps["taus"]], rows),
            Details(f"How each of the {len(ps['rows'])} flights ended", (
                Table(["law", "filter tau [s]", "status", "at t [s]", "message"], detail),))]


# --------------------------------------------------------------------- claims
#: The sections whose results the claims audit reads.
CLAIMS_NEED = ("table2", "fig13", "table3", "fixed_time", "fixed_time_attitude", "paper_sensitivity",
               "beyond_the_paper_motors", "beyond_the_paper_baselines")


def run_claims(inputs) -> Outcome:
    """The claims audit of :func:`.paper.audit_claims`, then the claims on real motors (:mod:`.saturation`)
    and against the strongest baselines (:mod:`.baselines`); the claims judged with equal-budget tuned
    gains are the tuning chapter's own audit (:mod:`.tuning`)."""
    res = {k: inputs.result(k) for k in CLAIMS_NEED}
    res["smoothness"] = paper.smoothness_probe()  # the laws' commands near zero error
    claims = [c.as_dict() for c in paper.audit_claims(res)]
    claims += [res["beyond_the_paper_motors"]["claim"], res["beyond_the_paper_baselines"]["claim"]]
    return Outcome(claims)


def claims_table(claims) -> Table:
    """Claim rows (results.json dicts) as a table; the verdict coloured by its :class:`~.base.Verdict`."""
    rows = []
    for d in claims:
        c = Claim.from_dict(d)
        claim = c.claim + ("" if c.paper else " (ours: not the paper's claim)")
        verdict = f"**{c.verdict_text}**" + (" (timed: depends on the machine and its load)" if c.timed else "")
        rows.append([claim, c.judged or MISSING, c.measured, Cell(verdict, c.verdict.tone), c.reason])
    return Table(["claim", "judged on", "measured", "verdict", "reason"], rows, css="text")


def claims_content(claims: list, results: dict) -> list:
    """The claims audit as a table."""
    return [claims_table(claims)]
