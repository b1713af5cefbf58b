"""Beyond the paper: Table 2 and the fixed-time check flown on the rigid-body plant, beside eq. 6.

Eq. 6 is the paper's design model (Euler-angle rates taken as body rates, part of the
gyroscopic coupling); :mod:`fxtquad.plant.rigid_body` is the vehicle. The same
controllers, gains and scenarios fly both (``[plant] model``); this module flies the
rigid body with the very experiment functions of :mod:`.reproduce` and says which of
the eq. 6 verdicts transfer.

:func:`run_rigid_body` returns the ``results.json`` section
``beyond_the_paper_rigid_body``; :func:`content` gives its tables for report.md and
report.html.
"""

from __future__ import annotations

import math
import time

from ..reporting.document import Heading, Markdown
from ..reporting.format import MISSING, NOT_A_NUMBER, Cell, Table, num
from . import paper_values as paper
from .base import Outcome, Verdict
from .paper import run_fixed_time, run_table2

#: Results key and report heading of the section.
RESULTS_KEY = "beyond_the_paper_rigid_body"
TITLE = "Beyond the paper: the rigid-body plant"
INTRO = ("Eq. 6 is the paper's design model: it integrates Euler-angle accelerations as if the Euler "
         "rates were body rates. The same controllers with the same gains fly the full rigid body "
         "(`[plant] model = \"rigid-body\"`: Newton-Euler with a unit quaternion, verified against MuJoCo; "
         "docs/rigid-body.md); they read the eq. 7 state computed from it. Table 2 (spiral, 100 s) and the "
         "fixed-time check are flown again; ratios are rigid body / eq. 6.")

#: The plant of this section (a key of :data:`fxtquad.plant.registry.PLANTS`).
PLANT = "rigid-body"
#: Relative change of an RMS error [fraction] within which a plant change "does not matter".
SAME_RMS = 0.10
AXES = ("x", "y", "z", "yaw")
#: "Nearly zero" yaw error [deg]: the paper's text gives "around 0.11 deg" for sliding mode, not zero.
NEARLY_ZERO_YAW_DEG = 0.1


def _completed(row) -> bool:
    return row is not None and row["status"] == "completed"


def _ratio(a, b):
    if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)) or b == 0.0:
        return None
    return a / b


def _table2_rows(eq6: dict, rigid: dict) -> list[dict]:
    by6 = {r["controller"]: r for r in eq6["rows"]}
    rows = []
    for r in rigid["rows"]:
        e = by6.get(r["controller"])
        both = _completed(r) and _completed(e)
        ratio = {ax: (_ratio(r["metrics"][f"{ax}_rms"], e["metrics"][f"{ax}_rms"]) if both else None)
                 for ax in AXES}
        rows.append({
            "controller": r["controller"], "status": r["status"], "message": r["message"],
            "fail_time": r["fail_time"], "metrics": r["metrics"],
            "eq6": {"status": e["status"] if e else None, "fail_time": e["fail_time"] if e else None,
                    **({f"{ax}_rms": e["metrics"][f"{ax}_rms"] for ax in AXES} if e else {}),
                    "max_tilt": e["metrics"]["max_tilt"] if e else None},
            "completes_both": both,
            "same_ending": e is not None and r["status"] == e["status"],
            "rms_ratio": ratio,
        })
    return rows


def _fixed_time_summary(eq6: dict, rigid: dict) -> list[dict]:
    out = []
    for name in dict.fromkeys(r["controller"] for r in eq6["rows"]):
        s6 = [r for r in eq6["rows"] if r["controller"] == name]
        sr = [r for r in rigid["rows"] if r["controller"] == name]
        w6 = max(r["settling_time"] for r in s6)
        wr = max(r["settling_time"] for r in sr)
        bound = eq6["t_max"].get(name)
        out.append({"controller": name, "t_max": bound, "runs": len(sr),
                    "worst_eq6": w6, "worst_rigid": wr,
                    "completed_eq6": sum(r["status"] == "completed" for r in s6),
                    "completed_rigid": sum(r["status"] == "completed" for r in sr),
                    "within_t_max_eq6": None if bound is None else w6 <= bound,
                    "within_t_max_rigid": None if bound is None else wr <= bound,
                    "max_tilt_deg_rigid": max(r["max_tilt_deg"] for r in sr)})
    return out


def _reduction(rows, ours, base, axis, plant):
    a = next((r for r in rows if r["controller"] == ours), None)
    b = next((r for r in rows if r["controller"] == base), None)
    if plant == "eq6":
        if a is None or b is None or a["eq6"]["status"] != "completed" or b["eq6"]["status"] != "completed":
            return None
        return 1.0 - a["eq6"][f"{axis}_rms"] / b["eq6"][f"{axis}_rms"]
    if not (_completed(a) and _completed(b)):
        return None
    return 1.0 - a["metrics"][f"{axis}_rms"] / b["metrics"][f"{axis}_rms"]


def _pct(v):
    return num(v, ".0%")


def _holds(ok: bool) -> str:
    return (Verdict.HOLDS if ok else Verdict.DOES_NOT_HOLD).value


def verdicts(t2_rows: list[dict], ft_summary: list[dict]) -> list[dict]:
    """The eq. 6 findings, each re-checked on the rigid body: ``finding``, ``eq6``, ``rigid_body``, ``transfers``."""
    out = []
    done6 = [r["controller"] for r in t2_rows if r["eq6"]["status"] == "completed"]
    doner = [r["controller"] for r in t2_rows if r["status"] == "completed"]
    out.append({"finding": "which controllers complete the 100-s spiral",
                "eq6": ", ".join(done6) or "none", "rigid_body": ", ".join(doner) or "none",
                "transfers": done6 == doner})
    both = [r for r in t2_rows if r["completes_both"]]

    def xy(r, plant):
        m = r["eq6"] if plant == "eq6" else r["metrics"]
        return math.hypot(m["x_rms"], m["y_rms"])

    rank6 = [r["controller"] for r in sorted(both, key=lambda r: xy(r, "eq6"))]
    rankr = [r["controller"] for r in sorted(both, key=lambda r: xy(r, "rigid"))]
    out.append({"finding": "ranking by horizontal RMS error (best first)", "eq6": " < ".join(rank6),
                "rigid_body": " < ".join(rankr), "transfers": rank6 == rankr})
    worst = max(both, key=lambda r: max(abs(r["rms_ratio"][a] - 1.0) for a in ("x", "y")), default=None)
    same = all(r["rms_ratio"][a] is not None and abs(r["rms_ratio"][a] - 1.0) <= SAME_RMS
               for r in both for a in ("x", "y", "z"))
    out.append({"finding": f"position RMS errors unchanged within {num(SAME_RMS, '.0%')} for every completed controller",
                "eq6": "reference", "rigid_body": "largest change: " + (
                    f"{worst['controller']} x {num(worst['rms_ratio']['x'], '.3f')}x, y {num(worst['rms_ratio']['y'], '.3f')}x"
                    if worst else NOT_A_NUMBER),
                "transfers": same})
    for (base, axis), claimed in paper.CLAIMED_REDUCTION.items():
        r6 = _reduction(t2_rows, "fxt-ibs", base, axis, "eq6")
        rr = _reduction(t2_rows, "fxt-ibs", base, axis, "rigid")
        if r6 is None and rr is None:
            continue
        holds6 = r6 is not None and r6 >= claimed
        holdsr = rr is not None and rr >= claimed
        out.append({"finding": f"fxt-ibs {axis}-error at least {num(claimed, '.0%')} below {base} (paper's claim)",
                    "eq6": f"{_pct(r6)} lower ({_holds(holds6)})",
                    "rigid_body": f"{_pct(rr)} lower ({_holds(holdsr)})",
                    "transfers": holds6 == holdsr})
    y6 = max((r["eq6"]["yaw_rms"] for r in both), default=None)
    yr = max((r["metrics"]["yaw_rms"] for r in both), default=None)
    if y6 is not None:
        h6, hr = math.degrees(y6) < NEARLY_ZERO_YAW_DEG, math.degrees(yr) < NEARLY_ZERO_YAW_DEG
        out.append({"finding": f"yaw error nearly zero: largest yaw RMS of the completed controllers below "
                               f"{num(NEARLY_ZERO_YAW_DEG, 'g')} deg (paper's claim)",
                    "eq6": f"{num(math.degrees(y6), '.2e')} deg ({_holds(h6)})",
                    "rigid_body": f"{num(math.degrees(yr), '.2e')} deg ({_holds(hr)})",
                    "transfers": h6 == hr})
    zero6 = [r["controller"] for r in both if r["eq6"]["yaw_rms"] == 0.0]
    zeror = [r["controller"] for r in both if r["metrics"]["yaw_rms"] == 0.0]
    out.append({"finding": "yaw axis never excited: yaw RMS exactly 0 (Jx = Jy, psi_d = 0)",
                "eq6": ", ".join(zero6) or "none",
                "rigid_body": (", ".join(zeror) or "none") + " (the Euler-rate kinematics couple roll and pitch "
                              "into yaw)" * (zeror != zero6),
                "transfers": zero6 == zeror})
    for s in ft_summary:
        if s["t_max"] is None:
            continue
        out.append({"finding": f"{s['controller']} settles within T_max = {num(s['t_max'], '.1f')} s from every tested error",
                    "eq6": f"worst {num(s['worst_eq6'], '.2f')} s ({_holds(s['within_t_max_eq6'])})",
                    "rigid_body": f"worst {num(s['worst_rigid'], '.2f')} s "
                                  f"({_holds(s['within_t_max_rigid'])})",
                    "transfers": s["within_t_max_eq6"] == s["within_t_max_rigid"]})
    settle6 = [s["controller"] for s in ft_summary if math.isfinite(s["worst_eq6"])]
    settler = [s["controller"] for s in ft_summary if math.isfinite(s["worst_rigid"])]
    out.append({"finding": "controllers that settle from every tested initial error (0.1-100 m)",
                "eq6": ", ".join(settle6) or "none", "rigid_body": ", ".join(settler) or "none",
                "transfers": settle6 == settler})
    return out


def run_rigid_body(progress, table2: dict, fixed_time: dict) -> dict:
    """Fly Table 2 and the fixed-time check on the rigid body; compare with the eq. 6 results given.

    Parameters
    ----------
    progress : Progress
        As for the other experiments of :mod:`.paper`.
    table2, fixed_time : dict
        The eq. 6 sections (:func:`.paper.run_table2`, :func:`.paper.run_fixed_time`).

    Returns
    -------
    dict
        ``plant``; ``table2`` (``rows``: the rigid-body row with its eq. 6 numbers, ``completes_both``,
        ``rms_ratio`` rigid/eq. 6 per axis); ``fixed_time`` (the rigid-body rows, ``t_max``, and a
        per-controller ``summary`` beside eq. 6); ``verdicts`` (each eq. 6 finding on both plants,
        ``transfers``); ``seconds`` (wall time).
    """
    t0 = time.perf_counter()
    t2, _ = run_table2(progress, plant=PLANT)
    ft = run_fixed_time(progress, plant=PLANT)
    rows = _table2_rows(table2, t2)
    summary = _fixed_time_summary(fixed_time, ft)
    return {"plant": PLANT, "table2": {"scenario": t2["scenario"], "rows": rows},
            "fixed_time": {"tolerance": ft["tolerance"], "duration": ft["duration"], "t_max": ft["t_max"],
                           "rows": ft["rows"], "summary": summary},
            "verdicts": verdicts(rows, summary), "seconds": time.perf_counter() - t0}


# --------------------------------------------------------------------- the report section
def run_section(inputs) -> Outcome:
    """The section's run: :func:`run_rigid_body` beside the eq. 6 ``table2`` and ``fixed_time``."""
    return Outcome(run_rigid_body(inputs.progress, inputs.result("table2"), inputs.result("fixed_time")))


def _ending(status, fail_time):
    return status if status == "completed" or status is None else f"{status} at {num(fail_time, '.3g')} s"


def _yes_no(v) -> Cell | str:
    return MISSING if v is None else Cell(num(bool(v)), "ok" if v else "bad")


def tables(sec: dict) -> tuple[Table, Table, Table]:
    """The section's three tables: Table 2 on both plants, the fixed-time check on both, the verdicts."""
    t2 = Table(["controller", "eq. 6", "rigid body", "x RMS [m] eq. 6 / rigid", "y RMS [m]", "z RMS [m]",
                "yaw RMS [deg]", "x, y RMS ratio", "max tilt [deg] rigid"])
    for r in sec["table2"]["rows"]:
        e, m, q = r["eq6"], r["metrics"], r["rms_ratio"]

        def pair(ax, scale=1.0):
            if not r["completes_both"]:
                return MISSING
            return f"{num(e[f'{ax}_rms'], scale=scale)} / {num(m[f'{ax}_rms'], scale=scale)}"

        t2.rows.append([r["controller"], _ending(e["status"], e["fail_time"]), _ending(r["status"], r["fail_time"]),
                        pair("x"), pair("y"), pair("z"), pair("yaw", 180 / math.pi),
                        f"{num(q['x'], '.3f')}, {num(q['y'], '.3f')}" if r["completes_both"] else MISSING,
                        num(m["max_tilt"], ".3g", 180 / math.pi)])
    ft = Table(["controller", "T_max [s]", "worst settling [s] eq. 6", "rigid body", "completed eq. 6 / rigid",
                "within T_max eq. 6 / rigid", "max tilt [deg] rigid"])
    for s in sec["fixed_time"]["summary"]:
        yn = " / ".join(MISSING if v is None else num(v) for v in (s["within_t_max_eq6"], s["within_t_max_rigid"]))
        ft.rows.append([s["controller"], num(s["t_max"], ".1f") if s["t_max"] is not None else "none (asymptotic)",
                        num(s["worst_eq6"], ".2f"), num(s["worst_rigid"], ".2f"),
                        f"{s['completed_eq6']} / {s['completed_rigid']} of {s['runs']}", yn,
                        num(s["max_tilt_deg_rigid"], ".3g")])
    vd = Table(["finding (on eq. 6)", "eq. 6", "rigid body", "transfers"],
               [[v["finding"], v["eq6"], v["rigid_body"], _yes_no(v["transfers"])] for v in sec["verdicts"]],
               css="text")
    return t2, ft, vd


def content(sec: dict, results: dict) -> list:
    """The chapter: which verdicts transfer, Table 2 and the fixed-time check on both plants."""
    t2, ft, vd = tables(sec)
    n = sum(v["transfers"] for v in sec["verdicts"])
    blocks = [Markdown(INTRO), Heading(f"Which verdicts transfer ({n} of {len(sec['verdicts'])})"), vd,
              Heading("Table 2 on both plants (spiral, 100 s)"), t2,
              Heading(f"Fixed-time check on both plants (settling to {sec['fixed_time']['tolerance']} m, runs of "
                      f"{sec['fixed_time']['duration']} s)"), ft]
    endings = "\n".join(f"- **{r['controller']}**: {r['message']}" for r in sec["table2"]["rows"]
                        if r["status"] != "completed")
    if endings:
        blocks.append(Markdown("Rigid-body runs that did not complete:\n\n" + endings))
    blocks.append(Markdown(f"Rigid-body flights took {num(sec['seconds'], '.1f')} s.", css="small"))
    return blocks


__all__ = ["PLANT", "RESULTS_KEY", "TITLE", "content", "run_rigid_body", "tables", "verdicts"]
