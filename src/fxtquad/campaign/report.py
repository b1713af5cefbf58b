"""The campaign report: ``summary.json`` and a self-contained ``report.html``, read from the store.

Per controller x grid point: the success rate (a flight succeeds when ``failed`` is false:
it completed and its position error stayed within ``FAIL_DISTANCE``) with its Wilson 95 %
interval (``scipy.stats.binomtest(...).proportion_ci(method="wilson")``), and for each
metric the mean, median, p95 and CVaR(0.9) with percentile-bootstrap 95 % intervals
(``scipy.stats.bootstrap``, 999 resamples, seeded by the campaign seed so the report
repeats). CVaR(0.9) is the mean of the worst ``ceil(0.1 n)`` values (the upper tail: every
metric is a cost). Statistics are over the flights whose metric is finite (``n`` says how
many). Figures: box plots per metric, failure rate against each grid axis; the worst flights
are listed with the command that replays them. The report never re-flies.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ..jsonsafe import json_safe
from ..outputs import staged_file, staged_output
from ..reporting.document import Chapter, Document, Heading, Markdown
from ..reporting.format import Table, interval, num
from .runner import load_stored_campaign, stored_rows

CONFIDENCE = 0.95
N_RESAMPLES = 999
CVAR_LEVEL = 0.9
#: Flights listed as the worst in the report.
N_WORST = 10
STATS = ("mean", "median", "p95", "cvar90")


def _tail_mean(s: np.ndarray, axis=-1) -> np.ndarray:
    n = s.shape[axis]
    t = max(1, math.ceil((1.0 - CVAR_LEVEL) * n))
    return np.mean(np.sort(s, axis=axis)[..., n - t:], axis=axis)


def _stats(x: np.ndarray, axis=-1) -> np.ndarray:
    """(4, ...) mean, median, p95 and CVaR(0.9) along ``axis``."""
    return np.stack([np.mean(x, axis=axis), np.median(x, axis=axis), np.quantile(x, 0.95, axis=axis),
                     _tail_mean(x, axis=axis)])


def describe(values, rng: np.random.Generator) -> dict:
    """Mean, median, p95, CVaR(0.9) of the finite ``values`` with bootstrap 95 % intervals.

    Returns ``{"n": finite count, stat: value, stat + "_ci": [low, high]}``; NaN without
    finite values, a zero-width interval when every value is equal or there is one.
    """
    from scipy.stats import bootstrap

    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    out: dict = {"n": int(x.size)}
    if x.size == 0:
        for s in STATS:
            out[s], out[s + "_ci"] = math.nan, [math.nan, math.nan]
        return out
    point = _stats(x)
    if x.size < 2 or np.all(x == x[0]):
        lo = hi = point
    else:
        ci = bootstrap((x,), _stats, n_resamples=N_RESAMPLES, confidence_level=CONFIDENCE, method="percentile",
                       vectorized=True, axis=-1, rng=rng).confidence_interval
        lo, hi = ci.low, ci.high
    for i, s in enumerate(STATS):
        out[s], out[s + "_ci"] = float(point[i]), [float(lo[i]), float(hi[i])]
    return out


def wilson(successes: int, n: int) -> list:
    """Wilson 95 % interval of a proportion ``successes / n`` (NaN when n = 0)."""
    from scipy.stats import binomtest

    if n == 0:
        return [math.nan, math.nan]
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=CONFIDENCE, method="wilson")
    return [float(ci.low), float(ci.high)]


def summarize(out_dir) -> dict:
    """The ``summary.json`` dict of a campaign directory (see the module docstring)."""
    camp, st = load_stored_campaign(out_dir)
    try:
        rows = stored_rows(camp, st)
        meta = st.meta()
    finally:
        st.close()
    rng = np.random.default_rng(camp.seed)
    metrics = list(camp.metrics) + [m for m in ("position_rms", "max_position_error") if m not in camp.metrics]
    cells = []
    by_cell: dict = {}
    for r in rows:
        by_cell.setdefault((r["controller"], r["point"]), []).append(r)
    for c in camp.controllers:
        for p in range(camp.n_points):
            rs = by_cell.get((c, p), [])
            fails = sum(1 for r in rs if r["failed"] != 0.0)
            n = len(rs)
            cells.append({
                "controller": c, "point": p, "grid": camp.grid_labels(p), "n": n, "failed": fails,
                "success_rate": (n - fails) / n if n else math.nan, "success_ci": wilson(n - fails, n),
                "statuses": {s: sum(1 for r in rs if r["status"] == s) for s in sorted({r["status"] for r in rs})},
                "metrics": {m: describe([r[m] for r in rs], rng) for m in metrics},
            })
    by_axis = {}
    for j, (path, vals) in enumerate(camp.axes):
        table = {}
        for c in camp.controllers:
            table[c] = {}
            for i, (label, _) in enumerate(vals):
                rs = [r for r in rows if r["controller"] == c and camp.point_index(r["point"])[j] == i]
                fails = sum(1 for r in rs if r["failed"] != 0.0)
                table[c][label] = {"n": len(rs), "failed": fails,
                                   "failure_rate": fails / len(rs) if rs else math.nan,
                                   "failure_ci": wilson(fails, len(rs))}
        by_axis[path] = table
    per_controller = {}
    for c in camp.controllers:
        rs = [r for r in rows if r["controller"] == c]
        ok = [r for r in rs if r["failed"] == 0.0]
        per_controller[c] = {
            "n": len(rs), "failed": len(rs) - len(ok), "success_rate": len(ok) / len(rs) if rs else math.nan,
            "success_ci": wilson(len(ok), len(rs)),
            "median_ok": {m: _median_finite([r[m] for r in ok]) for m in metrics}}
    key = camp.metrics[0] if camp.metrics[0] != "failed" else "max_position_error"

    def badness(r):
        v = r[key]
        return (r["failed"] != 0.0, math.inf if not math.isfinite(v) else v)

    worst = sorted(rows, key=badness, reverse=True)[:N_WORST]
    return {
        "campaign": camp.name, "hash": camp.hash, "size": camp.size, "stored": len(rows),
        "fxtquad_version": meta.get("fxtquad_version"), "seed": camp.seed, "samples": camp.samples,
        "controllers": list(camp.controllers), "axes": {p: [lab for lab, _ in v] for p, v in camp.axes},
        "metrics": metrics, "confidence": CONFIDENCE, "cvar_level": CVAR_LEVEL, "n_resamples": N_RESAMPLES,
        "wall_time": float(sum(r["wall_time"] for r in rows)),
        "cells": cells, "by_axis": by_axis, "per_controller": per_controller,
        "worst_by": key,
        "worst": [{"sample": r["sample"], "controller": r["controller"], "grid": json.loads(r["grid"]),
                   "params": json.loads(r["params"]), "status": r["status"], "failed": bool(r["failed"]),
                   key: r[key], "message": r["message"],
                   "replay": f"fxtquad campaign replay {out_dir} --sample {r['sample']} --out replay-{r['sample']}"}
                  for r in worst],
    }


def _median_finite(values) -> float:
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    return float(np.median(x)) if x.size else math.nan


def _point_label(grid: dict) -> str:
    return ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in grid.items()) or "(no grid)"


def write_figures(summary: dict, rows_by_cell: dict, fig_dir: Path) -> dict:
    """Box plots per metric and failure rate per grid axis; ``{stem: png}``."""
    from ..reporting import figures as F

    figs = {}
    ctrls = summary["controllers"]
    colors = F.controller_colors(ctrls)
    points = sorted({c["point"] for c in summary["cells"]})
    labels = {c["point"]: _point_label(c["grid"]) for c in summary["cells"]}
    for m in summary["metrics"]:
        with F._style():
            fig = F._new_figure(max(6.0, 0.22 * len(points) * len(ctrls) + 2.0), 3.6)
            ax = fig.add_subplot()
            width = 0.8 / len(ctrls)
            for i, c in enumerate(ctrls):
                data = [np.asarray([v for v in rows_by_cell.get((c, p), {}).get(m, []) if math.isfinite(v)])
                        for p in points]
                pos = [p + (i - (len(ctrls) - 1) / 2) * width for p in points]
                keep = [(d, x) for d, x in zip(data, pos) if d.size]
                if keep:
                    bp = ax.boxplot([d for d, _ in keep], positions=[x for _, x in keep], widths=width * 0.9,
                                    patch_artist=True, showfliers=True, flierprops={"markersize": 2})
                    for box in bp["boxes"]:
                        box.set_facecolor(colors[i])
                        box.set_alpha(0.6)
                ax.plot([], [], color=colors[i], lw=6, alpha=0.6, label=c)
            ax.set_xticks(points, [labels[p] for p in points], rotation=30, ha="right", fontsize=7)
            ax.set_ylabel(m)
            ax.set_title(f"{m} per grid point and controller (finite values)")
            ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
            figs[f"campaign_box_{m}"] = F.save(fig, fig_dir, f"campaign_box_{m}")
    axes = summary["by_axis"]
    if axes:
        with F._style():
            fig = F._new_figure(3.2 * len(axes) + 1.5, 3.0)
            subs = fig.subplots(1, len(axes), squeeze=False)[0]
            for ax, (path, table) in zip(subs, axes.items()):
                labs = summary["axes"][path]
                xs = np.arange(len(labs))
                for i, c in enumerate(ctrls):
                    rate = np.array([table[c][lab]["failure_rate"] for lab in labs])
                    ci = np.array([table[c][lab]["failure_ci"] for lab in labs])
                    ax.errorbar(xs + (i - (len(ctrls) - 1) / 2) * 0.05, rate, yerr=[rate - ci[:, 0], ci[:, 1] - rate],
                                color=colors[i], marker="o", ms=3, capsize=2, label=c)
                ax.set_xticks(xs, labs)
                ax.set_xlabel(path)
                ax.set_ylim(-0.03, 1.03)
                ax.set_ylabel("failure rate (Wilson 95 %)")
            subs[-1].legend(loc="upper left", bbox_to_anchor=(1.01, 1.0))
            figs["campaign_failure_by_axis"] = F.save(fig, fig_dir, "campaign_failure_by_axis")
    return figs


def _ci(d: dict, s: str) -> str:
    lo, hi = d[s + "_ci"]
    return interval(d[s], lo, hi)


def _rate(rate, ci=None) -> str:
    """A rate as a percentage, with its interval: ``"96.7 % [83.3, 99.4]"``."""
    text = f"{num(rate, '.3g', 100)} %"
    return text if ci is None else f"{text} [{num(ci[0], '.3g', 100)}, {num(ci[1], '.3g', 100)}]"


def headline_table(summary: dict) -> Table:
    """The headline table: success rate and the first metric, per controller and grid point."""
    m = summary["metrics"][0] if summary["metrics"][0] != "failed" else summary["metrics"][1]
    rows = []
    for c in summary["cells"]:
        d = c["metrics"][m]
        rows.append([c["controller"], _point_label(c["grid"]), str(c["n"]), _rate(c["success_rate"], c["success_ci"]),
                     _ci(d, "median"), num(d["p95"], ".3g"), num(d["cvar90"], ".3g")])
    return Table(["controller", "grid point", "n", "success [Wilson 95 %]", f"{m} median [95 %]", f"{m} p95",
                  f"{m} CVaR(0.9)"], rows)


def headline_markdown(summary: dict) -> str:
    """A Markdown table: per controller, the success rate overall [Wilson 95 %] and for each value of each
    grid axis, and the median of the first metric over the flights that did not fail."""
    cols = [(path, lab) for path, labs in summary["axes"].items() for lab in labs]
    m = next(x for x in summary["metrics"] if x != "failed")
    head = (["controller", "success, all [95 %]"] + [f"{p.rsplit('.', 1)[-1]}={lab}" for p, lab in cols]
            + [f"median {m} (not failed)"])
    rows = []
    for c in summary["controllers"]:
        pc = summary["per_controller"][c]
        row = [c, _rate(pc["success_rate"], pc["success_ci"])]
        row += [_rate(1 - summary["by_axis"][path][c][lab]["failure_rate"]) for path, lab in cols]
        rows.append(row + [num(pc["median_ok"][m], ".3g")])
    return Table(head, rows).markdown() + "\n"


def document(summary: dict, figures: dict) -> Document:
    """The campaign report as a :class:`~fxtquad.reporting.document.Document` (``figures``: stem -> Figure)."""
    chapters = [Chapter("headline", "Success rate and headline metric per controller and grid point",
                        [headline_table(summary)])]
    for m in summary["metrics"]:
        rows = [[c["controller"], _point_label(c["grid"]), str(c["metrics"][m]["n"])]
                + [_ci(c["metrics"][m], s) for s in STATS] for c in summary["cells"]]
        chapters.append(Chapter(f"metric-{m}", m, [Table(["controller", "grid point", "n finite"]
                                                          + [f"{s} [95 %]" for s in STATS], rows)],
                                [f"campaign_box_{m}"]))
    if summary["by_axis"]:
        blocks = []
        for path, table in summary["by_axis"].items():
            labs = summary["axes"][path]
            rows = [[c] + [_rate(table[c][lab]["failure_rate"], table[c][lab]["failure_ci"]) for lab in labs]
                    for c in summary["controllers"]]
            blocks += [Heading(path), Table(["controller"] + labs, rows)]
        chapters.append(Chapter("failure-by-axis", "Failure rate against each grid axis (Wilson 95 %)", blocks,
                                ["campaign_failure_by_axis"]))
    wk = summary["worst_by"]
    rows = [[str(w["sample"]), w["controller"], _point_label(w["grid"]), w["status"], num(w[wk]), f"`{w['replay']}`"]
            for w in summary["worst"]]
    chapters.append(Chapter("worst", f"Worst flights (failed first, then by {wk})",
                            [Table(["K", "controller", "grid point", "status", wk, "replay"], rows)]))
    intro = Markdown(
        f"{summary['stored']} of {summary['size']} flights stored; {summary['samples']} samples per controller and "
        f"grid point, seed {summary['seed']}; controllers: {', '.join(summary['controllers'])}; fxtquad "
        f"{summary['fxtquad_version']}; campaign hash {summary['hash'][:12]}. Intervals: 95 % (Wilson for rates, "
        f"percentile bootstrap with {N_RESAMPLES} resamples for statistics); CVaR(0.9) = mean of the worst 10 %. "
        f"Units: SI, angles in rad. Flight time: {num(summary['wall_time'], '.3g')} s of worker time.", css="small")
    return Document(f"Campaign {summary['campaign']}", [intro], chapters,
                    page_title=f"fxtquad campaign {summary['campaign']}")


def write_report(out_dir) -> Path:
    """Write ``summary.json``, ``headline.md``, ``figures/campaign_*.png|svg`` and ``report.html`` into ``out_dir``."""
    from ..reporting.document import Figure, render_html

    out = Path(out_dir)
    summary = summarize(out)
    # every file whole or absent (fxtquad.outputs); figures/ is one output with its manifest
    with staged_file(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(json_safe(summary), indent=1, allow_nan=False) + "\n")
    with staged_file(out / "headline.md") as tmp:
        tmp.write_text(headline_markdown(summary))
    camp, st = load_stored_campaign(out)
    try:
        rows = stored_rows(camp, st)
    finally:
        st.close()
    by_cell: dict = {}
    for r in rows:
        cell = by_cell.setdefault((r["controller"], r["point"]), {})
        for m in summary["metrics"]:
            cell.setdefault(m, []).append(r[m])
    pngs = {}
    if rows:
        fig_dir = out / "figures"
        ours = not fig_dir.is_dir() or all(p.name.startswith("campaign_") for p in fig_dir.iterdir())
        with staged_output(fig_dir, command=f"fxtquad campaign report {out}", force=ours,
                           field="figures") as tmp:
            pngs = write_figures(summary, by_cell, tmp)
        pngs = {k: fig_dir / Path(p).relative_to(tmp) for k, p in pngs.items()}
    captions = {f"campaign_box_{m}": f"{m} per grid point and controller (box plots of the finite values)"
                for m in summary["metrics"]}
    captions["campaign_failure_by_axis"] = "Failure rate against each grid axis, with Wilson 95 % intervals"
    figs = {stem: Figure(stem, captions.get(stem, stem), png=png) for stem, png in pngs.items()}
    path = out / "report.html"
    with staged_file(path) as tmp:
        tmp.write_text(render_html(document(summary, figs), figs, out), encoding="utf-8")
    return path
