"""Beyond the paper, on real motors: every controller where the motors have limits and lag.

Experiments (results.json key ``beyond_the_paper_motors``):

1. Motor table -- the 100-s spiral with every registered controller on every vehicle preset
   whose motors are limited (``paper-limited``, ``crazyflie``, ``hummingbird``), beside the
   ideal Table 2 (preset ``paper``, unlimited motors).
2. Fixed-time check on ``paper-limited`` -- :func:`~.paper.run_fixed_time` flown with the
   saturation-aware laws, each run against its stated bound
   (:func:`~fxtquad.control.fxt_sat.settling_curve_bound`).
3. Wind -- moderate Dryden turbulence with RotorPy's drag on ``paper-limited``, several seeds.
4. Claims-audit row -- does "fixed-time integral backstepping beats PID and SMC" hold once
   the motors are real?

:func:`run_motors` returns the section's dict; :func:`content` gives its tables.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import REGISTRY, builtin_names
from ..control.fxt_sat import FxtSatGains, settling_bound_sat, settling_curve_bound
from ..metrics import tracking_errors
from ..metrics.core import TRANSIENT
from ..plant.vehicle import PRESETS
from ..reporting.claims import mpc_claims
from ..reporting.document import Heading, Markdown
from ..reporting.format import MISSING, Table, num
from ..scenario import load_scenario
from ..simulation import simulate
from .base import Claim, Outcome, Verdict
from .paper import DIRECTIONS, run_fixed_time
from .report import claims_table

#: Presets whose motors have limits (the "real vehicle" presets), in PRESETS order.
REAL_PRESETS = tuple(n for n, v in PRESETS.items() if v.actuators.limited)
#: The ideal vehicle of Table 2.
IDEAL_PRESET = "paper"
#: The saturation-aware laws with a stated bound on limited motors (the real-motor check flies them).
SAT_CONTROLLERS = ("fxt-ibs-sat", "fxt-bs-sat")
#: Vehicle of the fixed-time and wind checks.
CHECK_PRESET = "paper-limited"
#: Length of each fixed-time run on paper-limited [s] (the slowest measured settling is ~35 s).
FIXED_TIME_DURATION = 45.0
#: "Without a flip": the peak tilt stays below this [deg].
FLIP_DEG = 60.0
#: Moderate Dryden turbulence (MIL-F-8785C low altitude, W20 = 30 kt) at the spiral's height.
WIND = {"turbulence": "dryden", "intensity": "moderate", "altitude": 10.0}
#: Body-axis parasitic drag [N/(m/s)^2], RotorPy's (rotorpy/vehicles/hummingbird_params.py: c_Dx, c_Dy, c_Dz).
DRAG = [0.005, 0.005, 0.01]
WIND_SEEDS = (0, 1, 2, 3, 4)
WIND_CONTROLLERS = ("fxt-ibs-sat", "fxt-ibs-sat-do", "pid", "fxt-ibs", "indi", "l1-se3")
WIND_DURATION = 60.0
#: Baselines of the paper's headline claim.
BASELINES = ("pid", "smc")


def _deg(v):
    return float(v) * 180.0 / math.pi


def _row(r, **extra) -> dict:
    return _row_of(r.controller, r.status.value, r.fail_time, r.metrics, **extra)


def _row_of(controller, status, fail_time, m, **extra) -> dict:
    flip = not (_deg(m["max_tilt"]) < FLIP_DEG)
    return {**extra, "controller": controller, "status": status, "fail_time": fail_time,
            "max_tilt_deg": _deg(m["max_tilt"]), "flip": bool(flip),
            "ok": bool(status == "completed" and not flip),
            "x_rms": m["x_rms"], "y_rms": m["y_rms"], "z_rms": m["z_rms"],
            "x_rms_after": m["x_rms_after"], "y_rms_after": m["y_rms_after"], "z_rms_after": m["z_rms_after"],
            "saturation_share": m["saturation_share"]}


def run_motor_table(progress, names=None, table2=None) -> dict:
    """The 100-s spiral, every controller on the ideal vehicle and on every limited-motor preset.

    ``table2`` (the reproduction's Table 2, the same spiral on the ideal preset) supplies the
    ideal column instead of flying it again.
    """
    from .._parallel import fork_map

    names = list(names if names is not None else builtin_names())
    presets = (IDEAL_PRESET,) + REAL_PRESETS
    ideal = {r["controller"]: r for r in (table2 or {}).get("rows", [])}
    base = load_scenario("spiral")
    scenarios = {p: base.with_changes(vehicle={"preset": p}) for p in presets}
    jobs = [(p, n) for p in presets for n in names]

    def fly(job):  # a row is a few numbers: the flights go to every core (the same arithmetic as here)
        preset, name = job
        if preset == IDEAL_PRESET and name in ideal:
            t = ideal[name]
            return _row_of(name, t["status"], t["fail_time"], t["metrics"], vehicle=preset)
        return _row(simulate(scenarios[preset], name), vehicle=preset)

    with progress.task("Beyond the paper: real motors, spiral", len(jobs)) as step:
        rows = fork_map(fly, jobs, on_result=lambda _: step())
    return {"scenario": "spiral", "presets": list(presets), "ideal": IDEAL_PRESET, "controllers": names,
            "flip_deg": FLIP_DEG, "rows": rows}


def run_fixed_time_motors(progress) -> dict:
    """The fixed-time check on paper-limited with the saturation-aware laws, each run against its bound."""
    veh = PRESETS[CHECK_PRESET]
    bounds = {n: settling_bound_sat(FxtSatGains(integral=(n == "fxt-ibs-sat")), veh) for n in SAT_CONTROLLERS}
    ft = run_fixed_time(progress, names=SAT_CONTROLLERS, vehicle=CHECK_PRESET,
                        t_max={n: b["position"] for n, b in bounds.items()}, duration=FIXED_TIME_DURATION,
                        label=f"Fixed-time check on {CHECK_PRESET}")
    for r in ft["rows"]:
        r["bound"] = settling_curve_bound(r["e0"], DIRECTIONS[r["direction"]], bounds[r["controller"]])
        r["within_bound"] = bool(r["settling_time"] <= r["bound"])
        r["flip"] = bool(not (r["max_tilt_deg"] < FLIP_DEG))
    ft["vehicle"] = CHECK_PRESET
    ft["bounds"] = bounds
    ft["flip_deg"] = FLIP_DEG
    ft["all_completed"] = all(r["status"] == "completed" and not r["flip"] for r in ft["rows"])
    ft["all_within_bound"] = all(r["within_bound"] for r in ft["rows"])
    return ft


def run_wind(progress) -> dict:
    """Moderate Dryden turbulence + drag on paper-limited, the spiral, several seeds."""
    names = [n for n in WIND_CONTROLLERS if n in REGISTRY]
    base = load_scenario("spiral").with_changes(vehicle={"preset": CHECK_PRESET}, wind=WIND,
                                               aero={"drag": DRAG}, scenario={"duration": WIND_DURATION})
    rows = []
    with progress.task(f"Dryden wind on {CHECK_PRESET}", len(names) * len(WIND_SEEDS)) as step:
        for name in names:
            for seed in WIND_SEEDS:
                sc = base.with_changes(scenario={"seed": seed})
                r = simulate(sc, name)
                e = tracking_errors(r)
                rows.append(_row(r, seed=seed) | {"max_position_error": float(np.max(np.linalg.norm(e[:, :3], axis=1)))})
                step()
    done = {n: sum(r["ok"] for r in rows if r["controller"] == n) for n in names}
    return {"vehicle": CHECK_PRESET, "wind": WIND, "drag": DRAG, "duration": WIND_DURATION,
            "seeds": list(WIND_SEEDS), "rows": rows, "completed": done}


def _cell(rows, preset, name):
    for r in rows:
        if r["vehicle"] == preset and r["controller"] == name:
            return r
    return None


def _beats(a, b) -> bool:
    """Whether run a beats run b on the spiral: a flies (no flip) and b does not, or lower x and y RMS."""
    if a is None or not a["ok"]:
        return False
    if b is None or not b["ok"]:
        return True
    return a["x_rms"] < b["x_rms"] and a["y_rms"] < b["y_rms"]


def audit_motors(table: dict) -> dict:
    """The claims-audit row: fixed-time integral backstepping against PID and SMC, per vehicle."""
    rows = table["rows"]
    per = {}
    for preset in table["presets"]:
        per[preset] = {law: {b: _beats(_cell(rows, preset, law), _cell(rows, preset, b)) for b in BASELINES}
                       for law in ("fxt-ibs", "fxt-ibs-sat")}
    real = [p for p in table["presets"] if p != table["ideal"]]
    sat_real = all(all(per[p]["fxt-ibs-sat"].values()) for p in real)

    def fate(preset, name):
        r = _cell(rows, preset, name)
        if r is None:
            return f"{name} n/a"
        if not r["ok"]:
            return f"{name} {'flips' if r['flip'] else r['status']} (tilt {num(r['max_tilt_deg'], '.0f')} deg)"
        return f"{name} x/y RMS {num(r['x_rms'], '.3g')}/{num(r['y_rms'], '.3g')} m"

    measured = "; ".join(f"{p}: " + ", ".join(fate(p, n) for n in ("fxt-ibs", "fxt-ibs-sat") + BASELINES)
                         for p in real)
    family = all(any(all(per[p][law].values()) for law in ("fxt-ibs", "fxt-ibs-sat")) for p in real)
    flips = [p for p in real if not (_cell(rows, p, "fxt-ibs") or {}).get("ok", False)]
    if sat_real:
        verdict, scope = Verdict.HOLDS, "only for the saturation-aware law" if flips else ""
        reason = ("Fxt-ibs-sat, the fixed-time chain with its bounds designed from the vehicle, flies every "
                  "real preset and beats both baselines on each")
    elif family:
        verdict, scope = Verdict.HOLDS, "only with the saturation-aware law where the motors bind"
        reason = ("On the presets where the motors bind, of fxt-ibs and fxt-ibs-sat only fxt-ibs-sat flies and beats "
                  "both baselines; where they are strong the unbounded fxt-ibs flies and is the more precise (the "
                  "bounded law trades precision for its bandwidth caps)")
    else:
        verdict, scope = Verdict.DOES_NOT_HOLD, ""
        reason = "On some real preset no fixed-time integral backstepping law beats both baselines"
    if flips:
        reason = (f"fxt-ibs, designed for ideal motors, demands far more angular acceleration than the motors give "
                  f"and flips on {', '.join(flips)}: the ranking of Table 2 does not carry over. " + reason)
        # the claim compares two laws with two baselines; say which other laws fly where fxt-ibs flips
        compared = ("fxt-ibs", "fxt-ibs-sat") + tuple(BASELINES)
        also = {p: [r["controller"] for r in rows if r["vehicle"] == p and r["ok"] and r["controller"] not in compared]
                for p in flips}
        reason += ". Other laws that fly there (not part of this claim): " + "; ".join(
            f"{p}: {', '.join(v) if v else 'none'}" for p, v in also.items())
    return Claim("the abstract's 'fixed-time integral backstepping beats PID and SMC', carried to real motors "
                 "(the paper flies ideal motors only)",
                 "whole-run RMS of the 100-s spiral; " + measured, verdict, reason, scope,
                 extra={"per_vehicle": per},
                 judged=(f"fxt-ibs and fxt-ibs-sat against {' and '.join(BASELINES)}, default gains; the 100-s spiral "
                         f"on {', '.join(real)} (real motors), whole-run x and y RMS, a flip (tilt >= {num(FLIP_DEG, 'g')} deg) "
                         "loses"),
                 numbers={f"{p}/{law}/{b}": v for p in real for law, d in per[p].items() for b, v in d.items()},
                 paper=False).as_dict()


def run_motors(progress, table2=None) -> dict:
    """Every experiment of this section; the ``beyond_the_paper_motors`` results.

    ``table2``: the reproduction's Table 2 (reused for the ideal column).
    """
    table = run_motor_table(progress, table2=table2)
    return {"motor_table": table, "fixed_time": run_fixed_time_motors(progress), "wind": run_wind(progress),
            "claim": audit_motors(table)}


# --------------------------------------------------------------------- the report section
def run_section(inputs) -> Outcome:
    """The section's run: :func:`run_motors`, the ideal column taken from ``table2``."""
    return Outcome(run_motors(inputs.progress, table2=inputs.result("table2")))


def _motor_cell(r):
    if r is None:
        return MISSING
    if not r["ok"]:
        why = "flip" if r["flip"] else r["status"]
        return f"{why} ({num(r['max_tilt_deg'], '.0f')} deg)"
    return f"{num(r['x_rms_after'], '.3g')} / {num(r['y_rms_after'], '.3g')} / {num(r['z_rms_after'], '.3g')}"


def tables(sec) -> tuple[Table, Table, Table]:
    """The motor table, the fixed-time check on paper-limited and the wind table."""
    t = sec["motor_table"]
    motor = Table(["controller"] + [f"{p}{' (ideal, Table 2)' if p == t['ideal'] else ''}" for p in t["presets"]],
                  [[n] + [_motor_cell(_cell(t["rows"], p, n)) for p in t["presets"]] for n in t["controllers"]])
    ft = sec["fixed_time"]
    e0s = sorted({r["e0"] for r in ft["rows"]})
    fixed_rows = []
    for n in dict.fromkeys(r["controller"] for r in ft["rows"]):
        rs = [r for r in ft["rows"] if r["controller"] == n]
        cells = [n, num(ft["t_max"][n], ".1f")]
        for e0 in e0s:
            sub = [r for r in rs if r["e0"] == e0]
            worst = max(r["settling_time"] for r in sub)
            cells.append(f"{num(worst, '.1f')} (<= {num(max(r['bound'] for r in sub), '.0f')})")
        cells.append(num(max(r["max_tilt_deg"] for r in rs), ".1f"))
        fixed_rows.append(cells)
    fixed = Table(["controller", "T in region [s]"] + [f"{num(e, 'g')} m" for e in e0s] + ["peak tilt [deg]"], fixed_rows)
    w = sec["wind"]
    wind_rows = []
    for n in dict.fromkeys(r["controller"] for r in w["rows"]):
        rs = [r for r in w["rows"] if r["controller"] == n]
        ok = [r for r in rs if r["ok"]]
        xs = [r["x_rms_after"] for r in ok]
        wind_rows.append([n, f"{len(ok)} of {len(rs)}", num(float(np.median(xs)), ".3g") if xs else MISSING,
                          num(max(r["max_tilt_deg"] for r in rs), ".0f"),
                          num(max(r["max_position_error"] for r in ok), ".3g") if ok else MISSING])
    wind = Table(["controller", "completed without flip", f"median x RMS after {num(TRANSIENT, 'g')} s [m]", "peak tilt [deg]",
                  "largest position error (flown runs) [m]"], wind_rows)
    return motor, fixed, wind


def _notes(sec):
    ft = sec["fixed_time"]
    w = sec["wind"]
    return {
        "motor": (f"RMS x / y / z after {num(TRANSIENT, 'g')} s [m] of the eq. 79 spiral (100 s); 'flip' = peak tilt of "
                  f"{num(sec['motor_table']['flip_deg'], '.0f')} deg or more. Real presets: motor limits and lag "
                  "(docs/vehicles.md); the ideal column flies Table 1 as printed with unlimited motors."),
        "fixed": (f"Worst settling time [s] to {ft['tolerance']} m over the directions "
                  f"{', '.join(ft['directions'])} on {ft['vehicle']} (runs of {num(ft['duration'], '.0f')} s), with the "
                  "stated bound in brackets: the Lemma 1 bound inside the region where no stage saturates, plus "
                  "the reach time at the bounded speed from outside it (docs/fxt-ibs.md). "
                  + ("Every run completed without a flip" if ft["all_completed"] else "Some runs failed")
                  + ("; every run settled within its bound." if ft["all_within_bound"] else
                     "; some runs exceeded their bound.")),
        "wind": (f"Moderate Dryden turbulence (W20 = 30 kt) and drag {w['drag']} N/(m/s)^2 (RotorPy's) on "
                 f"{w['vehicle']}, the spiral for {num(w['duration'], '.0f')} s, seeds {w['seeds']}."),
    }


def content(sec: dict, results: dict) -> list:
    """The chapter: every controller on every vehicle, the fixed-time check and wind on paper-limited, the claim."""
    motor, fixed, wind = tables(sec)
    n = _notes(sec)
    return [Heading("Every controller on every vehicle, ideal and real motors"), motor, Markdown(n["motor"]),
            Heading(f"Fixed-time check on {sec['fixed_time']['vehicle']}"), fixed, Markdown(n["fixed"]),
            Heading("Moderate Dryden wind with drag"), wind, Markdown(n["wind"]),
            Heading("Claims audit on real motors"),
            claims_table([sec["claim"], *(c.as_dict() for c in mpc_claims(sec["motor_table"]))])]
