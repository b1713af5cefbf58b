"""cf-pid and cf-mellinger: the Crazyflie firmware's controllers against the facts sheet, closed forms and real logs.

Truth here: the firmware's published numbers (the facts sheet's derived values: THRUST_MIN at
command 7000, hover voltages), the Butterworth design of scipy, a pure-Python PID element
written from the sheet's description of ``pid.c``, the first-order lag of a proportional
position loop on a circle, and the flights' own logs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from fxtquad.actuators.thrust_map import FIRMWARE_MAPS, compensated_pwm, motor_thrust, motor_voltage
from fxtquad.control import CfMellinger, CfPID, CrazyflieHardware, make_controller
from fxtquad.control.cf_pid import ELEMENTS, EP, OFF_EL, S, pid_element
from fxtquad.control.crazyflie import H, hardware_vector, lowpass_coefficients
from fxtquad.errors import InputError
from fxtquad.plant.vehicle import PAPER, PRESETS
from fxtquad.scenario import load_scenario
from fxtquad.simulation import simulate

CF = PRESETS["crazyflie"]
NAMES = ["cf-pid", "cf-mellinger"]


# --------------------------------------------------------------------- thrust map and motor path
@pytest.mark.parametrize("name", sorted(FIRMWARE_MAPS))
def test_motor_voltage_inverts_the_cubic(name):
    m = FIRMWARE_MAPS[name]
    for f in np.linspace(m.thrust_min, m.thrust_max, 25):
        v = motor_voltage(f, *m.coefficients())
        assert m.c0 + m.c1 * v + m.c2 * v ** 2 + m.c3 * v ** 3 == pytest.approx(f, rel=1e-12)


def test_the_sheets_derived_numbers():
    """Sheet 4.4: with compensation, thrust 0.12 u / 65535 N; THRUST_MIN at u = 7000; V_m 0.774, 2.399, 3.080 V."""
    m = FIRMWARE_MAPS["2.1+"]
    assert m.thrust_min / m.thrust_max * 65535 == pytest.approx(7000.0, abs=1e-9)
    for f, v in ((m.thrust_min, 0.774), (0.0711, 2.399), (m.thrust_max, 3.080)):
        assert motor_voltage(f, *m.coefficients()) == pytest.approx(v, abs=6e-4)
    for vbat in (3.2, 3.7, 4.2):
        for u in (7000.0, 20000.0, 40000.0, 65535.0):
            pwm = compensated_pwm(u, vbat, *m.coefficients(), m.thrust_min, m.thrust_max)
            # the integer PWM ratio: within one count's thrust of the linear map
            assert motor_thrust(pwm, vbat, *m.coefficients()) == pytest.approx(0.12 * u / 65535, abs=2e-5)
    assert compensated_pwm(6999.0, 3.7, *m.coefficients(), m.thrust_min, m.thrust_max) == 0.0
    assert compensated_pwm(40000.0, 1.9, *m.coefficients(), m.thrust_min, m.thrust_max) == 0.0


def test_hover_count_and_similarity_scaling():
    hw = CrazyflieHardware()
    v = hardware_vector(hw, CF, 1e-3)
    assert v[H.s_f] == v[H.s_x] == v[H.s_y] == v[H.s_z] == 1.0  # the reference itself: no scaling
    assert abs(v[H.t_hover] - CF.m * 9.81 / 4 / 0.12 * 65535) <= 1.0  # linear map: 40181.4
    p = hardware_vector(hw, PAPER, 1e-3)
    assert p[H.t_hover] == v[H.t_hover] and p[H.s_f] == PAPER.m / CF.m and p[H.s_x] == PAPER.Jx / CF.Jx
    with pytest.raises(InputError, match="less than the reference vehicle's weight"):
        hardware_vector(CrazyflieHardware(mass=0.2), CF, 1e-3)
    # an identified vehicle brings its own map (10 % stronger motors): no scaling, ~10 % fewer counts to hover,
    # while the firmware still compensates with its compiled-in map
    fw = FIRMWARE_MAPS["2.1+"]
    strong = fw.model_copy(update={k: 1.1 * getattr(fw, k) for k in ("c0", "c1", "c2", "c3")})
    heavy = CF.model_copy(update={"m": 0.045})
    w = hardware_vector(CrazyflieHardware.of(heavy, thrust_map=strong, battery_voltage=3.9), heavy, 1e-3)
    assert w[H.s_f] == w[H.s_x] == 1.0 and list(w[H.fw:H.fw + 4]) == list(fw.coefficients())
    assert w[H.t_hover] == pytest.approx(0.045 * 9.81 / 4 / 0.12 * 65535 / 1.1, abs=2.0)


@pytest.mark.parametrize("name", NAMES)
def test_mixer_signs_follow_the_x_layout(name):
    """A positive control.roll raises M3, M4 (left): +x torque; a positive legacy control.pitch raises M1, M4
    (front): nose up, a negative true pitch torque; a positive control.yaw raises M1, M3: -z torque."""
    from fxtquad.control.crazyflie import firmware_inputs

    ctrl = make_controller(name)
    g = ctrl.params(CF)
    off = len(g) - H.size
    th = g[off + H.t_hover]
    for k, sign in ((1, 1.0), (2, -1.0), (3, -1.0)):
        cmd = [th, 0.0, 0.0, 0.0]
        cmd[k] = 2000.0
        u = np.zeros(4)
        firmware_inputs(*cmd, g, off, 1.0, u, 0.0)
        assert np.sign(u[k]) == sign and np.count_nonzero(u[1:]) == 1
    assert g[off + H.kappa] == FIRMWARE_MAPS["2.1+"].torque_ratio


def test_butterworth_coefficients_are_scipys():
    for fc, fs in ((20.0, 100.0), (80.0, 1000.0), (30.0, 500.0)):
        b0, b1, b2, a1, a2 = lowpass_coefficients(fc, fs)
        b, a = signal.butter(2, fc / (fs / 2))
        np.testing.assert_allclose([b0, b1, b2], b, rtol=1e-12)
        np.testing.assert_allclose([1.0, a1, a2], a, rtol=1e-12)


# --------------------------------------------------------------------- the PID element
def _pid_c(refs, meas, kp, ki, kd, ilimit, olimit, dt, wrap=False):
    """pid.c as the facts sheet (2.1) describes it, in plain Python (no filter)."""
    integ, prev, out = 0.0, meas[0], []
    for r, y in zip(refs, meas):
        e = r - y
        dy = y - prev
        if wrap:
            e = (e + 180.0) % 360.0 - 180.0
            dy = (dy + 180.0) % 360.0 - 180.0
        integ = min(max(integ + e * dt, -ilimit), ilimit)
        u = kp * e + kd * (-dy / dt) + ki * integ
        out.append(min(max(u, -olimit), olimit) if olimit else u)
        prev = y
    return np.array(out)


@pytest.mark.parametrize("element", ["roll_rate", "yaw"])
def test_pid_element_is_pid_c(element):
    ctrl = CfPID()
    g = ctrl.params(CF)
    i = ELEMENTS.index(element)
    p = OFF_EL + EP.size * i
    rng = np.random.default_rng(1)
    refs = rng.uniform(-200, 200, 300)
    meas = np.cumsum(rng.uniform(-30, 30, 300))
    k = S.el + 4 * i
    xc = np.zeros(ctrl.state_size)
    xc[k + 1] = meas[0]
    got = []
    for r, y in zip(refs, meas):
        dxc = np.zeros(ctrl.state_size)
        got.append(pid_element(r, y, xc, dxc, k, g, p))
        xc = xc + ctrl.period * dxc
    want = _pid_c(refs, meas, g[p + EP.kp], g[p + EP.ki], g[p + EP.kd], g[p + EP.ilimit], g[p + EP.olimit],
                  g[p + EP.dt], wrap=element == "yaw")
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-6)
    assert g[p + EP.dt] == 0.002 and g[p + EP.kp] == (250.0 if element == "roll_rate" else 6.0)


# --------------------------------------------------------------------- multi-rate structure, replay
def _flight(name, base="step-x", **changes):
    sc = load_scenario(base).with_changes(vehicle={"preset": "crazyflie"}, **changes)
    return simulate(sc, name)


@pytest.mark.parametrize("name", NAMES)
def test_loops_update_at_the_firmware_rates_and_flights_replay_bit_for_bit(name):
    r = _flight(name, scenario={"duration": 0.5})
    u = r.motor_commands  # the commands, before the motors' lag
    changed = np.flatnonzero(np.any(np.diff(u, axis=0) != 0.0, axis=1)) + 1  # steps where the command changed
    ms = np.round(r.t[changed] * 1000.0).astype(int)
    assert ms.size > 100 and np.all(ms % 2 == 0)  # the torques change on the 500 Hz ticks only
    if name == "cf-pid":  # the attitude set-point comes from the 100 Hz velocity loop
        ch = np.flatnonzero(np.diff(r.desired_attitude[:, 0]) != 0.0) + 1
        assert ch.size > 10 and np.all(np.round(r.t[ch] * 1000.0).astype(int) % 10 == 0)
    again = _flight(name, scenario={"duration": 0.5})
    assert np.array_equal(r.states, again.states) and np.array_equal(r.controller_states, again.controller_states)


@pytest.mark.parametrize("name", NAMES)
def test_the_controller_rate_must_be_a_multiple_of_the_firmware_tick(name):
    ctrl = make_controller(name)
    with pytest.raises(InputError, match="whole multiple of 1000 Hz"):
        ctrl.with_period(0.002)
    fast = ctrl.with_period(0.0005)
    sc = load_scenario("hover").with_changes(vehicle={"preset": "crazyflie"}, scenario={"duration": 2.0, "dt": 0.0005},
                                             initial={"position": [0.1, 0.0, 0.0]})
    r = simulate(sc, fast)
    assert r.status.value == "completed" and abs(r.states[-1, 8]) < 0.05


# --------------------------------------------------------------------- flying the crazyflie preset
@pytest.mark.parametrize("name", NAMES)
def test_hover_from_an_offset_and_a_step_settle(name):
    r = _flight(name, "hover", initial={"position": [0.3, -0.2, -0.1]}, scenario={"duration": 10.0})
    assert r.status.value == "completed"
    assert np.max(np.abs(r.states[-1, [8, 10, 6]])) < 0.01  # x, y, z within 1 cm after 10 s
    s = _flight(name, scenario={"duration": 8.0})
    assert s.status.value == "completed"
    assert abs(s.states[-1, 8] - 1.0) < 0.03 and np.max(np.abs(s.states[:, 10])) < 0.01
    assert np.max(s.states[:, 8]) < 1.25  # overshoot below 25 %


def _circle_error(name, radius=1.0, omega=0.5):
    sc = load_scenario("spiral").with_changes(
        vehicle={"preset": "crazyflie"}, scenario={"duration": 30.0},
        reference={"radius": radius, "omega": omega, "climb_rate": 0.0, "z0": 0.0})
    r = simulate(sc, name)
    assert r.status.value == "completed"
    late = r.t > 15.0  # steady state
    ex = r.references[late, 0] - r.states[late, 8]
    ey = r.references[late, 1] - r.states[late, 10]
    return float(np.sqrt(np.mean(ex * ex + ey * ey)))


def test_cf_pid_lags_a_circle_as_its_position_gain_predicts_and_the_mellinger_does_not():
    """The PID ignores the set-point's velocity: on a circle of radius R at omega its position loop
    (gain kp, fast inner loops) lags by |s / (s + kp)| = R omega / sqrt(omega^2 + kp^2); the Mellinger
    feeds the velocity and acceleration forward."""
    R, w, kp = 1.0, 0.5, 2.0
    pid = _circle_error("cf-pid", R, w)
    assert pid == pytest.approx(R * w / math.hypot(w, kp), rel=0.1)  # 0.247 m against 0.243 m
    assert _circle_error("cf-mellinger", R, w) < 0.25 * pid


# --------------------------------------------------------------------- against the flights' logs
def _shipped(path):
    from fxtquad.realdata import read_flight, shipped_data

    return read_flight(shipped_data() / path)


@pytest.mark.parametrize("path", ["paired-trefoil/pid/B9_trefoil_medium_rep1.csv.xz",
                                  "paired-trefoil/pid/B9_trefoil_slow_rep1.csv.xz"])
def test_cf_pid_recomputes_the_logged_pid_outputs(path):
    from fxtquad.control.cf_replay import replay_pid

    res = replay_pid(_shipped(path))
    a = res["agreement"]
    for out in ("roll", "pitch"):
        assert a[out]["corr"] > 0.97 and a[out]["rms_diff"] < 0.25 * a[out]["rms_logged_about_mean"], (out, a[out])
    assert a["thrust"]["corr"] > 0.9 and a["thrust"]["rms_diff"] < 0.3 * a["thrust"]["rms_logged_about_mean"]
    # the PWM, taken back through the thrust map and the mixer, is the logged thrust
    assert a["logged_thrust_vs_pwm"]["corr"] > 0.98


def test_cf_mellinger_torques_follow_the_logged_pwm():
    from fxtquad.control.cf_replay import replay_mellinger

    flight = _shipped("paired-trefoil/mellinger/B9_trefoil_medium_rep1.csv.xz")
    res = replay_mellinger(flight)
    a = res["agreement"]
    assert a["roll"]["corr"] > 0.5 and a["pitch"]["corr"] > 0.5
    # the mean thrust is the firmware's: m g with the z integral at its 0.4 m s clamp and the sag the
    # flight shows (the stock 29 g mass under a heavier vehicle); its fluctuations agree only loosely
    assert a["thrust"]["corr"] > 0.2 and abs(a["thrust"]["bias"]) < 0.05 * 60000
    i0, i1 = res["window"]
    sag = np.mean(flight.setpoint_position[i0:i1, 2] - flight.estimate_position[i0:i1, 2])
    g = CfMellinger().gains
    need = np.mean(res["from_pwm"][:, 0]) / g.mass_thrust - g.mass * 9.81 - g.ki_z * g.i_range_z  # N
    assert sag == pytest.approx(need / g.kp_z, rel=0.35)
