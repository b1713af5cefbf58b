"""Identification, open-loop model, the local waypoint pieces and fxtquad validate against the shipped flights."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fxtquad.plant.vehicle import PRESETS
from fxtquad.realdata import read_flight, shipped_data
from fxtquad.realdata.identify import (IDENTIFIED_FILE, flight_key, flight_window, lag, load_identified, read_split,
                                       specific_force, thrust)
from fxtquad.realdata.validate import FlightValidation, open_loop, ranking, summarise, _setpoint_knots
from fxtquad.reference.waypoints import waypoints_from_arrays

TREFOIL = "paired-trefoil/pid/B9_trefoil_medium_rep1"


def _flight(key):
    return read_flight(shipped_data() / f"{key}.csv.xz", name=f"{key}.csv.xz")


def test_thrust_is_the_firmware_map_at_the_reference_voltage():
    # facts sheet 4.4: hover of 0.029 kg <-> V_m = 2.399 V; THRUST_MIN <-> 0.774 V, THRUST_MAX <-> 3.080 V
    for vm, f in ((0.774, 0.012817578393224994), (3.080, 0.12)):
        pwm = np.array([[vm / 3.7 * 65535.0] * 4])
        assert thrust(pwm, np.array([3.7]))[0, 0] == pytest.approx(f, rel=2e-3)
    assert thrust(np.zeros((1, 4)), np.array([3.7])).sum() == 0.0


def test_lag_is_exact_for_a_held_step():
    x = np.r_[np.zeros(1), np.ones(50)]
    y = lag(x, 0.05)
    k = np.arange(51)
    assert np.allclose(y[1:], 1.0 - np.exp(-0.01 * (k[1:] - 1) / 0.05))


def test_split_never_names_a_trefoil_and_the_shipped_model_says_what_it_fitted():
    train, rule = read_split()
    assert train and rule and not any("trefoil" in k for k in train)
    model = load_identified()
    assert model.train == train
    assert 0.03 < model.mass < 0.06 and model.fit["rows"] > 10000
    # the preset is the identification, rounded once
    v = PRESETS["crazyflie-nb"]
    assert v.m == pytest.approx(model.mass, rel=1e-3)
    assert [v.Jx, v.Jy, v.Jz] == pytest.approx(model.inertia, rel=1e-3)
    assert v.actuators.delay == pytest.approx(model.closed_loop_delay) and v.l == model.arm  # what its closed loop flies
    assert model.closed_loop_delay < model.delay  # the open loop's includes the logged streams' offset
    assert PRESETS["crazyflie"].m == 0.030  # the old preset stays, unchanged
    assert json.loads(IDENTIFIED_FILE.read_text())["mass"] == model.mass


def test_open_loop_beats_the_constant_on_a_fast_trefoil_once_offset_removed():
    model = load_identified()
    f = _flight("paired-trefoil/pid/B9_trefoil_fast_rep1")
    w = flight_window(f)
    ol = open_loop(model, f, w)
    i0, i1 = w
    meas = f.specific_force[i0:i1]
    # the baseline is the RMS about the flight's mean, recomputed here
    assert ol["baseline_specific_force_rmse"] == pytest.approx(
        math.sqrt(np.mean(np.sum((meas - meas.mean(axis=0)) ** 2, axis=1))))
    assert ol["specific_force_rmse_unbiased"] < 0.7 * ol["baseline_specific_force_rmse"]
    pred = specific_force(model, f)[i0:i1]
    assert ol["specific_force_rmse"] == pytest.approx(math.sqrt(np.mean(np.sum((pred - meas) ** 2, axis=1))))


def test_window_and_real_rms_are_as_logged():
    f = _flight(TREFOIL)
    i0, i1 = flight_window(f)
    assert f.setpoint_active[i0:i1].all() and np.all(np.diff(f.rows[i0:i1]) == 1)
    e = f.position[i0:i1] - f.setpoint_position[i0:i1]
    assert 0.2 < math.sqrt(np.mean(np.sum(e * e, axis=1))) < 0.3  # README: about 0.27 m on a medium trefoil


def test_local_pieces_pass_through_the_samples_and_hold_a_step():
    t = np.r_[0.0, 0.01, 0.02, 1.0 + 0.01 * np.arange(20)]
    y = np.r_[0.0, 0.0, 0.0, 0.0, 0.5 + 0.01 * np.arange(19)]  # a hold, a 0.5 m step, then a 1 m/s ramp
    ref = waypoints_from_arrays(t, np.column_stack([y, y, y]), np.zeros(t.size), "local")
    r = np.zeros(18)
    for tk, yk in zip(t, y):
        ref.kernel.py_func(tk, ref.params, r)
        assert r[0] == pytest.approx(yk, abs=1e-12)
    for tt in np.linspace(0.0, 1.0, 50):  # the hold stays put (a global spline rings here)
        ref.kernel.py_func(tt, ref.params, r)
        assert abs(r[0]) < 1e-12
    ref.kernel.py_func(1.105, ref.params, r)
    assert r[0] == pytest.approx(0.595, abs=1e-9) and r[3] == pytest.approx(1.0, rel=1e-9)  # the ramp's 1 m/s


def test_local_pieces_carry_the_curve_s_own_derivatives():
    # a sine sampled at 10 ms: velocity, acceleration and jerk are the sine's (differences over
    # three neighbours put a 1e-4 error into v and a, which came back as a jerk of 47 m/s^3 here)
    t = 0.01 * np.arange(500)
    ref = waypoints_from_arrays(t, np.column_stack([np.sin(t), 0 * t, 0 * t]), np.zeros(t.size), "local")
    r = np.zeros(18)
    for tt in (1.0, 1.003, 2.0071, 3.3333):
        ref.kernel.py_func(tt, ref.params, r)
        assert r[0] == pytest.approx(math.sin(tt), abs=1e-9) and r[3] == pytest.approx(math.cos(tt), abs=1e-7)
        assert r[6] == pytest.approx(-math.sin(tt), abs=1e-5) and r[9] == pytest.approx(-math.cos(tt), abs=1e-3)


def test_held_setpoint_is_the_last_sample_with_no_feed_forward():
    # what the firmware does with a streamed position set-point: hold it, no velocity, acceleration, jerk
    t = np.array([0.0, 0.01, 0.025, 0.04])
    y = np.array([0.0, 0.1, -0.2, 0.3])
    ref = waypoints_from_arrays(t, np.column_stack([y, 2 * y, 3 * y]), np.zeros(t.size), "hold")
    r = np.zeros(18)
    for tt, yk in ((0.0, 0.0), (0.005, 0.0), (0.01, 0.1), (0.0249, 0.1), (0.03, -0.2), (0.05, 0.3)):
        ref.kernel.py_func(tt, ref.params, r)
        assert tuple(r[0:3]) == pytest.approx((yk, 2 * yk, 3 * yk), abs=1e-15) and not np.any(r[3:15])


@pytest.mark.slow
def test_a_mellinger_flight_flies_as_it_did():
    # the real vehicle flew every Mellinger trefoil; the simulation used to diverge within 2 s (the
    # setpoint's derivatives flown as feed-forward the firmware never got)
    from fxtquad.realdata.validate import EstimatorModel, closed_loop, thrust_trim

    f = _flight("paired-trefoil/mellinger/B9_trefoil_medium_rep3")
    w = flight_window(f)
    e = f.position[w[0]:w[1]] - f.setpoint_position[w[0]:w[1]]
    real = math.sqrt(np.mean(np.sum(e * e, axis=1)))
    model = load_identified()
    num, _, status, _ = closed_loop(f, w, "cf-mellinger", "crazyflie-nb", model, EstimatorModel(0.0, 0.0, 0.0),
                                    seed=1, trim=thrust_trim(model, f, w[0]))
    assert status == "completed" and abs(num["sim_position_rms"] / real - 1.0) < 0.1


def test_setpoint_knots_drop_held_repeats_but_keep_long_holds():
    f = _flight(TREFOIL)
    i0, i1 = flight_window(f)
    tk, pk = _setpoint_knots(f, i0, i1)
    assert tk[0] == 0.0 and tk.size < i1 - i0 and np.all(np.diff(tk) > 0)


def _row(file, ctrl, real, sim, digest):
    n = {"real_position_rms": real, "digest": digest, "specific_force_rmse": 1.0, "specific_force_rmse_unbiased": 0.5,
         "trimmed_specific_force_rmse": 0.6, "baseline_specific_force_rmse": 2.0,
         "kinematic_specific_force_rmse_unbiased": 0.4}
    if sim is not None:
        n.update(sim_position_rms=sim, sim_over_real=sim / real)
    return FlightValidation(file, ctrl, "completed" if sim is not None else "diverged", numbers=n)


def test_summary_counts_a_lost_simulation_and_a_duplicate_once():
    rows = [_row("a/mellinger/B9_trefoil_slow_rep1.csv", "cf-mellinger", 0.3, 0.33, "d1"),
            _row("a/mellinger/B9_trefoil_slow_rep2.csv", "cf-mellinger", 0.3, 0.33, "d1"),  # the same file again
            _row("a/pid/B9_trefoil_slow_rep1.csv", "cf-pid", 0.2, 0.21, "d2"),
            _row("a/pid/B9_trefoil_fast_rep1.csv", "cf-pid", 0.5, None, "d3")]
    s = summarise(rows, {"a/mellinger/B9_trefoil_slow_rep1", "a/mellinger/B9_trefoil_slow_rep2",
                         "a/pid/B9_trefoil_slow_rep1", "a/pid/B9_trefoil_fast_rep1"})
    cl = s["closed_loop"]
    assert s["test_flights"] == 3 and cl["simulation_lost"] == ["a/pid/B9_trefoil_fast_rep1.csv"]
    assert cl["worst_factor"] == math.inf and not cl["met_every_flight"]
    assert cl["median_abs_ratio_minus_1"] == pytest.approx(0.1)
    assert s["ranking"]["slow"]["sign_reproduced"] and s["ranking"]["speeds_reproduced"] == 1
    assert s["open_loop"]["median_ratio"] == 0.5


def test_validate_refuses_a_missing_folder_in_one_line(tmp_path):
    p = subprocess.run([sys.executable, "-m", "fxtquad.cli", "validate", "--data", str(tmp_path / "nope"),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "not a directory" in p.stderr


@pytest.mark.slow
def test_validate_writes_json_and_reports_for_one_pid_flight(tmp_path):
    import shutil

    d = tmp_path / "data" / "paired-trefoil" / "pid"
    d.mkdir(parents=True)
    shutil.copy(shipped_data() / f"{TREFOIL}.csv.xz", d)
    p = subprocess.run([sys.executable, "-m", "fxtquad.cli", "validate", "--data", str(tmp_path / "data"),
                        "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    v = json.loads((tmp_path / "o" / "validation.json").read_text())
    (f,) = v["flights"]
    assert f["file"] == "paired-trefoil/pid/B9_trefoil_medium_rep1.csv.xz" and f["controller"] == "cf-pid"
    assert f["status"] == "completed" and abs(f["sim_position_rms"] / f["real_position_rms"] - 1.0) < 0.2
    assert (tmp_path / "o" / "report.html").is_file() and (tmp_path / "o" / "manifest.json").is_file()


def test_readme_block_states_the_targets_from_the_section_summary():
    from fxtquad.reporting.readme import _real_flights_headline, real_flights_block

    rows = [_row("a/mellinger/B9_trefoil_slow_rep1.csv", "cf-mellinger", 0.3, 0.33, "d1"),
            _row("a/pid/B9_trefoil_slow_rep1.csv", "cf-pid", 0.2, 0.21, "d2")]
    summary = summarise(rows, {"a/mellinger/B9_trefoil_slow_rep1", "a/pid/B9_trefoil_slow_rep1"})
    h = {"real_flights": _real_flights_headline({"summary": summary, "flights": []})}
    text = real_flights_block(h)
    assert "2 test flights" in text and "1 of 3 speeds" in text and "0.075" in text  # median of 0.1 and 0.05
    assert real_flights_block({}) == "(no real-flight validation yet)"
