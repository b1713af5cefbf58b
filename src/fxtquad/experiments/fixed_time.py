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

The attitude verdict is the law's, judged at the step :data:`ATT_DT` where the settling times
have converged (the flights at each step of :data:`ATT_STEPS` show it; at the sampled loop's
1 ms a 1e5 rad/s error turns the vehicle 100 rad per step and the curve is the loop's, not the
law's: ``benchmarks/bench_fixed_time_dt.py`` prints 1e-3 to 1e-6 s). The sampled loop's own
limit (the largest error up to which every 1-kHz flight settles) is reported beside it. The
check's flights widen the run's limit box (:data:`ATT_LIMITS`): the default box ends a flight
at ``|psi| = 1e4`` rad, which a slow law reaches from 1e5 rad/s before it has braked.

Why this range, this channel and this threshold:

* three decades, 1e2 to 1e5 rad/s: the smallest error is twice the ball (a flight must start
  outside it), and each decade above needs a ten times finer step to resolve (the settling
  times converge once ``e0 * dt`` is well under a radian per step); three decades separate the
  two families by a factor of ten (next point), which two would not do with margin.
* yaw only: roll and pitch tilt the thrust and so drive the position loop, whose limits bind
  (the position check); the yaw channel alone is free of them on eq. 6.
* :data:`SHRINK` = 0.25: for a fixed-time term ``|z|^p`` (``p = 3/2`` for the ``V^(5/4)`` term
  of the fxt laws) each decade adds ``10^(1-p) = 0.32`` of the one before, so the last of three
  decades adds 0.1 of the first; an exponential law adds the same every decade (1.0). The
  threshold sits between, a factor 2.5 from the fixed-time value for measurement and
  higher-order effects.

Verdict (:class:`Verdict`), per controller and loop, from the curve ``T(e0)``:

* ``FIXED_TIME``: every flight settles, every settling time is within the law's stated
  bound (if it states one), and the last decade adds at most :data:`SHRINK` of what the
  first decade added (increments shrinking, not constant), or at most one step.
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

from ..reporting.format import num

#: Initial yaw-rate errors of the attitude check [rad/s].
ATT_E0 = (1e2, 3e2, 1e3, 3e3, 1e4, 3e4, 1e5)
#: The rate ball the attitude check settles into [rad/s] (above any rate a law commands to
#: correct a yaw error of pi with the default gains: fxt-ibs about 22 rad/s).
ATT_BALL = 50.0
#: The sampled loop's step: every shipped scenario's (a 1-kHz controller) [s].
LOOP_DT = 1e-3
#: The steps flown, coarse to fine [s]: the sampled loop, then down to the step the verdict is judged at.
ATT_STEPS = (LOOP_DT, 1e-4, 1e-5)
#: The step the attitude verdict is judged at [s] (module docstring: where the settling times have converged).
ATT_DT = ATT_STEPS[-1]
#: Length of each sampled-loop flight [s], and the longest of any attitude flight.
ATT_DURATION = 2.0
#: A finer-step flight of a law lasts ATT_MARGIN x the longest settling time of its sampled-loop flights + 0.1 s,
#: at least ATT_MIN_DURATION [s] (and at most ATT_DURATION): the long flights at 1e-5 s are what the check costs.
ATT_MARGIN, ATT_MIN_DURATION = 1.5, 0.3
#: The check's limit box (scenario ``[limits]``): only the law ends a flight.
ATT_LIMITS = {"angle": 1e9, "rate": 1e7}
#: A decade's increment at most this fraction of the first decade's counts as shrinking (module docstring).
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


def judge(e0, times, bound: float | None = None, step: float = LOOP_DT) -> dict:
    """The verdict on one curve (module docstring).

    Parameters
    ----------
    e0 : sequence of float
        Initial errors, increasing, spanning at least two decades.
    times : sequence of float
        Settling times [s]; ``inf`` where a flight did not settle (or diverged).
    bound : float, optional
        The law's stated settling-time bound [s] (None: it states none).
    step : float
        The flights' step [s]: a last decade that adds at most one step counts as shrinking.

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
    shrinking = last <= SHRINK * max(first, 0.0) or last <= step
    return out | {"verdict": Verdict.FIXED_TIME if shrinking else Verdict.GROWS}


def attitude_settling(result, ball: float = ATT_BALL) -> float:
    """Time after which ``|psi'| <= ball`` for the rest of the flight [s]; inf if never (or not completed)."""
    from ..metrics import settling_time

    if result.status.value != "completed":
        return math.inf
    return settling_time(result.t, result.column("dpsi"), ball)


def attitude_rows(names, dt: float = LOOP_DT, duration=ATT_DURATION, e0s=ATT_E0, log_dt: float = 1e-4,
                  on_result=None) -> list[dict]:
    """Fly the attitude check's flights (module docstring) at step ``dt`` [s].

    Parameters
    ----------
    names : sequence of str
        Registered controllers (default gains).
    dt : float
        Integration step and controller period [s].
    duration : float or dict
        Length of each flight [s], or per controller (name -> s).
    e0s : sequence of float
        Initial yaw-rate errors [rad/s].
    log_dt : float
        Logged resolution [s] (a row every ``max(1, round(log_dt/dt))`` steps; the settling time's resolution).
    on_result : callable, optional
        Called once per finished flight (progress).

    Returns
    -------
    list of dict
        ``controller, e0, dt, duration, settling_time, status, fail_time`` per flight, in ``names`` x ``e0s`` order.
    """
    from .._parallel import fork_map
    from ..scenario import load_scenario
    from ..simulation import simulate

    every = max(1, int(round(log_dt / dt)))
    base = load_scenario("hover").with_changes(scenario={"name": "fixed-time-attitude", "dt": float(dt)},
                                               output={"log_every": every}, limits=ATT_LIMITS)
    length = duration if isinstance(duration, dict) else {n: duration for n in names}
    length = {n: round(float(length[n]) / dt) * dt for n in names}  # a whole number of steps

    def fly(job):
        name, e0 = job
        sc = base.with_changes(scenario={"duration": length[name]},
                               initial={"position": [0.0, 0.0, 0.0], "rates": [0.0, 0.0, float(e0)]})
        r = simulate(sc, name)
        return {"controller": name, "e0": e0, "dt": dt, "duration": length[name], "settling_time": attitude_settling(r),
                "status": r.status.value, "fail_time": r.fail_time}

    jobs = sorted(((n, e0) for n in names for e0 in e0s), key=lambda j: -length[j[0]])  # longest first: even cores
    done = {(r["controller"], r["e0"]): r for r in fork_map(fly, jobs, on_result=on_result)}
    return [done[(n, e0)] for n in names for e0 in e0s]


def finer_durations(loop_rows, names) -> dict:
    """Each law's flight length at the finer steps [s]: :data:`ATT_MARGIN` x its longest finite
    sampled-loop settling time + 0.1 s, within [:data:`ATT_MIN_DURATION`, :data:`ATT_DURATION`]."""
    out = {}
    for n in names:
        ts = [r["settling_time"] for r in loop_rows if r["controller"] == n and math.isfinite(r["settling_time"])]
        out[n] = min(ATT_DURATION, max(ATT_MIN_DURATION, ATT_MARGIN * max(ts, default=0.0) + 0.1))
    return out


def run_attitude_check(progress, names, t_max: dict | None = None) -> dict:
    """Fly the attitude check (module docstring) for every controller in ``names``: the sampled loop at
    :data:`LOOP_DT`, then each finer step of :data:`ATT_STEPS`; the verdict at :data:`ATT_DT`.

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
        ``rows`` (the flights at ``dt`` = :data:`ATT_DT`: controller, e0, settling_time, status,
        fail_time), ``step_rows`` (every step's flights), ``verdicts`` per controller (judged at
        ``dt``; ``loop``: the same judged at the sampled loop's step, with the largest error it
        settles from; ``convergence``: the largest change of a settling time between the last two
        steps [s]), and the check's constants.
    """
    from ..control import make_controller
    from ..control.fxt import FxtGains, settling_bound

    names = list(names)
    if t_max is None:
        t_max = {}
        for n in names:
            g = getattr(make_controller(n), "gains", None)
            if isinstance(g, FxtGains):
                t_max[n] = settling_bound(g)["yaw"]
    step_rows = {}
    n_jobs = len(names) * len(ATT_E0) * len(ATT_STEPS)
    with progress.task(f"Fixed-time check, attitude (yaw rate 1e2-1e5 rad/s, dt {num(ATT_STEPS[0], 'g')}-{num(ATT_DT, 'g')} s)",
                       n_jobs) as step:
        step_rows[LOOP_DT] = attitude_rows(names, LOOP_DT, ATT_DURATION, on_result=lambda _: step())
        durations = finer_durations(step_rows[LOOP_DT], names)
        for dt in ATT_STEPS[1:]:
            step_rows[dt] = attitude_rows(names, dt, durations, on_result=lambda _: step())

    def curve(dt, n):
        return [r["settling_time"] for r in step_rows[dt] if r["controller"] == n]

    verdicts = {}
    prev = ATT_STEPS[-2] if len(ATT_STEPS) > 1 else ATT_DT
    for n in names:
        v = judge(ATT_E0, curve(ATT_DT, n), t_max.get(n), step=ATT_DT)
        loop = judge(ATT_E0, curve(LOOP_DT, n), t_max.get(n), step=LOOP_DT)
        pairs = list(zip(curve(prev, n), curve(ATT_DT, n)))
        change = [abs(a - b) for a, b in pairs if math.isfinite(a) and math.isfinite(b)]
        verdicts[n] = v | {"verdict": v["verdict"].value,
                           "loop": {"verdict": loop["verdict"].value, "settles_up_to": loop["settles_up_to"],
                                    "worst": loop["worst"], "dt": LOOP_DT},
                           "convergence": {"from": prev, "to": ATT_DT, "max_change": max(change, default=None),
                                           "same_settling": all(math.isfinite(a) == math.isfinite(b) for a, b in pairs)}}
    return {"e0": list(ATT_E0), "ball": ATT_BALL, "dt": ATT_DT, "loop_dt": LOOP_DT, "steps": list(ATT_STEPS),
            "duration": ATT_DURATION, "durations": durations, "limits": dict(ATT_LIMITS), "shrink": SHRINK,
            "t_max": t_max, "rows": step_rows[ATT_DT],
            "step_rows": [r for dt in ATT_STEPS for r in step_rows[dt]], "verdicts": verdicts}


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


__all__ = ["ATT_BALL", "ATT_DT", "ATT_DURATION", "ATT_E0", "ATT_LIMITS", "ATT_STEPS", "LOOP_DT", "SHRINK", "Verdict",
           "attitude_rows", "attitude_settling", "finer_durations", "judge", "position_verdicts",
           "run_attitude_check", "verdict_table"]
