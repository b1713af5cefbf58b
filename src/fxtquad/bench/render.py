"""Scorecards as Markdown and as an offline HTML page; several side by side (``bench compare``).

``scorecard.md`` is the scorecard's tables; ``scorecard.html`` is the same text in the page
shell every fxtquad report shares (:mod:`fxtquad.reporting.document`: markdown-it-py, jinja2),
with its figures inlined as SVG (no external asset, no script): the success heat map
(condition x vehicle, the mean over tasks), the margins as bars and the distribution of the
tracking RMS per condition. Numbers and tables go through :mod:`fxtquad.reporting.format`.
The summary score is always printed above the table it summarises.
"""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

from ..errors import InputError


def fmt(v, digits: int = 3) -> str:
    """A table cell in the reports' number format (``digits`` significant figures; inf as the
    reports show it; ``"inf"`` as stored in a scorecard, too)."""
    from ..reporting.format import num

    if isinstance(v, str):
        return {"inf": num(math.inf), "-inf": num(-math.inf)}.get(v, v)
    return num(v, f".{digits}g")


def _pct(rate) -> str:
    from ..reporting.format import num

    return num(rate, ".0f", 100.0) + ("" if rate is None or (isinstance(rate, float) and math.isnan(rate)) else " %")


def _table(head: list, rows: list) -> str:
    from ..reporting.format import Table

    return Table(head, [[str(c) for c in r] for r in rows]).markdown() + "\n"


def _rate_ci(c: dict) -> str:
    lo, hi = c["success_ci"]
    return f"{_pct(c['success_rate'])} [{_pct(lo)}, {_pct(hi)}]"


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


def _margin_text(m: dict) -> str:
    if m["status"] == "fails at lo":
        return f"fails at {fmt(m['range'][0])}"
    if m["status"] == "above range":
        return f">= {fmt(m['range'][1])}"
    return fmt(m["margin"])


def scorecard_markdown(card: dict) -> str:
    """``scorecard.md``: head, summary score, then every table behind it."""
    su, g = card["suite"], card["gains"]
    src = g["source"] + (f" ({g['file']}, sha256 {g['sha256'][:12]})" if g.get("file") else "")
    if g.get("objective"):
        prov = next(iter(g.get("provenance", {}).values()), {})
        src += (f" (the shipped `{g['objective']}` set of each vehicle, budget {prov.get('budget')} trials, "
                f"seed {prov.get('seed')}; docs/tuning.md)")
    lines = [f"# Scorecard: {card['controller']} on {su['name']}{' (quick)' if su['quick'] else ''}", "",
             f"Suite {su['name']} (version {su['version']}, hash `{su['hash'][:16]}`), split {su['split']}; "
             f"fxtquad {card['fxtquad_version']}; {card['flights']} flights; gains: {src}.", "",
             f"**Summary score: {fmt(card['score']['value'], 3)}** ({card['score']['definition']}); "
             "the tables below are what it summarises.", "",
             f"Success rule: {card['success_rule']}.", "",
             "## Success by condition and vehicle (mean over tasks)", ""]
    conds, vehs, rate = heat(card)
    lines.append(_table(["condition"] + vehs + ["all"],
                        [[c] + [_pct(rate[i, j]) for j in range(len(vehs))]
                         + [_pct(card["by_condition"][c]["success_rate"])] for i, c in enumerate(conds)]))
    lines += ["## Success by task", "",
              _table(["task"] + ["cells", "flights", "success"],
                     [[t, d["cells"], d["flights"], _pct(d["success_rate"])] for t, d in card["by_task"].items()])]
    lines += ["## Margins (stress tests)", "",
              "The largest value at which every sample succeeds, found by bisection on a grid of the "
              "stated resolution; the bracketing flights replay with `fxtquad bench replay`.", "",
              _table(["stress", "vehicle", "quantity", "margin", "unit", "bracket", "resolution", "rounds", "samples",
                      "passing flight", "failing flight"],
                     [[m["stress"], m["vehicle"], m["quantity"], _margin_text(m), m["unit"],
                       "[" + ", ".join("\u2014" if b is None else fmt(b) for b in m["bracket"]) + "]",
                       fmt(m["resolution"]), m["rounds"], m["samples"],
                       " ".join(f"`{i}`" for i in m["passing"]) or "\u2014",
                       " ".join(f"`{i}`" for i in m["failing"]) or "\u2014"] for m in card["margins"]])]
    w = card["interval_widths"]
    lines += ["## Cells", "",
              "Per task x vehicle x condition: success rate [Wilson 95 %], then median / p95 over the flights with "
              "a finite value. RMS and peak: position error [m]; recovery [s]; effort: sum of squared motor forces "
              "integrated [N^2 s]; saturation: share of steps with a motor command outside its limits. Interval "
              "widths by number of samples: " + "; ".join(f"n = {n}: median {fmt(d['median'], 2)}, max "
                                                       f"{fmt(d['max'], 2)}" for n, d in w.items()) + ".", ""]
    rows = []
    for c in card["cells"]:
        m = c["metrics"]
        rows.append([c["task"], c["vehicle"], c["condition"], c["n"], _rate_ci(c),
                     f"{fmt(m['position_rms']['median'])} / {fmt(m['position_rms']['p95'])}",
                     f"{fmt(m['max_position_error']['median'])} / {fmt(m['max_position_error']['p95'])}",
                     f"{fmt(m['recovery_time']['median'])}" + (" (required)" if c["recovery_required"] else ""),
                     fmt(m["control_effort"]["median"]), fmt(m["saturation_share"]["median"]),
                     " ".join(f"`{i}`" for i in c["failing"][:1]) or "\u2014"])
    lines.append(_table(["task", "vehicle", "condition", "n", "success [95 %]", "RMS med / p95", "peak med / p95",
                         "recovery med", "effort med", "saturation med", "a failing flight"], rows))
    return "\n".join(lines)


# --- figures -----------------------------------------------------------------------------------------
def _svg(fig) -> str:
    buf = io.StringIO()
    fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue()
    return text[text.index("<svg"):]


def figures(card: dict) -> list[dict]:
    """The page's figures: ``{"id", "svg", "caption"}`` each (success heat map, margins, RMS spread)."""
    from ..reporting import figures as F

    out = []
    conds, vehs, rate = heat(card)
    with F._style():
        fig = F._new_figure(1.6 + 1.3 * len(vehs), 0.9 + 0.32 * len(conds))
        ax = fig.add_subplot()
        im = ax.imshow(rate, vmin=0.0, vmax=1.0, cmap="RdYlGn", aspect="auto")
        ax.set_xticks(range(len(vehs)), vehs)
        ax.set_yticks(range(len(conds)), conds)
        ax.grid(False)
        for i in range(len(conds)):
            for j in range(len(vehs)):
                ax.text(j, i, _pct(rate[i, j]), ha="center", va="center", fontsize=8)
        fig.colorbar(im, ax=ax, label="success rate")
        ax.set_title(f"{card['controller']}: success by condition and vehicle")
        out.append({"id": "heat-map", "svg": _svg(fig), "caption": "Success rate by condition and vehicle, the mean "
                    "over the tasks (each cell of the table above weighs the same)."})
        ms = card["margins"]
        stresses = list(dict.fromkeys(m["stress"] for m in ms))
        if ms:
            fig = F._new_figure(2.4 * len(stresses) + 1.0, 2.6)
            axs = fig.subplots(1, len(stresses), squeeze=False)[0]
            colors = F.controller_colors(vehs)
            for ax, s in zip(axs, stresses):
                sel = [m for m in ms if m["stress"] == s]
                for k, m in enumerate(sel):
                    v = m["margin"] if m["margin"] is not None else 0.0
                    ax.bar(k, v, color=colors[vehs.index(m["vehicle"])] if m["vehicle"] in vehs else "grey")
                    ax.errorbar(k, v, yerr=[[0.0], [m["resolution"]]], color="black", capsize=3, lw=0.8)
                    if m["status"] != "bracketed":
                        ax.text(k, v, "fails at lo" if m["status"] == "fails at lo" else ">= hi", ha="center",
                                va="bottom", fontsize=7)
                ax.set_xticks(range(len(sel)), [m["vehicle"] for m in sel], rotation=30, ha="right", fontsize=7)
                ax.set_title(s)
                ax.set_ylabel(f"{sel[0]['quantity']} [{sel[0]['unit']}]", fontsize=7)
            out.append({"id": "margins", "svg": _svg(fig), "caption": "Margins per stress test and vehicle; the "
                        "whisker is one grid step (the resolution): the true limit lies below the bar's top plus it."})
        fig = F._new_figure(max(5.0, 0.55 * len(conds) + 1.5), 3.0)
        ax = fig.add_subplot()
        data = [[c["metrics"]["position_rms"]["median"] for c in card["cells"] if c["condition"] == cond
                 and c["metrics"]["position_rms"]["n"]] for cond in conds]
        keep = [(d, c) for d, c in zip(data, conds) if d]
        if keep:
            ax.boxplot([d for d, _ in keep], showfliers=True, flierprops={"markersize": 2})
            ax.set_xticks(range(1, len(keep) + 1), [c for _, c in keep], rotation=30, ha="right", fontsize=7)
            ax.set_yscale("log")
        ax.set_ylabel("position RMS, cell median [m]")
        ax.set_title("Tracking RMS by condition (over tasks and vehicles)")
        out.append({"id": "rms", "svg": _svg(fig), "caption": "Distribution over tasks and vehicles of each cell's "
                    "median position RMS, per condition (log scale)."})
    return out


def html_page(title: str, markdown: str, figs: list) -> str:
    """An offline HTML page in the reports' shared shell: ``markdown`` (its first ``#`` line is the
    title) then a chapter of the figures, inlined as SVG."""
    from ..reporting.document import Chapter, Document, Figure, Markdown, render_html

    body = markdown.split("\n", 1)[1] if markdown.startswith("# ") else markdown
    figures = {f["id"]: Figure(f["id"], f["caption"], html=f["svg"]) for f in figs}
    doc = Document(title, [Markdown(body)], [Chapter("figures", "Figures", [], list(figures))] if figs else [],
                   page_title=title)
    return render_html(doc, figures)


def write_reports(out_dir, card: dict) -> tuple[Path, Path]:
    """Write ``scorecard.md`` and ``scorecard.html`` into a bench directory."""
    from .run import _write

    out = Path(out_dir)
    md = scorecard_markdown(card)
    _write(out / "scorecard.md", md + "\n")
    html = html_page(f"fxtquad scorecard: {card['controller']} on {card['suite']['name']}", md, figures(card))
    _write(out / "scorecard.html", html)
    return out / "scorecard.md", out / "scorecard.html"


# --- several scorecards --------------------------------------------------------------------------------
def check_comparable(cards: list, names: list) -> None:
    """Refuse scorecards of different suites (name, version or hash) or quick with full, in one line."""
    ref = cards[0]["suite"]
    for card, name in zip(cards[1:], names[1:]):
        s = card["suite"]
        for key in ("name", "version", "hash", "quick"):
            if s[key] != ref[key]:
                raise InputError(f"bench compare: {name} is a scorecard of suite {s['name']} v{s['version']} "
                                 f"(hash {str(s['hash'])[:12]}{', quick' if s['quick'] else ''}), {names[0]} of "
                                 f"{ref['name']} v{ref['version']} (hash {str(ref['hash'])[:12]}"
                                 f"{', quick' if ref['quick'] else ''}): only scorecards of one suite compare")


def _label(card: dict) -> str:
    return card["controller"] + ("" if card["gains"]["source"] == "default" else f" ({card['gains']['source']})")


def compare_markdown(cards: list) -> str:
    """Side by side: summary scores, success per condition, margins (one column per scorecard)."""
    labels = [_label(c) for c in cards]
    su = cards[0]["suite"]
    lines = [f"# Scorecards on {su['name']}{' (quick)' if su['quick'] else ''}", "",
             f"Suite hash `{su['hash'][:16]}`. Summary score: {cards[0]['score']['definition']}; the tables below "
             "are what it summarises.", "",
             _table(["", *labels], [["summary score", *[fmt(c["score"]["value"], 3) for c in cards]],
                                    ["flights", *[c["flights"] for c in cards]]]),
             "## Success by condition (mean over tasks and vehicles)", ""]
    conds = cards[0]["conditions"]
    lines.append(_table(["condition", *labels],
                        [[k, *[_pct(c["by_condition"].get(k, {}).get("success_rate")) for c in cards]] for k in conds]))
    lines += ["## Success by vehicle", "",
              _table(["vehicle", *labels], [[v, *[_pct(c["by_vehicle"].get(v, {}).get("success_rate")) for c in cards]]
                                            for v in cards[0]["vehicles"]])]
    lines += ["## Success by task", "",
              _table(["task", *labels], [[t, *[_pct(c["by_task"].get(t, {}).get("success_rate")) for c in cards]]
                                         for t in cards[0]["tasks"]])]
    keys = [(m["stress"], m["vehicle"]) for m in cards[0]["margins"]]
    rows = []
    for s, v in keys:
        row = [s, v]
        for c in cards:
            m = next((m for m in c["margins"] if (m["stress"], m["vehicle"]) == (s, v)), None)
            row.append("\u2014" if m is None else f"{_margin_text(m)} {m['unit'] if m['unit'] != '1' else ''}".strip())
        rows.append(row)
    lines += ["## Margins", "", _table(["stress", "vehicle", *labels], rows)]
    return "\n".join(lines)


def compare_figures(cards: list) -> list[dict]:
    """Summary scores as bars and success per condition, one line per scorecard."""
    from ..reporting import figures as F

    labels = [_label(c) for c in cards]
    colors = F.controller_colors(labels)
    conds = cards[0]["conditions"]
    with F._style():
        fig = F._new_figure(max(6.0, 0.6 * len(conds) + 2.5), 3.2)
        ax = fig.add_subplot()
        for lab, col, c in zip(labels, colors, cards):
            ax.plot(range(len(conds)), [c["by_condition"].get(k, {}).get("success_rate", np.nan) for k in conds],
                    marker="o", color=col, label=f"{lab} ({fmt(c['score']['value'], 3)})")
        ax.set_xticks(range(len(conds)), conds, rotation=30, ha="right", fontsize=7)
        ax.set_ylim(-0.03, 1.03)
        ax.set_ylabel("success rate")
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), title="controller (score)")
        return [{"id": "by-condition", "svg": _svg(fig), "caption": "Success by condition, the mean over tasks and "
                 "vehicles; the summary score of each scorecard in the legend."}]


__all__ = ["scorecard_markdown", "write_reports", "html_page", "figures", "compare_markdown", "compare_figures",
           "check_comparable", "heat"]
