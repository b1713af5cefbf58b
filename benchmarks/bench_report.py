"""Rendering the reproduction's report: chapters, report.md and report.html, from a reproduction's output.

Run: ``python benchmarks/bench_report.py OUT`` where ``OUT`` is a directory written by
``fxtquad reproduce`` (its results.json and figures/). Nothing is flown or drawn again: it
times :func:`fxtquad.experiments.reproduce.document` and the two renderings (figures
embedded as the report embeds them, without the interactive view), and prints medians of
``--repeat`` runs. Drawing the figures (``reporting.figures.save_all``) is the rest of the
report's time (``figure_seconds`` in results.json).
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from fxtquad.experiments.registry import SECTIONS
from fxtquad.experiments.reproduce import document, load_results
from fxtquad.reporting.document import Figure, render_html, render_markdown


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="a directory written by `fxtquad reproduce`")
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    results = load_results(args.out / "results.json")
    pngs = {p.stem: p for p in sorted((args.out / "figures").glob("*.png"))}
    figs = {stem: Figure(stem, stem, png=p) for stem, p in pngs.items()}
    stems = {SECTIONS[0].key: list(figs)}  # which chapter shows them does not change the work
    times = {"document": [], "report.md": [], "report.html": []}
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        doc = document(results, stems)
        t1 = time.perf_counter()
        render_markdown(doc, figs, args.out)
        t2 = time.perf_counter()
        page = render_html(doc, figs, args.out)
        t3 = time.perf_counter()
        for key, dt in zip(times, (t1 - t0, t2 - t1, t3 - t2)):
            times[key].append(dt)
    print(f"{len(figs)} figures, report.html {len(page) / 1e6:.1f} MB without the interactive view")
    for key, ts in times.items():
        print(f"{key:<12} median {1e3 * statistics.median(ts):8.1f} ms over {args.repeat}")
    print(f"for scale: figure_seconds (drawing + report.html) {results.get('figure_seconds', float('nan')):.1f} s, "
          f"simulation_seconds {results.get('simulation_seconds', float('nan')):.1f} s")


if __name__ == "__main__":
    main()
