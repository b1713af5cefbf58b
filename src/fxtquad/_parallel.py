"""Independent jobs on every core: one fork-based map for the report's figures and the reproduction's flights.

Forked workers inherit the caller's memory (the flown runs, the compiled kernels), so
neither the function nor its items are pickled; only results travel back. Results come
in the order of the items, whatever the number of workers, and each is computed exactly
as it would be here, so the output does not depend on the machine's core count.
"""

from __future__ import annotations

import multiprocessing
import os

_JOB = None  # (fn, items) of the fork_map call in progress; its forked workers read it


def _call(i: int):
    fn, items = _JOB
    return fn(items[i])


def cores() -> int:
    """The cores this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def local_workers(requested: int | None = None, jobs: int | None = None) -> int:
    """How many local worker processes to start: ``requested`` (default :func:`cores`), capped.

    The flights are compute-bound, so processes beyond the cores this process may run on only
    share them (and each costs its memory and start-up); none beyond the number of ``jobs``
    either. ``-j 1000`` on two cores starts two. :func:`capped_note` says so in one line.

    Parameters
    ----------
    requested : int, optional
        What the user asked for (``--workers/-j``); None or 0 means every core.
    jobs : int, optional
        Independent jobs to spread (no cap when None).
    """
    n = cores() if not requested else int(requested)
    cap = cores() if jobs is None else min(cores(), max(1, int(jobs)))
    return max(1, min(n, cap))


def capped_note(requested: int | None) -> str | None:
    """One line saying that ``requested`` workers were capped at :func:`cores` (None when not capped)."""
    if requested and int(requested) > cores():
        return (f"note: -j {int(requested)}: {cores()} worker processes (the cores this process may run on; "
                "more would only share them)")
    return None


def fork_map(fn, items, workers: int | None = None, on_result=None) -> list:
    """``[fn(item) for item in items]``, shared among forked worker processes.

    Parameters
    ----------
    fn : callable
        Any callable (a closure is fine: workers are forked, not sent it); its results must pickle.
    items : iterable
    workers : int, optional
        Processes (default :func:`cores`). With one, one item, no ``fork`` start method, or when
        called from a worker itself, the items are mapped here, in order.
    on_result : callable, optional
        Called with each result as it arrives, in item order (a progress bar's step).
    """
    global _JOB
    items = list(items)
    n = local_workers(workers, len(items)) if items else 0
    out = []
    if (n <= 1 or "fork" not in multiprocessing.get_all_start_methods()
            or multiprocessing.current_process().daemon or _JOB is not None):
        for item in items:
            out.append(fn(item))
            if on_result is not None:
                on_result(out[-1])
        return out
    _JOB = (fn, items)
    pool = None
    try:
        from .lifeline import child_init, deferred_interrupts  # Ctrl-C is the caller's (fxtquad.lifeline)

        # a worker forked while a Ctrl-C is handled as usual would raise it (and print a traceback)
        # before its initializer ignores it: fork them with Ctrl-C deferred (the parent acts after)
        with deferred_interrupts():
            pool = multiprocessing.get_context("fork").Pool(n, initializer=child_init, initargs=(os.getpid(),))
        for res in pool.imap(_call, range(len(items)), chunksize=1):
            out.append(res)
            if on_result is not None:
                on_result(res)
        pool.close()  # every result is in: the workers leave on their own (no signal, no lock left held)
        pool.join()
        pool = None
    finally:
        _JOB = None
        if pool is not None:
            pool.terminate()  # an error, a Ctrl-C, or the deferred Ctrl-C that arrived as the pool was made
    return out


class Background:
    """:func:`fork_map` started now and collected later: the caller works while the workers do.

    ``Background(fn, items)`` forks the workers at once; :meth:`results` returns ``[fn(item) for
    item in items]`` (waiting for what is not done). Without workers (one core, no ``fork``, or
    inside a worker) the items are mapped by :meth:`results` itself, here. Use it as a context
    manager, so that the workers end with the block.

    Parameters
    ----------
    fn : callable
        As :func:`fork_map`'s.
    items : iterable
    workers : int, optional
        Processes (default :func:`cores`).
    """

    def __init__(self, fn, items, workers: int | None = None):
        global _JOB
        self._fn, self._items = fn, list(items)
        n = min(cores() if workers is None else workers, len(self._items))
        self._pool = self._async = None
        if (n >= 1 and "fork" in multiprocessing.get_all_start_methods()
                and not multiprocessing.current_process().daemon and _JOB is None and self._items):
            from .lifeline import child_init

            _JOB = (fn, self._items)
            try:
                self._pool = multiprocessing.get_context("fork").Pool(n, initializer=child_init,
                                                                      initargs=(os.getpid(),))
            finally:
                _JOB = None  # the workers hold their copy; this process may fork_map again meanwhile
            self._async = self._pool.map_async(_call, range(len(self._items)), chunksize=1)

    def results(self) -> list:
        """The results, in item order."""
        if self._async is None:
            return [self._fn(item) for item in self._items]
        return self._async.get()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self._pool is not None:
            if exc[0] is None:
                self._pool.close()
            else:
                self._pool.terminate()
            self._pool.join()
        return False
