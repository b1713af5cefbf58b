"""The benchmark: ``fxtquad bench``, one scorecard for any controller (docs/benchmark.md).

The suite is versioned data (:func:`load_suite`, ``scenario/data/suites/fxtquad-2.toml``; the
suites live with the scenarios, :mod:`fxtquad.scenario.suite`, below the bench and the tuner): tasks,
vehicles, conditions with their seeds, a ``train``/``test`` split, and stress tests whose
margins are found by bisection. Its flights go through the campaign runner (processes or
Dask, a kill-safe store) and the batch engine.

From Python (the same objects as the CLI)::

    from fxtquad.bench import load_suite, fly_jobs
    suite = load_suite("fxtquad-2")
    jobs = suite.jobs("train", "pid", gains={"kp_xy": 1.5})       # the tuner's training set
    rows = fly_jobs(jobs, "out/trial-0")                           # job id -> store row
    ok = [success(rows[j.id], needs_recovery(suite, j.task, j.condition)) for j in jobs]

    from fxtquad.bench import run_bench
    run_bench("fxt-ibs", "out/bench-fxt-ibs")                      # scorecard.json/.md/.html
"""

from .flights import fly_jobs
from .run import read_scorecard, run_bench
from .score import needs_recovery, success
from .suite import DEFAULT_SUITE, SPLITS, Job, Suite, load_suite, shipped_suites

__all__ = ["DEFAULT_SUITE", "SPLITS", "Job", "Suite", "load_suite", "shipped_suites", "fly_jobs", "run_bench",
           "read_scorecard", "success", "needs_recovery"]
