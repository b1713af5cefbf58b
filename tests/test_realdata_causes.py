"""The measured causes of sim-vs-real differences: the battery as a logged series, the controllers'
integrals from the log, the closed loop's delay, the thrust offset's decomposition, the ranking's spread."""

import json
import math

import numpy as np
import pytest

from fxtquad.actuators.thrust_map import FIRMWARE_MAPS, compensated_pwm, motor_thrust
from fxtquad.control import make_controller
from fxtquad.control.crazyflie import TICK, H, CrazyflieHardware, battery, hardware_vector, motor_forces, supply_filter
from fxtquad.errors import InputError
from fxtquad.plant.vehicle import PRESETS
from fxtquad.realdata import read_flight, shipped_data
from fxtquad.realdata.identify import IDENTIFIED_FILE, battery_series, flight_window, load_identified
from fxtquad.realdata.validate import (DELAY_CANDIDATES, difference_interval, logged_integrators, start_row,
                                       thrust_offset)

CF = PRESETS["crazyflie"]
FW = FIRMWARE_MAPS["2.1+"]
LOW_BATTERY = "paired-trefoil/pid/B9_trefoil_medium_rep2"


def _flight(key):
    return read_flight(shipped_data() / f"{key}.csv.xz", name=f"{key}.csv.xz")


def test_supply_filter_is_the_firmware_s_recursion_on_the_interpolated_trace():
    trace = np.array([3.7, 3.5, 3.6, 3.2, 3.3])
    step = 0.01
    vs = supply_filter(trace, step)
    # independent: V_s += 0.01 (V_bat - V_s) every 1 ms tick, V_bat linear between samples
    v = trace[0]
    ticks = {0: v}
    for k in range(1, 41):
        v += 0.01 * (np.interp(k * TICK, np.arange(5) * step, trace) - v)
        ticks[k] = v
    assert vs == pytest.approx([ticks[10 * i] for i in range(5)], abs=1e-12)


def test_battery_trace_reaches_the_motors_and_the_compensation():
    trace = (3.8, 3.6, 3.2, 3.1)
    beta = -0.3
    hw = CrazyflieHardware(battery_trace=trace, battery_step=0.01, battery_coefficient=beta, battery_v_ref=3.7)
    g = hardware_vector(hw, CF, TICK)
    vs = supply_filter(np.array(trace), 0.01)
    assert g.size == H.size + 2 * len(trace) and g[H.bat_n] == 4
    for t in (0.0, 0.004, 0.0125, 0.03, 0.5):
        vb, v_s = battery(t, g, 0)
        assert vb == pytest.approx(np.interp(t, [0, 0.01, 0.02, 0.03], trace), abs=1e-15)
        assert v_s == pytest.approx(np.interp(t, [0, 0.01, 0.02, 0.03], vs), abs=1e-15)
        # one motor's force, recomputed from the map, the compensation and the battery term
        cmd = 40000.0
        pwm = compensated_pwm(cmd, v_s, *FW.coefficients(), FW.thrust_min, FW.thrust_max)
        want = (1.0 + beta * (vb - 3.7)) * motor_thrust(min(pwm, 65535.0), vb, *FW.coefficients())
        assert motor_forces(cmd, 0.0, 0.0, 0.0, g, 0, t)[0] == pytest.approx(want, rel=1e-12)


def test_without_a_trace_the_hardware_block_is_what_it_was():
    g = hardware_vector(CrazyflieHardware(), CF, TICK)
    assert g.size == H.size and g[H.bat_n] == 0.0 and g[H.beta] == 0.0
    for t in (0.0, 1.0):
        f = motor_forces(39000.0, 0.0, 0.0, 0.0, g, 0, t)[0]
        pwm = compensated_pwm(39000.0, 3.7, *FW.coefficients(), FW.thrust_min, FW.thrust_max)
        assert f == motor_thrust(pwm, 3.7, *FW.coefficients())  # bit for bit: the battery term is 1.0


def test_initial_sets_named_entries_and_refuses_unknown_ones():
    from fxtquad.plant.quadrotor import state_vector

    x0 = state_vector([0, 0, 1], [0, 0, 0], [0, 0, 0], [0, 0, 0])
    r0 = np.zeros(18)
    r0[2] = 1.0
    for name, entry in (("cf-pid", "vz_integral"), ("cf-mellinger", "int_ez_offset")):
        ctrl = make_controller(name)
        seeded = type(ctrl)(initial={entry: 0.25})
        xc = seeded.initial_state(x0, r0, CF)
        i = ctrl.state_names.index(entry)
        assert xc[i] == pytest.approx(0.25 - seeded.preload(entry, CF), abs=1e-15)
        assert seeded.with_period(TICK / 2).initial == {entry: 0.25}
        with pytest.raises(InputError, match="no state entry"):
            type(ctrl)(initial={"nope": 1.0})


def test_logged_integrals_give_back_the_logged_pid_outputs():
    # cf-pid's own kernel, started from the integrals the log gives, computes the logged thrust
    # and desired angles at the row before the simulation starts
    from fxtquad.control.cf_pid import S, CfPID
    from fxtquad.control.cf_replay import _states

    f = _flight(LOW_BATTERY)
    i0, _ = flight_window(f)
    s0 = start_row(f, i0)
    init = logged_integrators(f, s0, "cf-pid")
    assert set(init) == {"z_integral", "vx_integral", "vy_integral", "vz_integral"}
    ctrl = CfPID(hardware=CrazyflieHardware(gyro_cutoff=0.0), initial=init)
    g = ctrl.params(CF)
    k = s0 - 1
    x = _states(f)[k]
    r = np.zeros(18)
    r[0:3] = f.setpoint_position[k]
    xc = ctrl.initial_state(x, r, CF)
    xc[[ctrl.state_names.index(n) for n in init]] = [v - ctrl.preload(n, CF) for n, v in init.items()]
    u, dxc, aux = np.zeros(4), np.zeros(ctrl.state_size), np.zeros(2)
    ctrl.kernel(0.0, x, xc, r, g, u, dxc, aux)
    new = xc + ctrl.period * dxc
    thrust = g[len(g) - H.size + H.t_hover] + math.floor(new[S.thrust] + 0.5)
    logged = f.pid_outputs[k]
    assert abs(thrust - logged[3]) < 600  # PWM counts, of about 58000 (the median over 10 rows)
    assert abs(new[S.roll_des] - logged[0]) < 1.0 and abs(new[S.pitch_des] - logged[1]) < 1.0  # deg


def test_battery_series_passes_through_the_logged_samples():
    f = _flight(LOW_BATTERY)
    s = battery_series(f)
    new = np.r_[0, np.flatnonzero(np.diff(f.vbat) != 0) + 1]
    assert np.array_equal(s[new], f.vbat[new]) and s.min() >= f.vbat.min() and s.max() <= f.vbat.max()


def test_thrust_offset_is_not_the_accelerometer():
    # motion capture alone says how much thrust per mass the vehicle had: the accelerometer agrees
    # with it to 1 %, so the model's offset on the trefoils is thrust (or mass), not the sensor
    model = load_identified()
    for key in ("paired-trefoil/pid/B9_trefoil_slow_rep3", LOW_BATTERY):
        f = _flight(key)
        d = thrust_offset(model, f, flight_window(f))
        assert abs(d["accelerometer_over_kinematics"] - 1.0) < 0.01
        assert d["accelerometer_over_model"] == pytest.approx(
            d["accelerometer_over_kinematics"] * d["kinematics_over_model"], rel=1e-12)
    assert d["battery"]["min"] < d["battery"]["median"] < d["battery"]["max"]


def test_the_closed_loop_delay_was_chosen_on_the_train_split():
    model = load_identified()
    cl = json.loads(IDENTIFIED_FILE.read_text())["fit"]["closed_loop_delay"]
    assert model.closed_loop_delay in DELAY_CANDIDATES and set(cl["real_spread"]) == set(model.train)
    ratios = {float(k): v for k, v in cl["median_spread_ratio"].items()}
    assert min(ratios, key=lambda d: abs(math.log(ratios[d]))) == model.closed_loop_delay
    assert model.closed_loop_delay < model.delay  # the open loop's 40 ms includes the logs' stream offsets


def test_welch_interval_is_scipy_s():
    from scipy.stats import ttest_ind

    a, b = [0.30, 0.28, 0.31, 0.29], [0.25, 0.27, 0.22]
    ci = ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert difference_interval(a, b) == pytest.approx([ci.low, ci.high], rel=1e-10)
    assert difference_interval([0.3], b) is None


def test_the_open_loop_delay_drives_the_attitude_loop_into_a_limit_cycle():
    # the identified open-loop delay (40 ms) flown as physical: the motors' spread is ~10x the real
    # one and the low-battery PID flight falls; at the closed loop's delay it flies as it did
    from fxtquad.realdata.identify import motor_forces as logged_forces
    from fxtquad.realdata.validate import EstimatorModel, closed_loop, motor_spread, thrust_trim

    f = _flight(LOW_BATTERY)
    w = flight_window(f)
    model = load_identified()
    real = motor_spread(logged_forces(model, f)[w[0]:w[1]])
    est = EstimatorModel(0.0, 0.0, 0.0)
    trim = thrust_trim(model, f, w[0])
    lost, series, status, _ = closed_loop(f, w, "cf-pid", "crazyflie-nb", model, est, 1, trim,
                                          overrides={"actuators": {"delay": model.delay}})
    assert status == "diverged" and motor_spread(series["forces"]) > 5 * real
    num, series, status, _ = closed_loop(f, w, "cf-pid", "crazyflie-nb", model, est, 1, trim)
    e = f.position[w[0]:w[1]] - f.setpoint_position[w[0]:w[1]]
    assert status == "completed"
    assert abs(num["sim_position_rms"] / math.sqrt(np.mean(np.sum(e * e, axis=1))) - 1.0) < 0.2


def test_ablations_change_one_cause_at_a_time_and_land_in_the_diagnostics():
    from fxtquad.realdata.validate import EstimatorModel, validate_flight

    f = _flight(LOW_BATTERY)
    r = validate_flight(f, "auto", "crazyflie-nb", load_identified(), EstimatorModel(0.0, 0.0165, 0.0), seed=3,
                        ablations=True)
    d = r.row()["diagnostics"]
    ab = d["ablations"]
    assert set(ab) == {"battery_median", "integrals_at_hover", "equal_motors", "motor_trim_before_window",
                       "open_loop_delay"}
    assert r.status == "completed" and ab["open_loop_delay"]["status"] == "diverged"  # the 40 ms limit cycle
    sim = r.numbers["sim_position_rms"]
    for k in ("battery_median", "integrals_at_hover", "equal_motors", "motor_trim_before_window"):  # not the cause here
        assert ab[k]["status"] == "completed" and abs(ab[k]["sim_position_rms"] - sim) < 0.01
    assert set(d["initial_integrals"]) == {"z_integral", "vx_integral", "vy_integral", "vz_integral"}
    assert d["motor_trim"]["identified"] == load_identified().motor_gains
    assert d["sim_motor_spread"] < 5 * d["real_motor_spread"]


RAMP = "flights/B6_linear_ramp_rep2"  # a test flight: only measured here, never fitted


def test_at_the_cap_the_model_has_the_thrust_the_vehicle_had():
    # the one flight outside 1.6 has a motor at 65535 on a quarter of its rows; on those rows the
    # model's thrust per mass (logged PWM and battery through the identified map) is the
    # accelerometer's within 1 %: the map does not overstate the thrust at the cap at 3.2 V
    from fxtquad.realdata.identify import specific_force

    model = load_identified()
    for key in (RAMP, "flights/B2_circle_fast_rep2"):  # 3.2 V test, 3.1 V train
        f = _flight(key)
        i0, i1 = flight_window(f)
        d = thrust_offset(model, f, (i0, i1))
        cap = np.any(f.pwm[i0:i1] >= 65535.0, axis=1)
        assert d["pwm_at_cap_share"] == pytest.approx(cap.mean()) and cap.sum() >= 10
        ratio = f.specific_force[i0:i1, 2][cap].mean() / specific_force(model, f)[i0:i1, 2][cap].mean()
        assert d["cap_rows_accelerometer_over_model"] == pytest.approx(ratio, rel=1e-12)
        assert abs(ratio - 1.0) < 0.01
        assert d["battery"]["median"] < 3.3
    # the cap binds on one motor at a time: the others are thousands of counts below
    f = _flight(RAMP)
    i0, i1 = flight_window(f)
    top = f.pwm[i0:i1] >= 65535.0
    assert top[:, 3].sum() > 0.95 * np.any(top, axis=1).sum() and np.all(top.sum(axis=1) <= 1)


def test_motor_trim_before_the_window_is_the_flight_s_own():
    from fxtquad.realdata.identify import SIGNS
    from fxtquad.realdata.identify import motor_forces as logged_forces
    from fxtquad.realdata.validate import motor_trim

    model = load_identified()
    f = _flight(RAMP)
    i0, i1 = flight_window(f)
    s0 = start_row(f, i0)
    before, window = motor_trim(model, f, s0, i0), motor_trim(model, f, i0, i1)
    # independent: the trimmed forces' mean roll, pitch and yaw moments over those rows vanish, mean gain 1
    F = logged_forces(model.model_copy(update={"motor_gains": [1.0] * 4}), f)[s0:i0].mean(axis=0)
    assert SIGNS @ (np.asarray(before) * F) == pytest.approx(np.zeros(3), abs=1e-12)
    assert np.mean(before) == pytest.approx(1.0)
    # this flight's motors share the thrust unlike the train average (motor 1 strong, motor 4 weak):
    # the 0.7 s before the window say so, to within 0.04 of the window's own
    assert max(abs(a - b) for a, b in zip(before, window)) < 0.045
    assert max(abs(a - b) for a, b in zip(model.motor_gains, window)) > 0.15
    assert before[0] > 1.2 and before[3] < 0.8


def test_motion_capture_and_the_accelerometer_disagree_as_much_as_the_model_does():
    # the open loop's floor: motion capture's body specific force against the accelerometer, both
    # means removed, nothing modelled, is over half the constant's RMS on a medium trefoil
    from fxtquad.realdata.identify import kinematic_specific_force
    from fxtquad.realdata.validate import open_loop

    model = load_identified()
    f = _flight("paired-trefoil/pid/B9_trefoil_medium_rep1")
    w = flight_window(f)
    ol = open_loop(model, f, w)
    meas = f.specific_force[w[0]:w[1]]
    kin = kinematic_specific_force(f)[w[0]:w[1]]
    e = (kin - kin.mean(axis=0)) - (meas - meas.mean(axis=0))
    assert ol["kinematic_specific_force_rmse_unbiased"] == pytest.approx(math.sqrt(np.mean(np.sum(e * e, axis=1))))
    assert ol["kinematic_specific_force_rmse_unbiased"] > 0.6 * ol["baseline_specific_force_rmse"]
    assert ol["specific_force_rmse_unbiased"] > 0.6 * ol["baseline_specific_force_rmse"]


def test_the_shipped_motor_gains_balance_the_train_split_s_moments():
    # the identification's step 3 recomputed from the train flights: bit for bit the shipped gains
    from fxtquad.realdata.identify import ROW, balancing_gains, delay, lag, read_split, thrust

    model = load_identified()
    F = np.zeros(4)
    for key in read_split()[0]:
        f = _flight(key)
        s = slice(*flight_window(f))
        F += lag(delay(thrust(f.pwm, f.vbat, beta=model.battery_coefficient), int(round(model.delay / ROW))),
                 model.time_constant)[s].sum(axis=0)
    assert balancing_gains(F).tolist() == model.motor_gains
