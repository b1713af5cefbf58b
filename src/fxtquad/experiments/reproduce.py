"""``fxtquad reproduce``: every section of :data:`~.registry.SECTIONS`, every controller, one report.

:func:`run_all` runs the sections (each after those it needs) and returns the results
(the ``results.json`` data) with the flights; :func:`document` turns results into the
report's chapters, in the order of the list; :func:`reproduce` also draws every section's
figures and writes ``report.md``, ``report.html`` (one renderer, the same chapters) and
``results.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from .. import __version__
from ..jsonsafe import json_safe
from ..reporting.document import Chapter, Document, Figure, Markdown
from ..reporting.format import num
from .base import Inputs, run_order
from .progress import SilentProgress
from .registry import SECTIONS

TITLE = ("fxtquad: reproduction of 'Fixed time controller for police quadcopter aircraft based on integral "
         "backstepping method'")


@dataclass
class Reproduction:
    """Everything the reproduction computed: the results dict and, per section key, its flights."""

    results: dict
    flights: dict = field(default_factory=dict)

    def inputs(self, section, sections=SECTIONS) -> Inputs:
        """What ``section`` may read of this reproduction (its own and its needs' results and flights)."""
        return Inputs(section, {s.key: s.stored(self.results) for s in sections}, self.flights)


def _place(results: dict, section, value) -> None:
    node = results
    for part in section.path[:-1]:
        node = node[part]  # the enclosing section comes earlier in the list
    node[section.path[-1]] = value


def run_all(progress=None, sections=SECTIONS) -> Reproduction:
    """Run every section; returns the results dict and the flights.

    Parameters
    ----------
    progress : progress reporter, optional
        :mod:`.progress` (default: silent).
    sections : sequence of Section
        The sections to run (default: all, :data:`~.registry.SECTIONS`); results.json holds
        them in this order.
    """
    from .._jit import end_async, warm_async

    progress = progress or SilentProgress()
    t0 = time.perf_counter()
    # every kernel missing from the disk cache compiles on the other cores while the sections run,
    # those of the first flights first; a section waits only for a kernel it needs and is not ready
    bg = warm_async(first=first_kernels())
    seconds = {"compile": time.perf_counter() - t0}
    done, flights, extra = {}, {}, {}
    try:
        for s in run_order(sections):
            t1 = time.perf_counter()
            out = s.run(Inputs(s, done, flights, progress))
            seconds[s.key] = time.perf_counter() - t1
            done[s.key], flights[s.key] = out.result, out.flights
            extra.update(out.extra)
    except BaseException:
        end_async(bg, wait=False)
        raise
    t1 = time.perf_counter()
    end_async(bg)  # the kernels no section needed, for the next run (nothing left, usually)
    seconds["compile"] += time.perf_counter() - t1
    res = {"fxtquad_version": __version__, "generated": datetime.now(timezone.utc).isoformat(timespec="seconds"),
           **extra}
    for s in sections:
        _place(res, s, done[s.key])
    res["simulation_seconds"] = time.perf_counter() - t0
    res["section_seconds"] = seconds  # wall time of the kernels' warm-up and of each section's run
    return Reproduction(res, flights)


def first_kernels() -> list:
    """The kernels the reproduction needs first, in order: the engine's loop, the ideal spiral flight's
    blocks, then each controller in Table 2's order."""
    from ..actuators.motors import ideal_kernel
    from ..blocks import null_measure, null_project
    from ..control import make_controller
    from ..plant.quadrotor import eq6_output, quadrotor_rhs
    from ..reference.trajectories import spiral_kernel
    from ..simulation.engine import run_loop
    from .paper import CONTROLLERS, available

    laws = [getattr(make_controller(n), "kernel", None) for n in available(CONTROLLERS)]
    return [run_loop, quadrotor_rhs, eq6_output, null_project, null_measure, ideal_kernel, spiral_kernel,
            *(k for k in laws if k is not None)]


def document(results: dict, figure_stems: dict | None = None, sections=SECTIONS) -> Document:
    """The report of ``results`` (a results.json dict): one chapter per section, in list order.

    ``figure_stems`` maps a section key to the stems of its figures (from :func:`draw_figures`).
    A section missing from ``results`` is a chapter with a note.
    """
    figure_stems = figure_stems or {}
    chapters = []
    for s in sections:
        res = s.stored(results)
        blocks = (s.content(res, results) if res is not None
                  else [Markdown(f"*{s.title}: not in the results; section skipped.*", css="note")])
        chapters.append(Chapter(s.anchor, s.title, blocks, list(figure_stems.get(s.key, []))))
    seconds = results.get("simulation_seconds")
    intro = Markdown(
        f"fxtquad {results.get('fxtquad_version', '?')}, generated {results.get('generated', '?')}"
        + (f"; simulations took {num(seconds, '.1f')} s" if isinstance(seconds, (int, float)) else "")
        + ". Vehicle: Table 1 as printed (preset `paper`). Deviations from the printed equations: "
          "docs/paper-errata.md. Controllers: docs/controllers.md"
        + (f" (flown: {', '.join(results['controllers'])})" if results.get("controllers") else "")
        + ". Units: SI; angles in degrees.")
    return Document(TITLE, [intro], chapters, page_title="fxtquad report")


def draw_figures(rep: Reproduction, out_dir, sections=SECTIONS) -> tuple[dict, dict]:
    """Draw every section's figures into ``out_dir/figures`` (on every core).

    Returns
    -------
    figures : dict of str to Figure
        Stem -> the drawn figure (PNG path, or the HTML of an interactive view).
    stems : dict of str to list of str
        Section key -> the stems of its figures, in order.
    """
    from ..reporting.figures import save_all

    jobs, stems = [], {}
    for s in sections:
        if s.stored(rep.results) is None:
            continue
        mine = s.figures(rep.inputs(s, sections))
        stems[s.key] = [j.stem for j in mine]
        jobs += mine
    seen = [j.stem for j in jobs]
    dup = sorted({x for x in seen if seen.count(x) > 1})
    if dup:
        raise ValueError(f"figure stems drawn by more than one job: {dup}")
    static = [j for j in jobs if not j.interactive]
    paths = save_all([(j.stem, j.draw, j.args) for j in static], Path(out_dir) / "figures")
    figures = {j.stem: (Figure(j.stem, j.caption, png=paths[j.stem]) if not j.interactive
                        else Figure(j.stem, j.caption, html=j.draw(*j.args))) for j in jobs}
    return figures, stems


def reproduce(out_dir: str | Path, progress=None, figures: bool = True, *, force: bool = False,
              command: str = "fxtquad.experiments.reproduce") -> Path:
    """Run everything and write report.md, results.json (and figures, report.html) into ``out_dir``.

    ``out_dir`` is written whole or not at all, with a ``manifest.json``
    (:func:`fxtquad.outputs.staged_output`): a previous complete output is replaced whole,
    other non-empty directories are refused unless ``force``.

    Returns
    -------
    Path
        The report.md path.
    """
    from ..outputs import check_target, staged_output

    out = Path(out_dir)
    check_target(out, force=force)  # before minutes of work, not after
    rep = run_all(progress)
    with staged_output(out, command=command, force=force) as tmp:
        write_reports(rep, tmp, figures=figures)
    return out / "report.md"


def write_reports(rep: Reproduction, out_dir, figures: bool = True, sections=SECTIONS) -> tuple[dict, dict]:
    """Write ``results.json``, ``report.md`` and (with ``figures``) ``figures/`` and ``report.html`` into ``out_dir``.

    Both reports are rendered from the same chapters (:func:`document`). ``figure_seconds``
    (drawing and report.html) is added to the results.

    Returns
    -------
    paths : dict of str to Path
        ``json``, ``markdown`` and (with ``figures``) ``html``.
    figures : dict of str to Figure
        What :func:`draw_figures` drew (empty without ``figures``).
    """
    from ..reporting.document import render_html, render_markdown

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    figs, stems, written = {}, {}, {}
    if figures:
        t0 = time.perf_counter()
        figs, stems = draw_figures(rep, out, sections)
        written["html"] = out / "report.html"
        written["html"].write_text(render_html(document(rep.results, stems, sections), figs, out), encoding="utf-8")
        rep.results["figure_seconds"] = time.perf_counter() - t0
    written["json"] = out / "results.json"
    written["json"].write_text(json.dumps(json_safe(rep.results), indent=1, allow_nan=False) + "\n")
    written["markdown"] = out / "report.md"
    written["markdown"].write_text(render_markdown(document(rep.results, stems, sections), figs, out),
                                   encoding="utf-8")
    return written, figs


def load_results(path: str | Path) -> dict:
    """A results.json read back as :func:`run_all` returned it: ``"inf"``/``"-inf"`` as floats again
    (NaN stays null, which the report shows as NaN: ``n/a``)."""
    from ..jsonsafe import revive

    return revive(json.loads(Path(path).read_text()))
