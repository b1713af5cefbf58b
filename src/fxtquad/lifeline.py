"""Child processes that never outlive their command, and SIGTERM handled like Ctrl-C.

One place for every command that spreads work over processes (``campaign run``, and the
commands that reuse it: ``bench``, ``tune``; :func:`fxtquad._parallel.fork_map`). The rules:

* **A child dies with its owner.** Whatever kills the command (Ctrl-C, SIGTERM, SIGKILL, the
  OOM killer), its workers, the forkserver they fork from and multiprocessing's resource
  tracker exit within about a second on their own. On Linux the kernel does it:
  ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` in each worker (its parent: the forkserver, or the owner
  for a forked pool) and in the forkserver (its parent: the owner); the resource tracker exits
  when the last process holding its pipe is gone. Everywhere, and on Linux as a second line, a
  watchdog thread in each worker polls the owner (``os.pidfd_open`` where there is one, else
  ``os.getppid()`` and ``os.kill(owner, 0)``) and ends the worker when the owner is gone. The
  watchdog needs the GIL, so while a worker is inside a long compiled call it acts only when
  the call returns; the kernel's signal does not wait.
* **Signals are the owner's.** Workers and the forkserver ignore SIGINT and run in their own
  process groups, so a Ctrl-C in the terminal or a SIGTERM to the whole group (what ``timeout``
  sends) reaches the owner only, which finishes or cancels its work and stops the workers
  itself. The forkserver is spawned with SIGINT ignored (an ignored signal stays ignored across
  ``exec``), so a Ctrl-C during its start-up imports prints no traceback.
* **SIGTERM is Ctrl-C.** Inside :func:`terminate_as_interrupt` the owner turns SIGTERM into
  :class:`Terminated` (a ``KeyboardInterrupt``), so one ``except KeyboardInterrupt`` commits the
  work in flight and says how to resume for both; the exit status is ``128 + signal``.

API
---
``process_pool(workers, preload=())``
    A ``concurrent.futures.ProcessPoolExecutor`` on the forkserver with every rule above
    (``preload``: modules the forkserver imports once, so that workers fork with them loaded).
``child_init(owner_pid)``
    The initializer that applies the rules in a worker (``process_pool`` passes it; use it for
    a pool built by hand: ``initializer=child_init, initargs=(os.getpid(),)``).
``terminate_as_interrupt()``
    Context manager for the owner: SIGTERM raises :class:`Terminated` inside it.
``deferred_interrupts()``
    Context manager for the owner: Ctrl-C and SIGTERM wait until it ends. Wrap each
    ``executor.submit`` in it: a submit may start a worker, and a worker interrupted while
    being handed its start-up data prints a traceback.
``exit_status(err)``
    The exit status for an interrupt: 130 for Ctrl-C, 143 for SIGTERM.
``exit_now(status)``
    Flush and end the process at once (what the CLI does after an interrupt).
``exit_refused(what)``
    Context manager: inside, ``os._exit`` called from this thread raises :class:`ExitRefused`
    instead of ending the process (a user's module at import, a user's law during a flight),
    so that a command never ends with a success status and none of its outputs.
``quiet_start()`` / ``end_quiet_start()``
    Called by ``fxtquad/__init__`` when the process is the ``fxtquad`` command, and by the CLI
    once it runs: until then a Ctrl-C or SIGTERM exits at once with status 130/143 and no
    traceback (an interrupt during the first imports has nothing to clean up).

Example (what ``campaign run`` does)::

    from fxtquad.lifeline import process_pool, terminate_as_interrupt
    with terminate_as_interrupt():
        ex = process_pool(2, preload=["fxtquad.campaign.runner"])
        try:
            with deferred_interrupts():
                fut = ex.submit(fn, job)
            ...  # commit results; except KeyboardInterrupt: commit what is in flight
        finally:
            ex.shutdown(wait=True)
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

#: How often a worker's watchdog looks at its owner [s] where it has to poll.
POLL_SECONDS = 0.5
#: Exit status of a worker that found its owner gone.
ORPHAN_STATUS = 3
_PR_SET_PDEATHSIG = 1
_ENV_OWNER = "FXTQUAD_LIFELINE_OWNER"  # set only while the forkserver is being started
_QUIET = (signal.SIGINT, signal.SIGTERM)
#: The signals the innermost :func:`deferred_interrupts` block has held back. A worker forked inside the
#: block inherits the holding handler until :func:`child_init` restores SIGTERM's default: a SIGTERM that
#: arrives in between (a pool terminated before a slow worker started) is held here, in the worker's copy.
_CAUGHT: list = []


class Terminated(KeyboardInterrupt):
    """SIGTERM (or another terminating signal) received inside :func:`terminate_as_interrupt`."""

    def __init__(self, signum: int = signal.SIGTERM):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def exit_status(err: BaseException) -> int:
    """``128 + signal`` for an interrupt: 130 for Ctrl-C (``KeyboardInterrupt``), 143 for SIGTERM."""
    return 128 + getattr(err, "signum", signal.SIGINT)


def signal_name(err: BaseException) -> str:
    """``"Ctrl-C"`` or the signal's name (``"SIGTERM"``) of an interrupt."""
    return signal.Signals(err.signum).name if isinstance(err, Terminated) else "Ctrl-C"


def _raise_terminated(signum, _frame):
    raise Terminated(signum)


@contextmanager
def terminate_as_interrupt():
    """Inside: SIGTERM raises :class:`Terminated` (a ``KeyboardInterrupt``) in the main thread.

    Outside the main thread (where Python cannot set handlers) it does nothing. The previous
    handler is restored on exit.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


@contextmanager
def deferred_interrupts():
    """Inside: Ctrl-C and SIGTERM wait until the block ends, then act as usual.

    For steps that must not be cut in half, such as handing a worker process its start-up
    data (a half-started worker prints a traceback). Main thread only; elsewhere it does nothing.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got = []
    _CAUGHT.clear()  # a process forked inside this block inherits the handler and this list (child_init reads it)

    def hold(signum, _frame):
        got.append(signum)
        _CAUGHT.append(signum)

    old = {sig: signal.signal(sig, hold) for sig in _QUIET}
    try:
        yield
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        if got:
            signal.raise_signal(got[0])  # now handled by the handler that was in force


class ExitRefused(BaseException):
    """Raised instead of ``os._exit(status)`` inside :func:`exit_refused` (not an ``Exception``:
    user code that catches every ``Exception`` does not swallow it)."""

    def __init__(self, status, what: str = "user code"):
        super().__init__(f"{what} called os._exit({status!r})")
        self.status = status


@contextmanager
def exit_refused(what: str = "user code"):
    """Inside: ``os._exit`` called from this thread raises :class:`ExitRefused` (``what`` names the
    caller in its message); other threads (a worker's watchdog) exit as usual."""
    real, me = os._exit, threading.get_ident()

    def refuse(status):
        if threading.get_ident() != me:
            real(status)
        raise ExitRefused(status, what)

    os._exit = refuse
    try:
        yield
    finally:
        os._exit = real


# ----------------------------------------------------------------- the first imports
def _launched_as_cli() -> bool:
    argv = list(getattr(sys, "orig_argv", sys.argv))
    if "-m" in argv:
        i = argv.index("-m")
        return i + 1 < len(argv) and argv[i + 1] == "fxtquad.cli"
    return bool(sys.argv) and os.path.basename(sys.argv[0]) == "fxtquad"


def _exit_quietly(signum, _frame):
    # nothing is written yet; skipping finalisation also skips the noise of half-built
    # objects an interrupted import leaves (numba's, llvmlite's "Exception ignored in ...")
    exit_now(128 + signum)


def exit_now(status: int) -> None:
    """Flush stdout and stderr and end the process at once with ``status`` (no finalisation).

    For the end of an interrupted command, after its own cleanup: an interrupt in the middle
    of a library's work (numba loading a kernel) leaves objects whose destructors print
    "Exception ignored in ..." at a normal interpreter exit.
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    os._exit(status)


def quiet_start() -> None:
    """If this process is the ``fxtquad`` command: Ctrl-C/SIGTERM exit at once, quietly, until
    :func:`end_quiet_start` (a library import changes nothing)."""
    if _launched_as_cli() and threading.current_thread() is threading.main_thread():
        for sig in _QUIET:
            if signal.getsignal(sig) in (signal.default_int_handler, signal.SIG_DFL):
                signal.signal(sig, _exit_quietly)


def end_quiet_start() -> None:
    """Back to Python's own handling: Ctrl-C raises ``KeyboardInterrupt``, SIGTERM terminates."""
    if threading.current_thread() is not threading.main_thread():
        return
    if signal.getsignal(signal.SIGINT) is _exit_quietly:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    if signal.getsignal(signal.SIGTERM) is _exit_quietly:
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


# ----------------------------------------------------------------- children
def _die_with_parent() -> bool:
    """Linux: ask the kernel to SIGKILL this process when its parent exits. False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def _watch(owner_pid: int, parent_pid: int, poll: float) -> None:
    fd = None
    if hasattr(os, "pidfd_open"):
        try:
            fd = os.pidfd_open(owner_pid)
        except OSError:
            fd = None
    if fd is not None:
        import select

        p = select.poll()
        p.register(fd, select.POLLIN)
        while not p.poll(None):  # readable once the owner has terminated (a zombie counts)
            pass
    else:
        while os.getppid() == parent_pid and _alive(owner_pid):
            time.sleep(poll)
    os._exit(ORPHAN_STATUS)


def child_init(owner_pid: int, poll: float = POLL_SECONDS) -> None:
    """Make this process (a pool worker) a well-behaved child of ``owner_pid`` (module docstring).

    Parameters
    ----------
    owner_pid : int
        The process that runs the command (``os.getpid()`` there).
    poll : float
        Watchdog period [s] where the owner cannot be waited for (no ``pidfd_open``).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        os.setpgid(0, 0)  # group signals (a terminal's Ctrl-C, `timeout`) are the owner's
    except OSError:
        pass
    signal.signal(signal.SIGTERM, signal.SIG_DFL)  # the pool's terminate() must work (the forkserver ignores it)
    if signal.SIGTERM in _CAUGHT:  # terminated while still starting, its SIGTERM held by the inherited handler:
        os._exit(128 + signal.SIGTERM)  # left alive, it would wait forever on a queue its killed peer held
    parent = os.getppid()
    _die_with_parent()
    if not _alive(owner_pid) or os.getppid() != parent:  # the owner died before we got here
        os._exit(ORPHAN_STATUS)
    threading.Thread(target=_watch, args=(owner_pid, parent, poll), name="fxtquad-lifeline", daemon=True).start()


def _in_forkserver() -> None:
    """Run at import in a forkserver that :func:`process_pool` started (the first module it
    preloads): die with the owner, and leave the owner's signals to the owner."""
    owner = os.environ.pop(_ENV_OWNER, None)
    if owner is None or "multiprocessing.forkserver" not in sys.modules:
        return
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        os.setpgid(0, 0)
    except OSError:
        pass
    if os.getppid() == int(owner):
        _die_with_parent()


_in_forkserver()


def _start_forkserver(preload) -> None:
    """Start the forkserver (if none runs) with our rules; ``preload`` as :func:`process_pool`'s."""
    from multiprocessing import forkserver

    server = forkserver._forkserver
    if server._forkserver_pid is not None:
        return  # already running (started by an earlier pool of this process)
    server.set_forkserver_preload([__name__] + [m for m in preload if m != __name__])
    # an ignored signal stays ignored across exec: the forkserver starts deaf to Ctrl-C (a
    # Ctrl-C during these few milliseconds of spawning is lost, not a traceback); it ignores
    # SIGTERM and leaves the terminal's process group as soon as it imports this module
    main = threading.current_thread() is threading.main_thread()
    old = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    if main:  # PDEATHSIG follows the thread that forks: only the main thread's lives as long as we do
        os.environ[_ENV_OWNER] = str(os.getpid())
    try:
        server.ensure_running()
    finally:
        os.environ.pop(_ENV_OWNER, None)
        if main:
            signal.signal(signal.SIGINT, old)


def process_pool(workers: int, preload=()):
    """A ``ProcessPoolExecutor`` of ``workers`` processes that keep the rules of this module.

    Parameters
    ----------
    workers : int
        Processes.
    preload : sequence of str
        Modules the forkserver imports once (workers fork with them loaded); only the first
        pool of a process starts the forkserver, later pools reuse it.

    Returns
    -------
    concurrent.futures.ProcessPoolExecutor
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    # forkserver: workers do not inherit the owner's threads (numba's, a progress bar's)
    ctx = mp.get_context("forkserver")
    with deferred_interrupts():
        _start_forkserver(list(preload))
    return ProcessPoolExecutor(workers, mp_context=ctx, initializer=child_init, initargs=(os.getpid(),))


__all__ = ["Terminated", "child_init", "deferred_interrupts", "end_quiet_start", "exit_now", "exit_status", "process_pool", "quiet_start",
           "signal_name", "terminate_as_interrupt", "POLL_SECONDS", "ORPHAN_STATUS"]
