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
from .base import Inputs, Outcome, run_order
from .progress import SilentProgress
from .registry import SECTIONS

TITLE = ("fxtquad: reproduction of 'Fixed time controller for police quadcopter aircraft based on integral "
         "backstepping method'")


@dataclass
class Reproduction:
    """Everything the reproduction computed: the results dict and, per section key, its flights
    (and its figures, when :func:`run_all` drew them)."""

    results: dict
    flights: dict = field(default_factory=dict)
    #: section key -> (its figures' stems, stem -> Figure) drawn by :func:`run_all` already
    drawn: dict = field(default_factory=dict)

    def inputs(self, section, sections=SECTIONS) -> Inputs:
        """What ``section`` may read of this reproduction (its own and its needs' results and flights)."""
        return Inputs(section, {s.key: s.stored(self.results) for s in sections}, self.flights)


def _place(results: dict, section, value) -> None:
    node = results
    for part in section.path[:-1]:
        node = node[part]  # the enclosing section comes earlier in the list
    node[section.path[-1]] = value


def run_all(progress=None, sections=SECTIONS, workers: int | None = None, figures_dir=None,
            keep_flights: bool = True) -> Reproduction:
    """Run every section; returns the results dict and the flights.

    The sections run on every core, each in its own process and after the sections it needs
    (:func:`.concurrent.run_sections`), and compile the kernels they need as they need them;
    the results are placed in list order, the same whatever order they finish in.

    Parameters
    ----------
    progress : progress reporter, optional
        :mod:`.progress` (default: silent).
    sections : sequence of Section
        The sections to run (default: all, :data:`~.registry.SECTIONS`); results.json holds
        them in this order.
    workers : int, optional
        Processes at once (default: the cores; 1 runs the sections here, one after the other).
    figures_dir : str or Path, optional
        Where each section draws its figures as soon as it has run, in its own process (beside
        the sections still running); :func:`write_reports` then uses them (``drawn``).
    keep_flights : bool
        Return the flights (False: ``flights`` is None for every section whose flights no
        section in another process reads; they are not sent back, which saves gigabytes).
    """
    from .concurrent import cpu_seconds, run_sections

    progress = progress or SilentProgress()
    t0, c0 = time.perf_counter(), cpu_seconds()
    done, flights, extra = {}, {}, {}
    seconds, cpu, drawn = {}, {}, {}
    # flights read by a section that may not run in their process (it needs more than them)
    far = {k for s in sections for k in s.flights_of if set(s.needs) - {k}}

    def run(s, prog):
        out = s.run(Inputs(s, done, flights, prog))
        done[s.key], flights[s.key] = out.result, out.flights  # for what runs next in this process
        figs = None
        if figures_dir is not None:
            t1, c1 = time.perf_counter(), cpu_seconds()
            mine = _draw_section(s, Inputs(s, done, flights), figures_dir)
            figs = (mine, time.perf_counter() - t1, cpu_seconds() - c1)
        if not keep_flights and s.key not in far:
            out = Outcome(out.result, None, out.extra)
        return out, figs

    order = run_order(sections)
    if workers != 1:
        from .._jit import ready_compiler

        ready_compiler()  # once here, not in every section's process and every worker they fork
    for s, (out, figs), wall, spent in run_sections(order, run, progress, workers):
        done.setdefault(s.key, out.result)  # (run here, one after the other: stored by run already)
        flights.setdefault(s.key, out.flights)
        extra[s.key], seconds[s.key], cpu[s.key] = out.extra, wall, spent
        if figs is not None:
            drawn[s.key], fig_wall, fig_cpu = figs
            seconds[s.key] -= fig_wall
            cpu[s.key] -= fig_cpu
            seconds["figures"] = seconds.get("figures", 0.0) + fig_wall
            cpu["figures"] = cpu.get("figures", 0.0) + fig_cpu
    res = {"fxtquad_version": __version__, "generated": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    for s in order:  # in the order they ran one after the other before
        res.update(extra[s.key])
    for s in sections:
        _place(res, s, done[s.key])
    res["simulation_seconds"] = time.perf_counter() - t0
    # wall time of each section's run (sections run side by side: these add up to more than the whole);
    # "compile": the warm-up before the sections, none now (each compiles what it needs when it needs it)
    res["section_seconds"] = {"compile": 0.0, **{s.key: seconds[s.key] for s in order}}
    # CPU time of each section (its process and its children, first compilations included) and of all
    res["section_cpu_seconds"] = {s.key: cpu[s.key] for s in order}
    if drawn:  # the figures drawn by the sections' processes, after each run (not in the above)
        res["section_seconds"]["figures"] = seconds["figures"]
        res["section_cpu_seconds"]["figures"] = cpu["figures"]
    res["simulation_cpu_seconds"] = cpu_seconds() - c0
    return Reproduction(res, flights, drawn)


def _draw_section(s, inputs: Inputs, figures_dir) -> tuple[list, dict]:
    """Draw the figures of section ``s``: (their stems in order, stem -> Figure)."""
    from ..reporting.figures import save_all

    jobs = s.figures(inputs)
    static = [j for j in jobs if not j.interactive]
    paths = save_all([(j.stem, j.draw, j.args) for j in static], Path(figures_dir))
    return [j.stem for j in jobs], {j.stem: (Figure(j.stem, j.caption, png=paths[j.stem]) if not j.interactive
                                             else Figure(j.stem, j.caption, html=j.draw(*j.args))) for j in jobs}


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

    The sections whose figures :func:`run_all` drew already (``rep.drawn``) are not drawn again.

    Returns
    -------
    figures : dict of str to Figure
        Stem -> the drawn figure (PNG path, or the HTML of an interactive view).
    stems : dict of str to list of str
        Section key -> the stems of its figures, in order.
    """
    from ..reporting.figures import save_all

    jobs, stems, figures = [], {}, {}
    for s in sections:
        if s.stored(rep.results) is None:
            continue
        if s.key in rep.drawn:
            stems[s.key], mine = rep.drawn[s.key]
            figures.update(mine)
            continue
        mine = s.figures(rep.inputs(s, sections))
        stems[s.key] = [j.stem for j in mine]
        jobs += mine
    seen = [x for v in stems.values() for x in v]
    dup = sorted({x for x in seen if seen.count(x) > 1})
    if dup:
        raise ValueError(f"figure stems drawn by more than one job: {dup}")
    static = [j for j in jobs if not j.interactive]
    paths = save_all([(j.stem, j.draw, j.args) for j in static], Path(out_dir) / "figures")
    figures.update({j.stem: (Figure(j.stem, j.caption, png=paths[j.stem]) if not j.interactive
                             else Figure(j.stem, j.caption, html=j.draw(*j.args))) for j in jobs})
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
    with staged_output(out, command=command, force=force) as tmp:
        # each section draws its figures into the staged output as soon as it has run
        rep = run_all(progress, figures_dir=Path(tmp) / "figures" if figures else None, keep_flights=False)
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
