"""The fixed-time check that can fail: settling time against initial error over several decades.

A law is fixed-time when its settling time is bounded by a constant, whatever the initial
error. Settling under a bound over a handful of errors proves nothing: an exponentially
stable law (PID, a linear reaching law) also settles quickly from moderate errors. What
tells them apart is the *growth* of the settling time with the error: for an exponential
law it grows by a constant ``ln(10) / lambda`` per decade of initial error, for ever; for a
fixed-time law the increments shrink to zero (for the ``|z|^(3/2)`` term the time from e0
to a ball is ``2 / (k2 sqrt(e_ball)) - 2 / (k2 sqrt(e0))``, bounded; each decade adds
``1/sqrt(10)`` of the last).

Two loops are checked, with every controller:

* **attitude** -- where a bound can hold: the yaw channel, which is decoupled from the
  position loop on eq. 6 (``Jx = Jy``, level hover: the thrust stays vertical whatever the
  yaw), flown on the ideal-motor vehicle from initial yaw-rate errors of :data:`ATT_E0`
  [rad/s] (three decades), without the angle's wrap-around entering the measure: the settling
  time is the time after which ``|psi'| <= ATT_BALL`` for good (the deceleration phase; the
  largest rate any law commands to correct a yaw error of pi is below this ball).
* **position** -- the existing 0.1-100 m check (:func:`fxtquad.experiments.paper.run_fixed_time`):
  with a tilt limit and no thrust reversal, every law's settling time grows with the error
  once those limits bind (a 70 deg tilt gives at most g tan 70 deg sideways, braking a climb is
  limited by gravity), so no verdict "fixed-time" is possible there and the curve says so.

Verdict (:class:`Verdict`), per controller and loop, from the curve ``T(e0)``:

* ``FIXED_TIME``: every flight settles, every settling time is within the law's stated
  bound (if it states one), and the last decade adds at most :data:`SHRINK` of what the
  first decade added (increments shrinking, not constant).
* ``GROWS``: every flight settles but the increments do not shrink (an asymptotic law, or one
  whose limits bind): the growth per decade over the last decade is reported.
* ``EXCEEDS_BOUND``: a settling time above the law's own stated bound (the claim fails).
* ``FAILS``: a flight does not settle in the flown time, or diverges (the sampled loop at
  dt = 1 ms has a largest rate it can handle: the check reports where).
"""

from __future__ import annotations

import enum
import math

import numpy as np

#: Initial yaw-rate errors of the attitude check [rad/s].
ATT_E0 = (1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5)
#: The rate ball the attitude check settles into [rad/s] (above any rate a law commands to
#: correct a yaw error of pi with the default gains: fxt-ibs about 22 rad/s).
ATT_BALL = 50.0
#: Length of each attitude flight [s].
ATT_DURATION = 10.0
#: A decade's increment at most this fraction of the first decade's counts as shrinking.
SHRINK = 0.25


class Verdict(str, enum.Enum):
    """The outcome of the check for one controller and loop (module docstring)."""

    FIXED_TIME = "fixed-time in the tested range"
    GROWS = "grows with the initial error"
    EXCEEDS_BOUND = "exceeds its stated bound"
    FAILS = "does not settle"


def _decade_increments(e0, ts):
    """(first decade's increment, last decade's increment) of T over log10(e0) [s per decade]."""
    x = np.log10(np.asarray(e0, float))
    t = np.asarray(ts, float)
    first = np.interp(x[0] + 1.0, x, t) - t[0]
    last = t[-1] - np.interp(x[-1] - 1.0, x, t)
    return float(first), float(last)


def judge(e0, times, bound: float | None = None) -> dict:
    """The verdict on one curve (module docstring).

    Parameters
    ----------
    e0 : sequence of float
        Initial errors, increasing, spanning at least two decades.
    times : sequence of float
        Settling times [s]; ``inf`` where a flight did not settle (or diverged).
    bound : float, optional
        The law's stated settling-time bound [s] (None: it states none).

    Returns
    -------
    dict
        ``verdict`` (:class:`Verdict`), ``first_decade`` and ``last_decade`` increments [s],
        ``worst`` [s], ``bound``, ``settles_up_to`` (the largest initial error up to which every
        flight settled; None if the smallest did not).
    """
    ts = [float(t) for t in times]
    upto = None  # the largest initial error up to which every flight settled
    for e, t in zip(e0, ts):
        if not math.isfinite(t):
            break
        upto = float(e)
    out = {"bound": bound, "worst": max(ts), "first_decade": None, "last_decade": None, "settles_up_to": upto}
    if not all(math.isfinite(t) for t in ts):
        return out | {"verdict": Verdict.FAILS}
    first, last = _decade_increments(e0, ts)
    out |= {"first_decade": first, "last_decade": last}
    if bound is not None and max(ts) > bound:
        return out | {"verdict": Verdict.EXCEEDS_BOUND}
    shrinking = last <= SHRINK * max(first, 0.0) or last <= 1e-3  # 1 ms: a step of the loop
    return out | {"verdict": Verdict.FIXED_TIME if shrinking else Verdict.GROWS}


def attitude_settling(result, ball: float = ATT_BALL) -> float:
    """Time after which ``|psi'| <= ball`` for the rest of the flight [s]; inf if never (or not completed)."""
    from ..metrics import settling_time

    if result.status.value != "completed":
        return math.inf
    return settling_time(result.t, result.column("dpsi"), ball)


def attitude_rows(names, dt: float = 1e-3, duration: float = ATT_DURATION, e0s=ATT_E0, log_dt: float = 1e-4,
                  on_result=None) -> list[dict]:
    """Fly the attitude check's flights (module docstring) at step ``dt`` [s] for ``duration`` [s].

    Parameters
    ----------
    names : sequence of str
        Registered controllers (default gains).
    dt : float
        Integration step and controller period [s].
    duration : float
        Length of each flight [s].
    e0s : sequence of float
        Initial yaw-rate errors [rad/s].
    log_dt : float
        Logged resolution [s] (a row every ``max(1, round(log_dt/dt))`` steps; the settling time's resolution).
    on_result : callable, optional
        Called once per finished flight (progress).

    Returns
    -------
    list of dict
        ``controller, e0, dt, settling_time, status, fail_time`` per flight, in ``names`` x ``e0s`` order.
    """
    from .._parallel import fork_map
    from ..scenario import load_scenario
    from ..simulation import simulate

    every = max(1, int(round(log_dt / dt)))
    base = load_scenario("hover").with_changes(scenario={"name": "fixed-time-attitude", "duration": float(duration),
                                                         "dt": float(dt)}, output={"log_every": every})

    def fly(job):
        name, e0 = job
        r = simulate(base.with_changes(initial={"position": [0.0, 0.0, 0.0], "rates": [0.0, 0.0, float(e0)]}), name)
        return {"controller": name, "e0": e0, "dt": dt, "settling_time": attitude_settling(r), "status": r.status.value,
                "fail_time": r.fail_time}

    return fork_map(fly, [(n, e0) for n in names for e0 in e0s], on_result=on_result)


def run_attitude_check(progress, names, t_max: dict | None = None) -> dict:
    """Fly the attitude check (module docstring) for every controller in ``names``.

    Parameters
    ----------
    progress : progress reporter (:mod:`.progress`)
    names : sequence of str
        Registered controllers.
    t_max : dict, optional
        Stated yaw-channel bound per controller [s] (default: the fxt laws' Lemma 1 bound).

    Returns
    -------
    dict
        ``rows`` (controller, e0, settling_time, status, fail_time), ``verdicts`` per controller,
        and the check's constants.
    """
    from .._parallel import fork_map
    from ..control import make_controller
    from ..control.fxt import FxtGains, settling_bound
    from ..scenario import load_scenario
    from ..simulation import simulate

    if t_max is None:
        t_max = {}
        for n in names:
            g = getattr(make_controller(n), "gains", None)
            if isinstance(g, FxtGains):
                t_max[n] = settling_bound(g)["yaw"]
    base = load_scenario("hover").with_changes(scenario={"name": "fixed-time-attitude", "duration": ATT_DURATION},
                                               output={"log_every": 1})

    def fly(job):
        name, e0 = job
        r = simulate(base.with_changes(initial={"position": [0.0, 0.0, 0.0], "rates": [0.0, 0.0, float(e0)]}), name)
        return {"controller": name, "e0": e0, "settling_time": attitude_settling(r), "status": r.status.value,
                "fail_time": r.fail_time}

    jobs = [(n, e0) for n in names for e0 in ATT_E0]
    with progress.task("Fixed-time check, attitude (yaw rate 1e2-1e5 rad/s)", len(jobs)) as step:
        rows = fork_map(fly, jobs, on_result=lambda _: step())
    verdicts = {}
    for n in names:
        ts = [r["settling_time"] for r in rows if r["controller"] == n]
        v = judge(ATT_E0, ts, t_max.get(n))
        verdicts[n] = v | {"verdict": v["verdict"].value}
    return {"e0": list(ATT_E0), "ball": ATT_BALL, "duration": ATT_DURATION, "shrink": SHRINK, "t_max": t_max,
            "rows": rows, "verdicts": verdicts}


def position_verdicts(fixed: dict) -> dict:
    """Verdicts on the position check's curves (worst direction per initial error), per controller."""
    out = {}
    names = list(dict.fromkeys(r["controller"] for r in fixed["rows"]))
    for n in names:
        rows = [r for r in fixed["rows"] if r["controller"] == n]
        e0 = sorted({r["e0"] for r in rows})
        worst = [max(r["settling_time"] for r in rows if r["e0"] == e) for e in e0]
        v = judge(e0, worst, fixed.get("t_max", {}).get(n))
        out[n] = v | {"verdict": v["verdict"].value}
    return out


def verdict_table(verdicts: dict, unit: str = "s") -> tuple[list[str], list[list]]:
    """Header and rows of a verdict table (one row per controller; numbers unformatted)."""
    header = ["controller", "verdict", "worst [s]", "stated bound [s]", "first decade [s]", "last decade [s]"]
    rows = []
    for n, v in verdicts.items():
        rows.append([n, v["verdict"], v["worst"], v["bound"], v["first_decade"], v["last_decade"]])
    return header, rows


__all__ = ["ATT_BALL", "ATT_DURATION", "ATT_E0", "SHRINK", "Verdict", "attitude_settling", "judge",
             "position_verdicts", "run_attitude_check", "verdict_table"]
