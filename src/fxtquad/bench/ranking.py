"""Ranks with intervals and paired comparisons of scorecards of one suite (docs/benchmark.md).

Both read only scorecards (``scorecard.json``), whose cells keep every flight's outcome in
sample order (``outcomes``, ``rms``): two scorecards of one suite flew the same flights with
the same seeds, so flight ``i`` of a cell is the same flight in both.

* :func:`rank_rows`: every row's score interval and **rank interval**, by the paired bootstrap of
  :func:`fxtquad.bench.score.replicates` (each resample draws the same cells and flights for
  every row; the rows are ranked in each resample; the rank interval holds the middle 95 % of
  a row's ranks). Two neighbours (by score) are **separated** when the 95 % interval of their
  paired score difference excludes 0; a row separated from both neighbours shows its rank, any
  other ``tied (a-b)``, ``a-b`` its rank interval widened to the ranks of the neighbours it is
  tied with.
* :func:`paired`: B against A, per cell and overall. Per cell: success by an exact sign test on
  the flights where exactly one of the two succeeds (McNemar's exact test), tracking by a sign
  test on the position RMS of the flights both fly successfully; overall: the paired bootstrap
  interval of each score's difference. A difference is reported at the 5 % level.
* :func:`seed_variant`, :func:`order_stability`: the same leaderboard under another seed root
  (the suite with ``[suite] seed`` replaced: the same tasks, vehicles and conditions, other
  draws, turbulence and noise), and how far its order moved: Kendall's tau between the two
  orders and every row whose rank under one root lies outside its rank interval under the other.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..reporting.format import num
from . import score as S

#: Level of every test.
ALPHA = 0.05


def check_comparable(cards: list, names: list, what: str = "bench compare") -> None:
    """Refuse scorecards of different suites (name, version or hash) or quick with full, in one line."""
    ref = cards[0]["suite"]
    for card, name in zip(cards[1:], names[1:]):
        s = card["suite"]
        for key in ("name", "version", "hash", "quick"):
            if s[key] != ref[key]:
                raise InputError(f"{what}: {name} is a scorecard of suite {s['name']} v{s['version']} "
                                 f"(hash {str(s['hash'])[:12]}{', quick' if s['quick'] else ''}), {names[0]} of "
                                 f"{ref['name']} v{ref['version']} (hash {str(ref['hash'])[:12]}"
                                 f"{', quick' if ref['quick'] else ''}): only scorecards of one suite compare")
        if [(c["task"], c["vehicle"], c["condition"], c["n"]) for c in card["cells"]] != \
                [(c["task"], c["vehicle"], c["condition"], c["n"]) for c in cards[0]["cells"]]:
            raise InputError(f"{what}: {name} holds other cells than {names[0]} (a scorecard of a subset?): "
                             "only scorecards of the same flights compare")


def label(card: dict) -> str:
    """``controller`` or ``controller (gains source)``."""
    return card["controller"] + ("" if card["gains"]["source"] == "default" else f" ({card['gains']['source']})")


def _ci(x: np.ndarray) -> list:
    a = ALPHA / 2.0
    lo, hi = np.quantile(x, [a, 1.0 - a])
    return [float(lo), float(hi)]


def order_key(card: dict) -> tuple:
    """Sort key of a row: success score, then tracking score (both descending), then the label."""
    v = card["score"]["value"]
    t = card.get("tracking_score", {}).get("value")
    return (-(v if v is not None and math.isfinite(v) else -1.0),
            -(t if t is not None and math.isfinite(t) else -1.0), label(card))


def rank_rows(cards: list) -> list[dict]:
    """The leaderboard's rows in rank order (module docstring).

    Returns
    -------
    list of dict
        ``controller``, ``gains``, ``score``, ``score_ci``, ``tracking_score``, ``tracking_ci``,
        ``rank``, ``rank_interval`` ([best, worst] over the resamples), ``shown`` (the rank or
        ``"tied (a-b)"``), ``flights``; ``card`` is the scorecard.
    """
    if not cards:
        return []
    h = cards[0]["suite"]["hash"]
    ranked = sorted(cards, key=order_key)
    reps = [S.replicates(c["cells"], h) for c in ranked]
    sc = np.array([r["score"] for r in reps])  # (rows, B)
    tr = np.array([r["tracking_score"] for r in reps])
    # rank in each resample: by success score, ties by tracking score (lexicographic, as the point order)
    order = np.lexsort((-tr, -sc), axis=0)
    ranks = np.empty_like(order)
    cols = np.arange(sc.shape[1])
    ranks[order, cols] = np.arange(1, len(ranked) + 1)[:, None]
    sep = []
    for i in range(len(ranked) - 1):
        lo, hi = _ci(sc[i] - sc[i + 1])
        sep.append(lo > 0.0 or hi < 0.0)
    rows = []
    for i, c in enumerate(ranked):
        r = np.sort(ranks[i])
        k = len(r)
        lo = int(r[int(math.floor(ALPHA / 2 * k))])
        hi = int(r[min(k - 1, int(math.ceil((1 - ALPHA / 2) * k)) - 1)])
        tied_up = i > 0 and not sep[i - 1]
        tied_down = i < len(sep) and not sep[i]
        if tied_up or tied_down:  # the ranks it may hold: its interval, and the neighbours it is tied with
            a, b = min(lo, i + 1 - tied_up), max(hi, i + 1 + tied_down)
            shown = f"tied ({a}-{b})"
        else:
            shown = str(i + 1)
        rows.append({"controller": c["controller"], "gains": c["gains"]["source"], "score": c["score"]["value"],
                     "score_ci": c["score"].get("ci"), "tracking_score": c["tracking_score"]["value"],
                     "tracking_ci": c["tracking_score"].get("ci"), "rank": i + 1, "rank_interval": [lo, hi],
                     "shown": shown, "separated_from_next": bool(sep[i]) if i < len(sep) else None,
                     "flights": c["flights"], "card": c})
    return rows


def _sign_test(wins: int, losses: int) -> float:
    """Two-sided exact sign test p-value of ``wins`` against ``losses`` (ties left out); 1 when none."""
    n = wins + losses
    if n == 0:
        return 1.0
    from scipy.stats import binomtest

    return float(binomtest(wins, n, 0.5).pvalue)


def _verdict(p: float, delta: float, better: str, worse: str) -> str:
    if p >= ALPHA or delta == 0:
        return "no difference"
    return better if delta > 0 else worse


def paired(a: dict, b: dict) -> dict:
    """B against A, paired over the same flights and seeds (module docstring).

    Returns
    -------
    dict
        ``{"a", "b", "overall": {score, tracking_score: {a, b, difference, ci, differs, words}},
        "cells": [{task, vehicle, condition, n, success: {...}, tracking: {...}}],
        "cells_differing": {success, tracking}, "method", "alpha"}``.
    """
    h = a["suite"]["hash"]
    ra, rb = S.replicates(a["cells"], h), S.replicates(b["cells"], h)
    overall = {}
    for key in ("score", "tracking_score"):
        d = rb[key] - ra[key]
        ci = _ci(d)
        diff = b[key]["value"] - a[key]["value"]
        differs = ci[0] > 0.0 or ci[1] < 0.0
        word = "success score" if key == "score" else "tracking score"
        span = f"[{num(ci[0], '.3g')}, {num(ci[1], '.3g')}]"
        if differs:
            words = (f"B's {word} is {'higher' if diff > 0 else 'lower'} by {num(abs(diff), '.3g')} "
                     f"(95 % interval of B - A: {span})")
        else:
            words = f"no difference in {word} (B - A = {num(diff, '.3g')}, 95 % interval {span} holds 0)"
        overall[key] = {"a": a[key]["value"], "b": b[key]["value"], "difference": diff, "ci": ci,
                        "differs": bool(differs), "words": words}
    cells = []
    for ca, cb in zip(a["cells"], b["cells"]):
        oa = [ch == "1" for ch in ca["outcomes"]]
        ob = [ch == "1" for ch in cb["outcomes"]]
        b_only = sum(1 for x, y in zip(oa, ob) if y and not x)
        a_only = sum(1 for x, y in zip(oa, ob) if x and not y)
        p = _sign_test(b_only, a_only)
        both = [(x, y) for x, y, ga, gb in zip(ca["rms"], cb["rms"], oa, ob) if ga and gb]
        b_lower = sum(1 for x, y in both if y < x)
        a_lower = sum(1 for x, y in both if x < y)
        pt = _sign_test(b_lower, a_lower)
        cells.append({"task": ca["task"], "vehicle": ca["vehicle"], "condition": ca["condition"], "n": ca["n"],
                      "success": {"a": ca["success_rate"], "b": cb["success_rate"], "b_only": b_only,
                                  "a_only": a_only, "p": p,
                                  "verdict": _verdict(p, b_only - a_only, "B succeeds more", "B succeeds less")},
                      "tracking": {"flights": len(both), "b_lower": b_lower, "a_lower": a_lower, "p": pt,
                                   "verdict": _verdict(pt, b_lower - a_lower, "B tracks closer",
                                                       "B tracks worse")}})
    return {"a": label(a), "b": label(b), "suite": a["suite"], "overall": overall, "cells": cells,
            "cells_differing": {"success": sum(c["success"]["verdict"] != "no difference" for c in cells),
                                "tracking": sum(c["tracking"]["verdict"] != "no difference" for c in cells)},
            "alpha": ALPHA, "resamples": S.BOOTSTRAP,
            "method": "per cell: exact sign tests over the same flights (success: the flights exactly one "
                      "succeeds on; tracking: position RMS on the flights both succeed on); overall: paired "
                      "bootstrap over cells and flights of each score's difference"}


#: Targets of the order's stability under another seed root (docs/benchmark.md).
STABILITY_TAU = 0.8


def seed_variant(suite: str, seed: int, out_dir) -> "Path":
    """A copy of suite ``suite`` (shipped name or file) with ``[suite] seed = seed``, and the
    files it names, written to ``out_dir``; its path.

    The copy is another suite (another hash): its scorecards are never ranked with the
    original's, only their orders compared (:func:`order_stability`).
    """
    import json
    import shutil
    import tomllib
    from pathlib import Path

    import tomli_w

    from ..scenario.suite import load_suite

    su = load_suite(suite)
    data = json.loads(json.dumps(su.data))
    data["suite"]["seed"] = int(seed)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for f in Path(su.base_dir).glob("*.csv"):
        shutil.copy(f, out / f.name)
    path = out / f"{su.name}-seed-{int(seed)}.toml"
    text = tomli_w.dumps(data)
    tomllib.loads(text)
    if not path.exists() or path.read_text() != text:
        path.write_text(text)
    return path


def order_stability(a: dict, b: dict, seeds=None) -> dict:
    """How the order of leaderboard ``b`` (``leaderboard.json`` data) differs from ``a``'s.

    Returns
    -------
    dict
        ``seed_roots`` (as given), ``rows`` (the rows both rank), ``kendall_tau`` (Kendall's tau-b
        between the two rank orders, :func:`scipy.stats.kendalltau`), ``moved`` (each row whose
        rank under one root lies outside its rank interval under the other: controller, gains,
        both ranks and both intervals), ``targets`` and whether each is ``met``.
    """
    from scipy.stats import kendalltau

    key = lambda r: (r["controller"], r["gains"])  # noqa: E731
    ra = {key(r): r for r in a["rows"]}
    rb = {key(r): r for r in b["rows"]}
    common = [k for k in ra if k in rb]
    tau = float(kendalltau([ra[k]["rank"] for k in common], [rb[k]["rank"] for k in common]).statistic) \
        if len(common) > 1 else None
    moved = []
    for k in common:
        (lo, hi), (lo2, hi2) = ra[k]["rank_interval"], rb[k]["rank_interval"]
        if not (lo <= rb[k]["rank"] <= hi) or not (lo2 <= ra[k]["rank"] <= hi2):
            moved.append({"controller": k[0], "gains": k[1], "rank": [ra[k]["rank"], rb[k]["rank"]],
                          "rank_interval": [[lo, hi], [lo2, hi2]]})
    return {"seed_roots": list(seeds) if seeds is not None else None, "rows": len(common), "kendall_tau": tau,
            "moved": moved, "targets": {"kendall_tau": STABILITY_TAU, "moved": 0},
            "met": {"kendall_tau": tau is not None and tau >= STABILITY_TAU, "moved": not moved}}


__all__ = ["ALPHA", "STABILITY_TAU", "check_comparable", "label", "order_key", "rank_rows", "paired", "seed_variant",
           "order_stability"]
