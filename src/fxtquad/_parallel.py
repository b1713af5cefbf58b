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
    n = min(cores() if workers is None else workers, len(items))
    out = []
    if (n <= 1 or "fork" not in multiprocessing.get_all_start_methods()
            or multiprocessing.current_process().daemon or _JOB is not None):
        for item in items:
            out.append(fn(item))
            if on_result is not None:
                on_result(out[-1])
        return out
    _JOB = (fn, items)
    try:
        from .lifeline import child_init  # Ctrl-C is the caller's; workers die with it (fxtquad.lifeline)

        with multiprocessing.get_context("fork").Pool(n, initializer=child_init, initargs=(os.getpid(),)) as pool:
            for res in pool.imap(_call, range(len(items)), chunksize=1):
                out.append(res)
                if on_result is not None:
                    on_result(res)
    finally:
        _JOB = None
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
