"""The ``FlightSet`` protocol: what the campaign runner runs.

:func:`fxtquad.campaign.runner.run_campaign` flies any object with these members into a
kill-safe store, on local processes or a Dask cluster. A campaign file
(:class:`fxtquad.campaign.spec.Campaign`) and a benchmark's jobs
(:class:`fxtquad.bench.flights.JobSet`) implement it; a tuning trial flies without a store
(:class:`fxtquad.tuning.evaluate.Evaluator`) but refuses flights by the same rule 6
(:func:`fxtquad.campaign.runner.fly_or_refuse`). The rules, numbered as the runner relies on them:

1. ``size`` flights, numbered ``0 .. size - 1``; ``sample(k)`` rebuilds flight ``k`` from the
   set alone (in a worker process: only the set and ``k`` travel), the same flight on every call;
2. ``hash`` changes whenever any flight would: a store holding another hash is refused;
3. ``data`` (JSON-able) and ``base`` (a :class:`~fxtquad.scenario.Scenario`) are what the store
   records (``name`` is its label);
4. ``controllers`` lists the controller names in flight order of first appearance, and
   ``decode(k)`` gives ``(controller index, point, sample)`` of flight ``k``, the numbers its
   store row carries (and that :func:`~fxtquad.campaign.runner.stored_rows` checks);
5. ``plugins`` holds ``(name, factory)`` of the controllers registered in this process only,
   adopted by each worker before it flies;
6. ``refusals``: ``"raise"`` (a flight whose law refuses its gains on its vehicle stops the run,
   a campaign's rule: bad input) or ``"fail"`` (it is stored as a failed flight with status
   ``refused`` and the law's one-line reason, a benchmark's rule: a cell a gain set cannot fly
   is a failed cell, never an aborted scorecard).

``tests/test_flightset.py`` runs every implementation through these rules.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

#: ``FlightSet.refusals`` values.
REFUSALS = ("raise", "fail")
#: Status of a flight whose law refused its gains on its vehicle (rule 6, ``refusals = "fail"``), e.g. a
#: ``-sat`` law's ``thrust_share`` that leaves no upward acceleration: a failed flight.
REFUSED = "refused"


@runtime_checkable
class FlightSet(Protocol):
    """What :func:`~fxtquad.campaign.runner.run_campaign` flies (module docstring, rules 1-6)."""

    name: str
    refusals: str

    @property
    def size(self) -> int:
        """Number of flights."""

    @property
    def hash(self) -> str:
        """SHA-256 of everything that decides the flights."""

    @property
    def data(self) -> dict:
        """What the store records about the set (JSON-able)."""

    @property
    def base(self):
        """A base scenario the store records."""

    @property
    def controllers(self) -> tuple:
        """Controller names, in order of first appearance."""

    @property
    def plugins(self) -> tuple:
        """``(name, factory)`` of run-time controllers, for worker processes."""

    def sample(self, k: int):
        """Flight ``k`` as a :class:`~fxtquad.campaign.spec.Sample` (scenario built here)."""

    def decode(self, k: int) -> tuple:
        """``(controller index, point, sample)`` of flight ``k``."""


__all__ = ["FlightSet", "REFUSALS", "REFUSED"]
