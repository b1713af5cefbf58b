"""The README's result tables, generated, so that the README cannot drift from a reproduction.

The README's tables live between markers ``<!-- generated:NAME -->`` and
``<!-- /generated:NAME -->``; everything between them is written by this module from

* ``docs/data/headline.json``: the numbers of a reproduction that the README quotes,
  extracted from its ``results.json`` by :func:`headline` (deterministic numbers only: no
  timings, so the same code gives the same file on every machine), and
* ``docs/data/leaderboard.json``: the benchmark's leaderboard (``fxtquad bench leaderboard``),
  whose rows are rendered with the caption that says what they rank (suite, version, split,
  flights; :mod:`fxtquad.reporting.leaderboard`, as ``docs/leaderboard.md`` is); without it, the
  first table of ``docs/leaderboard.md`` is copied;
* ``docs/data/solving.json``: the online-solving laws' timings
  (``benchmarks/bench_controllers.py --solving --json``), for the claims on their cost.

The claims beyond the paper's (real flights, ``mpc``/``nmpc``, the leaderboard) are computed from
those numbers here, when the blocks are rendered (:mod:`fxtquad.reporting.claims`). The docs pages
in :data:`GENERATED` carry generated blocks too; every command below covers them.

Commands (from the repository root)::

    python -m fxtquad.reporting.readme --results out/reproduce/results.json   # refresh headline.json, README.md, docs
    python -m fxtquad.reporting.readme --check                                 # exit 1 if a generated block is stale

``tests/test_readme.py`` fails when README.md's generated blocks differ from what
headline.json and the leaderboard give, and ``tests/test_reproduce.py`` when a fresh
reproduction's headline differs from headline.json.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

from ..jsonsafe import json_safe, revive
from . import benchmarks as B
from . import claims as C
from .format import MISSING, Table, num

#: The repository's files this module reads and writes (relative to the repository root).
HEADLINE = Path("docs/data/headline.json")
LEADERBOARD = Path("docs/leaderboard.md")
LEADERBOARD_DATA = Path("docs/data/leaderboard.json")
#: The online-solving laws' timings (``benchmarks/bench_controllers.py --solving --json``; timed, so not
#: in the headline).
SOLVING = Path("docs/data/solving.json")
README = Path("README.md")
#: Every file with generated blocks, the README first (the docs pages quote the same numbers and verdicts).
GENERATED = (README, Path("docs/validation.md"), Path("docs/controllers.md"), Path("docs/performance.md"),
             Path("docs/gym.md"), Path("docs/tuning.md"), Path("docs/observer.md"), Path("docs/campaigns.md"))
#: The benchmarks' records (:mod:`fxtquad.reporting.benchmarks`; timed, so not in the headline).
BENCHMARKS = B.BENCHMARKS

_MARK = re.compile(r"(<!-- generated:(?P<name>[a-z0-9-]+) -->\n)(?P<body>.*?)(<!-- /generated:(?P=name) -->)",
                   re.S)

def load_headline(path) -> dict:
    """A stored headline (:data:`HEADLINE`), infinities revived."""
    return revive(json.loads(Path(path).read_text()))


def headline(results: dict) -> dict:
    """The numbers the README quotes, from a reproduction's ``results.json`` (no timings).

    Returns
    -------
    dict
        ``table2`` (per controller: status, fail time [s], x/y/z RMS [m], yaw RMS [rad]) and the
        paper's rows, ``fig13`` settling times [s], ``claims`` (claim, verdict, scope),
        ``fixed_time`` (attitude verdicts), ``real_motors`` (RMS after 10 s [m] or the flip, per
        preset and controller, and the ideal preset), ``tuning``, ``real_flights``
        (:func:`fxtquad.reporting.claims.real_flight_numbers`), the fxtquad version. The claims beyond
        the paper's (real flights, mpc/nmpc, the leaderboard) are computed from these numbers when the
        blocks are rendered (:mod:`fxtquad.reporting.claims`).
    """
    t2 = results["table2"]
    table2 = []
    for r in t2["rows"]:
        m = r["metrics"]
        table2.append({"controller": r["controller"], "status": r["status"], "fail_time": r.get("fail_time"),
                       **{k: m.get(k) for k in ("x_rms", "y_rms", "z_rms", "yaw_rms")}})
    fig13 = [{"controller": r["controller"], "status": r["status"], "settling_time": r["settling_time"],
              "paper_settling_time": r["paper_settling_time"]} for r in results["fig13"]["rows"]]
    claims = [_claim_headline(c) for c in results["claims"]]
    att = results.get("fixed_time_attitude", {})
    fixed = {n: {"verdict": v["verdict"], "worst": v["worst"], "first_decade": v.get("first_decade"),
                 "last_decade": v["last_decade"], "settles_up_to": v.get("settles_up_to"), "dt": att.get("dt"),
                 "convergence": v.get("convergence"), "loop": v.get("loop")}
             for n, v in att.get("verdicts", {}).items()}
    mt = results.get("beyond_the_paper_motors", {}).get("motor_table", {})
    motors = [{"vehicle": r["vehicle"], "controller": r["controller"], "ok": r["ok"], "flip": r["flip"],
               "max_tilt_deg": r["max_tilt_deg"], "status": r["status"],
               **{k: r.get(k) for k in ("x_rms_after", "y_rms_after", "z_rms_after")}} for r in mt.get("rows", [])]
    return {"fxtquad_version": results.get("fxtquad_version"), "table2": table2, "paper_table2": t2.get("paper"),
            "paper_row_for": t2.get("paper_row_for"), "fig13": fig13, "claims": claims, "fixed_time": fixed,
            "real_motors": {"presets": mt.get("presets", []), "ideal": mt.get("ideal"), "rows": motors},
            "tuning": _tuning_headline(results.get("equal_budget_tuning")),
            "real_flights": C.real_flight_numbers(results.get("against_real_flights")),
            "observer": _observer_headline((results.get("beyond_the_paper") or {}).get("observer"))}


def _observer_headline(ob) -> dict | None:
    """The observer's wind target as the headline keeps it (its numbers, not its verdict)."""
    wt = (ob or {}).get("wind_target")
    if not wt or wt.get("rms_do") is None:
        return None
    return {k: wt.get(k) for k in ("condition", "do", "base", "rms_do", "rms_base", "failures_do", "required_ratio",
                                   "others")}


def _claim_headline(c: dict) -> dict:
    """A claim row as the headline keeps it: the claim, what it judges, its verdict and the numbers it cites."""
    return {"claim": c["claim"], "verdict": c["verdict"], "scope": c.get("scope", ""), "judged": c.get("judged", ""),
            "paper": c.get("paper", True), "timed": c.get("timed", False), "numbers": c.get("numbers", {})}


def comparable(h: dict) -> dict:
    """``h`` without what differs between machines: a timed claim's verdict, scope and numbers (its claim
    and what it judges stay). :func:`headline_differences` compares these."""
    out = dict(h)
    out["claims"] = [c if not c.get("timed") else {k: c[k] for k in ("claim", "judged", "timed")}
                     for c in h.get("claims", [])]
    return out


def _tuning_headline(tu) -> dict:
    """The equal-budget tuning section's numbers: Table 2 and real-motor test costs with both gain sets."""
    if not tu:
        return {"ideal": [], "real": {"presets": [], "rows": []}, "claims": [], "constraint": None}

    def cost(c, k):
        return (c or {}).get(k)

    ideal = []
    for r in tu["ideal"]["rows"]:
        d, t, c = r["default"], r["tuned"], r["costs"]
        ideal.append({"controller": r["controller"], "default_status": d["status"], "default_x_rms": d.get("x_rms"),
                      "tuned_status": (t or {}).get("status"), "tuned_x_rms": (t or {}).get("x_rms"),
                      "tuned_meets_constraint": (t or {}).get("meets_constraint"),
                      "n_params": cost(c, "n_params"), "budget": cost(c, "budget"),
                      **{k: cost(c, k) for k in ("train_default", "train_tuned", "test_default", "test_tuned")}})
    real = [{"vehicle": r["vehicle"], "controller": r["controller"],
             "tuned_ok": (r["tuned"] or {}).get("ok"), "tuned_flip": (r["tuned"] or {}).get("flip"),
             **{k: cost(r["costs"], k) for k in ("test_default", "test_tuned")}} for r in tu["real"]["rows"]]
    # the scope says where the tuned verdict holds ("with tuned gains" and its "; default gains: ..." tail
    # are the table's two columns)
    claims = [{"claim": c["claim"], "verdict_default": c.get("verdict_default"),
               "verdict_tuned": c.get("verdict_tuned", c["verdict"]),
               "scope": c.get("scope", "").split("; default gains:")[0].removeprefix("with tuned gains").strip(),
               "judged": c.get("judged", ""), "paper": c.get("paper", True), "numbers": c.get("numbers", {})}
              for c in tu["claims"]]
    return {"ideal": ideal, "real": {"presets": tu["real"].get("presets", []), "rows": real}, "claims": claims,
            "constraint": tu["ideal"].get("constraint"), "real_objective": tu["real"].get("objective"),
            "ideal_objective": tu["ideal"].get("objective")}


def headline_differences(a, b, rtol: float = 1e-9, path: str = "") -> list[str]:
    """Where two headlines differ: paths such as ``table2[0].x_rms``.

    Numbers agree within ``rtol`` (relative; a reproduction on another CPU may round the last
    bits differently), NaN agrees with NaN, everything else must be equal. Two headlines are
    compared as :func:`comparable` gives them (a timed claim's verdict differs between machines).
    """
    if not path and isinstance(a, dict) and isinstance(b, dict):
        a, b = comparable(a), comparable(b)
    return _differences(a, b, rtol, path)


def _differences(a, b, rtol: float, path: str) -> list[str]:
    if isinstance(a, dict) and isinstance(b, dict):
        keys = list(dict.fromkeys([*a, *b]))
        return [d for k in keys for d in _differences(a.get(k), b.get(k), rtol, f"{path}.{k}" if path else k)]
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return [path]
        return [d for i, (x, y) in enumerate(zip(a, b)) for d in _differences(x, y, rtol, f"{path}[{i}]")]
    num_types = (int, float)
    if isinstance(a, num_types) and isinstance(b, num_types) and not isinstance(a, bool) and not isinstance(b, bool):
        if math.isnan(a) and math.isnan(b):
            return []
        return [] if a == b or math.isclose(a, b, rel_tol=rtol, abs_tol=0.0) else [path]
    return [] if a == b else [path]


def _status(r) -> str:
    if r["status"] == "completed":
        return "completed"
    t = r.get("fail_time")
    if t is None:
        return r["status"]
    return f"{r['status']} at {num(t * 1e3, '.0f')} ms" if t < 1 else f"{r['status']} at {num(t, '.3g')} s"


#: How the paper names the rows of its Table 2.
PAPER_ROWS = {"pid": "PID method", "smc": "Sliding mode method", "fxt-ibs": "Proposed method"}


def table2_block(h: dict) -> str:
    """Table 2 (spiral, 100 s, whole-run RMS): the paper's rows, then every controller's."""
    paper, row_for = h.get("paper_table2") or {}, h.get("paper_row_for") or {}
    rows = []
    for name, p in paper.items():
        rows.append([f"paper: {PAPER_ROWS.get(name, name)}", "Table 2 as printed", num(p.get("x"), ".3g"), num(p.get("y"), ".3g"),
                     num(p.get("z"), ".3g"), num(p.get("yaw"), ".3g")])
    for r in h["table2"]:
        name = r["controller"]
        ok = r["status"] == "completed"
        cells = [num(r[k], ".3g") if ok else MISSING for k in ("x_rms", "y_rms", "z_rms")]
        yaw = num(r["yaw_rms"], ".2g", 180.0 / math.pi) if ok else MISSING
        rows.append([f"`{name}`", _status(r), *cells, yaw])
    return Table(["controller", "run", "x RMS [m]", "y RMS [m]", "z RMS [m]", "yaw RMS [deg]"], rows).markdown()


def fig13_block(h: dict) -> str:
    """Fig. 13: settling time of the 1 m step against the paper's."""
    rows = [[f"`{r['controller']}`", _status(r) if r["status"] != "completed" else num(r["settling_time"], ".3g"),
             num(r["paper_settling_time"], "g")] for r in h["fig13"]]
    return Table(["controller", "settling to 2 cm [s]", "paper [s]"], rows).markdown()


def _claim_cell(c: dict) -> str:
    return c["claim"] + ("" if c.get("paper", True) else " (ours: not the paper's claim)")


def claims_block(h: dict) -> str:
    """The claims audit: each claim, what its verdict judges (controller, gains, flights) and the verdict."""
    rows = []
    for c in h["claims"]:
        verdict = f"**{c['verdict']}**" + (f" {c['scope']}" if c["scope"] else "")
        if c.get("timed"):
            verdict += " (timed on the machine that wrote this table)"
        rows.append([_claim_cell(c), c.get("judged") or MISSING, verdict])
    return Table(["claim", "judged on", "verdict"], rows).markdown()


def fixed_time_block(h: dict) -> str:
    """The attitude loop's fixed-time verdicts at the converged step, and the sampled 1-kHz loop's limit."""
    rows, dt = [], None
    for n, v in h["fixed_time"].items():
        dt = v.get("dt", dt)
        loop, conv = v.get("loop") or {}, v.get("convergence") or {}
        shrink = (v["last_decade"] / v["first_decade"] if v.get("first_decade") and v.get("last_decade") is not None
                  and v["first_decade"] > 0 else None)
        rows.append([f"`{n}`", v["verdict"], num(v["worst"], ".3g"), num(v["last_decade"], ".4f"),
                     num(shrink, ".2f"), num(conv.get("max_change"), ".4f"), loop.get("verdict", MISSING),
                     num(loop.get("settles_up_to"), "g")])
    at = f" at dt = {num(dt, 'g')} s" if dt else ""
    return Table(["controller", f"verdict{at}", "worst [s]", "last decade adds [s]", "last / first decade",
                  "largest change from dt x 10 [s]", "sampled loop, 1 ms: verdict", "1 ms: settles up to [rad/s]"],
                 rows).markdown()


def real_motors_block(h: dict) -> str:
    """The spiral on real motors: x RMS after 10 s [m], or the flip, per preset."""
    rm = h["real_motors"]
    presets = rm["presets"]
    names = list(dict.fromkeys(r["controller"] for r in rm["rows"]))
    rows = []
    for n in names:
        cells = [f"`{n}`"]
        for p in presets:
            r = next((r for r in rm["rows"] if r["controller"] == n and r["vehicle"] == p), None)
            if r is None:
                cells.append(MISSING)
            elif r["ok"]:
                cells.append(num(r["x_rms_after"], ".2g"))
            else:
                cells.append(f"flips ({num(r['max_tilt_deg'], '.0f')}°)" if r["flip"] else _status(r))
        rows.append(cells)
    text = Table(["controller", *[f"`{p}`" for p in presets]], rows).markdown()
    lost = {n: [p for p in presets if not next((r["ok"] for r in rm["rows"] if r["controller"] == n
                                                 and r["vehicle"] == p), True)] for n in names}
    every = [n for n in names if not lost[n]]
    if names:
        text += ("\n\nFly every preset without a flip: " + (", ".join(f"`{n}`" for n in every) or "none")
                 + ". Flip or fail: " + "; ".join(f"`{n}` on {', '.join(v)}" for n, v in lost.items() if v) + ".")
    return text


def leaderboard_block(text: str, data: dict | None = None) -> str:
    """The leaderboard's caption and ranking from its data; without data, the first table of ``text``
    (``docs/leaderboard.md``)."""
    if data is not None:
        from .leaderboard import leaderboard_caption, leaderboard_table

        return leaderboard_caption(data) + "\n\n" + leaderboard_table(data, full=False).markdown()
    lines = text.splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("|")), None)
    if start is None:
        return "(no leaderboard yet)"
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return "\n".join(lines[start:end])


def load_leaderboard_data(path) -> dict | None:
    """``leaderboard.json`` (:data:`LEADERBOARD_DATA`), or None when there is none."""
    p = Path(path)
    return revive(json.loads(p.read_text())) if p.is_file() else None


def _arrow(a, b, fmt=".3g") -> str:
    return f"{num(a, fmt)} → {num(b, fmt)}" if a is not None else MISSING


def tuning_block(h: dict) -> str:
    """Table 2's spiral with default and tuned gains, and the tuning costs on train and test."""
    tu = h.get("tuning") or {}
    rows = []
    for r in tu.get("ideal", []):
        if r["tuned_status"] is None:
            continue
        x_d = num(r["default_x_rms"], ".3g") if r["default_status"] == "completed" else r["default_status"]
        x_t = num(r["tuned_x_rms"], ".3g") if r["tuned_status"] == "completed" else r["tuned_status"]
        rows.append([f"`{r['controller']}`", num(r["n_params"], ".0f"), x_d, x_t,
                     "yes" if r["tuned_meets_constraint"] else "**no**",
                     _arrow(r["train_default"], r["train_tuned"]), _arrow(r["test_default"], r["test_tuned"])])
    if not rows:
        return "(no tuned gain sets yet)"
    name, limit = tu.get("constraint") or ("constraint", None)
    return Table(["controller", "tuned parameters", "spiral x RMS, default [m]", "tuned [m]",
                  f"tuned set keeps `{name}` <= {num(limit, 'g')}", "train cost: default → tuned",
                  "test cost: default → tuned"], rows).markdown()


def tuning_real_block(h: dict) -> str:
    """Real motors: each vehicle's ``track-real`` test cost with default and with tuned gains."""
    rm = (h.get("tuning") or {}).get("real") or {}
    presets, rows = rm.get("presets", []), rm.get("rows", [])
    names = list(dict.fromkeys(r["controller"] for r in rows if r["test_tuned"] is not None))
    if not names:
        return "(no tuned gain sets yet)"
    out = []
    for n in names:
        cells = [f"`{n}`"]
        for p in presets:
            r = next((r for r in rows if r["controller"] == n and r["vehicle"] == p), None)
            cells.append(MISSING if r is None or r["test_tuned"] is None else _arrow(r["test_default"], r["test_tuned"]))
        out.append(cells)
    return Table(["controller", *[f"`{p}`: default → tuned" for p in presets]], out).markdown()


def claims_tuned_block(h: dict) -> str:
    """The claims judged with both gain sets."""
    rows = [[_claim_cell(c), c.get("judged") or MISSING, f"**{c['verdict_default']}**",
             f"**{c['verdict_tuned']}**" + (f" ({c['scope']})" if c["scope"] else "")]
            for c in (h.get("tuning") or {}).get("claims", [])]
    if not rows:
        return "(no tuned gain sets yet)"
    return Table(["claim", "judged on", "default gains", "tuned gains"], rows).markdown()


def _verdict(c) -> str:
    """A computed verdict as a cell: bold, with its scope; a timed one says so."""
    return C.claims_rows([c])[0][3]


def claims_table_block(claims, reason: bool = False) -> str:
    """Claims beyond the paper's as a table: claim, what it judges, what was measured, the verdict (and why)."""
    rows = [r if reason else r[:4] for r in C.claims_rows(claims)]
    return Table(["claim", "judged on", "measured", "verdict", *(["why"] if reason else [])], rows).markdown()


def real_flights_block(h: dict) -> str:
    """How close the simulator is to the real Crazyflie, and whether it ranks its two controllers as reality
    does: each target with its verdict (:func:`fxtquad.reporting.claims.real_flight_claims`)."""
    r = h.get("real_flights")
    if not r:
        return "(no real-flight validation yet)"
    c = C.real_flight_claims(r)
    t = {**C.REAL_TARGETS, **(r.get("targets") or {})}
    rows = [["closed loop: median \\|sim/real − 1\\| of the position RMS", num(r["closed_median"]),
             f"≤ {num(t['closed_median'], '.2f')}", _verdict(c[0])],
            ["closed loop: worst factor (a lost simulation counts as ∞)", num(r["closed_worst"]),
             f"≤ {num(t['closed_factor'], 'g')}", _verdict(c[1])],
            ["closed loop: median over the completed simulations", num(r["closed_median_completed"]), "", ""],
            ["open loop: median specific-force RMSE / constant-thrust baseline", num(r["open_median"]),
             f"≤ {num(t['open'], 'g')}", _verdict(c[2])],
            ["open loop: worst trefoil flight", num(r["open_worst_trefoil"]), f"≤ {num(t['open'], 'g')}", _verdict(c[3])],
            ["sign of (Mellinger − PID) tracking RMS reproduced", f"{r['speeds_reproduced']} of 3 speeds",
             f"≥ {t['speeds']}", _verdict(c[4])]]
    return (f"Judged on {c[0].judged}.\n\n"
            + Table([f"{r['test_flights']} test flights", "measured", "target", "verdict"], rows).markdown())


def real_flights_detail_block(h: dict) -> str:
    """Per controller, the completed test flights' agreement; per trefoil speed, the real and simulated
    (Mellinger − PID) differences."""
    r = h.get("real_flights")
    if not r:
        return "(no real-flight validation yet)"
    per = [[f"`{c}`", num(r.get("controllers", {}).get(c), ".0f"), num(v["flights"], ".0f"), num(v["median"], ".2g"),
            num(v["worst_factor"], ".3g")] for c, v in (r.get("completed") or {}).items()]
    sp = [[s, num(v["real_difference"], "+.2g"), num(v["sim_difference"], "+.2g"),
           "yes" if v["sign_reproduced"] else ("not testable" if v["sim_difference"] is None else "no")]
          for s, v in (r.get("speeds") or {}).items()]
    return (Table(["controller", "test flights", "completed", "median \\|sim/real − 1\\|", "worst factor"], per).markdown()
            + "\n\n" + Table(["trefoil speed", "real Mellinger − PID [m]", "simulated [m]", "sign reproduced"],
                              sp).markdown())


def mpc_claims_block(h: dict) -> str:
    """``mpc`` and ``nmpc`` against ``fxt-ibs-sat`` on real motors, computed from the real-motor table."""
    return claims_table_block(C.mpc_claims(h.get("real_motors")), reason=True)


def solving_claims_block(solving: dict | None) -> str:
    """The online-solving laws' cost per control step against their targets and the paper's Table 3."""
    return claims_table_block(C.solving_claims(solving), reason=True)


def leaderboard_claims_block(h: dict, data: dict | None) -> str:
    """The leaderboard's stability claim (from its ``stability`` field), and the reproduction's controllers
    that have no row (computed from the headline and the leaderboard's rows)."""
    text = claims_table_block(C.leaderboard_claims(data), reason=True)
    flown = list(dict.fromkeys([*(r["controller"] for r in h.get("table2", [])),
                                *(r["controller"] for r in (h.get("real_motors") or {}).get("rows", []))]))
    ranked = {r["controller"] for r in (data or {}).get("rows", [])}
    missing = [n for n in flown if n not in ranked]
    if data and missing:
        text += ("\n\nControllers of the reproduction without a leaderboard row: "
                 + ", ".join(f"`{n}`" for n in missing) + ".")
    return text


def load_solving(path) -> dict | None:
    """``solving.json`` (:data:`SOLVING`), or None when there is none."""
    p = Path(path)
    return revive(json.loads(p.read_text())) if p.is_file() else None


def benchmark_block(name: str, records: dict | None) -> str:
    """A benchmark's table from its record (``docs/data/benchmarks.json``): its rows and columns as measured, a
    target column whose verdict is computed from the judged number, and the command, date and load under it."""
    rec = (records or {}).get(name)
    if not rec:
        return f"(no record {name!r} in {B.BENCHMARKS}: run its benchmark with --record)"
    verdicts = iter(C.benchmark_claims(name, rec))
    rows = []
    for row in rec["rows"]:
        target = MISSING
        if row.get("target") is not None:
            u = f" {row['unit']}" if row.get("unit") else ""
            target = f"{row['sense']} {C.bound_text(row['target'])}{u}: {C.target_text(next(verdicts))}"
        rows.append([row["what"], *(num(v, row.get("spec", ".4g")) for v in row["values"]), target])
    load = [num(x, ".2f") for x in rec.get("load") or []]
    said = {0: "not recorded", 1: load[0] if load else "", 2: " before, ".join(load) + " after"}.get(
        len(load), ", ".join(load))
    tail = (f"Measured with `{rec['command']}` on {rec['date']} (load average {said}, "
            f"{num(rec.get('cores'), '.0f')} cores).")
    note = f" {rec['note']}" if rec.get("note") else ""
    return Table(["what", *rec["columns"], "target"], rows).markdown().rstrip("\n") + "\n\n" + tail + note


def tuning_targets_block() -> str:
    """The shipped tuned sets' targets (wall time per controller, tuned better than default on the test split),
    computed from the sets' provenance."""
    from ..control.tuned import tuned_sets

    claims = C.tuning_claims(tuned_sets())
    return claims_table_block(claims, reason=True) if claims else "(no shipped tuned sets)"


#: An alias kept for callers of the earlier name (:func:`fxtquad.reporting.claims.real_flight_numbers`).
_real_flights_headline = C.real_flight_numbers


#: Block name -> how it is made from (headline, leaderboard: its text and its data, other sources:
#: ``{"solving": solving.json}``).
BLOCKS = {
    "table2": lambda h, lb, src: table2_block(h),
    "fig13": lambda h, lb, src: fig13_block(h),
    "claims": lambda h, lb, src: claims_block(h),
    "fixed-time": lambda h, lb, src: fixed_time_block(h),
    "real-motors": lambda h, lb, src: real_motors_block(h),
    "mpc-claims": lambda h, lb, src: mpc_claims_block(h),
    "solving-claims": lambda h, lb, src: solving_claims_block(src.get("solving")),
    "leaderboard": lambda h, lb, src: leaderboard_block(*lb) if isinstance(lb, tuple) else leaderboard_block(lb),
    "leaderboard-claims": lambda h, lb, src: leaderboard_claims_block(h, lb[1] if isinstance(lb, tuple) else None),
    "tuning": lambda h, lb, src: tuning_block(h),
    "tuning-real": lambda h, lb, src: tuning_real_block(h),
    "claims-tuned": lambda h, lb, src: claims_tuned_block(h),
    "real-flights": lambda h, lb, src: real_flights_block(h),
    "real-flights-detail": lambda h, lb, src: real_flights_detail_block(h),
    "tuning-targets": lambda h, lb, src: tuning_targets_block(),
    "observer-wind": lambda h, lb, src: claims_table_block(C.observer_claims(h.get("observer")), reason=True),
}
#: Blocks named ``bench-NAME``: the benchmark record NAME (:func:`benchmark_block`).
BENCH_PREFIX = "bench-"


def _block(name: str):
    if name.startswith(BENCH_PREFIX):
        return lambda h, lb, src: benchmark_block(name[len(BENCH_PREFIX):], src.get("benchmarks"))
    return BLOCKS[name]


def render(readme: str, h: dict, leaderboard="", sources: dict | None = None) -> str:
    """``readme`` (the README or a docs page) with every generated block rewritten from the headline, the
    leaderboard (``docs/leaderboard.md``'s text, or ``(text, leaderboard.json data)``) and the other
    ``sources`` (``{"solving": solving.json data}``).

    Raises
    ------
    KeyError
        A marker names a block this module does not make.
    """
    src = sources or {}

    def repl(m):
        return m.group(1) + _block(m.group("name"))(h, leaderboard, src).rstrip("\n") + "\n" + m.group(4)

    return _MARK.sub(repl, readme)


def stale_blocks(readme: str, h: dict, leaderboard="", sources: dict | None = None) -> list[str]:
    """Names of the generated blocks whose text differs from what they would be now."""
    fresh = [m.group("body") for m in _MARK.finditer(render(readme, h, leaderboard, sources))]
    return [m.group("name") for m, body in zip(_MARK.finditer(readme), fresh) if m.group("body") != body]


def sources_at(root) -> tuple[dict, tuple, dict]:
    """The headline, the leaderboard ``(text, data)`` and the other sources of the repository at ``root``."""
    root = Path(root)
    lb = ((root / LEADERBOARD).read_text() if (root / LEADERBOARD).exists() else "",
          load_leaderboard_data(root / LEADERBOARD_DATA))
    return load_headline(root / HEADLINE), lb, {"solving": load_solving(root / SOLVING),
                                                "benchmarks": B.load_records(root / BENCHMARKS)}


def main(argv=None) -> int:
    """``python -m fxtquad.reporting.readme``: refresh headline.json (``--results``), README.md and the docs pages of
    :data:`GENERATED`, or ``--check``.

    Returns
    -------
    int
        0, or 1 when ``--check`` finds a stale block (named in one line on stderr).
    """
    ap = argparse.ArgumentParser(prog="python -m fxtquad.reporting.readme", description=__doc__.split("\n\n")[0])
    ap.add_argument("--results", help="results.json of a reproduction: refresh docs/data/headline.json from it")
    ap.add_argument("--root", default=".", help="repository root (default: the current directory)")
    ap.add_argument("--check", action="store_true", help="only check; exit 1 if a generated block is stale")
    args = ap.parse_args(argv)
    root = Path(args.root)
    if args.results:
        h = headline(revive(json.loads(Path(args.results).read_text())))
        (root / HEADLINE).parent.mkdir(parents=True, exist_ok=True)
        (root / HEADLINE).write_text(json.dumps(json_safe(h), indent=1, allow_nan=False) + "\n")
    h, lb, src = sources_at(root)
    files = [f for f in GENERATED if (root / f).exists()]
    if args.check:
        stale = {f: stale_blocks((root / f).read_text(), h, lb, src) for f in files}
        stale = {f: v for f, v in stale.items() if v}
        if stale:
            print("stale generated blocks: " + "; ".join(f"{f}: {', '.join(v)}" for f, v in stale.items())
                  + " (python -m fxtquad.reporting.readme to refresh)", file=sys.stderr)
            return 1
        return 0
    for f in files:
        (root / f).write_text(render((root / f).read_text(), h, lb, src))
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
