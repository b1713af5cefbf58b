"""Stress tests: the largest value of one quantity at which every sample still succeeds.

For each stress test and vehicle the quantity lives on a grid ``lo + n * resolution``,
``n = 0 .. N`` (``N = floor((hi - lo) / resolution)``). A value *passes* when every one of
its samples succeeds (the suite's success rule, :func:`fxtquad.bench.score.success`).
The search keeps a bracket ``[a, b]`` of grid indices, ``a`` passing and ``b`` failing:

1. round 0 flies both ends, ``n = 0`` and ``n = N``. If ``0`` fails the margin is below the
   range (``status = "fails at lo"``); if ``N`` passes it is at least ``hi``
   (``"above range"``); otherwise the bracket is ``[0, N]``;
2. each further round flies ``points`` values evenly inside the bracket (one: bisection;
   three: the bracket shrinks four-fold per round); the new ``b`` is the smallest failing
   value, the new ``a`` the largest passing value below it;
3. it stops when ``b - a = 1``: the margin is ``lo + a * resolution``, resolved to one
   grid step, and the flights at ``a`` (passing) and ``b`` (failing) are the bracketing
   flights, each an id that ``fxtquad bench replay`` flies again.

Every value is flown with the same samples (the same seeds), so the search compares the
controller with itself; a non-monotone result (a pass above a failure) is kept in the
record (``flown``) and does not move the bracket above the smallest failure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class Search:
    """The state of one stress search (one stress test, one vehicle).

    Attributes
    ----------
    stress : str
    vehicle : str
    lo, resolution : float
        The grid: value ``lo + n * resolution``.
    n_max : int
        N, the grid's last index.
    points : int
        Values per round inside the bracket.
    results : dict
        Grid index -> whether every sample succeeded (after a round is flown).
    rounds : int
        Rounds flown.
    """

    stress: str
    vehicle: str
    lo: float
    resolution: float
    n_max: int
    points: int
    results: dict = field(default_factory=dict)
    rounds: int = 0

    def value(self, n: int) -> float:
        """The quantity at grid index ``n``."""
        return self.lo + n * self.resolution

    @property
    def bracket(self) -> tuple | None:
        """``(a, b)``: the largest passing index below the smallest failing one, and that one;
        None before round 0 or when an end decides it."""
        if 0 not in self.results or self.n_max not in self.results:
            return None
        if not self.results[0] or self.results[self.n_max]:
            return None
        b = min(n for n, ok in self.results.items() if not ok)
        a = max(n for n, ok in self.results.items() if ok and n < b)
        return a, b

    @property
    def status(self) -> str:
        """``"pending"``, ``"fails at lo"``, ``"above range"`` or ``"bracketed"``."""
        if 0 not in self.results or self.n_max not in self.results:
            return "pending"
        if not self.results[0]:
            return "fails at lo"
        if self.results[self.n_max]:
            return "above range"
        a, b = self.bracket
        return "bracketed" if b - a <= 1 else "pending"

    def next_points(self) -> list[int]:
        """Grid indices the next round flies (empty when the search is over)."""
        if 0 not in self.results or self.n_max not in self.results:
            return sorted({0, self.n_max} - set(self.results))
        if self.status != "pending":
            return []
        a, b = self.bracket
        out = []
        for j in range(1, self.points + 1):
            n = a + int(round(j * (b - a) / (self.points + 1)))
            if a < n < b and n not in self.results and n not in out:
                out.append(n)
        return out

    @property
    def margin(self) -> float | None:
        """The margin: the passing end of the bracket, ``hi`` when above range, None when it fails at lo."""
        st = self.status
        if st == "fails at lo" or st == "pending":
            return None
        if st == "above range":
            return self.value(self.n_max)
        return self.value(self.bracket[0])


def searches(suite, vehicles, quick: bool) -> list[Search]:
    """One fresh :class:`Search` per stress test and vehicle, in suite order."""
    out = []
    for st in suite.stress.values():
        res = st.quick_resolution if quick else st.resolution
        n_max = int(math.floor((st.hi - st.lo) / res + 1e-9))
        for v in vehicles:
            out.append(Search(st.name, v, st.lo, res, n_max, st.points))
    return out


__all__ = ["Search", "searches"]
