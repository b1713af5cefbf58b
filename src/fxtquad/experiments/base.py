"""What a report section is: the contract every section of ``fxtquad reproduce`` follows.

A :class:`Section` is one object in :data:`fxtquad.experiments.registry.SECTIONS`, the
ordered list that ``fxtquad reproduce`` runs and that report.md and report.html show,
in that order. Its rules:

1. ``key`` names its results: ``results.json[key]`` (or the path ``stored_at``), and the
   key other sections put in their ``needs``.
2. ``run(inputs)`` flies its experiment and returns an :class:`Outcome`: the results
   (JSON-able: numbers, strings, lists, dicts; SI units, angles in rad), optionally its
   flights (for its figures and for sections that need them) and top-level extras.
   ``inputs`` (:class:`Inputs`) holds the results of the sections named in ``needs`` and the
   flights of those in ``flights_of`` only: reading another is an error, so ``needs`` is always
   the truth. A section
   runs after every section it needs (the list order otherwise).
3. ``content(result, results)`` returns the blocks of its chapter (Markdown, headings,
   :class:`~fxtquad.reporting.format.Table`, details; :mod:`fxtquad.reporting.document`)
   from its result alone (``results``: the whole results dict, read-only): the report can
   be rendered again from results.json. It is rendered to Markdown and HTML by one
   renderer, so both say the same.
4. ``figures(inputs)`` returns :class:`FigureJob` s (stem, drawing function and its
   arguments, caption), drawn together on every core; they appear in its chapter.

Claims carry a :class:`Verdict`, never words read back with a regex; a qualified verdict
keeps its qualification in ``scope`` (:class:`Claim`). Both are defined in
:mod:`fxtquad.reporting.claims`, beside the claims the README computes from its numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Mapping

from ..reporting.claims import Claim, Verdict  # noqa: F401 (a section's claim rows; defined with the claims of the README)


@dataclass(frozen=True)
class Outcome:
    """What :attr:`Section.run` returns: its ``result``, its ``flights`` (any object, e.g. a
    list of results) and ``extra`` top-level results.json keys (kept for older readers)."""

    result: dict
    flights: Any = None
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class FigureJob:
    """A figure of a section: ``draw(*args)`` returns a matplotlib figure saved as
    ``figures/<stem>.png|svg``; with ``interactive`` it returns an HTML fragment shown in
    report.html only (report.md names it)."""

    stem: str
    draw: Callable
    args: tuple
    caption: str
    interactive: bool = False


class Inputs:
    """The results and flights a section may read: its own and those of its ``needs``."""

    def __init__(self, section: "Section", results: Mapping, flights: Mapping, progress=None):
        self.section = section
        self._results = results
        self._flights = flights
        self.progress = progress

    def _allowed(self, key):
        key = self.section.key if key is None else key
        if key != self.section.key and key not in self.section.needs:
            raise KeyError(f"section {self.section.key!r} reads {key!r} but does not list it in its needs")
        return key

    def result(self, key: str | None = None) -> dict:
        """The results of section ``key`` (default: this section's own, once it has run)."""
        return self._results[self._allowed(key)]

    def flights(self, key: str | None = None):
        """The flights of section ``key`` (default: this section's own); None if it kept none.

        Another section's flights are readable only when it is in this section's ``flights_of``.
        """
        key = self._allowed(key)
        if key != self.section.key and key not in self.section.flights_of:
            raise KeyError(f"section {self.section.key!r} reads the flights of {key!r} but does not list it in "
                           "its flights_of")
        return self._flights.get(key)


def _no_figures(inputs: Inputs) -> list:
    return []


@dataclass(frozen=True)
class Section:
    """One section of the reproduction (see the module docstring for the rules).

    Attributes
    ----------
    key : str
        Its results' name (results.json key, unless ``stored_at``) and its name in ``needs``.
    title : str
        The chapter heading in report.md and report.html.
    anchor : str
        The chapter's HTML id (stable: links point at it).
    run : callable
        ``run(inputs) -> Outcome``.
    content : callable
        ``content(result, results) -> list of blocks``.
    figures : callable
        ``figures(inputs) -> list of FigureJob`` (default: none).
    needs : tuple of str
        Keys of the sections whose results or flights ``run`` and ``figures`` read.
    stored_at : tuple of str
        Path of its results in results.json (default ``(key,)``), e.g. inside another's.
    flights_of : tuple of str
        Those of ``needs`` whose flights (not only results) it reads: it runs in their process,
        right after them (:mod:`.concurrent`), so that flights are never sent between processes.
    """

    key: str
    title: str
    anchor: str
    run: Callable
    content: Callable
    figures: Callable = _no_figures
    needs: tuple = ()
    stored_at: tuple = ()
    flights_of: tuple = ()

    @property
    def path(self) -> tuple:
        """Where its results live in results.json."""
        return self.stored_at or (self.key,)

    def stored(self, results: Mapping):
        """Its results inside a results.json dict, or None when they are not there."""
        node = results
        for part in self.path:
            if not isinstance(node, Mapping) or part not in node:
                return None
            node = node[part]
        return node


def run_order(sections) -> list:
    """``sections`` in the order they can run: each after all it needs, otherwise as listed.

    Raises
    ------
    ValueError
        A section needs a key no section has, or needs form a cycle.
    """
    sections = list(sections)
    keys = {s.key for s in sections}
    for s in sections:
        missing = [n for n in s.needs if n not in keys]
        if missing:
            raise ValueError(f"section {s.key!r} needs {missing}, which no section provides")
    done, order = set(), []
    while len(order) < len(sections):
        ready = next((s for s in sections if s.key not in done and set(s.needs) <= done), None)
        if ready is None:
            left = [s.key for s in sections if s.key not in done]
            raise ValueError(f"the needs of sections {left} form a cycle")
        order.append(ready)
        done.add(ready.key)
    return order
