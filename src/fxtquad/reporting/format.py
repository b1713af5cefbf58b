"""How every report shows a number, and the one table builder behind every report table.

Numbers (:func:`num`): a format spec (``".4g"`` by default) after an optional scale; the
values that are not numbers are shown the same way everywhere:

==========  ============  ==========================================================
value       shown as      meaning
==========  ============  ==========================================================
+inf        ``∞``         never reached (a settling time of a run that did not settle)
-inf        ``-∞``
NaN, None   ``n/a``       not measured (a statistic of a failed flight, an empty set;
                          results.json stores NaN as null)
bool        ``yes``/``no``
str         itself        (already formatted text)
==========  ============  ==========================================================

A cell that does not apply (a statistic that is not shown, no bound) is :data:`MISSING`,
placed by the table, not by :func:`num`.

Tables (:class:`Table`): a header, rows of cells and, per cell, an optional tone
(``ok``, ``bad``, ``warn``: the HTML colours it). Cell and header text is inline
Markdown (``**bold**``, `` `code` ``), so one table renders to report.md
(:meth:`Table.markdown`), to HTML (:meth:`Table.html`, through markdown-it-py) and to a
console (:meth:`Table.rich`) with the same cells.
"""

from __future__ import annotations

import html as _html
import math
from dataclasses import dataclass, field
from functools import lru_cache
from numbers import Real

#: Shown for +inf (and, with a minus sign, -inf).
INFINITY = "\u221e"
#: Shown for NaN and None.
NOT_A_NUMBER = "n/a"
#: Shown for cells that do not apply (tables place it; :func:`num` never returns it).
MISSING = "\u2014"
#: Tones a cell can carry (the HTML colours them).
TONES = ("ok", "bad", "warn")


def num(v, spec: str = ".4g", scale: float = 1.0) -> str:
    """A value as report text (see the module docstring for the rules).

    Parameters
    ----------
    v : float, int, bool, str or None
        The value, in the unit the report shows after ``scale``.
    spec : str
        A format spec for the number (``".4g"``, ``".2f"``, ``".0%"``...).
    scale : float
        Multiplies the number before it is formatted (e.g. 180/pi for rad -> deg).
    """
    if v is None:
        return NOT_A_NUMBER
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "yes" if v else "no"
    if not isinstance(v, Real):  # numpy scalars are Reals; anything else is shown as text
        return str(v)
    x = float(v) * scale
    if math.isnan(x):
        return NOT_A_NUMBER
    if math.isinf(x):
        return INFINITY if x > 0 else "-" + INFINITY
    return format(x, spec)


def interval(v, low, high, spec: str = ".3g", scale: float = 1.0, unit: str = "") -> str:
    """``"v [low, high]"`` (each through :func:`num`), e.g. a statistic and its confidence interval."""
    u = f" {unit}" if unit else ""
    return f"{num(v, spec, scale)}{u} [{num(low, spec, scale)}, {num(high, spec, scale)}]"


@dataclass(frozen=True)
class Cell:
    """One table cell: inline-Markdown ``text`` and an optional ``tone`` (one of :data:`TONES`)."""

    text: str
    tone: str | None = None

    def __post_init__(self):
        if self.tone is not None and self.tone not in TONES:
            raise ValueError(f"tone {self.tone!r} is not one of {TONES}")


def _text(c) -> str:
    return c.text if isinstance(c, Cell) else str(c)


@lru_cache(maxsize=1)
def markdown_parser():
    """The markdown-it-py parser of every report: CommonMark with tables; raw HTML is escaped."""
    from markdown_it import MarkdownIt

    return MarkdownIt("commonmark", {"html": False}).enable("table")


#: Characters that can start inline Markdown (or an entity, or an escape); text without any is plain.
_INLINE_MARKUP = frozenset("*_`[]!<>&\\~")


def inline_html(text: str) -> str:
    """Inline Markdown (one cell, one heading) as escaped HTML."""
    text = str(text)
    if _INLINE_MARKUP.isdisjoint(text):  # most cells are numbers: no parser needed for them
        return _html.escape(text, quote=False).replace("\"", "&quot;")
    return markdown_parser().renderInline(text)


@dataclass
class Table:
    """A report table: header, rows (str or :class:`Cell`), right-aligned columns, a CSS class.

    Parameters
    ----------
    header : sequence of str
    rows : sequence of sequence of (str or Cell)
        Each row as long as the header (checked).
    right : sequence of int
        Columns aligned right in Markdown (``---:``) and on a console (the HTML aligns every
        column but the first right, except in tables of class ``claims``).
    css : str
        HTML class of the table (e.g. ``"claims"``: text columns, aligned left).
    """

    header: list
    rows: list = field(default_factory=list)
    right: tuple = ()
    css: str = ""

    def __post_init__(self):
        self.header = [str(h) for h in self.header]
        self.rows = [list(r) for r in self.rows]
        for r in self.rows:
            if len(r) != len(self.header):
                raise ValueError(f"row of {len(r)} cells under a header of {len(self.header)}: {r!r}")

    def markdown(self) -> str:
        """A GitHub-flavoured Markdown table (``|`` in a cell is escaped, line breaks become spaces)."""
        def cell(c):
            return " ".join(_text(c).replace("|", "\\|").split())

        rule = "|" + "|".join("---:" if i in self.right else "---" for i in range(len(self.header))) + "|"
        lines = ["| " + " | ".join(cell(h) for h in self.header) + " |", rule]
        lines += ["| " + " | ".join(cell(c) for c in r) + " |" for r in self.rows]
        return "\n".join(lines)

    def html(self) -> str:
        """An HTML table; each cell's inline Markdown rendered and escaped, its tone as its class."""
        def td(c, tag="td"):
            klass = f' class="{c.tone}"' if isinstance(c, Cell) and c.tone else ""
            return f"<{tag}{klass}>{inline_html(_text(c))}</{tag}>"

        head = "".join(f"<th>{inline_html(h)}</th>" for h in self.header)
        body = "".join("<tr>" + "".join(td(c) for c in r) + "</tr>" for r in self.rows)
        klass = f' class="{_html.escape(self.css)}"' if self.css else ""
        return f"<table{klass}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"

    def rich(self, title: str = "", transpose: bool = False):
        """The table as a :class:`rich.table.Table` (text as it is: brackets are not markup).

        ``transpose``: one row per column of this table, one column per row (wide tables on a
        console: e.g. many metrics of a few runs).
        """
        from rich.markup import escape
        from rich.table import Table as RichTable

        header, rows = self.header, [[_text(c) for c in r] for r in self.rows]
        right = set(self.right)
        if transpose:
            header, rows = [header[0]] + [r[0] for r in rows], [[h] + [r[i] for r in rows]
                                                                 for i, h in enumerate(header) if i > 0]
            right = set(range(1, len(header)))
        out = RichTable(title=escape(title) if title else None)
        for i, h in enumerate(header):
            out.add_column(escape(str(h)), justify="right" if i in right else "left", no_wrap=(i == 0))
        for r in rows:
            out.add_row(*[escape(str(c)) for c in r])
        return out
