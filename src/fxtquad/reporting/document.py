"""A report as data, and the one renderer that writes it as Markdown and as a self-contained page.

A :class:`Document` is a title, an introduction and :class:`Chapter` s; a chapter is a list
of blocks (:class:`Markdown`, :class:`Heading`, :class:`~.format.Table`, :class:`Details`)
and the stems of its figures. :func:`render_markdown` and :func:`render_html` render the
same blocks, so report.md and report.html cannot say different things:

=================  ==================================  =========================================
block              report.md                           report.html
=================  ==================================  =========================================
Markdown           the text                            markdown-it-py (raw HTML escaped)
Heading            ``### text``                        ``<h3>``
Table              a GitHub table                      ``<table>`` (cell tones as classes)
Details            ``<details>`` around the blocks     ``<details>`` (GitHub folds it too)
figure             a link to ``figures/<stem>.png``    the PNG embedded (base64), SVG linked;
                                                       an interactive view inlined
=================  ==================================  =========================================

The page shell (``templates/page.html.j2``: contents, style sheet, sections) is jinja2 and
shared by every report of the package (the reproduction, a campaign); nothing in a page is
fetched from a network.
"""

from __future__ import annotations

import base64
import os
import re
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from .format import Table, inline_html, markdown_parser


@dataclass(frozen=True)
class Markdown:
    """Markdown text (paragraphs, lists, inline markup); ``css``: an HTML class around it
    (``"small"`` for a footnote, ``"note"`` for a remark about the report itself)."""

    text: str
    css: str = ""


@dataclass(frozen=True)
class Heading:
    """A subheading inside a chapter (``###``)."""

    text: str


@dataclass(frozen=True)
class Details:
    """Blocks folded away behind ``summary`` (long tables of every run)."""

    summary: str
    blocks: tuple


@dataclass(frozen=True)
class Figure:
    """A figure that was drawn: ``png`` (an SVG beside it is linked), or an interactive ``html`` fragment."""

    stem: str
    caption: str
    png: Path | None = None
    html: str = ""

    @property
    def anchor(self) -> str:
        return f"fig-{slug(self.stem)}"


@dataclass
class Chapter:
    """One ``##`` section: ``anchor`` (HTML id), ``title``, ``blocks``, and the stems of its figures."""

    anchor: str
    title: str
    blocks: list = field(default_factory=list)
    figures: list = field(default_factory=list)


@dataclass
class Document:
    """A whole report: ``title`` (``#``), ``intro`` blocks, ``chapters``; ``page_title`` for the browser tab."""

    title: str
    intro: list
    chapters: list
    page_title: str = "fxtquad report"


def slug(name: str) -> str:
    """A file- and anchor-safe form of a controller or run label."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "_", str(name)).strip("_")
    return s or "run"


# -- Markdown -------------------------------------------------------------------------------
def _block_md(b) -> str:
    if isinstance(b, Markdown):
        return b.text
    if isinstance(b, Heading):
        return f"### {b.text}"
    if isinstance(b, Table):
        return b.markdown()
    if isinstance(b, Details):
        inner = "\n\n".join(_block_md(x) for x in b.blocks)
        return f"<details><summary>{b.summary}</summary>\n\n{inner}\n\n</details>"
    raise TypeError(f"not a report block: {b!r}")


def _figure_md(f: Figure, out_dir: Path) -> str:
    if f.png is None:
        return f"- {f.stem} (interactive, in report.html): {f.caption}"
    rel = Path(os.path.relpath(f.png, out_dir)).as_posix()
    return f"- [{f.stem}]({rel}): {f.caption}"


def render_markdown(doc: Document, figures: dict | None = None, out_dir: str | Path = ".") -> str:
    """The document as Markdown (readable on GitHub); figures as links relative to ``out_dir``."""
    figures = figures or {}
    parts = [f"# {doc.title}"] + [_block_md(b) for b in doc.intro]
    for ch in doc.chapters:
        parts += [f"## {ch.title}"] + [_block_md(b) for b in ch.blocks]
        figs = [figures[s] for s in ch.figures if s in figures]
        if figs:
            parts += ["Figures:", "\n".join(_figure_md(f, Path(out_dir)) for f in figs)]
    return "\n\n".join(p for p in parts if p) + "\n"


# -- HTML -----------------------------------------------------------------------------------
def _block_html(b) -> str:
    if isinstance(b, Markdown):
        body = markdown_parser().render(b.text)
        return f'<div class="{b.css}">{body}</div>' if b.css else body
    if isinstance(b, Heading):
        return f"<h3>{inline_html(b.text)}</h3>"
    if isinstance(b, Table):
        return b.html()
    if isinstance(b, Details):
        return (f"<details><summary>{inline_html(b.summary)}</summary>"
                + "".join(_block_html(x) for x in b.blocks) + "</details>")
    raise TypeError(f"not a report block: {b!r}")


@lru_cache(maxsize=1)
def _environment():
    from jinja2 import Environment, PackageLoader, StrictUndefined, select_autoescape

    return Environment(loader=PackageLoader("fxtquad.reporting", "templates"),
                       autoescape=select_autoescape(["html", "j2"]), undefined=StrictUndefined,
                       keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


def _figure_view(f: Figure, out_dir: Path) -> dict:
    view = {"stem": f.stem, "anchor": f.anchor, "caption": f.caption, "html": "", "png": "", "svg": "",
            "missing": ""}
    if f.png is None:
        view["html"] = f.html
    elif not Path(f.png).is_file():
        view["missing"] = str(f.png)
    else:
        view["png"] = base64.b64encode(Path(f.png).read_bytes()).decode("ascii")
        svg = Path(f.png).with_suffix(".svg")
        if svg.is_file():
            view["svg"] = Path(os.path.relpath(svg, out_dir)).as_posix()
    return view


def render_html(doc: Document, figures: dict | None = None, out_dir: str | Path = ".") -> str:
    """The document as one self-contained HTML page (figures embedded; SVG links relative to ``out_dir``)."""
    from markupsafe import Markup

    figures = figures or {}
    out = Path(out_dir)
    chapters = []
    for ch in doc.chapters:
        figs = [_figure_view(figures[s], out) for s in ch.figures if s in figures]
        for f in figs:
            f["html"] = Markup(f["html"])
        chapters.append({"anchor": ch.anchor, "title": ch.title, "figures": figs,
                         "body": Markup("".join(_block_html(b) for b in ch.blocks))})
    return _environment().get_template("page.html.j2").render(
        page_title=doc.page_title, title=doc.title, chapters=chapters,
        intro=Markup("".join(_block_html(b) for b in doc.intro)))


def write_report(doc: Document, out_dir: str | Path, figures: dict | None = None, *,
                 markdown: str | None = "report.md", html: str | None = "report.html") -> dict[str, Path]:
    """Write the document into ``out_dir`` as ``markdown`` and/or ``html`` (None: not that one); ``{kind: path}``."""
    out = Path(out_dir)
    written = {}
    if markdown:
        written["markdown"] = out / markdown
        written["markdown"].write_text(render_markdown(doc, figures, out), encoding="utf-8")
    if html:
        written["html"] = out / html
        written["html"].write_text(render_html(doc, figures, out), encoding="utf-8")
    return written
