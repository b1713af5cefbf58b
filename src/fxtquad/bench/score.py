"""The success rule, the scorecard (``scorecard.json``, schema :data:`SCHEMA`) and its summary score.

Success (the campaigns' rule, plus recovery): a flight succeeds when it completed and its
position error stayed within ``FAIL_DISTANCE`` (2 m) throughout (``failed`` is false) and,
when its task asks for recovery and its condition has an event (a gust, a force step, a
rotor fault, a payload), its ``recovery_time`` is finite: after the event the position error
re-entered the 0.05 m band (``RECOVERY_TOL``) and stayed there.

Summary score: 100 x the mean, over every task x vehicle x condition cell, of the cell's
success rate (each cell weighs the same, whatever its number of samples). It is never shown
without the table it summarises (docs/benchmark.md).

Everything here is a function of the stored rows and the suite: no clock, no path, no
randomness, so a rerun (any number of workers) writes the same bytes.
"""

from __future__ import annotations

import math

import numpy as np

#: Version of the scorecard's layout (docs/benchmark.md documents every key).
SCHEMA = "fxtquad-scorecard/1"
#: The statistics of each metric, over a cell's flights with a finite value.
METRICS = ("position_rms", "max_position_error", "recovery_time", "control_effort", "saturation_share")
SUCCESS_RULE = ("completed, and the position error within 2 m (FAIL_DISTANCE) throughout; where the task asks for "
                "recovery and the condition has an event, the position error back within 0.05 m (RECOVERY_TOL) "
                "for good after it (finite recovery_time)")
SCORE_DEFINITION = "100 x the mean over task x vehicle x condition cells of the cell's success rate"


def needs_recovery(suite, task: str, condition: str | None = None, stress: str | None = None) -> bool:
    """Whether flights of ``task`` under ``condition`` (or in stress test ``stress``) must recover."""
    ev = suite.stress[stress].event if stress is not None else suite.conditions[condition].event
    return bool(suite.tasks[task].recovery and ev)


def success(row: dict, recovery: bool) -> bool:
    """The success rule (module docstring) for one stored flight row."""
    if row["failed"] != 0.0 or row["status"] != "completed":
        return False
    return (not recovery) or math.isfinite(row["recovery_time"])


def _stats(values) -> dict:
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        return {"n": 0, "median": math.nan, "p95": math.nan}
    return {"n": int(x.size), "median": float(np.median(x)), "p95": float(np.quantile(x, 0.95))}


def cell_summary(suite, task, vehicle, condition, items: list) -> dict:
    """One task x vehicle x condition cell from its ``(job id, row)`` pairs: success rate with its
    Wilson interval, the statistics of :data:`METRICS`, the first failing flights."""
    from ..campaign.report import wilson

    rows = [r for _, r in items]
    rec = needs_recovery(suite, task, condition)
    ok = [success(r, rec) for r in rows]
    n, k = len(rows), sum(ok)
    out = {"task": task, "vehicle": vehicle, "condition": condition, "n": n, "successes": k,
           "success_rate": k / n if n else math.nan, "success_ci": wilson(k, n), "recovery_required": rec,
           "statuses": {s: sum(1 for r in rows if r["status"] == s) for s in sorted({r["status"] for r in rows})}}
    out["metrics"] = {m: _stats([r[m] for r in rows]) for m in METRICS}
    out["failing"] = [i for (i, _), good in zip(items, ok) if not good][:3]
    return out


def pooled(cells: list, key: str) -> dict:
    """Success over the cells grouped by ``key`` (task, vehicle or condition): the mean of the cells' rates."""
    groups: dict = {}
    for c in cells:
        groups.setdefault(c[key], []).append(c)
    return {g: {"cells": len(cs), "flights": sum(c["n"] for c in cs),
                "success_rate": float(np.mean([c["success_rate"] for c in cs]))} for g, cs in groups.items()}


def summary_score(cells: list) -> float:
    """:data:`SCORE_DEFINITION`."""
    return 100.0 * float(np.mean([c["success_rate"] for c in cells])) if cells else math.nan


def margin_summary(suite, search, ids: dict) -> dict:
    """A stress search's result: margin, bracket, resolution and the flights that bracket it."""
    st = suite.stress[search.stress]
    out = {"stress": search.stress, "vehicle": search.vehicle, "task": st.task, "quantity": st.quantity,
           "unit": st.unit, "status": search.status, "margin": search.margin, "resolution": search.resolution,
           "range": [search.value(0), search.value(search.n_max)], "rounds": search.rounds,
           "samples": len(next(iter(ids.values()))) if ids else 0,
           "flown": [[search.value(n), bool(ok)] for n, ok in sorted(search.results.items())]}
    a, b = {"bracketed": search.bracket, "fails at lo": (None, 0), "above range": (search.n_max, None)}.get(
        search.status, (None, None))
    out["bracket"] = [None if a is None else search.value(a), None if b is None else search.value(b)]
    # one flight of the passing value, and the first failing flight of the failing one
    out["passing"] = [] if a is None else [ids[a][0][0]]
    out["failing"] = [] if b is None else [i for i, ok in ids[b] if not ok][:1]
    return out


def interval_widths(cells: list) -> dict:
    """Widths of the cells' Wilson intervals: the precision the suite's sample counts buy."""
    by_n: dict = {}
    for c in cells:
        lo, hi = c["success_ci"]
        by_n.setdefault(c["n"], []).append(hi - lo)
    return {str(n): {"cells": len(w), "median": float(np.median(w)), "max": float(np.max(w))}
            for n, w in sorted(by_n.items())}


__all__ = ["SCHEMA", "METRICS", "SUCCESS_RULE", "SCORE_DEFINITION", "success", "needs_recovery", "cell_summary",
           "pooled", "summary_score", "margin_summary", "interval_widths"]
