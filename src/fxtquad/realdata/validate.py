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
from .identify import (ROW, Identified, _smooth, angular_acceleration, angular_acceleration_model, balancing_gains,
                       battery_series, body_velocity, flight_key, flight_window, kinematic_specific_force,
                       load_identified, motor_forces, read_split, specific_force)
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
#: Rows before the simulation's start whose logged PID outputs give its velocity integrals (:func:`logged_integrators`).
SEED_ROWS = 10
#: Actuation delays [s] the closed loop is flown with on the train flights (:func:`fit_closed_loop_delay`).
DELAY_CANDIDATES = tuple(round(0.005 * k, 3) for k in range(9))
#: How the closed loop takes the battery: the logged series (:func:`battery_trace`) or the window's median.
BATTERY_MODES = ("series", "median")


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
    the thrust scaled by the flight's pre-window ``trim`` (:func:`thrust_trim`);
    ``kinematic_specific_force_rmse_unbiased`` is motion capture's body specific force
    (:func:`~.identify.kinematic_specific_force`) against the accelerometer, both means removed:
    how well an independent measurement of the same quantity agrees with it (no model).
    """
    i0, i1 = w
    full = specific_force(model, f)
    pred = full[i0:i1]
    trimmed = pred.copy()
    trimmed[:, 2] = trim * (pred[:, 2] + model.drag_linear[1] * body_velocity(f)[i0:i1, 2] / model.mass) \
        - model.drag_linear[1] * body_velocity(f)[i0:i1, 2] / model.mass
    meas = f.specific_force[i0:i1]
    base = meas - meas.mean(axis=0)
    kin = kinematic_specific_force(f)[i0:i1]
    aa_m = _smooth(angular_acceleration(f))[i0:i1]
    aa_p = _smooth(angular_acceleration_model(model, f))[i0:i1]
    aa_m = aa_m - aa_m.mean(axis=0)
    aa_p = aa_p - aa_p.mean(axis=0)
    bias = (pred - meas).mean(axis=0)
    # the one scale that fits the predicted angular acceleration best (J_model / J_effective per axis):
    # a diagnostic of the inertia the logs cannot identify, never used for the scored numbers
    aa_k = (aa_p * aa_m).sum(axis=0) / np.maximum((aa_p * aa_p).sum(axis=0), 1e-300)
    return {
        "specific_force_rmse": _rms_rows(pred - meas),
        "baseline_specific_force_rmse": _rms_rows(base),
        "specific_force_bias": [float(v) for v in bias],
        "specific_force_rmse_unbiased": _rms_rows(pred - meas - bias),
        "trimmed_specific_force_rmse": _rms_rows(trimmed - meas),
        "kinematic_specific_force_rmse_unbiased": _rms_rows(kin - kin.mean(axis=0) - base),
        "thrust_trim": trim,
        "angular_acceleration_rmse": _rms_rows(aa_p - aa_m),
        "baseline_angular_acceleration_rmse": _rms_rows(aa_m),
        "angular_acceleration_best_scale": [float(v) for v in aa_k],
        "angular_acceleration_rmse_best_scale": _rms_rows(aa_p * aa_k[None, :] - aa_m),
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


def make_controller_for(name: str, vehicle, vbat: float, model: Identified, trim: float = 1.0,
                        trace: tuple[float, ...] = (), initial: dict | None = None, motor_gains: bool = True):
    """The controller ``name`` for the identified vehicle at battery voltage ``vbat`` [V].

    The firmware controllers (``cf-pid``, ``cf-mellinger``) get the identified thrust map scaled
    by the flight's ``trim``, the identified battery term and the vehicle as their reference; the
    battery is the series ``trace`` [V, one sample per :data:`~.identify.ROW` from the
    simulation's start] when given, else constant at ``vbat``; ``initial`` sets named state
    entries (:func:`logged_integrators`); ``motor_gains`` is ``True`` (the identified gains),
    ``False`` (four equal motors) or four gains [-] (:func:`motor_trim`). Any other registered
    controller gets its defaults.
    """
    from ..control import make_controller

    ctrl = make_controller(name)
    if name in ("cf-pid", "cf-mellinger"):
        from ..actuators.thrust_map import FIRMWARE_MAPS, ThrustMap
        from ..control.crazyflie import CrazyflieHardware

        c = [trim * v for v in model.map_coefficients]
        fw = FIRMWARE_MAPS["2.1+"]
        tm = ThrustMap(c0=c[0], c1=c[1], c2=c[2], c3=c[3], thrust_min=fw.thrust_min, thrust_max=fw.thrust_max,
                       torque_ratio=model.torque_ratio)
        hw = CrazyflieHardware.of(vehicle, thrust_map=tm, battery_voltage=float(vbat), battery_trace=tuple(trace),
                                  battery_step=ROW, battery_coefficient=float(model.battery_coefficient),
                                  battery_v_ref=float(model.v_ref),
                                  motor_gains=_gains(model, motor_gains))
        ctrl = type(ctrl)(hardware=hw, initial=initial)
    return ctrl


def _gains(model: Identified, motor_gains) -> tuple[float, float, float, float]:
    """The four motor gains a closed loop flies: the identified ones, four equal ones, or those given."""
    if motor_gains is True:
        return tuple(float(k) for k in model.motor_gains)
    if motor_gains is False:
        return (1.0, 1.0, 1.0, 1.0)
    return tuple(float(k) for k in motor_gains)


def motor_trim(model: Identified, f: RealFlight, start: int, stop: int) -> list[float]:
    """Each motor's gain [-] (mean 1) that makes the mean roll, pitch and yaw moments of rows
    ``start`` to ``stop`` (exclusive) vanish, from the logged PWM through the identified map at
    equal gains: the identification's step 3 (:func:`~.identify.identify`) on one flight's rows.
    Measured before the scored window (``stop`` its first row), it says how that flight's motors
    share the thrust without reading a scored row."""
    F = motor_forces(model.model_copy(update={"motor_gains": [1.0, 1.0, 1.0, 1.0]}), f)[start:stop].sum(axis=0)
    return [float(v) for v in balancing_gains(F)]


def battery_trace(f: RealFlight, s0: int, i1: int) -> tuple[float, ...]:
    """The logged battery (:func:`~.identify.battery_series`) from row ``s0`` to ``i1`` on a uniform
    :data:`~.identify.ROW` grid from ``t[s0]`` [V]."""
    vb = battery_series(f)[s0:i1]
    t = f.t[s0:i1] - f.t[s0]
    grid = np.arange(int(math.floor(t[-1] / ROW)) + 2) * ROW
    return tuple(float(v) for v in np.interp(grid, t, vb))


def logged_integrators(f: RealFlight, s0: int, controller: str) -> dict[str, float]:
    """The firmware controller's integrals at row ``s0``, from what the log allows (docs/validation.md).

    Both laws' position integrals are the logged error (set-point minus on-board estimate) summed
    from the first row with an active set-point (where the firmware's integrals start at 0) to
    ``s0``, one 10 ms step per row (the PID's position loop runs at 100 Hz; the Mellinger's 500 Hz
    sum is the same integral), each clamped as the firmware clamps it. ``cf-pid`` then takes its
    three velocity integrals from its logged outputs over the :data:`SEED_ROWS` rows before ``s0``
    (median): the desired roll and legacy pitch give ``s_vy``, ``s_vx``, the thrust command
    ``s_vz``, each output's own equation solved for the integral (rows where it was clamped
    left out). The attitude and rate integrals are not logged: they start at 0.
    """
    from ..control.cf_mellinger import CfMellingerGains
    from ..control.cf_pid import LIMIT_FACTOR, THRUST_SCALE, CfPIDGains

    act = np.flatnonzero(f.setpoint_active[:s0])
    if act.size == 0:
        return {}
    a0 = int(act[0])
    e = f.setpoint_position[a0:s0] - f.estimate_position[a0:s0]
    if controller == "cf-mellinger":
        gn = CfMellingerGains()
        lim = np.array([gn.i_range_xy, gn.i_range_xy, gn.i_range_z])
        ip = np.zeros(3)
        for row in e:
            ip = np.clip(ip + row * ROW, -lim, lim)
        return {"int_ex": float(ip[0]), "int_ey": float(ip[1]), "int_ez_offset": float(ip[2])}
    if controller != "cf-pid":
        return {}
    gn = CfPIDGains()
    sz = np.clip(np.cumsum(e[:, 2]) * ROW, -gn.posvel_ilimit, gn.posvel_ilimit)  # the limit (5000) never binds
    out = {"z_integral": float(sz[-1])}
    k = np.arange(max(a0, s0 - SEED_ROWS), s0)
    if k.size == 0:
        return out
    psi = f.estimate_euler[k, 2]
    c, s = np.cos(psi), np.sin(psi)
    sp, p, v = f.setpoint_position[k], f.estimate_position[k], f.estimate_velocity[k]
    vlim = LIMIT_FACTOR * gn.vel_max_xy
    vdx = np.clip(gn.pos_kp_xy * (c * (sp[:, 0] - p[:, 0]) + s * (sp[:, 1] - p[:, 1])), -vlim, vlim)
    vdy = np.clip(gn.pos_kp_xy * (-s * (sp[:, 0] - p[:, 0]) + c * (sp[:, 1] - p[:, 1])), -vlim, vlim)
    vbx = c * v[:, 0] + s * v[:, 1]
    vby = -s * v[:, 0] + c * v[:, 1]
    roll, pitch_l, thrust = f.pid_outputs[k, 0], f.pid_outputs[k, 1], f.pid_outputs[k, 3]
    vzlim = LIMIT_FACTOR * max(gn.vel_max_z, 0.5)
    szk = sz[k - a0]
    vdz = np.clip(gn.pos_kp_z * (sp[:, 2] - p[:, 2]) + gn.pos_ki_z * szk, -vzlim, vzlim)
    tl = gn.tilt_limit
    ok_p, ok_r = np.abs(pitch_l) < tl, np.abs(roll) < tl
    ok_t = (thrust > gn.thrust_min) & (thrust < 65535.0)
    if gn.vel_ki_xy > 0 and ok_p.any():  # pitch_L = -(kp (vdx - vbx) + ki s_vx)
        out["vx_integral"] = float(np.median((-pitch_l - gn.vel_kp_xy * (vdx - vbx))[ok_p]) / gn.vel_ki_xy)
    if gn.vel_ki_xy > 0 and ok_r.any():  # roll = -(kp (vdy - vby) + ki s_vy)
        out["vy_integral"] = float(np.median((-roll - gn.vel_kp_xy * (vdy - vby))[ok_r]) / gn.vel_ki_xy)
    if gn.vel_ki_z > 0 and ok_t.any():  # T = 1000 (kp (vdz - vz) + ki s_vz) + base
        vz_out = (thrust - gn.thrust_base) / THRUST_SCALE - gn.vel_kp_z * (vdz - v[:, 2])
        out["vz_integral"] = float(np.median(vz_out[ok_t]) / gn.vel_ki_z)
    return out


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
                overrides: dict | None = None, battery: str = "series",
                seeded: bool = True, motor_gains: bool | list[float] = True) -> tuple[dict, dict, str, str]:
    """Fly the flight's setpoints in the simulator (module docstring).

    ``battery`` is ``"series"`` (the logged voltage over time, :func:`battery_trace`) or
    ``"median"`` (constant at the window's median); ``seeded`` starts the firmware controller's
    integrals from the log (:func:`logged_integrators`), else at their hover values;
    ``motor_gains`` gives each motor its identified gain (``True``), all four the map's thrust
    (``False``), or the four gains given (:func:`motor_trim`).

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
    if battery not in BATTERY_MODES:
        raise InputError(f"battery: one of {', '.join(BATTERY_MODES)} (got {battery!r})")
    trace = battery_trace(f, s0, i1) if battery == "series" else ()
    initial = logged_integrators(f, s0, controller) if seeded else None
    ctrl = make_controller_for(controller, vehicle, vbat, model, trim, trace, initial, motor_gains)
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
        if model.closed_loop_delay is not None:
            data["actuators"] = {"delay": float(model.closed_loop_delay)}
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


def motor_spread(forces: np.ndarray) -> float:
    """RMS [N] of four motor forces (n, 4) about their row's mean, each motor's mean offset taken off
    (a weaker motor's steady trim is not an oscillation): how hard the attitude loop works."""
    d = forces - forces.mean(axis=1, keepdims=True)
    d = d - d.mean(axis=0)
    return float(np.sqrt(np.mean(d * d)))


def fit_closed_loop_delay(flights: list[RealFlight], train: list[str], model: Identified,
                          candidates: tuple[float, ...] = DELAY_CANDIDATES) -> dict:
    """The PWM-to-thrust delay the closed loop flies, chosen on the train flights only (docs/validation.md).

    The open-loop delay (:attr:`~.identify.Identified.delay`) is where the logged moments correlate
    best with the gyro; it includes the logging offset between the streams, and flown as a physical
    delay it drives the firmware's attitude loop into a limit cycle that the real vehicle does not
    show. Each candidate is flown (``cf-pid``/``cf-mellinger`` as each flight flew) on every train
    flight; its score is the median over the train flights of the simulated motors' spread
    (:func:`motor_spread`) over the real one (the logged PWM through the identified map); a lost
    flight counts infinite. The candidate whose median is nearest 1 (in ratio) is taken.

    Returns
    -------
    dict
        ``delay`` [s], ``median_spread_ratio`` per candidate, ``real_spread`` per flight [N].
    """
    chosen = [f for f in flights if flight_key(f) in train and flight_window(f) is not None]
    est = measure_estimator(chosen)
    real = {}
    for f in chosen:
        i0, i1 = flight_window(f)
        real[flight_key(f)] = motor_spread(motor_forces(model, f)[i0:i1])
    scores = {}
    for d in candidates:
        ratios = []
        for k, f in enumerate(chosen):
            w = flight_window(f)
            trim = thrust_trim(model, f, w[0])
            num, series, status, _ = closed_loop(f, w, f.controller_hint, "crazyflie-nb", model, est, SEED + k, trim,
                                                 overrides={"actuators": {"delay": float(d)}})
            if status != "completed":
                ratios.append(math.inf)
                continue
            t_real = f.t[w[0]:w[1]]
            keep = (series["t"] >= t_real[0]) & (series["t"] <= t_real[-1])
            ratios.append(motor_spread(series["forces"][keep]) / real[flight_key(f)])
        scores[f"{d:.3f}"] = float(np.median(ratios))
    best = min(scores, key=lambda k: abs(math.log(scores[k])) if 0 < scores[k] < math.inf else math.inf)
    return {"delay": float(best), "median_spread_ratio": scores,
            "real_spread": {k: round(v, 6) for k, v in real.items()}}


def thrust_offset(model: Identified, f: RealFlight, w: tuple[int, int]) -> dict:
    """Where a flight's open-loop thrust offset sits (docs/validation.md), over window ``w``.

    ``accelerometer_over_kinematics``: mean body-z specific force of the accelerometer over that of
    motion capture (:func:`~.identify.kinematic_specific_force`): the accelerometer's scale and bias;
    ``kinematics_over_model``: motion capture's over the model's (the thrust per mass the map misses:
    battery, propellers, mass); their product is the accelerometer's over the model's. Also the
    battery (median, range, the drop from the first kept row), the share of rows with a motor at the
    65535 cap and the accelerometer's over the model's body-z specific force on those rows (``None``
    with fewer than 10), and the height (ground effect: lowest and median height over the window) [m].
    """
    i0, i1 = w
    meas = f.specific_force[i0:i1, 2].mean()
    kin = kinematic_specific_force(f)[i0:i1, 2].mean()
    full = specific_force(model, f)
    pred = full[i0:i1, 2].mean()
    cap = np.any(f.pwm[i0:i1] >= 65535.0, axis=1)
    vb = f.vbat[i0:i1]
    return {"accelerometer_over_kinematics": float(meas / kin), "kinematics_over_model": float(kin / pred),
            "accelerometer_over_model": float(meas / pred),
            "battery": {"median": float(np.median(vb)), "min": float(vb.min()), "max": float(vb.max()),
                        "first_row": float(f.vbat[0])},
            "pwm_at_cap_share": float(np.mean(cap)),
            "cap_rows_accelerometer_over_model": float(f.specific_force[i0:i1, 2][cap].mean()
                                                       / full[i0:i1, 2][cap].mean()) if cap.sum() >= 10 else None,
            "height_min": float(f.position[i0:i1, 2].min()), "height_median": float(np.median(f.position[i0:i1, 2]))}


def validate_flight(f: RealFlight, controller: str, vehicle_name: str, model: Identified, est: EstimatorModel,
                    seed: int = 0, closed: bool = True, ablations: bool = False) -> FlightValidation:
    """One flight's open- and closed-loop comparison (module docstring).

    ``diagnostics`` holds the measured causes (:func:`thrust_offset`, the integrals the simulation
    started from, the real and simulated motor spread, the motor gains measured before the window
    and over it, :func:`motor_trim`); with ``ablations`` also the simulated position RMS with the
    battery at its median, with the integrals at their hover values, with four equal motors, with
    the motor gains measured before the window (and the thrust trim through them), and with the
    open loop's delay, each changed alone.
    """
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
    trim_before = motor_trim(model, f, start_row(f, i0), i0)
    diag = {"thrust_offset": thrust_offset(model, f, w),
            "real_motor_spread": motor_spread(motor_forces(model, f)[i0:i1]),
            "motor_trim": {"before_window": trim_before, "window": motor_trim(model, f, i0, i1),
                           "identified": [float(k) for k in model.motor_gains]}}
    status, message, series = "completed", "", {}
    if closed:
        sim, series, status, message = closed_loop(f, w, ctrl, vehicle_name, model, est, seed, trim)
        numbers.update(sim)
        if "sim_position_rms" in sim and numbers["real_position_rms"] > 0:
            numbers["sim_over_real"] = sim["sim_position_rms"] / numbers["real_position_rms"]
        diag["initial_integrals"] = logged_integrators(f, start_row(f, i0), ctrl)
        if "forces" in series and "sim_position_rms" in sim:
            keep = (series["t"] >= f.t[i0]) & (series["t"] <= f.t[i1 - 1])
            diag["sim_motor_spread"] = motor_spread(series["forces"][keep])
        if ablations:
            variants = {"battery_median": {"battery": "median"}, "integrals_at_hover": {"seeded": False},
                        "equal_motors": {"motor_gains": False},
                        "motor_trim_before_window": {"motor_gains": trim_before},
                        "open_loop_delay": {"overrides": {"actuators": {"delay": float(model.delay)}}}}
            abl = {}
            # the thrust trim measured through the same motors (the collective depends on the gains)
            trims = {"motor_trim_before_window": thrust_trim(
                model.model_copy(update={"motor_gains": trim_before}), f, i0)}
            for name, kw in variants.items():
                s2, _, st2, _ = closed_loop(f, w, ctrl, vehicle_name, model, est, seed, trims.get(name, trim), **kw)
                abl[name] = {"status": st2, "sim_position_rms": s2.get("sim_position_rms")}
            diag["ablations"] = abl
    numbers["diagnostics"] = diag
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
        sfk = [r.numbers["kinematic_specific_force_rmse_unbiased"] / b for r, b in zip(flown, base)]
        tre = [(r, s) for r, s in zip(flown, sf) if "trefoil" in r.file]
        out["open_loop"] = {
            "median_ratio": float(np.median(sf)), "median_ratio_unbiased": float(np.median(sfu)),
            "median_ratio_trimmed": float(np.median(sft)),
            "worst_trefoil_ratio_trimmed": _max([s for r, s in zip(flown, sft) if "trefoil" in r.file]),
            "worst_trefoil_ratio_unbiased": _max([s for r, s in zip(flown, sfu) if "trefoil" in r.file]),
            "median_ratio_kinematic": float(np.median(sfk)),
            "worst_trefoil_ratio_kinematic": _max([s for r, s in zip(flown, sfk) if "trefoil" in r.file]),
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


def _spread(v: list[float]) -> dict:
    a = np.asarray([x for x in v if math.isfinite(x)], float)
    if a.size == 0:
        return {"n": 0}
    return {"n": int(a.size), "mean": float(a.mean()), "std": float(a.std(ddof=1)) if a.size > 1 else None,
            "min": float(a.min()), "max": float(a.max())}


def difference_interval(a: list[float], b: list[float], level: float = 0.95) -> list[float] | None:
    """Welch's ``level`` interval of ``mean(a) - mean(b)`` [m], or ``None`` with fewer than two of each."""
    from scipy.stats import t as student

    a = np.asarray(a, float)
    b = np.asarray(b, float)
    if a.size < 2 or b.size < 2:
        return None
    va, vb = a.var(ddof=1) / a.size, b.var(ddof=1) / b.size
    se = math.sqrt(va + vb)
    dof = (va + vb) ** 2 / (va ** 2 / (a.size - 1) + vb ** 2 / (b.size - 1)) if se > 0 else 1.0
    h = float(student.ppf(0.5 + level / 2, dof)) * se
    d = float(a.mean() - b.mean())
    return [d - h, d + h]


def ranking(rows: list[FlightValidation]) -> dict:
    """Per trefoil speed, the sign of (Mellinger - PID) mean position RMS, real and simulated, with the
    flight-to-flight spread of each and Welch's 95 % interval of the real and simulated differences."""
    out = {}
    for speed in ("slow", "medium", "fast"):
        sel = [r for r in rows if "trefoil" in r.file and f"_{speed}" in r.file]
        by = {c: [r for r in sel if r.controller == c] for c in ("cf-pid", "cf-mellinger")}
        if not by["cf-pid"] or not by["cf-mellinger"]:
            continue
        rv = {c: [r.numbers["real_position_rms"] for r in v] for c, v in by.items()}
        sv = {c: [r.numbers.get("sim_position_rms", math.nan) for r in v] for c, v in by.items()}
        real = {c: float(np.mean(v)) for c, v in rv.items()}
        sim = {c: float(np.mean(v)) for c, v in sv.items()}
        dr = real["cf-mellinger"] - real["cf-pid"]
        ds = sim["cf-mellinger"] - sim["cf-pid"]  # NaN when a simulation was lost: not reproduced
        ci = difference_interval(rv["cf-mellinger"], rv["cf-pid"])
        out[speed] = {"real_pid": real["cf-pid"], "real_mellinger": real["cf-mellinger"], "sim_pid": sim["cf-pid"],
                      "sim_mellinger": sim["cf-mellinger"], "real_difference": dr, "sim_difference": ds,
                      "sign_reproduced": bool(math.isfinite(ds) and np.sign(dr) == np.sign(ds)),
                      "flights": {c: len(v) for c, v in by.items()},
                      "real_spread": {c: _spread(v) for c, v in rv.items()},
                      "sim_spread": {c: _spread(v) for c, v in sv.items()},
                      "real_difference_interval": ci,
                      "sim_difference_interval": difference_interval(sv["cf-mellinger"], sv["cf-pid"]),
                      "real_sign_resolved": bool(ci is not None and (ci[0] > 0 or ci[1] < 0))}
    out["speeds_reproduced"] = sum(1 for v in out.values() if isinstance(v, dict) and v["sign_reproduced"])
    out["met"] = out["speeds_reproduced"] >= 2
    return out


def validate(data: str | Path, controller: str = AUTO, vehicle: str = "crazyflie-nb",
             model: Identified | None = None, closed: bool = True,
             ablations: bool = False) -> tuple[list[FlightValidation], list, dict]:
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
    ablations : bool
        Also fly each flight with one cause changed at a time (:func:`validate_flight`; 6x the flights).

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
        r = validate_flight(f, controller, vehicle, model, est, seed=SEED + k, closed=closed, ablations=ablations)
        r.numbers["digest"] = f.digest
        r.numbers["used_for_identification"] = flight_key(f) in train
        rows.append(r)
    test = {flight_key(f) for f in flights if flight_key(f) not in train}
    summary = summarise(rows, test)
    summary["closed_loop_delay"] = model.closed_loop_delay if model.closed_loop_delay is not None else model.delay
    summary["estimator_model"] = {"delay": est.delay, "position_noise": est.position_noise,
                                  "velocity_noise": est.velocity_noise}
    summary["refused"] = [{"file": r.file, "reason": r.reason} for r in refused]
    return rows, refused, summary
