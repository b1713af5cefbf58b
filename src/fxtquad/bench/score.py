"""The success rule, the scorecard (``scorecard.json``, schema :data:`SCHEMA`), its two scores and their intervals.

Success (the campaigns' rule, plus recovery): a flight succeeds when it completed and its
position error stayed within ``FAIL_DISTANCE`` (2 m) throughout (``failed`` is false) and,
when its task asks for recovery and its condition has an event (a gust, a force step, a
rotor fault, a payload), its ``recovery_time`` is finite: after the event the position error
re-entered the 0.05 m band (``RECOVERY_TOL``) and stayed there. A flight the law refuses to
fly (its gains impossible for that flight's vehicle: status ``refused``) fails.

Scores (docs/benchmark.md). The **success score** is 100 x the mean, over every task x vehicle
x condition cell, of the cell's success rate (each cell weighs the same, whatever its number of
samples). The **tracking score** is 100 x the mean over the cells of ``1 / (1 + m / RMS_SCALE)``,
``m`` the cell's median position RMS over its successful flights (:data:`RMS_SCALE` = 0.1 m: a
cell tracked to 1 cm scores 91, to 10 cm 50, to 30 cm 25; a cell with no successful flight
scores 0). Neither is ever shown without the table it summarises.

Intervals. A cell's success rate has its Wilson 95 % interval; its median and 90th percentile of
position RMS, control effort and maximum tilt have percentile-bootstrap 95 % intervals over its
flights (:data:`BOOTSTRAP` resamples). Both scores have percentile-bootstrap intervals over the
cells and the flights (:func:`replicates`: each resample draws the cells with replacement, then
the flights inside each drawn cell). Every resample is seeded from the suite's hash and the
cell's name alone, so two scorecards of one suite resample the same cells and flights: their
intervals are paired (the leaderboard's rank intervals, ``bench compare``).

Everything here is a function of the stored rows and the suite: no clock, no path, no
unseeded randomness, so a rerun (any number of workers) writes the same bytes.
"""

from __future__ import annotations

import hashlib
import math

import numpy as np

from ..campaign.flightset import REFUSED

#: Version of the scorecard's layout (docs/benchmark.md documents every key).
SCHEMA = "fxtquad-scorecard/2"
#: The statistics of each metric, over a cell's flights with a finite value.
METRICS = ("position_rms", "max_position_error", "recovery_time", "control_effort", "saturation_share", "max_tilt")
#: The metrics whose median and 90th percentile get bootstrap intervals.
INTERVAL_METRICS = ("position_rms", "control_effort", "max_tilt")
SUCCESS_RULE = ("completed, and the position error within 2 m (FAIL_DISTANCE) throughout; where the task asks for "
                "recovery and the condition has an event, the position error back within 0.05 m (RECOVERY_TOL) "
                "for good after it (finite recovery_time); a flight the law refuses to fly fails")
SCORE_DEFINITION = "100 x the mean over task x vehicle x condition cells of the cell's success rate"
#: Position RMS [m] at which a cell's tracking value is one half.
RMS_SCALE = 0.1
TRACKING_DEFINITION = ("100 x the mean over cells of 1 / (1 + m / 0.1 m), m the cell's median position RMS over its "
                       "successful flights (0 for a cell with none)")
#: Bootstrap resamples of every interval.
BOOTSTRAP = 1000
#: Two-sided level of every interval.
CONFIDENCE = 0.95


def needs_recovery(suite, task: str, condition: str | None = None, stress: str | None = None) -> bool:
    """Whether flights of ``task`` under ``condition`` (or in stress test ``stress``) must recover."""
    ev = suite.stress[stress].event if stress is not None else suite.conditions[condition].event
    return bool(suite.tasks[task].recovery and ev)


def success(row: dict, recovery: bool) -> bool:
    """The success rule (module docstring) for one stored flight row."""
    if row["failed"] != 0.0 or row["status"] != "completed":
        return False
    return (not recovery) or math.isfinite(row["recovery_time"])


def _rng(*key) -> np.random.Generator:
    """A generator seeded by ``key`` alone (the suite's hash and a cell's name: the same in every scorecard)."""
    digest = hashlib.sha256("/".join(map(str, key)).encode()).digest()
    return np.random.Generator(np.random.PCG64(int.from_bytes(digest[:16], "little")))


def _quantile_ci(reps: np.ndarray) -> list:
    """The percentile interval (:data:`CONFIDENCE`) of bootstrap replicates (NaN ones left out)."""
    r = reps[np.isfinite(reps)]
    if r.size == 0:
        return [math.nan, math.nan]
    a = (1.0 - CONFIDENCE) / 2.0
    lo, hi = np.quantile(r, [a, 1.0 - a])
    return [float(lo), float(hi)]


def _stats(values, rng=None) -> dict:
    x = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if x.size == 0:
        out = {"n": 0, "median": math.nan, "p90": math.nan, "p95": math.nan}
        if rng is not None:
            out |= {"median_ci": [math.nan, math.nan], "p90_ci": [math.nan, math.nan]}
        return out
    out = {"n": int(x.size), "median": float(np.median(x)), "p90": float(np.quantile(x, 0.9)),
           "p95": float(np.quantile(x, 0.95))}
    if rng is not None:
        sample = x[rng.integers(0, x.size, (BOOTSTRAP, x.size))]
        out["median_ci"] = _quantile_ci(np.median(sample, axis=1))
        out["p90_ci"] = _quantile_ci(np.quantile(sample, 0.9, axis=1))
    return out


def tracking_value(rms_median: float) -> float:
    """A cell's tracking value from its median position RMS over successful flights [m] (NaN: none)."""
    return 0.0 if not math.isfinite(rms_median) else 1.0 / (1.0 + rms_median / RMS_SCALE)


def cell_summary(suite, task, vehicle, condition, items: list) -> dict:
    """One task x vehicle x condition cell from its ``(job id, row)`` pairs: success rate with its
    Wilson interval, the statistics of :data:`METRICS` (bootstrap intervals for
    :data:`INTERVAL_METRICS`), the tracking value, every flight's outcome, the first failing
    flights and, if the law refused some, why."""
    from ..campaign.report import wilson

    rows = [r for _, r in items]
    rec = needs_recovery(suite, task, condition)
    ok = [success(r, rec) for r in rows]
    n, k = len(rows), sum(ok)
    out = {"task": task, "vehicle": vehicle, "condition": condition, "n": n, "successes": k,
           "success_rate": k / n if n else math.nan, "success_ci": wilson(k, n), "recovery_required": rec,
           "statuses": {s: sum(1 for r in rows if r["status"] == s) for s in sorted({r["status"] for r in rows})}}
    out["metrics"] = {m: _stats([r[m] for r in rows], _rng(suite.hash, task, vehicle, condition, m)
                                if m in INTERVAL_METRICS else None) for m in METRICS}
    good_rms = [r["position_rms"] for r, g in zip(rows, ok) if g]
    med = float(np.median(good_rms)) if good_rms else math.nan
    out["tracking"] = {"rms_median": med, "value": tracking_value(med)}
    # every flight, in sample order (the same flights in every scorecard of the suite): paired statistics
    out["outcomes"] = "".join("1" if g else "0" for g in ok)
    out["rms"] = [float(r["position_rms"]) if g else None for r, g in zip(rows, ok)]
    out["failing"] = [i for (i, _), good in zip(items, ok) if not good][:3]
    refused = [r for r in rows if r["status"] == REFUSED]
    out["refused"] = {"flights": len(refused), "reason": refused[0]["message"]} if refused else None
    return out


def replicates(cells: list, suite_hash: str, n: int = BOOTSTRAP) -> dict:
    """Bootstrap replicates of the two scores over cells and flights (module docstring).

    The resampling depends on ``suite_hash``, the cells' names and their sizes only, so the
    replicates of two scorecards of one suite are paired: replicate ``b`` of each resamples the
    same cells and the same flights.

    Returns
    -------
    dict
        ``{"score": (n,), "tracking_score": (n,)}`` arrays.
    """
    if not cells:
        return {"score": np.full(n, np.nan), "tracking_score": np.full(n, np.nan)}
    rates = np.empty((n, len(cells)))
    track = np.empty((n, len(cells)))
    for j, c in enumerate(cells):
        rng = _rng(suite_hash, "cell", c["task"], c["vehicle"], c["condition"], c["n"])
        ok = np.frombuffer(c["outcomes"].encode(), dtype=np.uint8) == ord("1")
        rms = np.array([np.nan if v is None else v for v in c["rms"]], dtype=float)
        idx = rng.integers(0, len(ok), (n, len(ok)))
        rates[:, j] = ok[idx].mean(axis=1)
        v = rms[idx]
        with np.errstate(all="ignore"):
            have = np.isfinite(v).any(axis=1)
            med = np.full(n, np.nan)
            if have.any():
                med[have] = np.nanmedian(v[have], axis=1)
        track[:, j] = np.where(np.isfinite(med), 1.0 / (1.0 + med / RMS_SCALE), 0.0)
    pick = _rng(suite_hash, "cells", len(cells)).integers(0, len(cells), (n, len(cells)))
    rows = np.arange(n)[:, None]
    return {"score": 100.0 * rates[rows, pick].mean(axis=1), "tracking_score": 100.0 * track[rows, pick].mean(axis=1)}


def scores(cells: list, suite_hash: str) -> tuple[dict, dict]:
    """``(score, tracking_score)`` of the scorecard: value, 95 % interval, definition."""
    reps = replicates(cells, suite_hash)
    track = 100.0 * float(np.mean([c["tracking"]["value"] for c in cells])) if cells else math.nan
    return ({"value": summary_score(cells), "ci": _quantile_ci(reps["score"]), "definition": SCORE_DEFINITION},
            {"value": track, "ci": _quantile_ci(reps["tracking_score"]), "definition": TRACKING_DEFINITION,
             "rms_scale": RMS_SCALE})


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
    out["text"] = margin_text(out)
    # one flight of the passing value, and the first failing flight of the failing one
    out["passing"] = [] if a is None else [ids[a][0][0]]
    out["failing"] = [] if b is None else [i for i, ok in ids[b] if not ok][:1]
    return out


def margin_text(m: dict) -> str:
    """A margin in words: its value (with its unit), or where it lies outside the levels tried."""
    from ..reporting.format import num

    unit = "" if m["unit"] == "1" else f" {m['unit']}"
    if m["status"] == "fails at lo":
        return f"below the lowest level tried ({num(m['range'][0], '.3g')}{unit})"
    if m["status"] == "above range":
        return f"above the highest level tried ({num(m['range'][1], '.3g')}{unit})"
    if m["margin"] is None:
        return "not searched"
    return f"{num(m['margin'], '.3g')}{unit}"


def interval_widths(cells: list) -> dict:
    """Widths of the cells' Wilson intervals: the precision the suite's sample counts buy."""
    by_n: dict = {}
    for c in cells:
        lo, hi = c["success_ci"]
        by_n.setdefault(c["n"], []).append(hi - lo)
    return {str(n): {"cells": len(w), "median": float(np.median(w)), "max": float(np.max(w))}
            for n, w in sorted(by_n.items())}


__all__ = ["SCHEMA", "METRICS", "INTERVAL_METRICS", "SUCCESS_RULE", "SCORE_DEFINITION", "TRACKING_DEFINITION",
           "RMS_SCALE", "BOOTSTRAP", "REFUSED", "success", "needs_recovery", "cell_summary", "pooled", "summary_score",
           "scores", "replicates", "tracking_value", "margin_summary", "margin_text", "interval_widths"]
