"""Progress reporting for long experiments: rich bars on a terminal, or nothing."""

from __future__ import annotations

from contextlib import contextmanager


class SilentProgress:
    """The same interface as :class:`RichProgress`, doing nothing (``--quiet``)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False

    @contextmanager
    def task(self, name: str, total: int):
        yield lambda n=1: None


class RichProgress(SilentProgress):
    """One rich progress bar per experiment."""

    def __init__(self):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self._p = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                           TimeElapsedColumn(), transient=False)

    def __enter__(self):
        self._p.__enter__()
        return self

    def __exit__(self, *exc):
        return self._p.__exit__(*exc)

    @contextmanager
    def task(self, name: str, total: int):
        tid = self._p.add_task(name, total=total)
        yield lambda n=1: self._p.advance(tid, n)
