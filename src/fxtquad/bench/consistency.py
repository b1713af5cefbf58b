"""Is a scorecard what its own cells say? Every derived number of ``scorecard.json``, recomputed.

A scorecard is a file anyone can edit. Before ``bench compare``, ``bench replay`` or the
leaderboard read one (:func:`fxtquad.bench.run.read_scorecard`), :func:`check_scorecard`
recomputes from its cells, with the very functions that wrote it (:mod:`fxtquad.bench.score`),
everything that is derived from them, and refuses the first number that differs in one line.
What is checked (docs/benchmark.md, "What a scorecard must agree with"):

* each cell: ``n`` and ``successes`` are integers with ``0 <= successes <= n``,
  ``success_rate = successes / n``, ``success_ci`` is the Wilson interval of ``(successes, n)``,
  the ``statuses`` counts add up to ``n`` with at least ``successes`` completed, ``failing``
  lists ``min(3, n - successes)`` flights, and each metric's statistics cover at most ``n``
  flights with ``median <= p95``;
* the pooled success by task, vehicle and condition, ``interval_widths`` and the summary
  ``score`` are those of the cells; ``tasks``, ``conditions`` and ``vehicles`` name the
  cells' own; ``flights`` is at least the cells' flights;
* each stress margin: its ``status``, ``margin`` and ``bracket`` are what the search's own
  record of flown values (``flown``) gives (:class:`fxtquad.bench.stress.Search`).

What cannot be recomputed from the card (that its flights were flown as it says) is what
``fxtquad bench replay`` checks, one flight at a time, against the bench's stores.
"""

from __future__ import annotations

import math

from ..errors import InputError
from ..jsonsafe import revive
from . import score as S

#: Relative tolerance of a recomputed number (the card's numbers are written by ``repr``: exact).
RTOL = 1e-12


def _num(v) -> float:
    """A card's number as a float (None, NaN's JSON form, is NaN)."""
    return math.nan if v is None else float(v)


def _same(a, b) -> bool:
    a, b = _num(a), _num(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b or math.isclose(a, b, rel_tol=RTOL, abs_tol=1e-15)


def _int(v) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


class _Inconsistent(Exception):
    pass


def _require(ok: bool, what: str) -> None:
    if not ok:
        raise _Inconsistent(what)


def _check_cell(i: int, c) -> None:
    from ..campaign.report import wilson

    _require(isinstance(c, dict), f"cells[{i}] is not an object")
    where = f"cell {c.get('task')}/{c.get('vehicle')}/{c.get('condition')}"
    for key in ("task", "vehicle", "condition"):
        _require(isinstance(c.get(key), str), f"cells[{i}].{key} is not a name")
    n, k = c.get("n"), c.get("successes")
    _require(_int(n) and n >= 1, f"{where}: n = {n!r} is not a positive integer")
    _require(_int(k) and 0 <= k <= n, f"{where}: successes = {k!r} is not an integer in 0..n = {n}")
    _require(_same(c.get("success_rate"), k / n), f"{where}: success_rate = {c.get('success_rate')!r}, but "
             f"successes / n = {k}/{n} = {k / n:.6g}")
    ci = c.get("success_ci")
    want = wilson(k, n)
    _require(isinstance(ci, list) and len(ci) == 2 and all(_same(a, b) for a, b in zip(ci, want)),
             f"{where}: success_ci = {ci!r} is not the Wilson interval of {k}/{n} ({want[0]:.6g}, {want[1]:.6g})")
    st = c.get("statuses")
    _require(isinstance(st, dict) and all(_int(v) and v >= 0 for v in st.values()),
             f"{where}: statuses is not a count per status")
    _require(sum(st.values()) == n, f"{where}: statuses count {sum(st.values())} flights, n = {n}")
    _require(st.get("completed", 0) >= k, f"{where}: {k} successes but {st.get('completed', 0)} completed flights")
    fail = c.get("failing")
    _require(isinstance(fail, list) and len(fail) == min(3, n - k),
             f"{where}: failing lists {len(fail) if isinstance(fail, list) else fail!r} flights, "
             f"expected min(3, n - successes) = {min(3, n - k)}")
    ms = c.get("metrics")
    _require(isinstance(ms, dict) and set(ms) == set(S.METRICS), f"{where}: metrics are not {', '.join(S.METRICS)}")
    for m, s in ms.items():
        _require(isinstance(s, dict) and _int(s.get("n")) and 0 <= s["n"] <= n,
                 f"{where}: metrics.{m}.n is not an integer in 0..n = {n}")
        med, p95 = _num(s.get("median")), _num(s.get("p95"))
        if s["n"] == 0:
            _require(math.isnan(med) and math.isnan(p95), f"{where}: metrics.{m} has statistics of no flight")
        else:
            _require(not (med > p95), f"{where}: metrics.{m}: median {med:.6g} > p95 {p95:.6g}")


def _check_margin(i: int, m) -> None:
    from .stress import Search

    _require(isinstance(m, dict), f"margins[{i}] is not an object")
    where = f"margin {m.get('stress')}/{m.get('vehicle')}"
    lo, hi = (m.get("range") or [None, None])[:2]
    res = m.get("resolution")
    _require(all(isinstance(v, (int, float)) and math.isfinite(v) for v in (lo, hi, res)) and res > 0,
             f"{where}: range and resolution are not finite numbers")
    n_max = int(math.floor((hi - lo) / res + 1e-9))
    search = Search(str(m.get("stress")), str(m.get("vehicle")), lo, res, n_max, 1)
    flown = m.get("flown")
    _require(isinstance(flown, list), f"{where}: flown is not a list")
    for entry in flown:
        _require(isinstance(entry, list) and len(entry) == 2 and isinstance(entry[1], bool)
                 and isinstance(entry[0], (int, float)), f"{where}: flown entry {entry!r} is not [value, passed]")
        n = round((entry[0] - lo) / res)
        _require(0 <= n <= n_max and _same(search.value(n), entry[0]), f"{where}: flown value {entry[0]!r} is off "
                 "the stress grid")
        search.results[n] = entry[1]
    _require(m.get("status") == search.status, f"{where}: status {m.get('status')!r}, but its flown values give "
             f"{search.status!r}")
    _require(_same(m.get("margin"), search.margin), f"{where}: margin {m.get('margin')!r}, but its flown values "
             f"give {search.margin!r}")
    b = search.bracket if search.status == "bracketed" else {"fails at lo": (None, 0),
                                                              "above range": (n_max, None)}.get(search.status)
    want = [None if b is None or b[0] is None else search.value(b[0]), None if b is None or b[1] is None
            else search.value(b[1])]
    got = m.get("bracket")
    _require(isinstance(got, list) and len(got) == 2 and all((x is None and y is None) or
                                                             (x is not None and y is not None and _same(x, y))
                                                             for x, y in zip(got, want)),
             f"{where}: bracket {got!r}, but its flown values give {want!r}")


def _check_pooled(card: dict, cells: list) -> None:
    for key, group in (("by_task", "task"), ("by_vehicle", "vehicle"), ("by_condition", "condition")):
        want = S.pooled(cells, group)
        got = card.get(key)
        _require(isinstance(got, dict) and set(got) == set(want), f"{key} does not name the cells' {group}s")
        for g, w in want.items():
            o = got[g]
            _require(isinstance(o, dict) and o.get("cells") == w["cells"] and o.get("flights") == w["flights"]
                     and _same(o.get("success_rate"), w["success_rate"]),
                     f"{key}.{g}: {o!r} is not the cells' pooled success ({w['cells']} cells, {w['flights']} flights, "
                     f"rate {w['success_rate']:.6g})")
    want = S.interval_widths(cells)
    got = card.get("interval_widths")
    _require(isinstance(got, dict) and set(got) == set(want) and all(
        isinstance(got[n], dict) and got[n].get("cells") == w["cells"] and _same(got[n].get("median"), w["median"])
        and _same(got[n].get("max"), w["max"]) for n, w in want.items()), "interval_widths are not the cells' own")
    sc = card.get("score")
    value = S.summary_score(cells)
    _require(isinstance(sc, dict) and _same(sc.get("value"), value),
             f"score.value = {sc.get('value') if isinstance(sc, dict) else sc!r}, but the cells give {value:.6g} "
             f"({S.SCORE_DEFINITION})")


def check_scorecard(card: dict, where: str = "scorecard") -> dict:
    """Refuse a scorecard whose derived numbers are not those of its cells (module docstring).

    Parameters
    ----------
    card : dict
        A parsed ``scorecard.json`` of schema :data:`fxtquad.bench.score.SCHEMA`.
    where : str
        Names the file in the message.

    Returns
    -------
    dict
        ``card``, unchanged.

    Raises
    ------
    InputError
        One line: the first number (or list) that its cells contradict.
    """
    try:
        c = revive(card)
        cells = c.get("cells")
        _require(isinstance(cells, list) and cells, "cells is not a non-empty list")
        for i, cell in enumerate(cells):
            _check_cell(i, cell)
        keys = [(x["task"], x["vehicle"], x["condition"]) for x in cells]
        _require(len(set(keys)) == len(keys), "a task/vehicle/condition cell appears twice")
        for key, group in (("tasks", "task"), ("conditions", "condition")):
            _require(isinstance(c.get(key), list) and set(c[key]) == {x[group] for x in cells},
                     f"{key} {c.get(key)!r} are not the cells' {group}s")
        _require(isinstance(c.get("vehicles"), list) and {x["vehicle"] for x in cells} <= set(c["vehicles"]),
                 "vehicles does not name every cell's vehicle")
        total = sum(x["n"] for x in cells)
        _require(_int(c.get("flights")) and c["flights"] >= total,
                 f"flights = {c.get('flights')!r}, fewer than the cells' {total} flights")
        _check_pooled(c, cells)
        margins = c.get("margins")
        _require(isinstance(margins, list), "margins is not a list")
        for i, m in enumerate(margins):
            _check_margin(i, m)
    except _Inconsistent as err:
        raise InputError(f"bench: {where} is not consistent with its own cells: {err}; it was edited or damaged "
                         "(run the bench again)") from None
    except (TypeError, ValueError, KeyError, AttributeError, ZeroDivisionError) as err:
        raise InputError(f"bench: {where} is not a well-formed scorecard ({type(err).__name__}: {err})") from None
    return card


__all__ = ["RTOL", "check_scorecard"]
