"""``fxtquad validate``: the simulator against real flights, open loop and closed loop (docs/validation.md).

For every flight below a folder (:func:`validate`):

* **open loop** -- the identified vehicle's specific force from the logged PWM, battery and
  body velocity (:func:`~.identify.specific_force`) against the accelerometer, RMSE of the
  3-vector [m/s^2], beside the constant-thrust baseline (the flight's mean measured specific
  force); the angular acceleration from the PWM moments against the differentiated gyro
  (both low-passed at 10 Hz), beside the zero baseline;
* **closed loop** -- the logged setpoints, held repeats dropped, each held until the next
  (``interpolation = "hold"``: the flights stream position set-points from the ground, which
  the firmware holds between packets and which carry no velocity, acceleration or body-rate
  feed-forward; docs/validation.md gives the evidence) flown from
  the logged state at the window's start by the flight's controller (``auto``: the path's
  hint) in the identified vehicle, at that flight's battery voltage, with the estimator
  model of :class:`EstimatorModel` (latency and noise of the on-board estimate against motion
  capture, measured on the train flights); the simulated position RMS against the same logged
  setpoints over the same rows as the real one.

``real_position_rms`` is the RMS over the window's rows of ``|p - sp|`` as logged (no time
shift); the window is :func:`~.identify.flight_window`'s. A flight is ``excluded`` only when less
than half of it is real data.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .identify import (Identified, _smooth, angular_acceleration, angular_acceleration_model, body_velocity, flight_key,
                       flight_window, load_identified, read_split, specific_force)
from .reader import RealFlight, read_directory

#: Simulation step [s] (the firmware's 1 kHz tick).
DT = 1e-3
#: Controllers ``--controller auto`` chooses between.
AUTO = "auto"
#: Least share of real rows a flight must have to be validated.
MIN_REAL = 0.5
#: How long the simulation flies before the scored window [s], and the rows after take-off it waits at least.
LEAD = 0.7
AIRBORNE_ROWS = 30
#: A setpoint held longer than this many rows stood still (:func:`_setpoint_knots`).
HOLD_ROWS = 5
#: Bounds of the per-flight thrust trim [-].
TRIM_RANGE = (0.7, 1.4)
#: Fixed seed of the estimator-noise draws (flight k takes child k).
SEED = 20260305


@dataclass(frozen=True)
class EstimatorModel:
    """The on-board estimate as the controller sees it: motion capture delayed and noisy.

    Attributes
    ----------
    delay : float
        Latency of the estimate behind motion capture [s] (a whole number of ms).
    position_noise : float
        Standard deviation of the estimate about motion capture [m].
    velocity_noise : float
        [m/s].
    """

    delay: float
    position_noise: float
    velocity_noise: float


def measure_estimator(flights: list[RealFlight], keys: list[str] | None = None) -> EstimatorModel:
    """Latency and noise of the EKF against motion capture over the given flights' windows.

    The latency is the shift (0 to 100 ms, by rows) that minimises the RMS of
    ``estimate(t) - mocap(t - L)``; the noise is that RMS per axis at the best shift.
    """
    chosen = [f for f in flights if keys is None or flight_key(f) in keys]
    best = None
    for d in range(0, 11):
        se_p = se_v = 0.0
        n = 0
        for f in chosen:
            w = flight_window(f)
            if w is None:
                continue
            i0, i1 = w
            i0 += d
            e = f.estimate_position[i0:i1] - f.position[i0 - d:i1 - d]
            ev = f.estimate_velocity[i0:i1] - f.velocity[i0 - d:i1 - d]
            se_p += float((e ** 2).sum())
            se_v += float((ev ** 2).sum())
            n += e.shape[0]
        if n == 0:
            continue
        rms = math.sqrt(se_p / (3 * n))
        if best is None or rms < best[1]:
            best = (d, rms, math.sqrt(se_v / (3 * n)))
    if best is None:
        return EstimatorModel(0.0, 0.0, 0.0)
    return EstimatorModel(delay=best[0] * 0.01, position_noise=best[1], velocity_noise=best[2])


@dataclass
class FlightValidation:
    """One flight's entry of validation.json (:meth:`row`) and the series its figures draw."""

    file: str
    controller: str
    status: str
    reason: str = ""
    window: tuple[float, float] | None = None
    numbers: dict = field(default_factory=dict)
    series: dict = field(default_factory=dict)

    def row(self) -> dict:
        """The JSON entry: file, controller, status, window [s], numbers; or the exclusion's reason."""
        if self.status == "excluded":
            return {"file": self.file, "controller": self.controller, "status": "excluded", "reason": self.reason}
        out = {"file": self.file, "controller": self.controller, "status": self.status,
               "window": list(self.window) if self.window else None}
        if self.reason:
            out["message"] = self.reason
        out.update(self.numbers)
        return out


def _rms_rows(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum(e * e, axis=1))))


def open_loop(model: Identified, f: RealFlight, w: tuple[int, int], trim: float = 1.0) -> dict:
    """Specific force and angular acceleration of the model against the logs over window ``w`` (module docstring).

    ``specific_force_rmse`` is the identified model's; ``trimmed_specific_force_rmse`` the same with
    the thrust scaled by the flight's pre-window ``trim`` (:func:`thrust_trim`).
    """
    i0, i1 = w
    full = specific_force(model, f)
    pred = full[i0:i1]
    trimmed = pred.copy()
    trimmed[:, 2] = trim * (pred[:, 2] + model.drag_linear[1] * body_velocity(f)[i0:i1, 2] / model.mass) \
        - model.drag_linear[1] * body_velocity(f)[i0:i1, 2] / model.mass
    meas = f.specific_force[i0:i1]
    base = meas - meas.mean(axis=0)
    aa_m = _smooth(angular_acceleration(f))[i0:i1]
    aa_p = _smooth(angular_acceleration_model(model, f))[i0:i1]
    aa_m = aa_m - aa_m.mean(axis=0)
    aa_p = aa_p - aa_p.mean(axis=0)
    bias = (pred - meas).mean(axis=0)
    return {
        "specific_force_rmse": _rms_rows(pred - meas),
        "baseline_specific_force_rmse": _rms_rows(base),
        "specific_force_bias": [float(v) for v in bias],
        "specific_force_rmse_unbiased": _rms_rows(pred - meas - bias),
        "trimmed_specific_force_rmse": _rms_rows(trimmed - meas),
        "thrust_trim": trim,
        "angular_acceleration_rmse": _rms_rows(aa_p - aa_m),
        "baseline_angular_acceleration_rmse": _rms_rows(aa_m),
    }


def _setpoint_knots(f: RealFlight, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
    """Times (from row ``i0``) and positions of the setpoint's new values (held repeats dropped).

    A hold longer than :data:`HOLD_ROWS` rows is a setpoint that really stood still: its last row
    is kept too, so that the spline stays put there instead of ringing across the gap.
    """
    sp = f.setpoint_position[i0:i1]
    t = f.t[i0:i1] - f.t[i0]
    n = sp.shape[0]
    changed = np.ones(n, dtype=bool)
    changed[1:] = np.any(sp[1:] != sp[:-1], axis=1)
    keep = changed.copy()
    starts = np.flatnonzero(changed)
    ends = np.append(starts[1:], n) - 1  # last row of each run of one value
    long = (ends - starts) > HOLD_ROWS
    keep[ends[long]] = True
    keep[-1] = True
    return t[keep], sp[keep]


def make_controller_for(name: str, vehicle, vbat: float, model: Identified, trim: float = 1.0):
    """The controller ``name`` for the identified vehicle at battery voltage ``vbat`` [V].

    The firmware controllers (``cf-pid``, ``cf-mellinger``) get the identified thrust map at
    that voltage (the battery term and the flight's ``trim`` folded into the map's scale) and the vehicle as their
    reference; any other registered controller its defaults.
    """
    from ..control import make_controller

    ctrl = make_controller(name)
    hw_cls = getattr(type(ctrl), "__init__", None)
    if name in ("cf-pid", "cf-mellinger") and hw_cls is not None:
        from ..actuators.thrust_map import FIRMWARE_MAPS, ThrustMap
        from ..control.crazyflie import CrazyflieHardware

        scale = trim * (1.0 + model.battery_coefficient * (vbat - model.v_ref))
        c = [scale * v for v in model.map_coefficients]
        fw = FIRMWARE_MAPS["2.1+"]
        tm = ThrustMap(c0=c[0], c1=c[1], c2=c[2], c3=c[3], thrust_min=fw.thrust_min, thrust_max=fw.thrust_max,
                       torque_ratio=model.torque_ratio)
        hw = CrazyflieHardware.of(vehicle, thrust_map=tm, battery_voltage=float(vbat))
        ctrl = type(ctrl)(hardware=hw)
    return ctrl


def thrust_trim(model: Identified, f: RealFlight, i0: int) -> float:
    """The flight's thrust scale measured before its scored window: mean measured over mean modelled
    body-z specific force on the rows from :func:`start_row` to the window's start (clipped to
    :data:`TRIM_RANGE`). It measures the battery and propellers of that flight; the scored rows never
    enter it."""
    s0 = start_row(f, i0)
    if i0 - s0 < 10:
        return 1.0
    pred = specific_force(model, f)[s0:i0, 2]
    k = float(f.specific_force[s0:i0, 2].mean() / pred.mean()) if pred.mean() > 0 else 1.0
    return min(max(k, TRIM_RANGE[0]), TRIM_RANGE[1])


def start_row(f: RealFlight, i0: int) -> int:
    """The row the simulation starts from: :data:`LEAD` s before the window, once airborne (the
    controller's integrators settle before the scored rows, as the real ones had)."""
    s0 = int(np.searchsorted(f.t, f.t[i0] - LEAD))
    lo = (f.takeoff_index or 0) + int(AIRBORNE_ROWS)
    return max(min(s0, i0), min(lo, i0))


def closed_loop(f: RealFlight, w: tuple[int, int], controller: str, vehicle_name: str, model: Identified,
                est: EstimatorModel, seed: int, trim: float = 1.0,
                overrides: dict | None = None) -> tuple[dict, dict, str, str]:
    """Fly the flight's setpoints in the simulator (module docstring).

    Returns
    -------
    numbers : dict
        ``sim_position_rms`` [m], ``sim_axis_rms`` (3,) [m].
    series : dict
        ``t`` [s from the file's first row], ``position`` (n, 3) [m], ``forces`` (n, 4) [N].
    status, message : str
        The run's status and message.
    """
    from ..plant.vehicle import get_vehicle
    from ..scenario.config import parse_scenario
    from ..simulation.simulate import simulate

    i0, i1 = w
    s0 = start_row(f, i0)
    tk, pk = _setpoint_knots(f, s0, i1)
    duration = math.floor((f.t[i1 - 1] - f.t[s0]) / DT) * DT
    vehicle = get_vehicle(vehicle_name)
    vbat = float(np.median(f.vbat[i0:i1]))
    ctrl = make_controller_for(controller, vehicle, vbat, model, trim)
    with tempfile.TemporaryDirectory(prefix="fxtquad-validate-") as tmp:
        path = Path(tmp) / "setpoints.csv"
        rows = "\n".join(f"{float(a)!r},{float(b[0])!r},{float(b[1])!r},{float(b[2])!r},0.0" for a, b in zip(tk, pk))
        path.write_text("t,x,y,z,yaw\n" + rows + "\n", encoding="utf-8")
        e = f.euler[s0]
        data = {
            "scenario": {"name": f"validate {f.file}", "duration": duration, "dt": DT, "seed": seed},
            "vehicle": {"preset": vehicle_name},
            "reference": {"kind": "waypoints", "file": str(path), "interpolation": "hold"},
            "initial": {"position": [float(v) for v in f.position[s0]],
                        "velocity": [float(v) for v in f.velocity[s0]],
                        "attitude": [float(e[0]), float(e[1]), float(e[2])],
                        "rates": [float(v) for v in f.gyro[s0]]},
            "aero": {"drag": [float(v) for v in model.drag_quadratic]},
            "output": {"log_every": 10},
            "limits": {"position": 50.0},
        }
        if est.position_noise > 0:
            # the measured latency is reported, not flown: the sensor block would delay the gyro
            # with the position, which the firmware reads directly (docs/validation.md)
            data["sensors"] = {"position_noise": est.position_noise}
        data.update(overrides or {})
        sc = parse_scenario(data, base_dir=tmp)
        res = simulate(sc, ctrl)
    from ..plant.quadrotor import X, Y, Z

    ts = res.t
    pos = res.states[:, [X, Y, Z]]
    t_real = f.t[i0:i1] - f.t[s0]
    n_ok = int(np.searchsorted(ts, t_real[-1], side="right"))
    if res.status.value != "completed" or ts.size < 2:
        return {}, {"t": ts + f.t[s0], "position": pos, "forces": res.motor_forces}, res.status.value, res.message
    sim_p = np.column_stack([np.interp(t_real, ts[:n_ok] if n_ok > 1 else ts, pos[:n_ok, k] if n_ok > 1 else pos[:, k])
                             for k in range(3)])
    err = sim_p - f.setpoint_position[i0:i1]
    numbers = {"sim_position_rms": _rms_rows(err),
               "sim_axis_rms": [float(v) for v in np.sqrt(np.mean(err * err, axis=0))]}
    series = {"t": ts + f.t[s0], "position": pos, "forces": res.motor_forces}
    return numbers, series, res.status.value, res.message


def validate_flight(f: RealFlight, controller: str, vehicle_name: str, model: Identified, est: EstimatorModel,
                    seed: int = 0, closed: bool = True) -> FlightValidation:
    """One flight's open- and closed-loop comparison (module docstring)."""
    ctrl = f.controller_hint if controller == AUTO else controller
    if f.real_fraction < MIN_REAL:
        why = "; ".join(sorted({r for _, _, r in f.cuts}))
        return FlightValidation(f.file, ctrl, "excluded",
                                reason=f"only {100 * f.real_fraction:.0f}% of the rows are real ({why})")
    w = flight_window(f)
    if w is None:
        return FlightValidation(f.file, ctrl, "excluded", reason="no airborne window with an active setpoint")
    i0, i1 = w
    err = f.position[i0:i1] - f.setpoint_position[i0:i1]
    numbers = {"real_position_rms": _rms_rows(err),
               "real_axis_rms": [float(v) for v in np.sqrt(np.mean(err * err, axis=0))]}
    trim = thrust_trim(model, f, i0)
    numbers.update(open_loop(model, f, w, trim))
    numbers["battery_median"] = float(np.median(f.vbat[i0:i1]))
    numbers["real_fraction"] = float(f.real_fraction)
    numbers["cuts"] = [[int(a), int(b), r] for a, b, r in f.cuts]
    status, message, series = "completed", "", {}
    if closed:
        sim, series, status, message = closed_loop(f, w, ctrl, vehicle_name, model, est, seed, trim)
        numbers.update(sim)
        if "sim_position_rms" in sim and numbers["real_position_rms"] > 0:
            numbers["sim_over_real"] = sim["sim_position_rms"] / numbers["real_position_rms"]
    series["real"] = {"t": f.t[i0:i1], "position": f.position[i0:i1], "setpoint": f.setpoint_position[i0:i1],
                      "pwm": f.pwm[i0:i1]}
    return FlightValidation(f.file, ctrl, status, reason=message, window=(float(f.t[i0]), float(f.t[i1 - 1])),
                            numbers=numbers, series=series)


def summarise(rows: list[FlightValidation], test: set[str]) -> dict:
    """The summary: the issue's targets on the test flights (not used for identification), with verdicts."""
    done = [r for r in rows if r.status == "completed" and "sim_over_real" in r.numbers]
    seen, uniq = set(), []
    for r in done:  # a file that repeats another byte for byte counts once
        d = r.numbers.get("digest")
        if d in seen:
            continue
        seen.add(d)
        uniq.append(r)
    tst = [r for r in uniq if _key(r.file) in test]
    # every test flight that was validated counts: one the simulation lost (diverged) has ratio inf
    flown = []
    for r in rows:
        if r.status != "excluded" and _key(r.file) in test and r.numbers.get("digest") not in {
                u.numbers.get("digest") for u in flown}:
            flown.append(r)
    ratios = [r.numbers.get("sim_over_real", math.inf) for r in flown]
    dev = [abs(x - 1.0) for x in ratios]
    lost = [r.file for r in flown if "sim_over_real" not in r.numbers]
    out: dict = {"flights": len(rows), "completed": len(done), "excluded": sum(r.status == "excluded" for r in rows),
                 "test_flights": len(flown), "train_flights": len([r for r in uniq if _key(r.file) not in test])}
    if flown:
        med = float(np.median(dev))
        worst = float(max(max(x, 1.0 / x) if x > 0 else math.inf for x in ratios))
        done_dev = [abs(r.numbers["sim_over_real"] - 1.0) for r in tst]
        out["closed_loop"] = {
            "median_abs_ratio_minus_1": med, "worst_factor": worst,
            "median_abs_ratio_minus_1_completed": _median(done_dev),
            "simulation_lost": lost,
            "target_median": 0.20, "target_factor": 1.6,
            "met_median": bool(med <= 0.20),
            "met_every_flight": bool(worst <= 1.6),
        }
    if flown:
        base = [r.numbers["baseline_specific_force_rmse"] for r in flown]
        sf = [r.numbers["specific_force_rmse"] / b for r, b in zip(flown, base)]
        sfu = [r.numbers["specific_force_rmse_unbiased"] / b for r, b in zip(flown, base)]
        sft = [r.numbers["trimmed_specific_force_rmse"] / b for r, b in zip(flown, base)]
        tre = [(r, s) for r, s in zip(flown, sf) if "trefoil" in r.file]
        out["open_loop"] = {
            "median_ratio": float(np.median(sf)), "median_ratio_unbiased": float(np.median(sfu)),
            "median_ratio_trimmed": float(np.median(sft)),
            "worst_trefoil_ratio_trimmed": _max([s for r, s in zip(flown, sft) if "trefoil" in r.file]),
            "worst_trefoil_ratio": float(max(s for _, s in tre)) if tre else None,
            "slow_flights_median_ratio": _median([s for r, s in zip(flown, sf) if "_slow" in r.file]),
            "target": 0.7, "met_median": bool(np.median(sf) <= 0.7),
            "met_every_trefoil": bool(tre and all(s <= 0.7 for _, s in tre)),
        }
        out["ranking"] = ranking(flown)
    return out


def _median(v):
    return float(np.median(v)) if v else None


def _max(v):
    return float(max(v)) if v else None


def _key(file: str) -> str:
    from .reader import flight_stem

    parent = str(Path(file).parent).replace("\\", "/")
    return flight_stem(file) if parent in ("", ".") else f"{parent}/{flight_stem(file)}"


def ranking(rows: list[FlightValidation]) -> dict:
    """Per trefoil speed, the sign of (Mellinger - PID) mean position RMS, real and simulated."""
    out = {}
    for speed in ("slow", "medium", "fast"):
        sel = [r for r in rows if "trefoil" in r.file and f"_{speed}" in r.file]
        by = {c: [r for r in sel if r.controller == c] for c in ("cf-pid", "cf-mellinger")}
        if not by["cf-pid"] or not by["cf-mellinger"]:
            continue
        real = {c: float(np.mean([r.numbers["real_position_rms"] for r in v])) for c, v in by.items()}
        sim = {c: float(np.mean([r.numbers.get("sim_position_rms", math.nan) for r in v])) for c, v in by.items()}
        dr = real["cf-mellinger"] - real["cf-pid"]
        ds = sim["cf-mellinger"] - sim["cf-pid"]  # NaN when a simulation was lost: not reproduced
        out[speed] = {"real_pid": real["cf-pid"], "real_mellinger": real["cf-mellinger"], "sim_pid": sim["cf-pid"],
                      "sim_mellinger": sim["cf-mellinger"], "real_difference": dr, "sim_difference": ds,
                      "sign_reproduced": bool(math.isfinite(ds) and np.sign(dr) == np.sign(ds)),
                      "flights": {c: len(v) for c, v in by.items()}}
    out["speeds_reproduced"] = sum(1 for v in out.values() if isinstance(v, dict) and v["sign_reproduced"])
    out["met"] = out["speeds_reproduced"] >= 2
    return out


def validate(data: str | Path, controller: str = AUTO, vehicle: str = "crazyflie-nb",
             model: Identified | None = None, closed: bool = True) -> tuple[list[FlightValidation], list, dict]:
    """Validate every flight below ``data`` (module docstring).

    Parameters
    ----------
    data : str or Path
        Folder of NanoBench flights (recursively).
    controller : str
        ``"auto"`` (the path's hint) or a controller name.
    vehicle : str
        Vehicle preset flown.
    model : Identified, optional
        The open-loop model (default: the shipped identification).
    closed : bool
        Fly the closed loop too.

    Returns
    -------
    rows : list of FlightValidation
    refusals : list of Refusal
    summary : dict

    Raises
    ------
    InputError
        ``data`` is not a folder, holds no flight, or an unknown controller or vehicle.
    """
    from ..control import make_controller
    from ..plant.vehicle import get_vehicle

    get_vehicle(vehicle)
    if controller != AUTO:
        make_controller(controller)
    model = model or load_identified()
    flights, refused = read_directory(data)
    if not flights and not refused:
        raise InputError(f"--data: no flight files (.csv, .csv.xz, .csv.gz) below {data}")
    train, _ = read_split()
    est = measure_estimator(flights, train) if any(flight_key(f) in train for f in flights) \
        else measure_estimator(flights)
    rows = []
    for k, f in enumerate(flights):
        r = validate_flight(f, controller, vehicle, model, est, seed=SEED + k, closed=closed)
        r.numbers["digest"] = f.digest
        r.numbers["used_for_identification"] = flight_key(f) in train
        rows.append(r)
    test = {flight_key(f) for f in flights if flight_key(f) not in train}
    summary = summarise(rows, test)
    summary["estimator_model"] = {"delay": est.delay, "position_noise": est.position_noise,
                                  "velocity_noise": est.velocity_noise}
    summary["refused"] = [{"file": r.file, "reason": r.reason} for r in refused]
    return rows, refused, summary
