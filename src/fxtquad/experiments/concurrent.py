"""The reproduction's sections on every core: each section in its own forked process, as many at once as cores.

:func:`run_sections` runs a list of sections, each after the sections it needs, in a process
forked from this one when it can start: the process inherits every result and flight
finished so far (nothing is pickled on the way in), runs the section, and sends back its
:class:`~.base.Outcome` and its wall and CPU seconds. Of the sections that can start, the one
heading the longest path of work (:func:`critical_path`: its own expected CPU seconds,
:data:`COST`, and those of the sections waiting for it) starts first, so that the sections that
wait for it start early and the others fill the second core beside them; a section that reads another's
flights runs right after it in its process (flights, gigabytes, never travel). Each section compiles the
kernels it needs when it first needs them; two processes needing the same kernel compile it
once (a lock on its disk-cache entry, :mod:`fxtquad._jit`). A section computes exactly what it
computes alone (its flights are deterministic), so the results do not depend on the order
sections finish in: the caller places them in list order.

Progress bars stay the caller's: a section's process sends its bars' steps back
(:class:`_ForwardedProgress`). Ctrl-C and SIGTERM are the caller's too (:mod:`fxtquad.lifeline`):
the sections' processes ignore SIGINT, die with the caller, and are ended by it.
"""

from __future__ import annotations

import multiprocessing
import os
import resource
import time
import traceback
from contextlib import contextmanager
from multiprocessing.connection import wait as _wait_any

from .progress import SilentProgress

#: Expected CPU seconds of the longest sections on a fresh install (their first kernels compiled
#: included): results.json ``section_cpu_seconds`` of a reproduction from an empty cache
#: (2026-12-25, rounded). With the sections that wait for them (:func:`critical_path`) they decide
#: which section starts first. A section not listed costs one second.
COST = {"table2": 60.0, "beyond_the_paper_motors": 55.0, "beyond_the_paper_baselines": 40.0, "beyond_the_paper": 40.0,
        "embedded": 20.0, "beyond_the_paper_rigid_body": 20.0, "fixed_time": 12.0, "against_real_flights": 10.0,
        "fixed_time_attitude": 9.0, "equal_budget_tuning": 5.0, "table3": 4.0}


def cpu_seconds() -> float:
    """CPU seconds [s] (user + system) of this process and of its children that have ended."""
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + c.ru_utime + c.ru_stime


class _ForwardedProgress(SilentProgress):
    """The progress reporter a section's process sees: its bars are drawn by the caller's reporter."""

    def __init__(self, conn):
        self._conn = conn
        self._tasks = 0

    @contextmanager
    def task(self, name: str, total: int):
        self._tasks += 1
        tid = self._tasks
        self._conn.send(("task", tid, name, total))
        try:
            yield lambda n=1: self._conn.send(("step", tid, n))
        finally:
            self._conn.send(("end", tid))


class SectionFailed(RuntimeError):
    """A section's process failed with an error that could not be sent back as itself."""


def _child(conn, run, chain, owner: int) -> None:
    from ..lifeline import child_init

    child_init(owner)
    for section in chain:
        t0, c0 = time.perf_counter(), cpu_seconds()
        try:
            out = run(section, _ForwardedProgress(conn))
            msg = ("done", section.key, out, time.perf_counter() - t0, cpu_seconds() - c0)
        except BaseException as err:  # noqa: BLE001 - sent to the caller, which raises it
            msg = ("error", err, traceback.format_exc())
        try:
            conn.send(msg)
        except Exception as err:  # the outcome or the error does not pickle
            msg = ("error", SectionFailed(f"section {section.key!r}: {type(err).__name__}: {err}"), "")
            conn.send(msg)
        if msg[0] == "error":
            break
    conn.close()
    os._exit(0)  # no atexit handlers, no flushing of the caller's inherited buffers


def chain_of(s, pending, done) -> list:
    """``s`` and the sections that read its flights (``flights_of``) and can run right after it, in its
    process: each needs nothing but what is done or earlier in the chain (in ``pending``'s order)."""
    chain = [s]
    for f in pending:
        have = done | {c.key for c in chain}
        if f is not s and set(f.flights_of) & have - done and set(f.needs) <= have:
            chain.append(f)
    return chain


def critical_path(order) -> dict:
    """Each section's expected CPU seconds (:data:`COST`) plus those of the longest chain of sections
    that need it, directly or not: the sections it holds up. ``order`` lists every section after those
    it needs (:func:`~.base.run_order`)."""
    tail: dict = {}
    for s in reversed(list(order)):
        after = [tail[f.key] for f in order if s.key in f.needs and f.key in tail]
        tail[s.key] = COST.get(s.key, 1.0) + max(after, default=0.0)
    return tail


def run_sections(order, run, progress, workers: int | None = None):
    """Run ``order``'s sections ``workers`` processes at a time, each forked; yield each section as it ends.

    A section that reads another's flights (``flights_of``) runs in that section's process,
    right after it (:func:`chain_of`), so that no flights are sent between processes for it.

    Parameters
    ----------
    order : sequence of Section
        Every section after those it needs (:func:`~.base.run_order`).
    run : callable
        ``run(section, progress) -> object`` (pickled back), called in the section's process; it
        reads the results of the sections it needs from this process's memory as it was at the
        fork (and what the sections before it in its process stored there), so the caller must
        store each yielded result before asking for the next.
    progress : progress reporter
        The caller's (:mod:`.progress`); the sections' bars are drawn on it.
    workers : int, optional
        Processes at once (default: the cores). With one, or where processes cannot be forked,
        the sections run here, one after the other.

    Yields
    ------
    (Section, object, float, float)
        The section, what ``run`` returned, its wall and its CPU seconds (its process and its children).
    """
    from .._parallel import cores

    workers = cores() if workers is None else max(1, int(workers))
    if (workers <= 1 or "fork" not in multiprocessing.get_all_start_methods()
            or multiprocessing.current_process().daemon):
        for s in order:
            t0, c0 = time.perf_counter(), cpu_seconds()
            out = run(s, progress)
            yield s, out, time.perf_counter() - t0, cpu_seconds() - c0
        return
    from ..lifeline import deferred_interrupts

    ctx = multiprocessing.get_context("fork")
    tail = critical_path(order)
    by_key = {s.key: s for s in order}
    pending, done = list(order), set()
    running: dict = {}  # connection -> (process, open bars, keys of its chain not done yet)
    try:
        while pending or running:
            while len(running) < workers:
                ready = [s for s in pending if set(s.needs) <= done]
                if not ready:
                    break
                s = max(ready, key=lambda s: tail[s.key])  # the longest path first; list order on ties
                chain = chain_of(s, pending, done)
                for c in chain:
                    pending.remove(c)
                mine, theirs = ctx.Pipe(duplex=False)
                with deferred_interrupts():  # a half-forked process would print a traceback
                    p = ctx.Process(target=_child, args=(theirs, run, chain, os.getpid()), name=f"section {s.key}")
                    p.start()
                theirs.close()
                running[mine] = (p, {}, [c.key for c in chain])
            for conn in _wait_any(list(running)):
                p, bars, keys = running[conn]
                try:
                    msg = conn.recv()
                except EOFError:
                    p.join()
                    msg = ("error", None, "") if not keys else \
                        ("error", SectionFailed(f"section {keys[0]!r}: its process ended without a result "
                                                f"(exit status {p.exitcode})"), "")
                if msg[0] == "task":
                    bar = progress.task(msg[2], msg[3])
                    bars[msg[1]] = (bar, bar.__enter__())
                elif msg[0] == "step":
                    bars[msg[1]][1](msg[2])
                elif msg[0] == "end":
                    bars.pop(msg[1])[0].__exit__(None, None, None)
                elif msg[0] == "done":
                    keys.remove(msg[1])
                    done.add(msg[1])
                    yield by_key[msg[1]], msg[2], msg[3], msg[4]
                else:  # the process's end: an error, or its chain done
                    del running[conn]
                    conn.close()
                    p.join()
                    for bar, _ in bars.values():
                        bar.__exit__(None, None, None)
                    if msg[1] is not None:
                        err = msg[1]
                        if msg[2] and not isinstance(err, (KeyboardInterrupt, SystemExit)):
                            err.add_note(f"in a section's process:\n{msg[2]}")
                        raise err
    finally:
        for conn, (p, _, _) in running.items():
            p.terminate()
        for conn, (p, _, _) in running.items():
            p.join()
            conn.close()
