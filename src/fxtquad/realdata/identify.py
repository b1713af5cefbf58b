"""A Crazyflie identified from real flights: thrust map, motor lag, mass, inertia, drag (docs/validation.md).

The fit reads only the flights of the fixed train split (:data:`SPLIT_FILE`, by flight, never by
row) over each flight's scored window (:func:`flight_window`), and uses the firmware's published
thrust map (``platform_defaults_cf2.h:63-70``, facts sheet 4.4; 2.1+ propellers, the stock set)
as its prior. The accelerometer alone sees thrust per unit mass, so the map's scale and the mass
cannot both be identified: the map is kept at its published scale at the nominal battery
voltage :data:`V_REF` and the mass is what makes it agree with the flights. What the flights then
give, in order:

1. **motor time constant** ``tau``: the first-order lag (grid :data:`TAU_GRID`) that best explains
   the body-z specific force from the lagged thrust, each flight's mean taken out (so a flight's
   thrust offset cannot bias the lag; the lag absorbs the logging offsets between streams too);
2. **mass and battery term**: ``a_z = (1 + beta (V_bat - V_REF)) sum_i k_i f(V_i) / m - c_z v_bz / m``,
   ``f`` the map in the motor voltage ``V_i = V_bat pwm_i / 65535``, by linear least squares;
3. **per-motor gains** ``k_i`` (mean 1): a flight's mean angular acceleration is zero, so the mean
   roll, pitch and yaw moments over the train rows vanish; three equations and the mean give the
   four gains (a centre-of-mass offset looks the same to roll and pitch: said in the docs);
4. **inertia**: the angular acceleration (differentiated gyro) against the lagged moments of the
   X layout (arm :data:`ARM`, the firmware's; yaw torque ratio :data:`TORQUE_RATIO`, the map's);
5. **drag**: body-x/y specific force against body velocity, linear (``-c v``) and quadratic
   (``-c |v| v``, what the plant models).

Each number goes into :class:`Identified` with its fit error; :func:`identify` is what
``fxtquad identify`` runs, :func:`load_identified` reads the shipped result.
"""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict

from ..errors import InputError
from .reader import G_LOG, PWM_MAX, RealFlight, flight_stem

DATA = Path(__file__).resolve().parent / "data"
#: The fixed train/test split by flight.
SPLIT_FILE = DATA / "split.toml"
#: The identified vehicle shipped with the package (what :func:`identify` wrote).
IDENTIFIED_FILE = DATA / "crazyflie-nb.json"

#: The firmware's thrust map, 2.1+ propellers: f = c0 + c1 V + c2 V^2 + c3 V^3 [N], V the motor voltage.
FIRMWARE_MAP = (-0.02476537915958403, 0.06523793527519485, -0.026792504967750107, 0.006776789303971145)
#: The firmware's rotor drag torque per newton of thrust [m] (THRUST2TORQUE, 2.1+).
TORQUE_RATIO = 0.0069928948992470565
#: Centre-to-motor arm [m] (``platform_defaults_cf2.h:47``); motors at (+-ARM/sqrt 2, +-ARM/sqrt 2).
ARM = 0.046
#: Battery voltage at which the identified map equals the firmware's [V] (a LiPo cell's nominal).
V_REF = 3.7
#: The firmware's mass [kg] (CF_MASS), for comparison only.
FIRMWARE_MASS = 0.029
#: Motor time constants [s] and delays [rows] tried.
TAU_GRID = tuple(round(0.005 * k, 3) for k in range(0, 13))
DELAY_GRID = tuple(range(0, 7))
#: The inertia the preset takes [kg m^2] at the firmware's mass, scaled by the identified mass:
#: the firmware's own (``controller_lee.c:53``, facts sheet 5), close to Foerster 2015's 1.40e-5,
#: 1.44e-5, 2.17e-5 for a 27 g Crazyflie 2.0. The logs bracket it too loosely to replace it.
PRIOR_INERTIA = (16.571710e-6, 16.655602e-6, 29.261652e-6)
#: Rows after take-off not scored [s] (the climb out of ground effect), and before landing.
SETTLE = 1.0
LAND_MARGIN = 0.5
#: Roll, pitch and yaw signs of each motor's force in the X layout (facts sheet 4.1):
#: tau_x = d (f3 + f4 - f1 - f2), tau_y = d (f2 + f3 - f1 - f4), tau_z = kappa (f2 + f4 - f1 - f3).
SIGNS = np.array([[-1.0, -1.0, 1.0, 1.0], [-1.0, 1.0, 1.0, -1.0], [-1.0, 1.0, -1.0, 1.0]])
#: Rows of logging period [s].
ROW = 0.01


class Identified(BaseModel):
    """The identified Crazyflie and how it was found (provenance), SI units.

    Parameters
    ----------
    mass : float
        [kg], with markers and deck, at the firmware map's scale (module docstring).
    inertia : list of float
        ``[Jx, Jy, Jz]`` [kg m^2].
    arm : float
        Centre-to-motor distance [m] (the firmware's).
    torque_ratio : float
        Rotor drag torque per newton [m] (the firmware's map).
    time_constant : float
        Motor first-order lag [s].
    delay : float
        Pure delay between the logged PWM and the thrust [s] (logging offsets included): the open loop's.
    closed_loop_delay : float or None
        The delay the closed loop flies [s], chosen on the train flights by the spread of the motor
        forces (:func:`~.validate.fit_closed_loop_delay`); ``None``: :attr:`delay`.
    map_coefficients : list of float
        The cubic ``c0..c3`` in the motor voltage [N, N/V, N/V^2, N/V^3] (the firmware's).
    battery_coefficient : float
        ``beta`` [1/V]: thrust scaled by ``1 + beta (V_bat - v_ref)``.
    v_ref : float
        [V].
    motor_gains : list of float
        ``k_1..k_4`` [-], mean 1: each motor's thrust relative to the map.
    drag_linear : list of float
        ``[c_xy, c_z]`` [N/(m/s)].
    drag_quadratic : list of float
        ``[c_x, c_y, c_z]`` [N/(m/s)^2], body axes, what the plant's ``[aero] drag`` takes.
    train : list of str
        The flights fitted (relative names without suffix).
    fit : dict
        Fit errors: RMS residuals [m/s^2, rad/s^2], standard errors, rows used.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    mass: float
    inertia: list[float]
    arm: float
    torque_ratio: float
    time_constant: float
    delay: float
    map_coefficients: list[float]
    battery_coefficient: float
    v_ref: float
    motor_gains: list[float]
    drag_linear: list[float]
    drag_quadratic: list[float]
    train: list[str]
    fit: dict
    closed_loop_delay: float | None = None

    def motor_thrust(self, pwm: np.ndarray, vbat: np.ndarray) -> np.ndarray:
        """Static thrust of each motor [N], (n, 4), from PWM (n, 4) [counts] and battery (n,) [V]."""
        return thrust(pwm, vbat, self.map_coefficients, self.motor_gains, self.battery_coefficient, self.v_ref)


def thrust(pwm, vbat, coefficients=FIRMWARE_MAP, gains=(1.0, 1.0, 1.0, 1.0), beta=0.0, v_ref=V_REF):
    """Per-motor thrust [N] (n, 4): ``k_i (1 + beta (V_bat - v_ref)) f(V_bat pwm_i / 65535)``, f floored at 0."""
    pwm = np.asarray(pwm, dtype=float)
    vb = np.asarray(vbat, dtype=float)[:, None]
    v = vb * pwm / PWM_MAX
    c0, c1, c2, c3 = coefficients
    f = np.maximum(c0 + v * (c1 + v * (c2 + v * c3)), 0.0)
    f = np.where(pwm > 0.0, f, 0.0)
    return f * np.asarray(gains)[None, :] * (1.0 + beta * (vb - v_ref))


def battery_series(f: RealFlight) -> np.ndarray:
    """The battery voltage [V] (n,) at every row: the 10 Hz samples (the rows where the held value
    changes, and the first) interpolated linearly in time, held after the last sample."""
    vb = f.vbat
    if vb.size < 2:
        return vb.copy()
    new = np.r_[0, np.flatnonzero(np.diff(vb) != 0.0) + 1]
    return np.interp(f.t, f.t[new], vb[new])


def lag(x: np.ndarray, tau: float, dt: float = ROW) -> np.ndarray:
    """First-order lag of rows ``x`` (n, ...) with time constant ``tau`` [s], exact for a held input, from rest at x[0]."""
    x = np.asarray(x, dtype=float)
    if tau <= 0.0:
        return x.copy()
    from scipy.signal import lfilter

    a = math.exp(-dt / tau)  # y[k] = a y[k-1] + (1 - a) x[k-1], y[0] = x[0]
    return x[0] + lfilter([0.0, 1.0 - a], [1.0, -a], x - x[0], axis=0)


def delay(x: np.ndarray, d: int) -> np.ndarray:
    """Rows ``x`` delayed by ``d`` rows, the first row held before."""
    if d <= 0:
        return x
    y = np.empty_like(x)
    y[d:] = x[:-d]
    y[:d] = x[0]
    return y


def _smooth(x: np.ndarray) -> np.ndarray:
    """Zero-phase 10 Hz low-pass of rows at 100 Hz (2nd-order Butterworth, forward and back)."""
    from scipy.signal import butter, filtfilt

    b, a = butter(2, 10.0 / 50.0)
    return filtfilt(b, a, x, axis=0)


def flight_window(f: RealFlight) -> tuple[int, int] | None:
    """Kept-row indices ``(i0, i1)`` (end exclusive) of the scored window, or ``None``.

    From :data:`SETTLE` s after take-off to :data:`LAND_MARGIN` s before landing, where a setpoint
    is active, and contiguous in the file (it ends at the first cut row).
    """
    if f.takeoff_index is None:
        return None
    t = f.t
    act = f.setpoint_active
    start = int(np.searchsorted(t, t[f.takeoff_index] + SETTLE))
    stop = int(np.searchsorted(t, t[f.landing_index - 1] - LAND_MARGIN, side="right"))
    on = np.flatnonzero(act[start:stop])
    if on.size == 0:
        return None
    i0 = start + int(on[0])
    i1 = start + int(on[-1]) + 1
    gaps = np.flatnonzero(np.diff(f.rows[i0:i1]) != 1)
    if gaps.size:
        i1 = i0 + int(gaps[0]) + 1
    return (i0, i1) if i1 - i0 >= 100 else None


def rotation(q: np.ndarray) -> np.ndarray:
    """Body-to-world rotation matrices (n, 3, 3) of scalar-last unit quaternions (n, 4)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1)], axis=1)


def body_velocity(f: RealFlight) -> np.ndarray:
    """Motion-capture velocity in body axes [m/s], (n, 3)."""
    return np.einsum("nji,nj->ni", rotation(f.quaternion), f.velocity)


def kinematic_specific_force(f: RealFlight, g: float = 9.81) -> np.ndarray:
    """The body specific force [m/s^2] (n, 3) motion capture implies: ``R^T (dv/dt + g e_z)``, the
    velocity differentiated and low-passed at 10 Hz (:func:`_smooth`); independent of the accelerometer."""
    acc = _smooth(np.gradient(f.velocity, f.t, axis=0))
    return np.einsum("nji,nj->ni", rotation(f.quaternion), acc + np.array([0.0, 0.0, g]))


def angular_acceleration(f: RealFlight) -> np.ndarray:
    """Body angular acceleration [rad/s^2] (n, 3): the gyro differentiated by a 5-row least-squares slope."""
    w = f.gyro
    t = f.t
    out = np.zeros_like(w)
    if t.size < 5:
        return out
    win = np.lib.stride_tricks.sliding_window_view(np.arange(t.size), 5)  # rows k-2..k+2
    tt = t[win] - t[win[:, 2]][:, None]
    out[2:-2] = np.einsum("kj,kjc->kc", tt, w[win]) / (tt * tt).sum(axis=1)[:, None]
    return out


def read_split(path: Path = SPLIT_FILE) -> tuple[list[str], str]:
    """The train flights (relative names without suffix) and the split's stated rule."""
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
        return list(data["train"]["flights"]), str(data["train"].get("rule", ""))
    except (OSError, KeyError, tomllib.TOMLDecodeError) as err:
        raise InputError(f"split: cannot read {path.name} ({err})") from None


def flight_key(f: RealFlight) -> str:
    """A flight's name in the split: its relative path without the flight suffix."""
    parent = str(Path(f.file).parent).replace("\\", "/")
    stem = flight_stem(f.file)
    return stem if parent in ("", ".") else f"{parent}/{stem}"


def _moments(F: np.ndarray, kappa: float = TORQUE_RATIO, arm: float = ARM) -> np.ndarray:
    """Roll, pitch, yaw moments [N m] (n, 3) of per-motor forces (n, 4) in the X layout."""
    d = arm / math.sqrt(2.0)
    return np.stack([d * F @ SIGNS[0], d * F @ SIGNS[1], kappa * F @ SIGNS[2]], axis=1)


def balancing_gains(F: np.ndarray) -> np.ndarray:
    """The four motor gains [-] (mean 1) under which motor forces summed over rows ``F`` (4,) [N]
    give zero roll, pitch and yaw moment (:data:`SIGNS`): three moment equations and the mean."""
    A = np.vstack([SIGNS * F[None, :], np.full(4, 0.25)])
    return np.linalg.solve(A, np.array([0.0, 0.0, 0.0, 1.0]))


def identify(flights: list[RealFlight], train: list[str]) -> Identified:
    """Fit the vehicle on the ``train`` flights (module docstring).

    Parameters
    ----------
    flights : list of RealFlight
        Any flights; only those named in ``train`` are read.
    train : list of str
        Names as :func:`flight_key` gives them.

    Returns
    -------
    Identified

    Raises
    ------
    InputError
        A train flight is missing or has no scored window.
    """
    by_key = {flight_key(f): f for f in flights}
    missing = [k for k in train if k not in by_key]
    if missing:
        raise InputError(f"identify: train flight {missing[0]!r} not found in --data")
    segs = []
    for k in train:
        f = by_key[k]
        w = flight_window(f)
        if w is None:
            raise InputError(f"identify: train flight {k!r} has no scored window")
        segs.append((f, slice(*w)))

    # 1. motor delay and lag: the pair whose lagged moments correlate best with the angular
    # acceleration (roll and pitch; both low-passed at 10 Hz, each flight's means out)
    grid = {}
    accel = [_smooth(angular_acceleration(f)[s]) for f, s in segs]
    accel = [W - W.mean(axis=0) for W in accel]
    for d in DELAY_GRID:
        for tau in TAU_GRID:
            Ms, Ws = [], []
            for (f, s), W in zip(segs, accel):
                M = _moments(lag(delay(thrust(f.pwm, f.vbat), d), tau))[s]
                Ms.append(_smooth(M - M.mean(axis=0)))
                Ws.append(W)
            M = np.vstack(Ms)[:, :2]
            W = np.vstack(Ws)[:, :2]
            grid[(d, tau)] = float(np.mean((M * W).sum(axis=0) / np.sqrt((M * M).sum(axis=0) * (W * W).sum(axis=0))))
    d_rows, tau = max(grid, key=grid.get)

    # 2. mass, battery term and vertical drag from the lagged thrust of the map at its published scale
    rows_z, ys = [], []
    for f, s in segs:
        F = lag(delay(thrust(f.pwm, f.vbat), d_rows), tau)[s]
        vb = f.vbat[s]
        S = F.sum(axis=1)
        vbz = body_velocity(f)[s, 2]
        rows_z.append(np.column_stack([S, S * (vb - V_REF), -vbz]))
        ys.append(f.specific_force[s, 2])
    X = np.vstack(rows_z)
    y = np.concatenate(ys)
    th, res, *_ = np.linalg.lstsq(X, y, rcond=None)
    inv_m, beta_m, cz_m = (float(v) for v in th)
    mass = 1.0 / inv_m
    beta = beta_m / inv_m
    cz = cz_m * mass
    rz = y - X @ th
    cov = np.linalg.inv(X.T @ X) * float(rz @ rz) / max(1, y.size - 3)
    mass_se = math.sqrt(cov[0, 0]) / inv_m ** 2

    # 3. per-motor gains from the mean moments
    Fbar = np.zeros(4)
    for f, s in segs:
        Fbar += lag(delay(thrust(f.pwm, f.vbat, beta=beta), d_rows), tau)[s].sum(axis=0)
    k = balancing_gains(Fbar)

    # 4. inertia: the angular acceleration against the moments, both ways (the two regressions
    # bracket it when both sides are noisy); the preset takes the prior (module docstring)
    Ms, Ws = [], []
    for f, s in segs:
        M = _moments(lag(delay(thrust(f.pwm, f.vbat, gains=k, beta=beta), d_rows), tau))[s]
        W = angular_acceleration(f)[s]
        Ms.append(_smooth(M - M.mean(axis=0)))
        Ws.append(_smooth(W - W.mean(axis=0)))
    M = np.vstack(Ms)
    W = np.vstack(Ws)
    mw = (M * W).sum(axis=0)
    j_low = mw / (W * W).sum(axis=0)  # M on W
    j_high = (M * M).sum(axis=0) / mw  # W on M
    rho = mw / np.sqrt((M * M).sum(axis=0) * (W * W).sum(axis=0))
    J = np.asarray(PRIOR_INERTIA) * mass / FIRMWARE_MASS

    # 5. drag, body x and y: linear and quadratic
    vs, axy = [], []
    for f, s in segs:
        vb = body_velocity(f)[s]
        vs.append(vb)
        axy.append(f.specific_force[s, :2] - f.specific_force[s, :2].mean(axis=0))
    V = np.vstack(vs)
    Axy = np.vstack(axy)
    vxy = V[:, :2].ravel()
    c_lin = -float(vxy @ Axy.ravel()) / float(vxy @ vxy) * mass
    speed = np.linalg.norm(V, axis=1, keepdims=True)
    q = (speed * V)[:, :2]
    c_quad_xy = -(q * Axy).sum(axis=0) / (q * q).sum(axis=0) * mass
    Xq = X.copy()
    Xq[:, 2] = -speed[:, 0] * V[:, 2]
    c_quad_z = float(np.linalg.lstsq(Xq, y, rcond=None)[0][2]) * mass
    xy_rms_lin = float(np.sqrt(((Axy + c_lin / mass * V[:, :2]) ** 2).mean()))
    xy_rms_0 = float(np.sqrt((Axy ** 2).mean()))
    mass_per_flight = {}
    for f, s in segs:
        F = lag(delay(thrust(f.pwm, f.vbat, beta=beta), d_rows), tau)[s].sum(axis=1)
        mass_per_flight[flight_key(f)] = round(float((F @ F) / (F @ f.specific_force[s, 2])), 5)

    fit = {
        "rows": int(y.size),
        "specific_force_z_rms": float(np.sqrt((rz ** 2).mean())),
        "specific_force_z_baseline_rms": float(np.std(y)),
        "mass_standard_error": mass_se,
        "battery_coefficient_standard_error": float(math.sqrt(cov[1, 1]) / inv_m),
        "delay_lag_correlation": {f"{d * ROW:.2f}s/{t:.3f}s": round(v, 4) for (d, t), v in grid.items()},
        "inertia_bracket": [[float(a), float(b)] for a, b in zip(j_low, j_high)],
        "moment_correlation": [float(v) for v in rho],
        "specific_force_xy_rms": xy_rms_lin,
        "specific_force_xy_baseline_rms": xy_rms_0,
        "mass_per_flight": mass_per_flight,
    }
    model = Identified(mass=mass, inertia=[float(v) for v in J], arm=ARM, torque_ratio=TORQUE_RATIO,
                       time_constant=float(tau), delay=d_rows * ROW, map_coefficients=list(FIRMWARE_MAP),
                       battery_coefficient=float(beta), v_ref=V_REF, motor_gains=[float(v) for v in k],
                       drag_linear=[c_lin, float(cz)],
                       drag_quadratic=[float(c_quad_xy[0]), float(c_quad_xy[1]), float(c_quad_z)],
                       train=list(train), fit=fit)
    # 6. the closed loop's delay, from closed-loop flights of the train split (the firmware controllers)
    from .validate import fit_closed_loop_delay

    cl = fit_closed_loop_delay(flights, train, model)
    return model.model_copy(update={"closed_loop_delay": cl["delay"], "fit": {**fit, "closed_loop_delay": cl}})


def load_identified(path: Path = IDENTIFIED_FILE) -> Identified:
    """The identified vehicle shipped with the package (or another :func:`identify` result file)."""
    try:
        return Identified(**json.loads(Path(path).read_text(encoding="utf-8")))
    except (OSError, ValueError) as err:
        raise InputError(f"identified vehicle: cannot read {Path(path).name} ({str(err).splitlines()[0]})") from None


def motor_forces(model: Identified, f: RealFlight) -> np.ndarray:
    """The model's motor forces [N] (n, 4) from the logged PWM and battery: map, delay, lag."""
    return lag(delay(model.motor_thrust(f.pwm, f.vbat), int(round(model.delay / ROW))), model.time_constant)


def specific_force(model: Identified, f: RealFlight) -> np.ndarray:
    """The model's body specific force [m/s^2] (n, 3) from the logged PWM, battery and attitude/velocity.

    ``(0, 0, sum f_i / m) - drag(v_body) / m`` with the motors lagged by the time constant and
    the linear drag of :attr:`Identified.drag_linear`.
    """
    F = motor_forces(model, f).sum(axis=1)
    vb = body_velocity(f)
    c_xy, c_z = model.drag_linear
    out = np.empty((f.n, 3))
    out[:, 0] = -c_xy * vb[:, 0] / model.mass
    out[:, 1] = -c_xy * vb[:, 1] / model.mass
    out[:, 2] = F / model.mass - c_z * vb[:, 2] / model.mass
    return out


def angular_acceleration_model(model: Identified, f: RealFlight) -> np.ndarray:
    """The model's body angular acceleration [rad/s^2] (n, 3) from the logged PWM, battery and gyro (Euler's equation)."""
    M = _moments(motor_forces(model, f), model.torque_ratio, model.arm)
    J = np.asarray(model.inertia)
    w = f.gyro
    return (M - np.cross(w, w * J[None, :])) / J[None, :]


def write_identified(model: Identified, path: Path) -> None:
    """Write :class:`Identified` as JSON (sorted keys, the shipped file's format)."""
    Path(path).write_text(json.dumps(model.model_dump(), indent=1, sort_keys=True) + "\n", encoding="utf-8")


__all__ = ["ARM", "balancing_gains", "battery_series", "kinematic_specific_force", "FIRMWARE_MAP", "FIRMWARE_MASS", "IDENTIFIED_FILE", "Identified", "SPLIT_FILE", "TORQUE_RATIO",
           "V_REF", "angular_acceleration", "angular_acceleration_model", "body_velocity", "flight_key",
           "flight_window", "identify", "lag", "load_identified", "read_split", "specific_force", "thrust",
           "write_identified"]
