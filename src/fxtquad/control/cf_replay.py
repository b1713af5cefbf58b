"""The firmware controllers against their own logs: ``cf-pid`` and ``cf-mellinger`` run on a real flight's
logged estimate and set-point, compared with what the vehicle logged that it computed.

Both leave out the last :data:`LANDING` s (the landing: the commander's set-point changes kind
there and the logged outputs leave the law).

* :func:`replay_pid` runs ``cf-pid``'s kernel once per log row (each row one 100 Hz position and
  velocity update) on the on-board estimate (``est_stateEstimate_*``, ``att_stateEstimate_*``)
  and the logged set-point (``sp_ctrltarget_x/y/z``, yaw 0: the yaw the PID logs as desired in
  flight), and compares the desired roll, the desired (legacy) pitch and the thrust it computes
  with ``pid_controller_roll/pitch/cmd_thrust``; and the thrust with the collective command
  recovered from the logged PWM (:func:`mixer_commands`).
* :func:`replay_mellinger` runs ``cf-mellinger``'s kernel five times per row (its 500 Hz ticks,
  the row's values held) on the same estimate, the logged gyro and the set-point with its
  velocity, acceleration and jerk by differences (the log holds only the position set-point),
  and compares its collective thrust and its roll, pitch and yaw torques with those the logged
  PWM imply (a Mellinger flight's ``pid_controller_*`` are stale).

The agreement cannot be exact: the log is 100 Hz samples of streams logged at different rates
and aligned by holding (the 500 Hz loops are sampled, their phase to the log unknown); the
controllers' integrals at the first row are unknown (the velocity integrals are set so that the
first row's outputs match, the others start at 0); the PWM is recovered through the firmware's
thrust map at the logged 10 Hz battery voltage, not the firmware's filtered one; and the vehicle
may have flown gains stored in its EEPROM or set by the client, which the log does not show.
"""

from __future__ import annotations

import math

import numpy as np

from ..actuators.thrust_map import FIRMWARE_MAPS, PWM_MAX, motor_thrust
from ..plant.vehicle import PRESETS
from .cf_mellinger import S as MS
from .cf_mellinger import D as MD
from .cf_mellinger import OFF_D as M_OFF_D
from .cf_mellinger import OFF_H as M_OFF_H
from .cf_mellinger import CfMellinger
from .cf_pid import ELEMENTS, EP, ES, OFF_EL, THRUST_SCALE, CfPID
from .cf_pid import OFF_H as P_OFF_H
from .cf_pid import S as PS
from .crazyflie import ATT_DIVIDER, H, TICK, CrazyflieHardware


def agreement(computed, logged) -> dict:
    """Pearson correlation, RMS difference, RMS of the logged signal and mean difference (computed - logged)."""
    a = np.asarray(computed, float)
    b = np.asarray(logged, float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    d = a - b
    corr = float(np.corrcoef(a, b)[0, 1]) if a.size > 2 and a.std() > 0 and b.std() > 0 else math.nan
    return {"corr": corr, "rms_diff": float(np.sqrt(np.mean(d * d))), "rms_logged": float(np.sqrt(np.mean(b * b))),
            "rms_logged_about_mean": float(b.std()), "bias": float(d.mean()), "rows": int(a.size)}


def mixer_commands(pwm, vbat, propellers: str = "2.1+") -> np.ndarray:
    """The legacy mixer's outputs ``(T, roll/2, pitch/2, yaw)`` [PWM units] that logged PWM ratios imply.

    Each ratio is taken back through the firmware's battery compensation with the map of
    ``propellers`` at the battery voltage ``vbat`` [V] (command = 65535 f / THRUST_MAX), then the
    mixer is inverted: ``T = mean(m)``, ``r = (m3 + m4 - m1 - m2) / 4``, ``p = (m1 + m4 - m2 - m3) / 4``,
    ``Y = (m1 + m3 - m2 - m4) / 4``. Exact only without the cap and at the filtered voltage.

    Parameters
    ----------
    pwm : (n, 4) array_like
        Logged ratios M1..M4 [counts].
    vbat : (n,) array_like
        Battery voltage [V].

    Returns
    -------
    (n, 4) ndarray
    """
    fw = FIRMWARE_MAPS[propellers]
    pwm = np.asarray(pwm, float)
    vb = np.asarray(vbat, float)
    f = np.array([[motor_thrust(float(p), float(v), *fw.coefficients()) for p in row] for row, v in zip(pwm, vb)])
    m = f / fw.thrust_max * PWM_MAX
    m1, m2, m3, m4 = m.T
    return np.column_stack([m.mean(axis=1), (m3 + m4 - m1 - m2) / 4.0, (m1 + m4 - m2 - m3) / 4.0,
                            (m1 + m3 - m2 - m4) / 4.0])


def _euler_rates(euler, gyro) -> np.ndarray:
    """ZYX Euler rates [rad/s] whose body rates are ``gyro`` at attitude ``euler`` (both (n, 3))."""
    phi, th = euler[:, 0], euler[:, 1]
    p, q, r = gyro.T
    sf, cf, tt, ct = np.sin(phi), np.cos(phi), np.tan(th), np.cos(th)
    return np.column_stack([p + (q * sf + r * cf) * tt, q * cf - r * sf, (q * sf + r * cf) / ct])


def _states(flight) -> np.ndarray:
    """(n, 12) eq. 7 states from the on-board estimate and the logged gyro."""
    from ..plant.quadrotor import state_vector

    rates = _euler_rates(flight.estimate_euler, flight.gyro)
    return np.array([state_vector(p, v, a, w) for p, v, a, w in
                     zip(flight.estimate_position, flight.estimate_velocity, flight.estimate_euler, rates)])


def _window(flight) -> tuple[int, int]:
    """Rows from the first with an active set-point (airborne) to :data:`LANDING` s before landing."""
    i0 = flight.takeoff_index if flight.takeoff_index is not None else 0
    i1 = flight.landing_index if flight.landing_index is not None else flight.n
    i1 = max(i0, i1 - int(round(LANDING / POS_T)))
    active = np.flatnonzero(np.any(flight.setpoint_position[i0:i1] != 0.0, axis=1))
    return (i0 + int(active[0]), i1) if active.size else (i0, i0)


def _step(ctrl, g, t, x, xc, r):
    u, dxc, aux = np.zeros(4), np.zeros(ctrl.state_size), np.zeros(2)
    ctrl.kernel(t, x, xc, r, g, u, dxc, aux)
    return xc + ctrl.period * dxc


def replay_pid(flight, gains=None) -> dict:
    """``cf-pid``'s position and velocity loops on a flight's log (module docstring).

    Parameters
    ----------
    flight : RealFlight
        A flight read by :func:`fxtquad.realdata.read_flight`.
    gains : CfPIDGains or mapping, optional
        Default: the firmware's.

    Returns
    -------
    dict
        ``window`` (first and last row + 1), ``t`` (rows' times [s]), ``computed`` and ``logged``
        ((m, 3): roll [deg], legacy pitch [deg], thrust [PWM]), ``pwm_thrust`` (the collective
        command the PWM implies), and ``agreement``: per output (``roll``, ``pitch``, ``thrust``,
        ``thrust_vs_pwm``) the :func:`agreement` dict.
    """
    vehicle = PRESETS["crazyflie"]
    ctrl = CfPID(gains, CrazyflieHardware(gyro_cutoff=0.0))
    g = ctrl.params(vehicle)
    i0, i1 = _window(flight)
    xs = _states(flight)
    rs = np.zeros((flight.n, 18))
    rs[:, 0:3] = flight.setpoint_position
    off = P_OFF_H
    iv = {e: PS.el + ES.size * ELEMENTS.index(e) + ES.integ for e in ("vx", "vy", "vz")}

    def outputs(xc):
        return np.array([xc[PS.roll_des], xc[PS.pitch_des], g[off + H.t_hover] + np.floor(xc[PS.thrust] + 0.5)])

    xc0 = np.zeros(ctrl.state_size)
    xc0[iv["vz"]] = -g[OFF_EL + EP.size * ELEMENTS.index("vz") + EP.preload]  # the firmware's integrals start at 0
    for k, name in enumerate(ELEMENTS):
        xc0[PS.el + ES.size * k + ES.prev] = _measurement(name, xs[i0])
    # the velocity integrals so that the first row's outputs are the logged ones
    first = outputs(_step(ctrl, g, 0.0, xs[i0], xc0, rs[i0]))
    gn = ctrl.gains
    log0 = flight.pid_outputs[i0]
    xc0[iv["vy"]] += (first[0] - log0[0]) / gn.vel_ki_xy  # roll = -PID_vy
    xc0[iv["vx"]] += (first[1] - log0[1]) / gn.vel_ki_xy  # legacy pitch = -PID_vx
    xc0[iv["vz"]] += (log0[3] - first[2]) / (THRUST_SCALE * gn.vel_ki_z)
    def run(dz):
        xc = xc0.copy()
        xc[iz] += dz
        out = np.zeros((i1 - i0, 3))
        for j, i in enumerate(range(i0, i1)):
            xc = _step(ctrl, g, POS_T * j, xs[i], xc, rs[i])
            out[j] = outputs(xc)
        return out

    # the z position integral at the first row: the one number fitted (least squares on the thrust)
    iz = PS.el + ES.size * ELEMENTS.index("z") + ES.integ
    logged = flight.pid_outputs[i0:i1][:, [0, 1, 3]]
    from scipy.optimize import minimize_scalar

    def cost(dz):
        d = run(dz)[:, 2] - logged[:, 2]
        return float(np.mean(d * d))

    grid = np.linspace(-Z_INTEGRAL_RANGE, Z_INTEGRAL_RANGE, Z_GRID)  # the cost has local minima (clamps)
    best = grid[int(np.argmin([cost(z) for z in grid]))]
    step = grid[1] - grid[0]
    dz = float(minimize_scalar(cost, bounds=(best - step, best + step), method="bounded",
                               options={"xatol": 1e-4}).x)
    out = run(dz)
    pwm_t = mixer_commands(flight.pwm[i0:i1], flight.vbat[i0:i1])[:, 0]
    agree = {name: agreement(out[:, k], logged[:, k]) for k, name in enumerate(("roll", "pitch", "thrust"))}
    agree["thrust_vs_pwm"] = agreement(out[:, 2], pwm_t)
    agree["logged_thrust_vs_pwm"] = agreement(logged[:, 2], pwm_t)
    return {"window": (i0, i1), "t": flight.t[i0:i1], "computed": out, "logged": logged, "pwm_thrust": pwm_t,
            "z_integral": dz, "agreement": agree}


#: The last seconds of a flight left out [s]: the landing, where the commander's set-point changes kind
#: (it jumps; a stop or a land command) and the logged outputs leave the law (the shipped flights land
#: in the last 2.5-3.1 s).
LANDING = 3.5
#: Range searched for the z position integral at the first row [m s], and the points of its grid.
Z_INTEGRAL_RANGE = 3.0
Z_GRID = 61
#: Rows of the moving average on the set-point's velocity and acceleration by differences (90 ms).
SMOOTH_ROWS = 9
#: Time between two 100 Hz position updates [s].
POS_T = 10 * TICK


def _measurement(name, x) -> float:
    """The measurement element ``name`` of cf-pid reads from the eq. 7 state (firmware units), for its D term."""
    from ..layout import DX, DY, DZ, PHI, PSI, THETA, X, Y, Z

    c, s = math.cos(x[PSI]), math.sin(x[PSI])
    deg = 180.0 / math.pi
    return {"x": c * x[X] + s * x[Y], "y": -s * x[X] + c * x[Y], "z": x[Z], "vx": c * x[DX] + s * x[DY],
            "vy": -s * x[DX] + c * x[DY], "vz": x[DZ], "roll": x[PHI] * deg, "pitch": -x[THETA] * deg,
            "yaw": x[PSI] * deg}.get(name, 0.0)


def replay_mellinger(flight, gains=None, feedforward: str = "none") -> dict:
    """``cf-mellinger`` on a flight's log, against what its PWM implies (module docstring).

    Parameters
    ----------
    flight : RealFlight
    gains : CfMellingerGains or mapping, optional
    feedforward : {"none", "velocity", "acceleration"}
        The set-point's velocity and acceleration the law is given: none (what a position
        set-point streamed without them gives the firmware), the velocity, or both, by differences
        of the logged position set-point (smoothed over :data:`SMOOTH_ROWS` rows). The log does not
        say which the flights sent; "none" agrees best with the PWM (docs/controllers.md).

    Returns
    -------
    dict
        ``window``, ``t``, ``computed`` and ``from_pwm`` ((m, 4): thrust, roll/2, pitch/2, yaw
        [PWM units], the mixer's inputs), and ``agreement`` per output (``thrust``, ``roll``,
        ``pitch``, ``yaw``).
    """
    vehicle = PRESETS["crazyflie"]
    ctrl = CfMellinger(gains, CrazyflieHardware(gyro_cutoff=0.0))
    g = ctrl.params(vehicle)
    i0, i1 = _window(flight)
    xs = _states(flight)
    dt_log = np.gradient(flight.t)
    sp = flight.setpoint_position
    if feedforward not in ("none", "velocity", "acceleration"):
        raise ValueError(f"feedforward: expected none, velocity or acceleration (got {feedforward!r})")
    v = _smooth(np.gradient(sp, axis=0) / dt_log[:, None])
    a = _smooth(np.gradient(v, axis=0) / dt_log[:, None])
    if feedforward == "none":
        v = np.zeros_like(v)
    if feedforward != "acceleration":
        a = np.zeros_like(a)
    rs = np.zeros((flight.n, 18))
    rs[:, 0:3], rs[:, 3:6], rs[:, 6:9] = sp, v, a  # jerk 0: three differences of the log are noise
    off = M_OFF_H

    def outputs(xc):
        return np.array([g[off + H.t_hover] + np.floor(xc[MS.thrust] + 0.5), 0.5 * xc[MS.roll], 0.5 * xc[MS.pitch],
                         xc[MS.yaw]])

    from_pwm = mixer_commands(flight.pwm[i0:i1], flight.vbat[i0:i1])
    xc = np.zeros(ctrl.state_size)
    xc[MS.ip + 2] = -g[M_OFF_D + MD.iz0]  # integrals start at 0
    first = outputs(_step(ctrl, g, 0.0, xs[i0], xc, rs[i0]))
    zb = math.cos(xs[i0][0]) * math.cos(xs[i0][2])
    xc[MS.ip + 2] += (from_pwm[0, 0] - first[0]) / (ctrl.gains.mass_thrust * ctrl.gains.ki_z * zb)
    out = np.zeros((i1 - i0, 4))
    tick = 0
    for k, i in enumerate(range(i0, i1)):
        n = min(i + 1, flight.n - 1)
        for q in range(POS_T_TICKS):  # the 500 Hz ticks, the log interpolated between its rows
            w = q / POS_T_TICKS
            xc = _step(ctrl, g, ATT_DIVIDER * TICK * tick, (1 - w) * xs[i] + w * xs[n], xc,
                       (1 - w) * rs[i] + w * rs[n])
            tick += 1
        out[k] = outputs(xc)
    agree = {name: agreement(out[:, q], from_pwm[:, q]) for q, name in enumerate(("thrust", "roll", "pitch", "yaw"))}
    return {"window": (i0, i1), "t": flight.t[i0:i1], "computed": out, "from_pwm": from_pwm, "agreement": agree}


def _smooth(a, rows: int = SMOOTH_ROWS) -> np.ndarray:
    """Centred moving average over ``rows`` rows of each column of ``a`` (n, k) (the ends: shorter windows)."""
    k = np.ones(rows)
    num = np.apply_along_axis(lambda c: np.convolve(c, k, mode="same"), 0, a)
    den = np.convolve(np.ones(len(a)), k, mode="same")[:, None]
    return num / den


#: Mellinger ticks per 100 Hz log row.
POS_T_TICKS = 5

__all__ = ["agreement", "mixer_commands", "replay_mellinger", "replay_pid"]
