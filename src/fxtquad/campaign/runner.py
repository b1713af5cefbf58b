"""Flying a campaign: chunks of flights on local processes or a Dask cluster, into the store.

Each flight is ``simulate(sample.scenario, sample.controller)`` and its metrics, computed
in the worker; only the metric row travels back, the time series is dropped there. A flight
depends on ``(campaign, K)`` alone, so the store holds the same numbers whatever the
number of workers, the chunking or the executor (local processes or Dask).

Resuming: the flights already in the store are skipped; each chunk is committed in one
transaction as it arrives. A changed campaign (its hash) is refused against an old store
unless ``new=True``, which starts the store afresh.
"""

from __future__ import annotations

import json
import math
import time
from concurrent import futures as cf
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from .._parallel import cores, local_workers
from ..errors import InputError
from ..lifeline import deferred_interrupts, exit_status, process_pool, signal_name, terminate_as_interrupt
from .flightset import REFUSED
from .spec import Campaign, campaign_from_data, metric_names
from .store import STORE_NAME, Store, store_path

#: Flights per Dask task: Dask's per-task overhead is a few hundred microseconds, a flight ~0.1-1 s.
DASK_CHUNK = 100
#: How long the client waits for a Dask scheduler before giving up.
DASK_TIMEOUT = "10s"
#: Largest local chunk (small chunks keep the progress bar and Ctrl-C responsive; a commit costs ~1 ms).
LOCAL_CHUNK = 20


def _row(camp: Campaign, s, res, campaign_hash: str) -> dict:
    row = {"sample": s.index, "campaign_hash": campaign_hash, "controller": s.controller, "point": s.point,
           "grid": json.dumps(s.grid), "params": json.dumps(s.params), "seed": s.seed}
    if isinstance(res, InputError):  # refused (FlightSet rule 6): a failed flight with the law's reason
        row.update(status=REFUSED, message=str(res))
        row.update({name: (1.0 if name == "failed" else math.nan) for name in metric_names()})
        row["version"], row["wall_time"] = __version__, 0.0
        return row
    m = res.metrics
    row.update(status=res.status.value, message=res.message)
    row.update({name: m[name] for name in metric_names()})
    row["version"] = __version__
    row["wall_time"] = res.wall_time
    return row


def fly_or_refuse(pairs) -> list:
    """Fly ``(scenario, controller)`` pairs in one batch; a flight whose wiring the law refuses
    (an :class:`~fxtquad.errors.InputError` for its gains on its vehicle) gives that error in
    its place, the others their results (the batch is flown again flight by flight only then)."""
    from ..simulation.batch import fly_batch

    pairs = list(pairs)
    try:
        return fly_batch(pairs)
    except InputError:
        out = []
        for p in pairs:
            try:
                out += fly_batch([p])
            except InputError as err:
                out.append(err)
        return out


def fly_chunk(camp: Campaign, ks, campaign_hash: str | None = None) -> list[dict]:
    """Fly the flights ``ks`` in one batch (:func:`fxtquad.simulation.batch.fly_batch`); their store rows.

    A flight the law refuses stops the run (an :class:`InputError`) unless the set says
    ``refusals = "fail"`` (:mod:`fxtquad.campaign.flightset`, rule 6): then its row has status
    ``refused``, ``failed = 1`` and NaN metrics.
    """
    from ..control.plugins import adopt
    from ..simulation.batch import fly_batch

    adopt(camp.plugins)  # a worker process knows the controllers registered in its parent

    h = campaign_hash or camp.hash
    t0 = time.perf_counter()
    samples = [camp.sample(int(k)) for k in ks]
    draw = (time.perf_counter() - t0) / max(1, len(samples))
    pairs = [(s.scenario, s.controller) for s in samples]
    results = fly_or_refuse(pairs) if getattr(camp, "refusals", "raise") == "fail" else fly_batch(pairs)
    rows = [_row(camp, s, r, h) for s, r in zip(samples, results)]
    for row in rows:
        row["wall_time"] += draw
    return rows


def fly_sample(camp: Campaign, k: int, campaign_hash: str | None = None) -> dict:
    """Fly flight K of a campaign alone; its store row (a dict of every column)."""
    return fly_chunk(camp, [k], campaign_hash)[0]


@dataclass
class RunOutcome:
    """What :func:`run_campaign` did.

    Attributes
    ----------
    total : int
        Flights in the campaign.
    stored : int
        Flights in the store at the end.
    flown : int
        Flights flown by this call.
    interrupted : bool
        True when Ctrl-C or SIGTERM stopped the run (after committing the chunks in flight),
        or a worker process died (the chunks it held are not stored).
    seconds : float
        Wall time of this call [s].
    reason : str
        What stopped an interrupted run: ``"Ctrl-C"``, ``"SIGTERM"``, ``"a worker process died ..."``.
    exit_status : int
        What the CLI exits with: 0, ``128 + signal`` for a signal, 1 for a dead worker.
    """

    total: int
    stored: int
    flown: int
    interrupted: bool
    seconds: float
    reason: str = ""
    exit_status: int = 0

    @property
    def complete(self) -> bool:
        """Whether every flight is stored."""
        return self.stored == self.total


def store_meta(camp: Campaign) -> dict:
    """What the store records about a campaign (enough to rebuild every flight)."""
    return {"hash": camp.hash, "name": camp.name, "campaign": camp.data, "base": camp.base.model_dump(mode="json"),
            "base_dir": camp.base.base_dir, "size": camp.size, "fxtquad_version": __version__}


#: What a campaign directory holds besides its store (``run``, ``report``, ``export``).
CAMPAIGN_FILES = frozenset({"report.html", "summary.json", "headline.md", "figures", "flights.csv", "flights.parquet"})


def check_campaign_dir(out_dir, force: bool = False, field: str = "--out") -> Path:
    """Check that ``out_dir`` may hold a campaign (docs/outputs.md, "Campaign directories").

    It may be absent, empty, or hold only a campaign's files (its store, report and exports);
    a directory with other files (a user's) is refused unless ``force``, which writes the
    campaign's files beside them and deletes none. Never the current or the home directory.

    Raises
    ------
    InputError
        One line; nothing on disk is changed.
    """
    from ..errors import check_out_dir
    from ..outputs import _is_leftover

    check_out_dir(out_dir, field)  # never the current or the home directory
    out = Path(out_dir)
    if out.is_dir() and not force:
        ours = CAMPAIGN_FILES | {STORE_NAME + s for s in ("", "-wal", "-shm", "-journal")}
        try:
            other = sorted(e.name for e in out.iterdir() if e.name not in ours and not _is_leftover(e.name))
        except OSError as err:
            raise InputError(f"{field}: cannot list {out}: {err.strerror or err}") from None
        if other:
            raise InputError(f"{field}: {out} holds files that are not a campaign's ({other[0]!r}"
                             f"{f' and {len(other) - 1} more' if len(other) > 1 else ''}); choose another "
                             "directory or pass --force to write the campaign beside them")
    return out


def check_store(camp: Campaign, out_dir, new: bool = False) -> None:
    """Raise :class:`InputError` if ``out_dir`` holds another campaign's store and ``new`` is False.

    Changes nothing on disk (the CLI checks before any work).
    """
    old = Store.recorded_hash(out_dir)
    if old is not None and old != camp.hash and not new:
        raise InputError(f"--out: {out_dir} holds a different campaign (hash {old[:12]}, this file {camp.hash[:12]}); "
                         "use --new to discard it, or another --out")


def open_store(camp: Campaign, out_dir, new: bool = False) -> Store:
    """The store of ``out_dir`` for ``camp``: created, or resumed if it holds the same campaign.

    A store whose creation was killed (no complete record) is created afresh.

    Raises
    ------
    InputError
        The store holds another campaign (different hash) and ``new`` is False.
    """
    check_store(camp, out_dir, new)
    out = Path(out_dir)
    if Store.recorded_hash(out) == camp.hash:
        return Store.open(out)
    path = store_path(out)
    for suffix in ("", "-wal", "-shm"):
        Path(str(path) + suffix).unlink(missing_ok=True)
    return Store.create(out, store_meta(camp), metric_names())


def load_stored_campaign(out_dir) -> tuple[Campaign, Store]:
    """The campaign a store was flown from (rebuilt from what it recorded) and the store.

    Raises
    ------
    InputError
        No store, or one whose recorded campaign is missing, not valid JSON or does not
        rebuild (an edited or damaged store), in one line.
    """
    from ..scenario.config import parse_scenario

    st = Store.open(out_dir)
    try:
        meta = st.meta()
        where = f"campaign: {st.path}"
        missing = [k for k in ("campaign", "base", "base_dir", "hash") if k not in meta]
        if missing:
            raise InputError(f"{where}: the campaign table has no {missing[0]!r} (the store was edited or damaged)")
        if not isinstance(meta["base_dir"], str) or not isinstance(meta["base"], dict):
            raise InputError(f"{where}: the recorded base scenario is not a table (the store was edited or damaged)")
        try:
            base = parse_scenario(meta["base"], base_dir=meta["base_dir"])
            camp = campaign_from_data(meta["campaign"], meta["base_dir"], base=base, check=False)
        except InputError as err:
            raise InputError(f"{where}: the recorded campaign is invalid (the store was edited or damaged): "
                             f"{err}") from None
        if camp.hash != meta["hash"]:
            raise InputError(f"campaign: {out_dir}: the recorded campaign does not rebuild to its hash "
                             "(a different fxtquad version, or an edited store)")
    except BaseException:
        st.close()
        raise
    return camp, st


def stored_rows(camp: Campaign, st: Store, where: str = "", args=()) -> list[dict]:
    """The store's rows (:meth:`Store.rows`), each checked to be a flight of ``camp``.

    Raises
    ------
    InputError
        A row whose sample, controller or grid point is not the campaign's, in one line.
    """
    rows = st.rows(where, args)
    for r in rows:
        k = r["sample"]
        ok = 0 <= k < camp.size
        if ok:
            c, p, _ = camp.decode(k)
            ok = r["controller"] == camp.controllers[c] and r["point"] == p
        if not ok:
            raise InputError(f"campaign: {st.path}: flight {k} is not a flight of the recorded campaign "
                             "(sample, controller or point edited; the store was edited or damaged)")
    return rows


@dataclass
class Replay:
    """What :func:`replay` flew.

    Attributes
    ----------
    sample : Sample
    result : SimulationResult
        The full time series of the flight.
    stored : dict or None
        Its store row (None if the campaign has not flown it yet).
    differ : list of str
        Metrics whose replayed value is not bit-identical to the stored one.
    """

    sample: object
    result: object
    stored: dict | None
    differ: list


def same_value(a, b) -> bool:
    """Bit-for-bit equality of two stored metric values (NaN equals NaN, a bool its 0/1)."""
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b


def replay_flight(scenario, controller, stored: dict | None, run_dir=None, *, force: bool = False,
                  command: str = "fxtquad.campaign.replay"):
    """Fly one stored flight again, alone, with its full time series; ``(result, metrics that differ)``.

    The one replay of the campaign and bench stores: the flight is flown with the metrics
    accumulated online (as the store's were, so equal bit for bit), compared with the stored
    row when there is one (``differ``: the metrics that are not bit-identical), and written
    to ``run_dir`` like ``fxtquad run`` when given (``force`` as
    :meth:`SimulationResult.save`).
    """
    from ..simulation import simulate

    res = simulate(scenario, controller, online_metrics=True)  # the store's metrics, bit for bit
    differ = [] if stored is None else [m for m in metric_names() if not same_value(res.metrics[m], stored[m])]
    if run_dir is not None:
        res.save(run_dir, force=force, command=command)
    return res, differ


def replay(out_dir, k: int, run_dir=None, *, force: bool = False,
           command: str = "fxtquad.campaign.replay") -> Replay:
    """Fly flight K of the campaign stored in ``out_dir`` again, alone, with its full time series
    (:func:`replay_flight`)."""
    camp, st = load_stored_campaign(out_dir)
    try:
        camp.decode(k)
        found = stored_rows(camp, st, "WHERE sample = ?", (k,))
    finally:
        st.close()
    s = camp.sample(k)
    stored = found[0] if found else None
    res, differ = replay_flight(s.scenario, s.controller, stored, run_dir, force=force, command=command)
    return Replay(s, res, stored, differ)


def _chunks(todo, size):
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def run_campaign(camp: Campaign, out_dir, *, workers: int | None = None, chunk: int | None = None,
                 dask: str | None = None, new: bool = False, force: bool = False, progress=None,
                 pool=None) -> RunOutcome:
    """Fly every flight of ``camp`` that ``out_dir``'s store lacks, committing chunk by chunk.

    Parameters
    ----------
    camp : Campaign
    out_dir : str or Path
        Campaign directory (created); holds ``campaign.sqlite``.
    workers : int, optional
        Local processes (default: all cores); 1 flies in this process. Ignored with ``dask``.
    chunk : int, optional
        Flights per task (default: up to LOCAL_CHUNK locally, DASK_CHUNK on Dask). Never
        changes a number in the store.
    dask : str, optional
        Address of a running ``dask.distributed`` scheduler (``tcp://host:8786``).
    new : bool
        Discard a store holding a different campaign instead of refusing it.
    force : bool
        Accept a directory holding other files (:func:`check_campaign_dir`).
    progress : callable, optional
        ``progress(done, total)`` after each committed chunk.
    pool : WorkerPool, optional
        A pool the caller keeps across several calls (:class:`WorkerPool`: one start, one
        compilation, for a bench's stress rounds); ``workers`` and ``dask`` are then its own.

    Returns
    -------
    RunOutcome
        Ctrl-C or SIGTERM (inside this call SIGTERM is a KeyboardInterrupt,
        :mod:`fxtquad.lifeline`) stops the run after the chunks in flight are committed
        (``interrupted=True``, ``reason``); it is not re-raised. Worker processes never
        outlive this call, however it ends.

    Raises
    ------
    InputError
        A directory or store that may not be used, or a flight refused during the run
        (a store this call created is then deleted: a refused campaign leaves none).
    """
    t0 = time.perf_counter()
    check_campaign_dir(out_dir, force)
    check_store(camp, out_dir, new)
    shared = pool
    if shared is not None:
        workers, dask = shared.workers, shared.dask
    if dask is not None or (workers or cores()) > 1:
        from ..control.plugins import check_sendable

        check_sendable(camp.plugins)  # a run-time controller must reach the workers (before any work)
    if shared is not None:
        pool = None
    else:
        pool = _executor(workers, dask) if dask is not None else None  # an unreachable scheduler fails before the store
    fresh = Store.recorded_hash(out_dir) != camp.hash  # this call creates the store
    made = [p for p in [Path(out_dir), *Path(out_dir).parents] if not p.exists()]  # directories it creates
    st = open_store(camp, out_dir, new=new)
    refused = False
    try:
        done = st.done()
        todo = [k for k in range(camp.size) if k not in done]
        n_done = len(done)
        if progress is not None:
            progress(n_done, camp.size)
        flown = 0
        h = camp.hash

        def commit(rows):
            nonlocal n_done, flown
            st.add(rows)
            n_done += len(rows)
            flown += len(rows)
            if progress is not None:
                progress(n_done, camp.size)

        stop = None  # (reason, exit status)
        with terminate_as_interrupt():  # SIGTERM (kill, timeout) stops the run as Ctrl-C does
            try:
                if todo and dask is None and (workers or cores()) == 1:
                    for ks in _chunks(todo, chunk or LOCAL_CHUNK):
                        commit(fly_chunk(camp, ks, h))
                elif todo and shared is not None:
                    stop = _run_pool(camp, todo, h, commit, shared.executor(), chunk, dask, keep=True)
                elif todo:
                    if pool is None:
                        from .._jit import warm

                        warm()  # compile what is missing once, on every core, before the workers load it
                        pool = _executor(workers, None)
                    ready, pool = pool, None  # _run_pool shuts it down
                    stop = _run_pool(camp, todo, h, commit, ready, chunk, dask)
            except KeyboardInterrupt as err:  # Ctrl-C or SIGTERM outside the pool's loop (starting it)
                stop = stop or (signal_name(err), exit_status(err))
            except InputError:
                refused = True  # a flight the checks before the run could not see (check_flights)
                raise
        return RunOutcome(camp.size, n_done, flown, stop is not None, time.perf_counter() - t0,
                          *(stop or ("", 0)))
    finally:
        st.close()
        if refused and fresh:  # a refused campaign leaves no store behind
            path = store_path(out_dir)
            for suffix in ("", "-wal", "-shm"):
                Path(str(path) + suffix).unlink(missing_ok=True)
            for d in made:  # innermost first, only if empty
                try:
                    d.rmdir()
                except OSError:
                    break
        if pool is not None:
            pool[0].shutdown(wait=False)
            if pool[1] is not None:
                pool[1].close()


def _executor(workers, dask):
    if dask is not None:
        try:
            from distributed import Client
        except ImportError:
            raise InputError("--dask: needs dask.distributed: pip install 'fxtquad[dask]'") from None
        try:
            client = Client(dask, timeout=DASK_TIMEOUT)
        except (OSError, TimeoutError, ValueError) as err:
            raise InputError(f"--dask: cannot reach the scheduler at {dask}: {err}") from None
        return client.get_executor(), client, len(client.scheduler_info().get("workers", {})) or 1
    n = local_workers(workers)  # never more processes than cores (-j 1000 on two cores: two)
    # the forkserver imports this module once and every worker forks from it; workers die
    # with this process whatever kills it, and leave Ctrl-C and SIGTERM to it (fxtquad.lifeline)
    return process_pool(n, preload=[__name__]), None, n


class WorkerPool:
    """Worker processes (or a Dask client) kept across several :func:`run_campaign` calls.

    A bench flies its cells and then round after round of stress values, each round decided by
    the one before; one pool serves them all, so the workers start and load the compiled
    kernels once (tuning's :class:`~fxtquad.tuning.evaluate.Evaluator` keeps one across its
    trials). Use as a context manager; it starts on first use (``warm``: compiling every kernel
    first, on every core). ``workers=1`` (no Dask) flies in the calling process and starts nothing.
    """

    def __init__(self, workers: int | None = None, dask: str | None = None, warm: bool = True):
        self.workers, self.dask, self.warm = workers, dask, warm
        self._pool = None

    @property
    def local(self) -> bool:
        """Whether flights fly in this process (one worker, no Dask)."""
        return self.dask is None and (self.workers or cores()) == 1

    def executor(self):
        """``(executor, client, n)``, started (and the kernels compiled) on first call."""
        if self._pool is None:
            if self.dask is None and self.warm:
                from .._jit import warm

                warm()  # compile what is missing once, on every core, before the workers load it
            self._pool = _executor(self.workers, self.dask)
        return self._pool

    def close(self) -> None:
        """Shut the workers down."""
        if self._pool is not None:
            ex, client, _ = self._pool
            self._pool = None
            if client is None:
                ex.shutdown(wait=True, cancel_futures=True)
            else:  # Dask's executor has no cancel_futures; closing the client ends its work
                ex.shutdown(wait=False)
                client.close()

    def __enter__(self):
        if self.dask is not None:
            self.executor()  # an unreachable scheduler fails now, before any work
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _run_pool(camp, todo, h, commit, pool, chunk, dask, keep: bool = False):
    """Fly ``todo`` on the pool, committing each chunk; ``None``, or ``(reason, exit status)`` if stopped.

    ``keep``: the pool belongs to the caller (:class:`WorkerPool`) and stays up."""
    from concurrent.futures.process import BrokenProcessPool

    ex, client, n = pool
    if chunk is None:
        chunk = DASK_CHUNK if dask is not None else max(1, min(LOCAL_CHUNK, math.ceil(len(todo) / (4 * n))))
    pending = _chunks(todo, chunk)[::-1]
    window = n + 1  # chunks in flight: every worker busy plus one queued, few to wait for on Ctrl-C
    running = set()
    stop = None
    try:
        while pending or running:
            try:
                while pending and len(running) < window and stop is None:
                    with deferred_interrupts():  # a submit may start a worker: never cut that in half
                        running.add(ex.submit(fly_chunk, camp, pending.pop(), h))
                if not running:
                    break
                finished, running = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                for fut in finished:
                    commit(fut.result())
            except KeyboardInterrupt as err:
                if stop is None:
                    stop = (signal_name(err), exit_status(err))
                pending = []
                for fut in list(running):
                    if fut.cancel():  # not started yet: nothing to wait for
                        running.discard(fut)
            except BrokenProcessPool:  # a worker was killed (the OOM killer, kill -9): keep what is stored
                stop = ("a worker process died (killed by a signal or out of memory); the chunks it held "
                        "are not stored", 1)
                pending, running = [], set()
    finally:
        if keep:
            cf.wait(running)  # nothing of this call left running on the caller's pool
        elif client is None:
            ex.shutdown(wait=True, cancel_futures=True)
        else:  # Dask's executor takes no cancel_futures
            ex.shutdown(wait=True)
        if client is not None and not keep:
            client.close()
    return stop


__all__ = ["run_campaign", "replay", "replay_flight", "Replay", "WorkerPool", "fly_or_refuse", "REFUSED", "same_value",
           "fly_sample", "fly_chunk", "open_store", "load_stored_campaign", "stored_rows", "RunOutcome",
           "STORE_NAME"]
