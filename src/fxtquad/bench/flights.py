"""Suite jobs through the campaign runner: processes or Dask, chunks committed to a kill-safe store.

:class:`JobSet` is a list of :class:`~fxtquad.bench.suite.Job` as the runner
(:func:`fxtquad.campaign.runner.run_campaign`) sees a campaign: ``size``, ``hash`` and
``sample(k)`` (flight ``k`` of the list, rebuilt from the suite and its job id in the
worker, so only the ids travel), plus what the store records. Flight ``k`` is flown by the
batch engine (:func:`fxtquad.simulation.batch.fly_batch`) like any campaign flight, and its
row holds the job id (``grid``), its draws (``params``) and its scenario seed. Killed and
started again on the same directory, the runner flies only the missing flights; the numbers
do not depend on the number of workers or the executor.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import tempfile
from dataclasses import dataclass
from functools import cached_property

from ..errors import InputError


@dataclass(frozen=True)
class JobSet:
    """Jobs of one suite, in order, as the campaign runner flies them (module docstring).

    Attributes
    ----------
    suite : Suite
    entries : tuple of (str, str, int)
        ``(job id, controller, index into gains)`` per flight.
    gains : tuple of tuple
        The distinct gain sets (``(name, value)`` pairs) the flights use.
    name : str
        What the store calls this set of flights.
    plugins : tuple
        ``(name, factory)`` of the controllers registered in this process only (plugins), sent
        to worker processes (the campaign runner adopts them there).
    """

    suite: object
    entries: tuple
    gains: tuple
    name: str = "bench"
    plugins: tuple = ()
    #: FlightSet rule 6: a flight the law refuses is a failed flight (status ``refused``).
    refusals: str = "fail"

    @classmethod
    def of(cls, jobs, name: str = "bench") -> "JobSet":
        """The job set of ``jobs`` (all of one suite)."""
        jobs = list(jobs)
        if not jobs:
            raise InputError("jobs: nothing to fly")
        suite = jobs[0].suite
        if any(j.suite is not suite and j.suite.hash != suite.hash for j in jobs):
            raise InputError("jobs: every job must come from the same suite")
        gains, index, entries = [], {}, []
        for j in jobs:
            if j.gains not in index:
                index[j.gains] = len(gains)
                gains.append(j.gains)
            entries.append((j.id, j.controller, index[j.gains]))
        ids = [e[0] for e in entries]
        if len(set(ids)) != len(ids):
            raise InputError("jobs: a job appears twice")
        from ..control.plugins import check_sendable, plugin_factories

        plugins = plugin_factories(dict.fromkeys(e[1] for e in entries))
        check_sendable(plugins)
        return cls(suite, tuple(entries), tuple(gains), name, plugins)

    # what the campaign runner reads --------------------------------------------------------
    @property
    def size(self) -> int:
        """Number of flights."""
        return len(self.entries)

    @property
    def controllers(self) -> tuple:
        """The controllers, in order of first appearance."""
        return tuple(dict.fromkeys(c for _, c, _ in self.entries))

    @cached_property
    def data(self) -> dict:
        """What the store records: the suite's identity and every flight's id, controller and gains."""
        return {"bench": {"suite": self.suite.name, "suite_hash": self.suite.hash, "name": self.name,
                          "gains": [dict(g) for g in self.gains], "flights": [list(e) for e in self.entries]}}

    @cached_property
    def hash(self) -> str:
        """SHA-256 of :attr:`data` (the suite's hash, the ids, controllers and gains)."""
        return hashlib.sha256(json.dumps(self.data, sort_keys=True, default=str).encode()).hexdigest()

    @cached_property
    def base(self):
        """A nominal scenario (the store records one; every flight's own scenario is rebuilt from its id)."""
        from ..scenario.config import parse_scenario

        return parse_scenario({"reference": {"kind": "hover"}}, base_dir=self.suite.base_dir)

    def decode(self, k: int) -> tuple:
        """``(controller index, 0, k)`` of flight ``k``."""
        if not 0 <= k < self.size:
            raise InputError(f"--sample: {k} is not a flight of this set (0..{self.size - 1})")
        return self.controllers.index(self.entries[k][1]), 0, k

    def job(self, k: int):
        """The :class:`~fxtquad.bench.suite.Job` of flight ``k``."""
        job_id, controller, g = self.entries[k]
        return self.suite.job(job_id, controller, dict(self.gains[g]))

    def sample(self, k: int):
        """Flight ``k`` as a campaign :class:`~fxtquad.campaign.spec.Sample` (scenario built here)."""
        from ..campaign.spec import Sample

        self.decode(k)
        j = self.job(k)
        return Sample(k, j.controller, 0, {"job": j.id}, j.draws, j.seed, j.scenario)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM stopped :func:`fly_jobs` after committing the chunks in flight (``outcome``)."""

    def __init__(self, outcome):
        super().__init__(getattr(outcome, "reason", "") or "interrupted")
        self.outcome = outcome


def run_jobs(jobs, out_dir, *, workers: int | None = None, dask: str | None = None, progress=None,
             name: str = "bench", pool=None):
    """:func:`fly_jobs` into ``out_dir``, also returning the runner's outcome (``(rows, outcome)``);
    ``pool``: a :class:`~fxtquad.campaign.runner.WorkerPool` kept across calls."""
    from ..campaign.runner import run_campaign
    from ..campaign.store import Store

    js = JobSet.of(jobs, name)
    outcome = run_campaign(js, out_dir, workers=workers, dask=dask, progress=progress, pool=pool)
    if outcome.interrupted:
        raise Interrupted(outcome)
    st = Store.open(out_dir)
    try:
        stored = {r["sample"]: r for r in st.rows()}
    finally:
        st.close()
    return {js.entries[k][0]: stored[k] for k in range(js.size)}, outcome


def fly_jobs(jobs, out_dir=None, *, workers: int | None = None, dask: str | None = None, progress=None,
             name: str = "bench") -> dict:
    """Fly suite jobs through the campaign runner; their store rows by job id.

    Parameters
    ----------
    jobs : sequence of Job
        From :meth:`Suite.jobs` / :meth:`Suite.stress_jobs` (one suite).
    out_dir : str or Path, optional
        Directory of the store (``campaign.sqlite``): flights already stored there are not
        flown again, so a killed call resumes. None: a temporary directory, removed after.
    workers : int, optional
        Local processes (default: all cores; 1 flies in this process).
    dask : str, optional
        Address of a ``dask.distributed`` scheduler.
    progress : callable, optional
        ``progress(done, total)`` after each committed chunk.
    name : str
        The store's name for this set of flights.

    Returns
    -------
    dict
        Job id -> the flight's store row (``status``, ``message``, ``seed``, every metric of
        :func:`fxtquad.metrics.compute_metrics`, ``wall_time`` ...), in job order.

    Raises
    ------
    Interrupted
        Ctrl-C or SIGTERM stopped the run (what is committed stays; call again to resume).
    InputError
        A job that cannot fly, or a directory holding a different set of flights.
    """
    tmp = None
    if out_dir is None:
        tmp = out_dir = tempfile.mkdtemp(prefix="fxtquad-jobs-")
    try:
        return run_jobs(jobs, out_dir, workers=workers, dask=dask, progress=progress, name=name)[0]
    finally:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)


__all__ = ["JobSet", "Interrupted", "fly_jobs", "run_jobs"]
