"""The rigid-body plant flown through ``fxtquad.simulate``: scenario, result, blocks, singularity.

The plant itself (closed forms, an independent formulation, MuJoCo) is tested in
tests/test_rigid_body.py; here it is the wiring: ``[plant] model``, the eq. 7 output
as ``states``, the extra columns, every robustness block acting on it, the status at
pitch +-90 deg, and closed-loop first-order agreement with eq. 6.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import fxtquad
from fxtquad.control import PythonController
from fxtquad.plant import quadrotor as q6
from fxtquad.plant import rigid_body as rb
from fxtquad.plant.registry import DEFAULT_PLANT, PLANTS, plant_block
from fxtquad.plant.vehicle import PAPER
from fxtquad.errors import InputError
from fxtquad.scenario import load_scenario, parse_scenario
from fxtquad.simulation.flight import wire

from test_blocks import ALL_ON

RIGID = {"model": "rigid-body"}


def _hover(plant="rigid-body", **changes):
    changes["scenario"] = {"duration": 2.0} | changes.get("scenario", {})
    return load_scenario("hover").with_changes(plant={"model": plant}, **changes)


# --- scenario and registry -------------------------------------------------------------------
def test_default_plant_is_eq6_and_registry_names_match_the_scenario_choice():
    assert DEFAULT_PLANT == "paper-eq6" and set(PLANTS) == {"paper-eq6", "rigid-body"}
    sc = load_scenario("spiral")
    assert sc.plant.model == "paper-eq6"
    assert "[plant]" in sc.to_toml()
    r = fxtquad.simulate(sc.with_changes(scenario={"duration": 0.1}), "pid")
    assert r.plant == "paper-eq6" and r.plant_states is r.states
    assert [c[0] for c in r.columns] == [c[0] for c in fxtquad.simulation.TIMESERIES_COLUMNS]


def test_unknown_plant_is_an_input_error():
    with pytest.raises(InputError, match=r"^plant\.model: unknown plant 'quaternion'"):
        plant_block("quaternion", PAPER, np.zeros(12))
    with pytest.raises(InputError, match=r"^plant\.model: "):
        parse_scenario({"reference": {"kind": "hover"}, "plant": {"model": "quaternion"}})


def test_vehicle_table_sets_the_rigid_body_fields():
    sc = _hover(vehicle={"preset": "paper-physical", "torque_ratio": 0.02, "rotor_inertia": 3e-6,
                         "thrust_coefficient": 2e-6})
    flight = wire(sc.resolved(), fxtquad.control.make_controller("pid"))
    p = flight.plant.params
    v = sc.build_vehicle()
    assert (v.torque_ratio, v.rotor_inertia, v.thrust_coefficient) == (0.02, 3e-6, 2e-6)
    assert p[rb.PARAM_INDEX.yaw_gain] == pytest.approx(0.02 / v.l, rel=1e-15)
    assert p[rb.PARAM_INDEX.rotor_inertia] == 3e-6
    assert p[rb.PARAM_INDEX.inv_thrust_coefficient] == pytest.approx(5e5, rel=1e-15)
    assert p[rb.PARAM_INDEX.pitch_horizon] == rb.PITCH_HORIZON_STEPS * sc.scenario.dt
    assert flight.flags.tolist()[:2] == [1, 0] and flight.plant.needs_project


# --- the result: eq. 7 output as states, the plant state beside it ------------------------------
def _independent_eq7(x):
    """Eq. 7 state from rigid-body states (n, 13) with SciPy's ZYX Euler angles and the
    body-rate -> Euler-rate matrix (not the plant's output map)."""
    q = x[:, rb.QW:rb.QZ + 1]
    psi, theta, phi = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_euler("ZYX").T
    p, qq, r = x[:, rb.P], x[:, rb.Q], x[:, rb.R]
    y = np.zeros((len(x), 12))
    y[:, q6.PHI], y[:, q6.THETA], y[:, q6.PSI] = phi, theta, psi
    y[:, q6.DPHI] = p + np.tan(theta) * (qq * np.sin(phi) + r * np.cos(phi))
    y[:, q6.DTHETA] = qq * np.cos(phi) - r * np.sin(phi)
    y[:, q6.DPSI] = (qq * np.sin(phi) + r * np.cos(phi)) / np.cos(theta)
    y[:, [q6.X, q6.Y, q6.Z]] = x[:, [rb.X, rb.Y, rb.Z]]
    y[:, [q6.DX, q6.DY, q6.DZ]] = x[:, [rb.VX, rb.VY, rb.VZ]]
    return y


def test_states_are_the_eq7_output_of_the_plant_states(tmp_path):
    sc = load_scenario("spiral").with_changes(plant=RIGID, scenario={"duration": 10.0})
    r = fxtquad.simulate(sc, "se3")
    assert r.status.value == "completed" and r.plant == "rigid-body"
    assert r.states.shape == (len(r.t), 12) and r.plant_states.shape == (len(r.t), 13)
    assert r.plant_state_names == rb.STATE_NAMES
    np.testing.assert_allclose(r.states, _independent_eq7(r.plant_states), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(r.plant_states[:, rb.QW:rb.QZ + 1], axis=1), 1.0, atol=1e-15)
    # the time series: the eq. 7 columns unchanged, then qw, qx, qy, qz, p, q, r
    out = r.save(tmp_path / "run")
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert header[-7:] == ["qw", "qx", "qy", "qz", "p", "q", "r"]
    assert header[:-7] == [c[0] for c in fxtquad.simulation.TIMESERIES_COLUMNS]
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    np.testing.assert_allclose(data[:, -7:], r.plant_states[:, 6:], rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(r.column("theta"), r.states[:, q6.THETA])
    np.testing.assert_array_equal(r.column("qw"), r.plant_states[:, rb.QW])


def test_python_engine_path_gives_the_same_flight_bit_for_bit():
    sc = _hover(**ALL_ON)
    a = fxtquad.simulate(sc, "fxt-ibs")
    b = fxtquad.simulate(sc, "fxt-ibs", python=True)
    for x, y in ((a.states, b.states), (a.plant_states, b.plant_states), (a.inputs, b.inputs),
                 (a.motor_forces, b.motor_forces)):
        np.testing.assert_array_equal(x, y)


# --- every robustness block acts on the rigid body as on eq. 6 --------------------------------------
def test_all_blocks_on_rigid_body_match_eq6_closely_near_hover():
    """Wind (mean, Dryden, gust), drag, noise/sine disturbances, sensors, motor limits and lag, model
    error: the exogenous signals are the same draws on both plants, and near hover (small angles)
    the two plants fly the same to second order."""
    sc6, scr = _hover("paper-eq6", **ALL_ON), _hover(**ALL_ON)
    a, b = fxtquad.simulate(sc6, "pid"), fxtquad.simulate(scr, "pid")
    assert a.status.value == b.status.value == "completed"
    for name in ("fd_x", "fd_y", "td_z"):
        np.testing.assert_array_equal(a.signals[name], b.signals[name])
    for name in ("x_meas", "phi_meas"):  # sensors read each plant's own eq. 7 output
        assert not np.array_equal(a.signals[name], b.signals[name])
    tilt = np.max(np.abs(a.states[:, [q6.PHI, q6.THETA]]))
    assert 0.05 < tilt < 0.3  # measured 0.13 rad (benchmarks/rigid_body_gaps.py)
    assert np.max(np.abs(a.position - b.position)) < 1e-4  # measured 1.7e-5 m
    assert np.max(np.abs(a.attitude - b.attitude)) < 0.05 * tilt ** 2  # measured 1.4e-4 rad
    # the wind the plant felt and the motor lag are there on the rigid body too
    assert np.max(np.abs(b.wind[:, 0] - 3.0)) > 0.1
    assert not np.array_equal(b.motor_forces, b.motor_commands)


def test_terminal_velocity_under_a_constant_push_on_the_rigid_body():
    """A 0.3 N push along x against drag 0.01 N/(m/s)^2 ends at v = sqrt(0.3/0.01) m/s (level, open loop)."""

    class Thrust(PythonController):
        name = "hover-thrust"

        def law(self, t, x, xc, r, vehicle):
            return np.array([vehicle.m * vehicle.g, 0, 0, 0]), np.zeros(0)

    sc = _hover(scenario={"duration": 20.0}, aero={"drag": [0.01, 0.01, 0.01]},
                disturbance={"force": {"kind": "constant", "value": [0.3, 0.0, 0.0]}})
    r = fxtquad.simulate(sc, Thrust())
    assert r.column("dx")[-1] == pytest.approx(math.sqrt(0.3 / 0.01), rel=1e-3)
    np.testing.assert_allclose(r.column("dz"), 0.0, atol=1e-12)
    np.testing.assert_allclose(r.plant_states[:, rb.QW], 1.0, atol=1e-15)


def test_controller_sees_the_measurement_on_the_rigid_body():
    sc = _hover(scenario={"duration": 30.0}, sensors={"position_bias": [0.2, 0.0, 0.0]})
    r = fxtquad.simulate(sc, "pid")
    assert r.column("x")[-1] == pytest.approx(-0.2, abs=2e-3)
    assert r.column("x_meas")[-1] == pytest.approx(0.0, abs=2e-3)


# --- pitch +-90 deg: a clear status, never garbage ----------------------------------------------
@pytest.mark.parametrize("controller, pitch_deg, rate", [("pid", 80.0, 20.0), ("pid", 85.0, 10.0),
                                                         ("se3", 60.0, 40.0), ("se3", 80.0, 20.0)])
def test_loop_through_pitch_90_ends_output_non_finite(controller, pitch_deg, rate):
    """A pitch-up that the controller cannot stop before +-90 deg ends there with the status,
    however fast it crosses (the check looks two steps ahead), with finite states before it."""
    sc = _hover(initial={"position": [0.0, 0.0, 0.0], "attitude": [0.0, math.radians(pitch_deg), 0.0],
                         "rates": [0.0, rate, 0.0]})
    r = fxtquad.simulate(sc, controller)
    assert r.status.value == "output-non-finite", r.message
    assert "singular at pitch = +-90 deg" in r.message and "\n" not in r.message
    assert np.all(np.isfinite(r.states[:-1])) and np.all(np.isfinite(r.inputs[:-1]))
    last = r.states[-1]
    assert np.all(np.isnan(last[[q6.DPHI, q6.DTHETA, q6.DPSI]]))
    # it stopped on the way up, within two steps of the pole at the present pitch rate
    theta = last[q6.THETA]
    pitch_rate = r.states[-2, q6.DTHETA]
    assert 0.5 * math.pi - theta <= rb.PITCH_HORIZON_STEPS * r.dt * pitch_rate + 2 * rb.COS_PITCH_MIN
    assert r.fail_time == pytest.approx(r.t[-1])


def test_recovered_pitch_up_completes_without_a_false_alarm():
    """se3 stops a 10 rad/s pitch-up from 85 deg at 89.6 deg: no status, Euler angles continuous."""
    sc = _hover(initial={"position": [0.0, 0.0, 0.0], "attitude": [0.0, math.radians(85.0), 0.0],
                         "rates": [0.0, 10.0, 0.0]})
    r = fxtquad.simulate(sc, "se3")
    assert r.status.value == "completed", r.message
    theta = np.degrees(r.states[:, q6.THETA])
    assert 89.0 < theta.max() < 90.0 - math.degrees(rb.COS_PITCH_MIN)
    assert np.max(np.abs(np.diff(r.states[:, q6.PHI]))) < 0.01


# --- eq. 6 and the rigid body agree to first order in closed loop -----------------------------------
@pytest.mark.parametrize("controller", ["se3", "pid"])
def test_closed_loop_gap_is_second_order_in_the_initial_attitude(controller):
    """From an attitude and rate offset of size a, hovering: the gap between the plants' flights
    (ZYX angles) scales as a^2 (log-log slope 2), so they agree to first order."""
    def fly(plant, a):
        sc = _hover(plant, scenario={"duration": 3.0},
                    initial={"position": [0.0, 0.0, 0.0], "attitude": [a, -0.7 * a, 0.5 * a],
                             "rates": [0.8 * a, 0.6 * a, -0.9 * a]})
        return fxtquad.simulate(sc, controller)

    amps = np.array([0.01, 0.02, 0.04])
    gaps = np.array([np.max(np.abs(fly("paper-eq6", a).attitude - fly("rigid-body", a).attitude)) for a in amps])
    slope = np.polyfit(np.log(amps), np.log(gaps), 1)[0]
    assert 1.9 < slope < 2.1, gaps
    assert gaps[0] < 2e-5  # rad at a = 0.01 (measured 1.2e-5 for se3, 1.1e-5 for pid)


def test_cli_run_writes_rigid_body_columns_and_repeats_exactly(tmp_path):
    from typer.testing import CliRunner

    from fxtquad.cli import app

    toml = tmp_path / "rb.toml"
    toml.write_text('[scenario]\nduration = 1\n[plant]\nmodel = "rigid-body"\n[reference]\nkind = "spiral"\n')
    a, b = tmp_path / "a", tmp_path / "b"
    run = CliRunner()
    assert run.invoke(app, ["run", "-s", str(toml), "-c", "se3", "-o", str(a)]).exit_code == 0
    assert 'model = "rigid-body"' in (a / "scenario.toml").read_text()
    assert run.invoke(app, ["run", "-s", str(a / "scenario.toml"), "-c", "se3", "-o", str(b)]).exit_code == 0
    assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes()
    assert (a / "timeseries.csv").read_text().splitlines()[0].endswith(",qw,qx,qy,qz,p,q,r")


def test_verdicts_say_when_a_finding_does_not_transfer():
    """Synthetic rows: a controller that completes on eq. 6 but diverges on the rigid body, and a
    fixed-time law beyond its T_max on the rigid body only, are reported as not transferring."""
    from fxtquad.experiments.rigid_body import verdicts

    def row(name, status6, status, x6, x, yaw6=0.0, yaw=0.0):
        m = {"x_rms": x, "y_rms": x, "z_rms": 0.01, "yaw_rms": yaw}
        both = status6 == status == "completed"
        return {"controller": name, "status": status, "metrics": m, "completes_both": both,
                "eq6": {"status": status6, "x_rms": x6, "y_rms": x6, "z_rms": 0.01, "yaw_rms": yaw6},
                "rms_ratio": {a: (m[f"{a}_rms"] / {"x": x6, "y": x6, "z": 0.01}[a] if both else None)
                              for a in ("x", "y", "z")} | {"yaw": None}}

    rows = [row("fxt-ibs", "completed", "completed", 0.02, 0.021), row("pid", "completed", "diverged", 0.1, 0.1),
            row("smc", "completed", "completed", 0.05, 0.05, 0.0, 1e-4)]
    summary = [{"controller": "fxt-ibs", "t_max": 10.0, "worst_eq6": 8.0, "worst_rigid": 12.0,
                "within_t_max_eq6": True, "within_t_max_rigid": False}]
    v = {x["finding"]: x for x in verdicts(rows, summary)}
    assert v["which controllers complete the 100-s spiral"]["transfers"] is False
    assert v["ranking by horizontal RMS error (best first)"]["transfers"] is True
    assert v["position RMS errors unchanged within 10% for every completed controller"]["transfers"] is True
    assert v["fxt-ibs settles within T_max = 10.0 s from every tested error"]["transfers"] is False
    zero = next(x for k, x in v.items() if k.startswith("yaw axis never excited"))
    assert zero["eq6"] == "fxt-ibs, smc" and zero["transfers"] is False
