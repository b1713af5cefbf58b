"""Which ids are flights of a suite, and which of them a bench flew (``fxtquad bench replay``).

:meth:`fxtquad.bench.suite.Suite.job` builds the job an id *spells*; :func:`suite_job` also
checks that the suite *has* it, so that an id can name only a flight that ``bench run``,
``tune`` or the stress search could fly:

* ``split/task/vehicle/condition/i``: the split, task, vehicle and condition exist and
  ``0 <= i < samples`` of the condition (``test/hover/crazyflie/nominal/99`` is refused
  when the condition has one sample);
* ``split/stress/NAME/vehicle/value/i``: ``value`` is a point of the stress test's grid
  (``lo + n * resolution``, or of its ``--quick`` grid, within ``[lo, hi]``) and
  ``0 <= i < samples``;
* the id is written as the suite writes it (``.../01`` or ``.../1.50`` are not ids).

:func:`not_flown_reason` says why a valid id is missing from a bench's stores (its split,
its condition or task outside ``--quick``, a stress value the search did not reach).
"""

from __future__ import annotations

import math

from ..errors import InputError


def _on_grid(value: float, lo: float, hi: float, res: float) -> bool:
    n_max = int(math.floor((hi - lo) / res + 1e-9))
    n = round((value - lo) / res)
    return 0 <= n <= n_max and lo + n * res == value


def suite_job(suite, job_id: str, controller: str, gains=None):
    """The job ``job_id`` names in ``suite``, refused unless the suite has that flight (module docstring).

    Raises
    ------
    InputError
        One line naming what is not the suite's (``sample: ...``).
    """
    from ..scenario.suite import _num  # how ids write a stress value

    try:
        job = suite.job(job_id, controller, gains)  # the id's syntax, its names
    except InputError as err:
        msg = str(err)
        raise InputError(msg if msg.startswith("sample: ") else f"sample: {job_id!r}: {msg}") from None
    if job.stress is not None:
        st = suite.stress[job.stress]
        n = max(st.samples, st.quick_samples)
        if not (math.isfinite(job.value)
                and any(_on_grid(job.value, st.lo, st.hi, r) for r in (st.resolution, st.quick_resolution))):
            raise InputError(f"sample: {job_id!r}: {job.value!r} is not a value stress test {st.name!r} flies "
                             f"(lo {st.lo:g} + n x {st.resolution:g} up to {st.hi:g})")
        canon = f"{job.split}/stress/{st.name}/{job.vehicle}/{_num(job.value)}/{job.sample}"
        what = f"stress test {st.name!r}"
    else:
        c = suite.conditions[job.condition]
        n = max(c.samples, c.quick_samples)
        canon = f"{job.split}/{job.task}/{job.vehicle}/{c.name}/{job.sample}"
        what = f"condition {c.name!r}"
    if not 0 <= job.sample < n:
        raise InputError(f"sample: {job_id!r}: {what} of suite {suite.name} has {n} sample(s) "
                         f"(0..{n - 1}), not {job.sample}")
    if job_id != canon:
        raise InputError(f"sample: {job_id!r} is not written as suite {suite.name} writes its ids ({canon!r})")
    return job


def not_flown_reason(suite, job, spec: dict) -> str:
    """Why a bench (its ``bench.json`` ``spec``) holds no row for the valid ``job``: one clause."""
    from .run import SPLIT

    quick = bool(spec.get("quick"))
    if job.split != SPLIT:
        return f"it is a {job.split}-split flight (tune flies those); a bench flies the {SPLIT} split"
    if job.stress is None:
        c = suite.conditions[job.condition]
        if quick and (not c.quick or job.task not in suite.quick_tasks or job.vehicle not in suite.quick_vehicles
                      or job.sample >= c.quick_samples):
            return "it is outside the --quick subset this bench flew"
        return "this bench has not flown it yet (interrupted?)"
    if quick and job.vehicle not in suite.quick_vehicles:
        return "its vehicle is outside the --quick subset this bench flew"
    return "the stress search of this bench did not fly that value"


__all__ = ["not_flown_reason", "suite_job"]
