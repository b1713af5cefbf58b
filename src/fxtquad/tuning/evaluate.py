"""Flying a gain set on a list of flights: through the batch engine, on this process or a pool.

A trial's flights are independent; :class:`Evaluator` spreads them over the campaign runner's
worker pool (local processes or Dask, :class:`fxtquad.campaign.runner.WorkerPool`: the same pool,
so its workers die with their command whatever kills it, :mod:`fxtquad.lifeline`) in chunks
balanced by steps, each chunk one :func:`~fxtquad.simulation.batch.fly_batch` call. A flight's
numbers do not depend on the flights batched with it, so a trial costs the same, bit for bit,
with one worker, two, or Dask.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..campaign.flightset import REFUSED  # a flight the law refused to fly: a failed flight

#: The indicators kept of every flight (the objective's cost and constraints are added).
KEPT = ("position_rms", "position_rms_after", "max_position_error", "saturation_share", "infeasible_command_share",
        "max_tilt", "failed", "survival_time")


@dataclass(frozen=True)
class FlightOutcome:
    """One flight of a trial: its status, steps flown and the indicators kept [SI]."""

    status: str
    steps: int
    metrics: dict
    wall_time: float




def fly_flights(controller: str, gains: dict, scenarios, keep=KEPT) -> list[FlightOutcome]:
    """Fly ``scenarios`` with ``controller`` and ``gains`` (a complete or partial gains table) in one batch.

    Module-level, so a worker process can run it; returns only the indicators in ``keep``. A
    flight whose wiring the law refuses (an :class:`~fxtquad.errors.InputError` for these gains
    on that flight's vehicle) is returned with status :data:`REFUSED`, 0 steps and NaN indicators.
    """
    from ..campaign.runner import fly_or_refuse
    from ..control import make_controller
    from ..errors import InputError

    ctrl = make_controller(controller, gains)
    res = fly_or_refuse([(sc, ctrl) for sc in scenarios])
    return [FlightOutcome(REFUSED, 0, {k: float("nan") for k in keep}, 0.0) if isinstance(r, InputError) else
            FlightOutcome(r.status.value, r.steps, {k: r.metrics[k] for k in keep}, r.wall_time) for r in res]


def balance(steps, n: int) -> list[list[int]]:
    """Indices of flights split into at most ``n`` chunks with nearly equal total steps (longest first)."""
    order = sorted(range(len(steps)), key=lambda i: (-steps[i], i))
    bins = [[] for _ in range(max(1, min(n, len(steps))))]
    load = [0] * len(bins)
    for i in order:
        b = load.index(min(load))
        bins[b].append(i)
        load[b] += steps[i]
    return [sorted(b) for b in bins if b]


class Evaluator:
    """Flies gain sets on flights, in this process (``workers=1``) or on a pool.

    Use as a context manager; the pool is started on first use and shut down at the end.

    Parameters
    ----------
    workers : int, optional
        Local processes (default: every core); 1 flies in this process. Ignored with ``dask``.
    dask : str, optional
        Address of a ``dask.distributed`` scheduler.
    """

    def __init__(self, workers: int | None = None, dask: str | None = None):
        from .._parallel import local_workers
        from ..campaign.runner import WorkerPool

        self.workers = local_workers(workers)  # never more processes than cores
        self.dask = dask
        self._pool = WorkerPool(self.workers, dask, warm=False)

    def __enter__(self):
        self._pool.__enter__()  # an unreachable scheduler fails now, before any work
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def _start(self):
        return self._pool.executor()

    @property
    def size(self) -> int:
        """Number of workers flights are spread over."""
        if self.dask is None:
            return self.workers
        return self._start()[2]

    def fly(self, controller: str, gains: dict, scenarios, keep=KEPT) -> list[FlightOutcome]:
        """Fly every scenario with the gain set; outcomes in scenario order."""
        scenarios = list(scenarios)
        if self.dask is None and self.workers == 1:
            return fly_flights(controller, gains, scenarios, keep)
        from ..lifeline import deferred_interrupts

        ex, _, n = self._start()
        chunks = balance([sc.n_steps for sc in scenarios], n)
        with deferred_interrupts():  # a submit may start a worker: never cut that in half
            futs = [ex.submit(fly_flights, controller, gains, [scenarios[i] for i in c], keep) for c in chunks]
        out: list = [None] * len(scenarios)
        try:
            for c, fut in zip(chunks, futs):
                for i, r in zip(c, fut.result()):
                    out[i] = r
        except BaseException:
            for fut in futs:
                fut.cancel()
            raise
        return out

    def close(self):
        """Shut the pool down (its workers exit)."""
        self._pool.close()


__all__ = ["Evaluator", "FlightOutcome", "KEPT", "REFUSED", "balance", "fly_flights"]
