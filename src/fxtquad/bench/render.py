"""Scorecards as reports: ``scorecard.md`` and ``scorecard.html``, and several side by side (``bench compare``).

A scorecard's report is a :class:`~fxtquad.reporting.document.Document` built from
:data:`SCORECARD_SECTIONS`, the chapters in order, each a
:class:`~fxtquad.experiments.base.Section` whose ``content(card, card)`` returns its blocks
(headings, :class:`~fxtquad.reporting.format.Table` s) from the scorecard alone and whose
figures (the success heat map, the margins as bars, the spread of the tracking RMS) are drawn
by :mod:`fxtquad.reporting.figures`; the one renderer (:mod:`fxtquad.reporting.document`)
writes it as Markdown and as an offline page with the figures inlined as SVG (no external
asset, no script). Numbers go through :mod:`fxtquad.reporting.format`. The two scores are
always printed, with their intervals, above the tables they summarise.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..experiments.base import FigureJob, Outcome, Section
from ..reporting.document import Chapter, Document, Figure, Heading, Markdown, render_html, render_markdown
from ..reporting.format import Cell, Table, interval, num
from . import score as S
from .ranking import check_comparable, label


def fmt(v, digits: int = 3) -> str:
    """A table cell in the reports' number format (``digits`` significant figures; inf as the
    reports show it; ``"inf"`` as stored in a scorecard, too)."""
    if isinstance(v, str):
        return {"inf": num(math.inf), "-inf": num(-math.inf)}.get(v, v)
    return num(v, f".{digits}g")


def pct(rate) -> str:
    """A rate in [0, 1] as a whole percentage (``n/a`` for none)."""
    text = num(rate, ".0f", 100.0)
    return text if rate is None or (isinstance(rate, float) and math.isnan(rate)) else text + " %"


def _ci(stat: dict, key: str, digits: int = 3) -> str:
    lo, hi = stat.get(f"{key}_ci", [None, None])
    return interval(stat[key], lo, hi, f".{digits}g")


def score_text(card: dict) -> str:
    """``score [lo, hi]`` of the success score."""
    s = card["score"]
    lo, hi = s.get("ci", [None, None])
    return interval(s["value"], lo, hi, ".3g")


def tracking_text(card: dict) -> str:
    """``score [lo, hi]`` of the tracking score."""
    s = card["tracking_score"]
    return interval(s["value"], *s["ci"], ".3g")


def heat(card: dict) -> tuple[list, list, np.ndarray]:
    """``(conditions, vehicles, rate)``: mean success rate over tasks, shape (conditions, vehicles)."""
    conds, vehs = card["conditions"], card["vehicles"]
    rate = np.full((len(conds), len(vehs)), np.nan)
    for i, c in enumerate(conds):
        for j, v in enumerate(vehs):
            xs = [x["success_rate"] for x in card["cells"] if x["condition"] == c and x["vehicle"] == v]
            if xs:
                rate[i, j] = float(np.mean(xs))
    return conds, vehs, rate


def margin_text(m: dict) -> str:
    """A margin in words (:func:`fxtquad.bench.score.margin_text`)."""
    return m.get("text") or S.margin_text(m)


def _flights(ids) -> str:
    return " ".join(f"`{i}`" for i in ids) or "\u2014"


# --- the chapters ------------------------------------------------------------------------------------
def _by_condition(card: dict, _=None) -> list:
    conds, vehs, rate = heat(card)
    return [Table(["condition"] + vehs + ["all"],
                  [[c] + [pct(rate[i, j]) for j in range(len(vehs))] + [pct(card["by_condition"][c]["success_rate"])]
                   for i, c in enumerate(conds)], right=tuple(range(1, len(vehs) + 2)))]


def _by_task(card: dict, _=None) -> list:
    return [Table(["task", "cells", "flights", "success"],
                  [[t, str(d["cells"]), str(d["flights"]), pct(d["success_rate"])] for t, d in card["by_task"].items()],
                  right=(1, 2, 3))]


def _margins(card: dict, _=None) -> list:
    rows = [[m["stress"], m["vehicle"], m["quantity"], Cell(margin_text(m), None if m["status"] == "bracketed"
                                                            else "warn"),
             "[" + ", ".join("\u2014" if b is None else fmt(b) for b in m["bracket"]) + "]" + (
                 "" if m["unit"] == "1" else f" {m['unit']}"),
             fmt(m["resolution"]), str(m["rounds"]), str(m["samples"]), _flights(m["passing"]), _flights(m["failing"])]
            for m in card["margins"]]
    return [Markdown("The largest value at which every sample succeeds, found by bisection on a grid of the stated "
                     "resolution; the bracket is the last passing and the first failing value tried (the true limit "
                     "lies between them), and its flights replay with `fxtquad bench replay`."),
            Table(["stress", "vehicle", "quantity", "margin", "bracket", "resolution", "rounds", "samples",
                   "passing flight", "failing flight"], rows)]


def _cells(card: dict, _=None) -> list:
    w = card["interval_widths"]
    widths = "; ".join(f"n = {n}: median {fmt(d['median'], 2)}, max {fmt(d['max'], 2)}" for n, d in w.items())
    rows = []
    for c in card["cells"]:
        m = c["metrics"]
        reason = (c.get("refused") or {}).get("reason")
        fail = f"refused ({c['refused']['flights']}): {reason}" if reason else _flights(c["failing"][:1])
        lo, hi = c["success_ci"]
        rows.append([c["task"], c["vehicle"], c["condition"], str(c["n"]),
                     Cell(interval(c["success_rate"], lo, hi, ".0f", 100.0, "%"),
                          "ok" if c["success_rate"] == 1 else ("bad" if c["success_rate"] == 0 else None)),
                     fmt(100.0 * c["tracking"]["value"]),
                     _ci(m["position_rms"], "median"), _ci(m["position_rms"], "p90"),
                     _ci(m["control_effort"], "median"), _ci(m["max_tilt"], "median"),
                     fmt(m["recovery_time"]["median"]) + (" (required)" if c["recovery_required"] else ""), fail])
    return [Markdown("Per task x vehicle x condition: success rate [Wilson 95 %]; tracking value (100 / (1 + m / "
                     f"{fmt(S.RMS_SCALE)} m), m the median RMS of the successful flights); then median and 90th "
                     "percentile [bootstrap 95 %] over the flights with a finite value. RMS: position error [m]; "
                     "effort: sum of squared motor forces integrated [N^2 s]; tilt: maximum tilt [rad]; recovery "
                     f"[s]. Success interval widths by number of samples: {widths}."),
            Table(["task", "vehicle", "condition", "n", "success [95 %]", "tracking", "RMS median [95 %]",
                   "RMS p90 [95 %]", "effort median [95 %]", "tilt median [95 %]", "recovery median",
                   "a failing flight"], rows, right=(3, 5))]


def _fig_heat(card):
    from ..reporting.figures import fig_success_heat

    conds, vehs, rate = heat(card)
    return fig_success_heat(conds, vehs, rate, f"{card['controller']}: success by condition and vehicle")


def _fig_margins(card):
    from ..reporting.figures import fig_margins

    return fig_margins(card["margins"], card["vehicles"]) if card["margins"] else None


def _fig_rms(card):
    from ..reporting.figures import fig_cell_rms

    conds = card["conditions"]
    return fig_cell_rms(conds, [[c["metrics"]["position_rms"]["median"] for c in card["cells"]
                                 if c["condition"] == cond and c["metrics"]["position_rms"]["n"]] for cond in conds])


def _stored(inputs):  # a scorecard's chapters are rendered from the scorecard; nothing to fly
    return Outcome(inputs.result())


#: The scorecard's chapters, in order (rendered by :func:`scorecard_document`).
SCORECARD_SECTIONS = (
    Section("by-condition", "Success by condition and vehicle (mean over tasks)", "by-condition", _stored,
            _by_condition, lambda card: [FigureJob("heat-map", _fig_heat, (card,), "Success rate by condition and vehicle, the mean "
                                          "over the tasks (each cell of the table weighs the same).")]),
    Section("by-task", "Success by task", "by-task", _stored, _by_task),
    Section("margins", "Margins (stress tests)", "margins", _stored, _margins,
            lambda card: [FigureJob("margins", _fig_margins, (card,), "Margins per stress test and vehicle; the whisker is one grid "
                           "step (the resolution): the true limit lies below the bar's top plus it.")]),
    Section("cells", "Cells", "cells", _stored, _cells,
            lambda card: [FigureJob("rms", _fig_rms, (card,), "Distribution over tasks and vehicles of each cell's median position "
                           "RMS, per condition (log scale).")]),
)


def _intro(card: dict) -> list:
    su, g = card["suite"], card["gains"]
    src = g["source"] + (f" ({g['file']}, sha256 {g['sha256'][:12]})" if g.get("file") else "")
    if g.get("objective"):
        prov = next(iter(g.get("provenance", {}).values()), {})
        src += (f" (the shipped `{g['objective']}` set of each vehicle, budget {prov.get('budget')} trials, "
                f"seed {prov.get('seed')}; docs/tuning.md)")
    blocks = [Markdown(f"Suite {su['name']} (version {su['version']}, hash `{su['hash'][:16]}`), split {su['split']}"
                       f"{', quick subset' if su['quick'] else ''}; fxtquad {card['fxtquad_version']}; "
                       f"{card['flights']} flights; gains: {src}."),
              Markdown(f"**Success score: {score_text(card)}** ({card['score']['definition']}); **tracking score: "
                       f"{tracking_text(card)}** ({card['tracking_score']['definition']}). Intervals: 95 %, "
                       f"bootstrap over cells and flights ({card['bootstrap']['resamples']} resamples). The tables "
                       "below are what they summarise."),
              Markdown(f"Success rule: {card['success_rule']}.")]
    if card.get("refused"):
        bad = [c for c in card["cells"] if c.get("refused")]
        blocks.append(Markdown(f"**{card['refused']} flights in {len(bad)} cells were refused by the law** (they "
                               f"count as failed): {bad[0]['refused']['reason']} (first: {bad[0]['task']} / "
                               f"{bad[0]['vehicle']} / {bad[0]['condition']}).", css="note"))
    return blocks


def scorecard_document(card: dict, with_figures: bool = True) -> tuple[Document, dict]:
    """The scorecard as a document and its figures (``{stem: Figure}``, SVG inlined)."""
    from ..reporting.figures import svg_text

    chapters, figures = [], {}
    for sec in SCORECARD_SECTIONS:
        stems = []
        for job in (sec.figures(card) if with_figures else []):
            fig = job.draw(*job.args)
            if fig is not None:
                figures[job.stem] = Figure(job.stem, job.caption, html=svg_text(fig))
                stems.append(job.stem)
        chapters.append(Chapter(sec.anchor, sec.title, sec.content(card, card), stems))
    title = f"Scorecard: {card['controller']} on {card['suite']['name']}{' (quick)' if card['suite']['quick'] else ''}"
    return Document(title, _intro(card), chapters, page_title=f"fxtquad scorecard: {card['controller']} on "
                                                                 f"{card['suite']['name']}"), figures


def scorecard_markdown(card: dict) -> str:
    """``scorecard.md``: head, the two scores, then every table behind them."""
    doc, _ = scorecard_document(card, with_figures=False)
    return render_markdown(doc)


def write_reports(out_dir, card: dict) -> tuple[Path, Path]:
    """Write ``scorecard.md`` and ``scorecard.html`` into a bench directory."""
    from .run import _write

    out = Path(out_dir)
    doc, figures = scorecard_document(card)
    _write(out / "scorecard.md", render_markdown(doc))
    _write(out / "scorecard.html", render_html(doc, figures))
    return out / "scorecard.md", out / "scorecard.html"


# --- several scorecards --------------------------------------------------------------------------------
def _paired_blocks(p: dict) -> list:
    o = p["overall"]
    blocks = [Markdown(f"B = {p['b']} against A = {p['a']}, paired over the same flights and seeds ({p['method']}; "
                       f"level {fmt(p['alpha'])}):"),
              Markdown(f"- {o['score']['words']};\n- {o['tracking_score']['words']};\n- cells where B differs: "
                       f"{p['cells_differing']['success']} in success, {p['cells_differing']['tracking']} in "
                       f"tracking, of {len(p['cells'])}.")]
    diff = [c for c in p["cells"] if c["success"]["verdict"] != "no difference"
            or c["tracking"]["verdict"] != "no difference"]
    if diff:
        blocks.append(Table(["task", "vehicle", "condition", "n", "success A / B", "success (sign test p)",
                             "tracking (sign test p)"],
                            [[c["task"], c["vehicle"], c["condition"], str(c["n"]),
                              f"{pct(c['success']['a'])} / {pct(c['success']['b'])}",
                              f"{c['success']['verdict']} ({fmt(c['success']['p'], 2)})",
                              f"{c['tracking']['verdict']} ({fmt(c['tracking']['p'], 2)})"] for c in diff]))
    return blocks


def compare_document(cards: list, pairs: list) -> tuple[Document, dict]:
    """Side by side (scores, success per condition, vehicle and task, margins), then each paired comparison."""
    from ..reporting.figures import fig_success_lines, svg_text

    labels = [label(c) for c in cards]
    su = cards[0]["suite"]
    intro = [Markdown(f"Suite {su['name']} (version {su['version']}, hash `{su['hash'][:16]}`). Success score: "
                      f"{cards[0]['score']['definition']}; tracking score: "
                      f"{cards[0]['tracking_score']['definition']}; 95 % intervals. The tables below are what they "
                      "summarise."),
             Table(["", *labels], [["success score", *[score_text(c) for c in cards]],
                                   ["tracking score", *[tracking_text(c) for c in cards]],
                                   ["flights", *[str(c["flights"]) for c in cards]]])]
    conds = cards[0]["conditions"]
    chapters = [Chapter("paired", f"Paired: {p['b']} against {p['a']}", _paired_blocks(p)) for p in pairs]
    chapters.append(Chapter("by-condition", "Success by condition (mean over tasks and vehicles)",
                            [Table(["condition", *labels], [[k, *[pct(c["by_condition"].get(k, {}).get("success_rate"))
                                                                  for c in cards]] for k in conds])], ["by-condition"]))
    chapters.append(Chapter("by-vehicle", "Success by vehicle", [Table(["vehicle", *labels], [
        [v, *[pct(c["by_vehicle"].get(v, {}).get("success_rate")) for c in cards]] for v in cards[0]["vehicles"]])]))
    chapters.append(Chapter("by-task", "Success by task", [Table(["task", *labels], [
        [t, *[pct(c["by_task"].get(t, {}).get("success_rate")) for c in cards]] for t in cards[0]["tasks"]])]))
    rows = []
    for s, v in [(m["stress"], m["vehicle"]) for m in cards[0]["margins"]]:
        ms = [next((m for m in c["margins"] if (m["stress"], m["vehicle"]) == (s, v)), None) for c in cards]
        rows.append([s, v, *["\u2014" if m is None else margin_text(m) for m in ms]])
    chapters.append(Chapter("margins", "Margins", [Table(["stress", "vehicle", *labels], rows)]))
    fig = fig_success_lines([f"{lab} ({fmt(c['score']['value'], 3)})" for lab, c in zip(labels, cards)], conds,
                            [[c["by_condition"].get(k, {}).get("success_rate", np.nan) for k in conds] for c in cards])
    figures = {"by-condition": Figure("by-condition", "Success by condition, the mean over tasks and vehicles; the "
                                      "success score of each scorecard in the legend.", html=svg_text(fig))}
    title = f"Scorecards on {su['name']}{' (quick)' if su['quick'] else ''}"
    return Document(title, intro, chapters, page_title=f"fxtquad: scorecards on {su['name']}"), figures


def compare_markdown(cards: list, pairs: list = ()) -> str:
    """``compare.md`` (:func:`compare_document`)."""
    return render_markdown(compare_document(cards, list(pairs))[0])


__all__ = ["SCORECARD_SECTIONS", "scorecard_document", "scorecard_markdown", "write_reports", "compare_document",
           "compare_markdown", "check_comparable", "heat", "fmt", "pct", "margin_text", "score_text", "tracking_text"]
