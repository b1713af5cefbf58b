"""Claims and their verdicts: the rows every claims table is made of, and the claims beyond the paper's
that the README and the docs compute from the numbers they cite.

A :class:`Claim` is one row: the claim, what it judges (controller, gains, flights), the numbers
its :class:`Verdict` is computed from, the verdict and why. The paper's claims are audited by the
reproduction (:mod:`fxtquad.experiments.paper`); the functions here judge the claims this package
makes about itself, each from one source of numbers and nothing else:

* :func:`real_flight_claims` -- how close the simulator is to the real Crazyflie, closed and open
  loop, and whether it ranks the firmware's two controllers as reality does; from the reproduction's
  section "Against real flights" (:func:`real_flight_numbers`, the same numbers ``fxtquad validate``
  writes to validation.json);
* :func:`mpc_claims` -- ``mpc`` and ``nmpc`` against ``fxt-ibs-sat`` on real motors, from the
  reproduction's real-motor table;
* :func:`solving_claims` -- their cost per control step against the targets and the paper's Table 3,
  from ``docs/data/solving.json`` (``benchmarks/bench_controllers.py --solving --json``; timed);
* :func:`leaderboard_claims` -- the leaderboard's stability under another seed root, from
  ``docs/data/leaderboard.json`` (its ``stability`` field, ``fxtquad bench leaderboard
  --stability-seed``; "not measured" without it).

Each returns claims whose verdict is "not testable as stated" or "not measured" where its numbers
are missing, so a table generated from them never states a verdict nothing measured. This module
sits in :mod:`fxtquad.reporting` so that the README generator (:mod:`.readme`) and the report's
sections compute the same verdicts from the same numbers.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

from .format import num

class Verdict(enum.Enum):
    """The verdict of a claim, and how the report colours it (``tone``)."""

    HOLDS = "holds"
    HOLDS_TRIVIALLY = "holds (trivially)"
    DOES_NOT_HOLD = "does not hold"
    NOT_TESTABLE = "not testable as stated"
    #: a measurement whose interval does not decide (e.g. timings that do not exclude equal times)
    NOT_MEASURABLE = "not measurable"
    #: nothing was measured yet (a field its source does not carry, a benchmark not run)
    NOT_MEASURED = "not measured"

    @property
    def tone(self) -> str:
        """``ok``, ``bad`` or ``warn`` (:data:`fxtquad.reporting.format.TONES`)."""
        return {Verdict.HOLDS: "ok", Verdict.DOES_NOT_HOLD: "bad"}.get(self, "warn")


@dataclass(frozen=True)
class Claim:
    """One row of a claims audit.

    Attributes
    ----------
    claim : str
        The paper's claim, with where it is made.
    measured : str
        What we measured, in numbers.
    verdict : Verdict
    reason : str
        Why the verdict follows from the measurement.
    scope : str
        Qualifies the verdict ("only for the saturation-aware law"); empty when it is plain.
    extra : dict
        Further data kept in results.json with the row (e.g. ``per_vehicle``).
    judged : str
        What the verdict is about: the controller(s), their gains and the flights (subset, step)
        it was measured on, e.g. ``"fxt-ibs vs pid, default gains; the 100-s spiral, preset paper"``.
    numbers : dict
        The numbers the verdict is computed from (name -> value), kept with the row so that a
        reproduction whose numbers move differs from the stored one (docs/data/headline.json).
    paper : bool
        Whether the claim is the paper's (False: a question of ours, "beyond the paper").
    timed : bool
        Whether the verdict rests on timings, which differ between machines and loads.
    """

    claim: str
    measured: str
    verdict: Verdict
    reason: str
    scope: str = ""
    extra: dict = field(default_factory=dict)
    judged: str = ""
    numbers: dict = field(default_factory=dict)
    paper: bool = True
    timed: bool = False

    @property
    def verdict_text(self) -> str:
        """The verdict as the report says it: ``"does not hold for the paper's law; ..."``."""
        return f"{self.verdict.value} {self.scope}".strip()

    def as_dict(self) -> dict:
        """The results.json row: ``claim``, ``measured``, ``verdict`` (the enum's value), ``scope``, ``reason``,
        ``judged``, ``numbers``, ``paper``, ``timed``, then :attr:`extra`."""
        return {"claim": self.claim, "measured": self.measured, "verdict": self.verdict.value, "scope": self.scope,
                "reason": self.reason, "judged": self.judged, "numbers": dict(self.numbers), "paper": self.paper,
                "timed": self.timed, **self.extra}

    @classmethod
    def from_dict(cls, d: dict) -> "Claim":
        """The row read back from results.json (``ValueError`` for a verdict that is not a :class:`Verdict`)."""
        known = {"claim", "measured", "verdict", "scope", "reason", "judged", "numbers", "paper", "timed"}
        return cls(d["claim"], d["measured"], Verdict(d["verdict"]), d["reason"], d.get("scope", ""),
                   {k: v for k, v in d.items() if k not in known}, d.get("judged", ""), dict(d.get("numbers") or {}),
                   bool(d.get("paper", True)), bool(d.get("timed", False)))



def _finite(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _number(v) -> bool:
    """A measured number (finite or infinite), not None/NaN."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and not math.isnan(v)


# --------------------------------------------------------------------- against real flights
#: The targets of the real-flight validation when the summary does not carry them (the same numbers
#: :func:`fxtquad.realdata.validate.summarise` judges by).
REAL_TARGETS = {"closed_median": 0.20, "closed_factor": 1.6, "open": 0.7, "speeds": 2}


def real_flight_numbers(sec: dict | None) -> dict | None:
    """The numbers the real-flight claims cite, from the section "Against real flights" (its ``summary``
    and ``flights``, as results.json and validation.json hold them), or None without the section.

    Returns
    -------
    dict
        ``test_flights``; closed loop ``closed_median`` (median of |sim/real − 1| of the position RMS,
        a lost simulation counted as ∞), ``closed_worst`` (the worst factor sim/real or real/sim),
        ``closed_lost``, ``closed_median_completed``; open loop ``open_median`` and ``open_worst_trefoil``
        (specific-force RMSE over the constant-thrust baseline), ``open_median_trimmed``; per trefoil
        speed the real and simulated (Mellinger − PID) mean position RMS [m] (``speeds``),
        ``speeds_reproduced``; the targets; ``vehicle``; ``controllers`` (test flights per controller);
        ``completed`` (per controller: completed test flights, their median |sim/real − 1| and worst factor).
    """
    if not sec:
        return None
    s = sec["summary"]
    cl, ol, rk = s.get("closed_loop", {}), s.get("open_loop", {}), s.get("ranking", {})
    speeds = {k: {"real_difference": v["real_difference"], "sim_difference": v["sim_difference"],
                  "sign_reproduced": v["sign_reproduced"]} for k, v in rk.items() if isinstance(v, dict)}
    test, seen = [], set()
    for f in sec.get("flights", []):  # a file that repeats another byte for byte counts once, as in the summary
        if f.get("status") == "excluded" or f.get("used_for_identification") or f.get("digest") in seen:
            continue
        seen.add(f.get("digest"))
        test.append(f)
    per = {}
    for f in test:
        per[f["controller"]] = per.get(f["controller"], 0) + 1
    completed = {}
    for c in per:
        r = sorted(f["sim_over_real"] for f in test if f["controller"] == c and _finite(f.get("sim_over_real")))
        dev = sorted(abs(x - 1.0) for x in r)
        completed[c] = {"flights": len(r), "median": _median(dev), "worst_factor": max((max(x, 1 / x) for x in r
                                                                                        if x > 0), default=None)}
    return {"test_flights": s.get("test_flights"), "closed_median": cl.get("median_abs_ratio_minus_1"),
            "closed_worst": cl.get("worst_factor"), "closed_lost": len(cl.get("simulation_lost", [])),
            "closed_median_completed": cl.get("median_abs_ratio_minus_1_completed"),
            "open_median": ol.get("median_ratio"), "open_worst_trefoil": ol.get("worst_trefoil_ratio"),
            "open_median_trimmed": ol.get("median_ratio_trimmed"), "speeds": speeds,
            "speeds_reproduced": rk.get("speeds_reproduced"),
            "targets": {"closed_median": cl.get("target_median", REAL_TARGETS["closed_median"]),
                        "closed_factor": cl.get("target_factor", REAL_TARGETS["closed_factor"]),
                        "open": ol.get("target", REAL_TARGETS["open"]), "speeds": REAL_TARGETS["speeds"]},
            "vehicle": sec.get("vehicle", "the identified vehicle"), "controllers": dict(sorted(per.items())),
            "completed": dict(sorted(completed.items()))}


def _median(v: list) -> float | None:
    """The median of a sorted list, None for an empty one."""
    if not v:
        return None
    n = len(v)
    return v[n // 2] if n % 2 else 0.5 * (v[n // 2 - 1] + v[n // 2])


def _at_most(claim: str, judged: str, value, target, what: str, numbers: dict, lost: int = 0) -> Claim:
    """A claim "``value`` <= ``target``" (not testable when nothing was measured)."""
    if not _number(value):
        return Claim(claim, f"{what}: not measured", Verdict.NOT_TESTABLE, "No test flight gave this number.",
                     judged=judged, numbers=numbers, paper=False)
    holds = value <= target
    why = f"{what} {num(value)} {'<=' if holds else '>'} {num(target, 'g')}"
    if lost and not math.isfinite(value):
        why += f" ({lost} simulation{'s' if lost > 1 else ''} lost, counted as ∞)"
    return Claim(claim, f"{what} {num(value)}", Verdict.HOLDS if holds else Verdict.DOES_NOT_HOLD, why + ".",
                 judged=judged, numbers=numbers, paper=False)


def real_flight_claims(rf: dict | None) -> list[Claim]:
    """How close the simulator is to the real vehicle, and whether it ranks the firmware controllers as
    reality does, judged on the test flights (never used for identification).

    Parameters
    ----------
    rf : dict or None
        :func:`real_flight_numbers` (the headline's ``real_flights``); None: every claim not testable.
    """
    rf = rf or {}
    t = {**{"closed_median": REAL_TARGETS["closed_median"], "closed_factor": REAL_TARGETS["closed_factor"],
            "open": REAL_TARGETS["open"], "speeds": REAL_TARGETS["speeds"]}, **(rf.get("targets") or {})}
    ctrl = rf.get("controllers") or {}
    who = (" and ".join(f"{c} ({n} flights)" for c, n in ctrl.items()) if ctrl else "cf-pid and cf-mellinger")
    base = (f"the firmware's {who} with the firmware's gains, in {rf.get('vehicle', 'the identified vehicle')} (identified from "
            f"the train split); the {num(rf.get('test_flights'), '.0f')} test flights of the shipped NanoBench data, "
            "never used for identification")
    closed = base + "; position RMS against the logged setpoint over each flight's window, a lost simulation counts as ∞"
    opened = base + "; the model's specific force from the logged PWM and battery against the accelerometer"
    lost = rf.get("closed_lost") or 0
    out = [
        _at_most(f"closed loop: the simulator's tracking error within {num(100 * t['closed_median'], '.0f')} % of the "
                 "real vehicle's (median |sim/real − 1| of the position RMS)", closed, rf.get("closed_median"),
                 t["closed_median"], "median |sim/real − 1|",
                 {"median": rf.get("closed_median"), "target": t["closed_median"],
                  "median_completed": rf.get("closed_median_completed"), "lost": lost}, lost),
        _at_most(f"closed loop: every test flight within a factor {num(t['closed_factor'], 'g')} of the real one",
                 closed, rf.get("closed_worst"), t["closed_factor"], "worst factor",
                 {"worst": rf.get("closed_worst"), "target": t["closed_factor"], "lost": lost}, lost),
        _at_most(f"open loop: the model's specific force within {num(t['open'], 'g')} x the error of a constant thrust "
                 "(median over the test flights)", opened, rf.get("open_median"), t["open"],
                 "median RMSE / constant-thrust baseline",
                 {"median": rf.get("open_median"), "target": t["open"], "median_trimmed": rf.get("open_median_trimmed")}),
        _at_most(f"open loop: every trefoil test flight within {num(t['open'], 'g')} x the constant-thrust error", opened,
                 rf.get("open_worst_trefoil"), t["open"], "worst trefoil flight",
                 {"worst": rf.get("open_worst_trefoil"), "target": t["open"]}),
        _ranking_claim(rf.get("speeds") or {}, t["speeds"], base),
    ]
    return out


def _ranking_claim(speeds: dict, need: int, base: str) -> Claim:
    """Whether the simulation orders cf-pid and cf-mellinger as the real flights do, per trefoil speed."""
    claim = (f"the simulator ranks the firmware's PID and Mellinger as reality does: the sign of (Mellinger − PID) "
             f"mean tracking RMS on the paired trefoils, at {need} of the 3 speeds at least")
    judged = base + "; the paired trefoil flights of each speed (mean position RMS per controller)"
    fate, numbers = {}, {}
    for speed, v in speeds.items():
        real, sim = v.get("real_difference"), v.get("sim_difference")
        numbers[f"{speed}/real"], numbers[f"{speed}/sim"] = real, sim
        if not _finite(real) or not _finite(sim):
            fate[speed] = "not testable (a simulation lost)" if _finite(real) else "not testable"
        elif (real > 0) == (sim > 0) and real != 0:
            fate[speed] = f"reproduced ({num(sim, '+.2g')} against {num(real, '+.2g')} m)"
        else:
            fate[speed] = f"the opposite sign ({num(sim, '+.2g')} against {num(real, '+.2g')} m)"
    done = sum(f.startswith("reproduced") for f in fate.values())
    open_ = sum(f.startswith("not testable") for f in fate.values())
    numbers["reproduced"], numbers["not_testable"] = done, open_
    scope = "; ".join(f"{s}: {f}" for s, f in fate.items())
    measured = f"{done} of {len(fate)} speeds reproduced"
    if not fate or open_ == len(fate):
        return Claim(claim, measured, Verdict.NOT_TESTABLE, "No speed has both a real and a simulated difference.",
                     scope, judged=judged, numbers=numbers, paper=False)
    if done >= need:
        return Claim(claim, measured, Verdict.HOLDS, f"The sign is reproduced at {done} speeds.", f"({scope})",
                     judged=judged, numbers=numbers, paper=False)
    reason = f"The sign is reproduced at {done} speed{'s' if done != 1 else ''} only; a lost simulation counts as not reproduced"
    if done + open_ >= need:
        reason += ", and the speeds not testable could still decide it once their simulations fly"
    return Claim(claim, measured, Verdict.DOES_NOT_HOLD, reason + ".", f"({scope})", judged=judged, numbers=numbers,
                 paper=False)


# --------------------------------------------------------------------- mpc and nmpc
#: The online-solving laws and the law they are held against on real motors.
SOLVING_LAWS = ("mpc", "nmpc")
MPC_REFERENCE = "fxt-ibs-sat"


def position_rms_after(row: dict) -> float | None:
    """Position RMS after the transient [m] of a real-motor table row: the root of the per-axis mean
    squares (x, y, z RMS over the same samples), None when a number is missing."""
    v = [row.get(k) for k in ("x_rms_after", "y_rms_after", "z_rms_after")]
    return math.sqrt(sum(x * x for x in v)) if all(_number(x) for x in v) else None


def mpc_claims(real_motors: dict | None, laws=SOLVING_LAWS, reference: str = MPC_REFERENCE) -> list[Claim]:
    """Each online-solving law at least as good as ``reference`` in position RMS after 10 s on the spiral
    on every preset with limited motors (the real-motor table: preset, controller, flip, RMS after 10 s).

    A preset where the law was not flown (``nmpc`` without CasADi) or where neither flies is not testable
    there; a flip (or a failed flight) of the law where ``reference`` flies loses.
    """
    rm = real_motors or {}
    rows = rm.get("rows") or []
    ideal = rm.get("ideal", "paper")
    presets = [p for p in rm.get("presets", []) if p != ideal]
    cell = {(r["vehicle"], r["controller"]): r for r in rows}
    out = []
    for law in laws:
        claim = (f"{law} at least as good as {reference} on real motors: position RMS after 10 s of the 100-s "
                 "spiral, every preset with limited motors")
        judged = (f"{law} and {reference}, default gains; the 100-s spiral (eq. 79) on {', '.join(presets) or 'no preset'} "
                  "(motor limits and lag), position RMS after 10 s (the root of x, y, z RMS after 10 s); a flip "
                  "(tilt >= 60 deg) or a failed flight loses")
        numbers, fate, lost_at = {}, {}, []
        for p in presets:
            a, b = cell.get((p, law)), cell.get((p, reference))
            ea = position_rms_after(a) if a and a["ok"] else None
            eb = position_rms_after(b) if b and b["ok"] else None
            numbers[f"{p}/{law}"], numbers[f"{p}/{reference}"] = ea, eb
            if a is None:
                fate[p] = None  # not flown
            elif ea is None and eb is None:
                fate[p] = None
            elif ea is None:
                fate[p] = False
                lost_at.append(f"{p}: {law} {'flips' if a['flip'] else a['status']} ({num(a['max_tilt_deg'], '.0f')} deg)")
            else:
                fate[p] = eb is None or ea <= eb
        tested = {p: f for p, f in fate.items() if f is not None}
        ratios = {p: numbers[f"{p}/{law}"] / numbers[f"{p}/{reference}"] for p in tested
                  if numbers[f"{p}/{law}"] is not None and numbers[f"{p}/{reference}"]}
        measured = "; ".join(f"{p}: {num(numbers[f'{p}/{law}'], '.2g')} against {num(numbers[f'{p}/{reference}'], '.2g')} m"
                             for p in presets if fate.get(p) is not None) or "not flown"
        ideal_row = cell.get((ideal, law))
        note = ""
        if ideal_row is not None and not ideal_row["ok"]:
            note = (f" On the ideal preset {ideal} (unlimited motors, not judged here) {law} "
                    f"{'flips' if ideal_row['flip'] else ideal_row['status']} ({num(ideal_row['max_tilt_deg'], '.0f')} deg).")
        if not tested:
            out.append(Claim(claim, measured, Verdict.NOT_TESTABLE, f"{law} was not flown on these presets (or neither "
                             "law flies there)." + note, judged=judged, numbers=numbers, paper=False))
            continue
        better = [p for p, f in tested.items() if f]
        worse = [p for p, f in tested.items() if not f]
        untested = [p for p, f in fate.items() if f is None]
        ratio_text = ", ".join(f"{p} x{num(r, '.2g')}" for p, r in ratios.items())
        reason = f"{law} / {reference} position RMS: {ratio_text}." if ratio_text else ""
        if lost_at:
            reason += " " + "; ".join(lost_at) + "."
        parts = []
        if worse:
            verdict = Verdict.DOES_NOT_HOLD
            parts = ([f"holds on {', '.join(better)}"] if better else []) + [f"not on {', '.join(worse)}"]
        else:
            verdict = Verdict.HOLDS
        if untested:
            parts.append(f"not testable on {', '.join(untested)}")
        scope = f"({'; '.join(parts)})" if parts else ""
        out.append(Claim(claim, measured, verdict, (reason + note).strip(), scope, judged=judged,
                         numbers=numbers, paper=False))
    return out


#: The targets per control step of the online-solving laws [s] (median per solve).
SOLVE_TARGETS = {"mpc": 1e-3, "nmpc": 5e-3}


def solving_claims(solving: dict | None, targets=SOLVE_TARGETS) -> list[Claim]:
    """Each online-solving law's cost per control step (one solve) against its target, and per engine step
    against the paper's Table 3, from ``docs/data/solving.json`` (``benchmarks/bench_controllers.py
    --solving --json``). Timed: the verdict is the machine's and its load's (said with it).

    The per-solve verdict follows the 95 % interval of the median over a flight's solves (the worst
    vehicle's): below the target holds, above does not, straddling is "not measurable".
    """
    rows = (solving or {}).get("rows") or []
    load = (solving or {}).get("load")
    paper_ms = (solving or {}).get("table3_with_integral_ms")
    when = (f"timed on {solving.get('date', 'an unknown date')} at load {num(load, '.1f')} on "
            f"{num(solving.get('cores'), '.0f')} cores" if solving else "")
    out = []
    for law, target in targets.items():
        mine = [r for r in rows if r["controller"] == law]
        claim = f"{law} costs at most {num(target * 1e3, 'g')} ms per control step (median per solve)"
        judged = (f"{law}, default gains; each call timed inside the spiral's first {num((solving or {}).get('seconds'), 'g')} s "
                  f"on {', '.join(r['vehicle'] for r in mine) or 'no vehicle'}; the worst vehicle's median")
        if not mine:
            out.append(Claim(claim, "not timed", Verdict.NOT_MEASURED, "docs/data/solving.json has no row for "
                             f"{law} (python benchmarks/bench_controllers.py --solving --json docs/data/solving.json).",
                             judged=judged, numbers={}, paper=False, timed=True))
            continue
        worst = max(mine, key=lambda r: r["median_solve_s"])
        lo, hi = worst.get("median_solve_low_s"), worst.get("median_solve_high_s")
        numbers = {f"{r['vehicle']}/median_solve_s": r["median_solve_s"] for r in mine}
        numbers |= {"low_s": lo, "high_s": hi, "target_s": target, "load": load}
        measured = "; ".join(f"{r['vehicle']}: {num(r['median_solve_s'] * 1e3, '.3g')} ms" for r in mine)
        if _finite(lo) and _finite(hi) and hi <= target:
            verdict = Verdict.HOLDS
        elif _finite(lo) and lo > target:
            verdict = Verdict.DOES_NOT_HOLD
        else:
            verdict = Verdict.NOT_MEASURABLE
        reason = (f"Worst median {num(worst['median_solve_s'] * 1e3, '.3g')} ms ({worst['vehicle']}), 95 % interval "
                  f"{num(lo * 1e3 if _finite(lo) else lo, '.3g')}-{num(hi * 1e3 if _finite(hi) else hi, '.3g')} ms, "
                  f"against {num(target * 1e3, 'g')} ms; {when}.")
        out.append(Claim(claim, measured, verdict, reason, judged=judged, numbers=numbers, paper=False, timed=True))
    per = [r for r in rows if _finite(r.get("mean_step_s"))]
    claim = ("the online-solving laws cost orders of magnitude more per engine step than the paper's law "
             "(Table 3: 0.02869 ms with integral terms)")
    judged = ("mpc and nmpc, default gains, mean per 1-ms engine step (solves and held steps) in the spiral's first "
              f"{num((solving or {}).get('seconds'), 'g')} s, against Table 3 as printed")
    if not per or not _finite(paper_ms):
        out.append(Claim(claim, "not timed", Verdict.NOT_MEASURED, "docs/data/solving.json is missing or has no "
                         "per-step mean.", judged=judged, numbers={}, paper=False, timed=True))
        return out
    factor = {f"{r['controller']}/{r['vehicle']}": r["mean_step_s"] / (paper_ms * 1e-3) for r in per}
    low = min(factor.values())
    orders = math.floor(math.log10(low)) if low > 0 else 0
    verdict = Verdict.HOLDS if low >= 10 else Verdict.DOES_NOT_HOLD
    out.append(Claim(claim, ", ".join(f"{k} x{num(v, '.3g')}" for k, v in factor.items()), verdict,
                     f"The cheapest is x{num(low, '.3g')} Table 3's time ({orders} order{'s' if orders != 1 else ''} "
                     f"of magnitude at least); {when}.", judged=judged,
                     numbers={**factor, "table3_ms": paper_ms, "load": load}, paper=False, timed=True))
    return out


# --------------------------------------------------------------------- the leaderboard
#: The stability targets: Kendall's tau between the orders under two seed roots, rows outside their interval.
STABILITY_TAU = 0.8


def leaderboard_claims(data: dict | None) -> list[Claim]:
    """The leaderboard's order is stable: Kendall's tau between the orders under two seed roots at least
    0.8 and no row outside its rank interval, from ``leaderboard.json``'s ``stability`` field (``fxtquad
    bench leaderboard --stability-seed S``: :func:`fxtquad.bench.ranking.order_stability`'s
    ``kendall_tau``, ``moved``, ``rows``, ``seed_roots``, ``targets``). "Not measured" while the field is
    absent or measured on another subset than the leaderboard's (a ``quick`` or ``suite`` that differs);
    measured on fewer rows than the leaderboard ranks, the scope says on which.
    """
    claim = (f"the leaderboard's order is stable under another seed root (Kendall's tau >= {STABILITY_TAU:g} between "
             "the two orders, no row outside its rank interval)")
    if not data:
        return [Claim(claim, "no leaderboard", Verdict.NOT_MEASURED, "There is no leaderboard.json.", paper=False)]
    su = data["suite"]
    subset = f"{su['name']} (version {su['version']}, {su['split']} split{', quick subset' if su.get('quick') else ''})"
    judged = f"the {len(data['rows'])} rows of the leaderboard on {subset}, fxtquad {data.get('fxtquad_version')}"
    st = data.get("stability")
    if not st or not _number(st.get("kendall_tau")):
        return [Claim(claim, "not measured", Verdict.NOT_MEASURED, "leaderboard.json has no stability field (fxtquad "
                      "bench leaderboard --stability-seed S measures it).", judged=judged, numbers={"kendall_tau": None},
                      paper=False)]
    target = float((st.get("targets") or {}).get("kendall_tau", STABILITY_TAU))
    tau, moved = float(st["kendall_tau"]), st.get("moved")
    moved_n = len(moved) if isinstance(moved, list) else moved
    seeds = st.get("seed_roots") or st.get("seeds") or []
    rows = st.get("rows")
    numbers = {"kendall_tau": tau, "target": target, "moved": moved_n, "rows": rows, "seed_roots": list(seeds)}
    measured = f"tau {num(tau, '.3f')} over {num(rows, '.0f')} rows, {num(moved_n, '.0f')} rows outside their interval"
    other = ("quick" in st and bool(st["quick"]) != bool(su.get("quick"))) or st.get("suite", su["name"]) != su["name"]
    if other:
        where = f"{st.get('suite', su['name'])}{', quick subset' if st.get('quick') else ''}"
        return [Claim(claim, measured, Verdict.NOT_MEASURED, "The stability was measured on another subset than this "
                      "leaderboard's.", f"for these {len(data['rows'])} rows; measured on {where}: {measured}",
                      judged=judged, numbers=numbers, paper=False)]
    ok = tau >= target and moved_n == 0
    scope = f"(on the {rows} rows both orders rank)" if rows != len(data["rows"]) else ""
    return [Claim(claim, measured, Verdict.HOLDS if ok else Verdict.DOES_NOT_HOLD,
                  f"Seed roots {', '.join(str(s) for s in seeds)}: tau {num(tau, '.3f')} "
                  f"({'>=' if tau >= target else '<'} {target:g}), {num(moved_n, '.0f')} rows moved out "
                  "of their rank interval.", scope, judged=judged, numbers=numbers, paper=False)]


# --------------------------------------------------------------------- the disturbance observer
def observer_claims(wt: dict | None) -> list[Claim]:
    """The observer's wind target, from the reproduction's ``beyond_the_paper.observer.wind_target``
    (:func:`fxtquad.experiments.observer.wind_target`): the law with the observer flies every seed on the wind
    condition, lowers its base law's median position RMS after 10 s by the required factor, and is lower than
    every other law. The verdict is recomputed here from the medians (``rms_do``, ``rms_base``, ``others``: every
    other law's median, NaN for one without a number, which counts as beaten) and the failures, not read from
    the section's ``met``, ``ratio`` or ``beats_every_other``."""
    claim = "a disturbance observer at least halves its base law's position error in strong wind and beats every other law"
    if not wt or not _number(wt.get("rms_do")):
        return [Claim(claim, "not flown", Verdict.NOT_TESTABLE, "The reproduction did not fly the wind condition.",
                      paper=False)]
    need = float(wt["required_ratio"])
    judged = (f"{wt['do']} against {wt['base']} and every other law, default gains; the 100-s spiral on "
              f"`{wt['condition']}`, median over the seeds of the position RMS after 10 s")
    do, base = float(wt["rms_do"]), wt["rms_base"]
    ratio = base / do if _number(base) and do > 0 else (math.inf if _number(base) else math.nan)
    fails = int(wt["failures_do"])
    others = {n: v for n, v in (wt.get("others") or {}).items() if n != wt["do"]}
    lower = sorted((n for n, v in others.items() if _number(v) and v <= do), key=lambda n: others[n])
    ok = fails == 0 and _number(ratio) and ratio >= need and not lower
    why = []
    if fails:
        why.append(f"{wt['do']} fails {fails} seed(s)")
    if not (_number(ratio) and ratio >= need):
        why.append(f"{wt['base']} / {wt['do']} = {num(ratio, '.3g')} < {num(need, 'g')}")
    if lower:
        why.append("as low or lower: " + ", ".join(f"{n} {num(others[n], '.3g')} m" for n in lower))
    return [Claim(claim, f"{wt['do']} {num(do, '.3g')} m, {wt['base']} {num(base, '.3g')} m "
                  f"(x{num(ratio, '.3g')}); {wt['do']} fails {fails} seed(s)",
                  Verdict.HOLDS if ok else Verdict.DOES_NOT_HOLD,
                  ("; ".join(why) + ".") if why else f"x{num(ratio, '.3g')} >= x{num(need, 'g')}, every seed flown, "
                  f"lower than the {len(others)} other laws.", judged=judged,
                  numbers={"rms_do": do, "rms_base": base, "ratio": ratio, "required_ratio": need,
                           "failures_do": fails, "as_low_or_lower": lower}, paper=False)]


# --------------------------------------------------------------------- the benchmarks' targets
def _judged_value(row: dict, columns: list):
    return row["values"][columns.index(row["judge"])]


def bound_text(v) -> str:
    """A target's bound as text: whole numbers with thousands separators (``10,000,000``), others as ``g``."""
    return num(v, ",.0f") if _finite(v) and float(v).is_integer() else num(v, "g")


def benchmark_claims(name: str, rec: dict | None) -> list[Claim]:
    """One claim per row of a benchmark record that names a target (:mod:`fxtquad.reporting.benchmarks`): the
    judged column's value against the bound, "holds" or "does not hold" from the number and nothing else, "not
    measured" when the value is missing. Timed: the verdict is the record's machine's and load's, which the
    reason says with the command. A projected value (CPU seconds over cores, a sample scaled to the whole)
    says so in the scope."""
    if not rec:
        return []
    load = rec.get("load") or []
    when = (f"`{rec['command']}` on {rec.get('date', 'an unknown date')}, load "
            f"{'-'.join(num(x, '.1f') for x in load) or num(None)} on {num(rec.get('cores'), '.0f')} cores")
    out = []
    for row in rec["rows"]:
        if row.get("target") is None:
            continue
        col, target, sense, unit = row["judge"], row["target"], row["sense"], row.get("unit", "")
        value = _judged_value(row, rec["columns"])
        u = f" {unit}" if unit else ""
        claim = f"{row['what']}: {col} {sense} {bound_text(target)}{u}"
        numbers = {"value": value, "target": target, "load": list(load)}
        scope = "(projected)" if row.get("projected") else ""
        if not _number(value):
            out.append(Claim(claim, "not measured", Verdict.NOT_MEASURED, f"The record {name!r} has no value; {when}.",
                             scope, judged=name, numbers=numbers, paper=False, timed=True))
            continue
        ok = value <= target if sense == "<=" else value >= target
        out.append(Claim(claim, f"{num(value, '.4g')}{u}", Verdict.HOLDS if ok else Verdict.DOES_NOT_HOLD,
                         f"{num(value, '.4g')}{u} against {sense} {bound_text(target)}{u}; {when}.", scope,
                         judged=name, numbers=numbers, paper=False, timed=True))
    return out


def target_text(c: Claim) -> str:
    """A claim on a target as a table cell: ``"met"`` / ``"not met"`` (bold) / ``"not measured"``, with its scope."""
    word = {Verdict.HOLDS: "**met**", Verdict.DOES_NOT_HOLD: "**not met**"}.get(c.verdict, c.verdict.value)
    return f"{word} {c.scope}".strip()


# --------------------------------------------------------------------- the shipped tuned sets' targets
#: Tuning one controller on an objective at the shipped budget, its studies' wall time summed [s].
TUNING_WALL_TARGET = 600.0


def tuning_claims(sets, converged_share: float | None = None) -> list[Claim]:
    """The shipped tuned sets' targets, from their provenance only (``sets``: objects with ``objective``,
    ``vehicle``, ``controller`` and ``provenance``, i.e. :func:`fxtquad.control.tuned.tuned_sets`):

    * for each objective, tuning one controller at the shipped budget (its studies, one per vehicle) takes
      at most :data:`TUNING_WALL_TARGET` [s]: the slowest controller's summed ``wall_time`` (timed);
    * tuned beats default on the test split for every study (``test_tuned < test_default``), with the
      studies where it does not named;
    * every search converged: its best cost fell by less than ``converged_share`` (default: tuning's
      :data:`fxtquad.control.tuned.LAST_THIRD_SHARE`) over the last third of its trials
      (``last_third_gain``), with the studies still improving named.
    """
    if converged_share is None:
        from ..control.tuned import LAST_THIRD_SHARE as converged_share
    sets = list(sets)
    out = []
    for obj in dict.fromkeys(t.objective for t in sets):
        mine = [t for t in sets if t.objective == obj]
        budget = sorted({str(t.provenance.get("budget")) for t in mine})
        judged = (f"the {len(mine)} shipped `{obj}` sets ({len({t.controller for t in mine})} controllers on "
                  f"{', '.join(dict.fromkeys(t.vehicle for t in mine))}), budget {', '.join(budget)}")
        out += [_tuning_wall_claim(obj, mine, judged), _tuning_better_claim(obj, mine, judged),
                _tuning_converged_claim(obj, mine, judged, converged_share)]
    return out


def _study(t) -> str:
    return f"{t.controller}@{t.vehicle}"


def _unmeasured(what: str, names: list) -> str:
    return f" Not measured ({what} missing): {', '.join(f'`{n}`' for n in names)}." if names else ""


def _tuning_wall_claim(obj, mine, judged) -> Claim:
    claim = (f"tuning one controller on `{obj}` at the shipped budget (every vehicle, one core per study) takes at "
             f"most {num(TUNING_WALL_TARGET / 60, 'g')} min")
    walls: dict = {}
    for t in mine:
        w = t.provenance.get("wall_time")
        walls[t.controller] = walls.get(t.controller, 0.0) + (float(w) if _number(w) else math.nan)
    known = {k: v for k, v in walls.items() if _finite(v)}
    untimed = sorted(set(walls) - set(known))
    if not known or untimed:
        return Claim(claim, f"{len(known)} of {len(walls)} controllers timed", Verdict.NOT_MEASURED,
                     "A controller's verdict needs every one of its studies timed." + _unmeasured("wall_time", untimed),
                     judged=judged, numbers={"untimed": untimed}, paper=False, timed=True)
    slow = max(known, key=known.get)
    return Claim(claim, f"slowest `{slow}` {num(known[slow], '.0f')} s; median "
                 f"{num(_median(sorted(known.values())), '.0f')} s",
                 Verdict.HOLDS if known[slow] <= TUNING_WALL_TARGET else Verdict.DOES_NOT_HOLD,
                 f"The studies' wall times summed per controller, as each set's provenance records them (the "
                 f"regeneration's machine and load), against {num(TUNING_WALL_TARGET, 'g')} s.", judged=judged,
                 numbers={"slowest": slow, "slowest_s": known[slow], "target_s": TUNING_WALL_TARGET},
                 paper=False, timed=True)


def _tuning_better_claim(obj, mine, judged) -> Claim:
    claim = f"tuned beats default on the test split for every `{obj}` study"
    costs = {_study(t): (t.provenance.get("test_default"), t.provenance.get("test_tuned")) for t in mine}
    missing = sorted(k for k, (d, t) in costs.items() if not (_number(d) and _number(t)))
    worse = [k for k, (d, t) in costs.items() if k not in missing and not t < d]
    names = "; ".join(f"`{k}` ({num(costs[k][0], '.3g')} default, {num(costs[k][1], '.3g')} tuned)" for k in worse)
    verdict = (Verdict.DOES_NOT_HOLD if worse else Verdict.NOT_MEASURED if missing else Verdict.HOLDS)
    reason = (("Not better: " + names + ".") if worse else "Every study's tuned test cost is below its default's."
              if not missing else "No study is worse, but not every study has both costs.")
    return Claim(claim, f"{len(costs) - len(worse) - len(missing)} of {len(costs)} studies",
                 verdict, reason + _unmeasured("test costs", missing), judged=judged,
                 numbers={"studies": len(costs), "not_better": worse, "not_measured": missing}, paper=False)


def _tuning_converged_claim(obj, mine, judged, share) -> Claim:
    claim = (f"every `{obj}` search converged within its budget (its best cost fell by less than "
             f"{num(100 * share, 'g')} % over the last third of the trials)")
    gains = {_study(t): t.provenance.get("last_third_gain") for t in mine}
    missing = sorted(k for k, v in gains.items() if not _number(v))
    moving = {k: v for k, v in gains.items() if k not in missing and not v < share}
    top = sorted(moving, key=lambda k: -moving[k])
    verdict = (Verdict.DOES_NOT_HOLD if moving else Verdict.NOT_MEASURED if missing else Verdict.HOLDS)
    reason = (("Still improving: " + ", ".join(f"`{k}` {num(100 * moving[k], '.3g')} %" for k in top) + "; the sets are "
               "the best found at this budget, not converged ones.") if moving else
              "Every study flattened before the last third of its budget." if not missing else
              "No study is still improving, but not every study records its convergence.")
    return Claim(claim, f"{len(gains) - len(moving) - len(missing)} of {len(gains)} converged", verdict,
                 reason + _unmeasured("last_third_gain", missing), judged=judged,
                 numbers={"still_improving": len(moving), "share": share, "not_measured": missing}, paper=False)


def claims_rows(claims) -> list[list[str]]:
    """Claim rows for a Markdown table: the claim, what it judges, what was measured, the verdict (bold, with
    its scope; a timed one says so) and why."""
    rows = []
    for c in claims:
        verdict = f"**{c.verdict.value}**" + (f" {c.scope}" if c.scope else "")
        if c.timed:
            verdict += " (timed: the machine's and its load's)"
        rows.append([c.claim, c.judged or "\u2014", c.measured, verdict, c.reason])
    return rows


__all__ = ["Claim", "Verdict", "benchmark_claims", "bound_text", "leaderboard_claims", "target_text", "tuning_claims", "mpc_claims", "observer_claims", "position_rms_after", "real_flight_claims",
           "real_flight_numbers", "solving_claims", "claims_rows"]
