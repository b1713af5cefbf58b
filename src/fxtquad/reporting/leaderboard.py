"""The leaderboard's table and caption, from its data (``leaderboard.json``, docs/benchmark.md).

Both ``docs/leaderboard.md`` (written by ``fxtquad bench leaderboard``) and the README's copy
(:mod:`fxtquad.reporting.readme`) are rendered here from the same rows, so the two cannot say
different things; the caption names the suite, its version, the split and the flight counts.
"""

from __future__ import annotations

from .format import MISSING, Table, interval, num


def leaderboard_caption(data: dict) -> str:
    """One line: what a leaderboard table ranks (suite, version, split, rows and flights)."""
    su = data["suite"]
    per = data["flights_per_row"]
    per = str(per) if isinstance(per, int) else f"{min(per)}-{max(per)}"
    return (f"Suite {su['name']} (version {su['version']}, {su['split']} split{', quick subset' if su['quick'] else ''}"
            f"), fxtquad {data['fxtquad_version']}: {len(data['rows'])} rows, {per} flights per row "
            f"({data['cell_flights']} in {data['cells']} cells, the rest stress tests); 95 % intervals over "
            f"{data['resamples']} bootstrap resamples of cells and flights." + _stability(data.get("stability")))


def _stability(st) -> str:
    if not st:
        return ""
    moved = len(st["moved"])
    which = "" if st.get("gains", "both") == "both" else f" of the {st['gains']}-gains rows"
    return (f" Under a second seed root ({st['seed_roots'][1]}) the order{which} has Kendall's tau "
            f"{num(st['kendall_tau'], '.3f')} with this one; " + (
                "no row left its rank interval." if not moved else
                f"{moved} row{'' if moved == 1 else 's'} left {'its' if moved == 1 else 'their'} rank interval."))


def _pct(rate) -> str:
    text = num(rate, ".0f", 100.0)
    return text if text == num(None) else text + " %"


def leaderboard_table(data: dict, full: bool = True) -> Table:
    """The ranking (``full``: with success per condition and each stress test's median margin)."""
    head = ["rank", "controller", "gains", "success score [95 %]", "tracking score [95 %]", "rank interval"]
    if full:
        head += [f"success: {c}" for c in data["conditions"]]
        head += [f"margin: {s} (median over vehicles)" for s in data["stresses"]]
    rows = []
    for r in data["rows"]:
        a, b = r["rank_interval"]
        row = [r["shown"], f"`{r['controller']}`", r["gains"], interval(r["score"], *r["score_ci"], ".3g"),
               interval(r["tracking_score"], *r["tracking_ci"], ".3g"), str(a) if a == b else f"{a}-{b}"]
        if full:
            row += [_pct(r["success_by_condition"][c]) for c in data["conditions"]]
            row += [MISSING if r["margins"][s] is None else r["margins"][s]["text"] or num(r["margins"][s]["margin"],
                                                                                          ".3g")
                    for s in data["stresses"]]
        rows.append(row)
    return Table(head, rows)


__all__ = ["leaderboard_caption", "leaderboard_table"]
