"""INDI, L1-SE3 and the specific force they (INDI) read, against closed forms and definitions.

Truth used here: the specific force of a rigid body is ``R^T (a + g e3)`` = thrust, drag and
external force over m (``plant.quadrotor.drag_force`` is the independent NumPy drag);
the INDI increment and the L1 adaptation law written out again; the predictor-error
recursion of the Euler-discretised L1 predictor; steady states of constant disturbances.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import fxtquad
from fxtquad.control import INDI, L1SE3, IndiGains, L1SE3Gains, PythonController, make_controller
from fxtquad.control import indi as indi_mod
from fxtquad.control import l1se3 as l1_mod
from fxtquad.errors import InputError
from fxtquad.plant import PAPER, PRESETS
from fxtquad.plant.quadrotor import PLANT_INPUT_SIZE, drag_force, eq6_plant
from fxtquad.plant.rigid_body import rigid_body_plant, state_from_eq7
from fxtquad.reference import REF_SIZE
from fxtquad.sensors.state import Sensors, sensor_block
from fxtquad.simulation.random import streams

from fxtquad.scenario import parse_scenario

from conftest import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z

RNG = np.random.default_rng(2027)
V = PRESETS["paper-physical"]


def make_scenario(scenario=None, reference=None, **sections):
    """A validated scenario: a hover at the origin on preset paper for 1 s unless told otherwise."""
    data = {"scenario": {"name": "test", "duration": 1.0, "dt": 1e-3, **(scenario or {})},
            "reference": reference or {"kind": "hover", "position": [0.0, 0.0, 0.0]}, **sections}
    return parse_scenario(data)


def _rot(phi, theta, psi):
    return Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()


# --- the specific force the plants measure -------------------------------------------------
@pytest.mark.parametrize("plant", ["eq6", "rigid-body"])
def test_specific_force_is_thrust_drag_and_force_over_mass(plant):
    drag = (0.01, 0.02, 0.03)
    for _ in range(50):
        y = np.zeros(12)
        y[[PHI, THETA, PSI]] = RNG.uniform(-1.0, 1.0, 3)
        y[[DX, DY, DZ]] = RNG.uniform(-5, 5, 3)
        y[[DPHI, DTHETA, DPSI]] = RNG.uniform(-1, 1, 3)
        p = (eq6_plant if plant == "eq6" else rigid_body_plant)(V, y, drag=drag, environment=True, dt=1e-3)
        uin = np.zeros(PLANT_INPUT_SIZE)
        uin[:4] = RNG.uniform([1.0, -0.01, -0.01, -0.01], [5.0, 0.01, 0.01, 0.01])
        uin[4:7] = RNG.uniform(-3, 3, 3)  # wind
        uin[7:10] = RNG.uniform(-1, 1, 3)  # external force [N]
        uin[10:13] = RNG.uniform(-1e-3, 1e-3, 3)
        dx = np.zeros(p.state.size)
        p.kernel(0.0, p.state, uin, p.params, dx)
        m = np.zeros(3)
        p.measure(p.state, dx, p.params, m)
        R = _rot(y[PHI], y[THETA], y[PSI])
        f_world = drag_force(y[None], uin[None, 4:7], drag)[0] + uin[7:10]
        expected = np.array([0.0, 0.0, uin[0] / V.m]) + R.T @ f_world / V.m
        np.testing.assert_allclose(m, expected, rtol=1e-12, atol=1e-13)
        assert p.measurements == ("ax", "ay", "az")


def test_flight_logs_the_true_specific_force_of_the_held_command():
    """Ideal motors, no environment: at t_k the vehicle feels the command held before the new one."""
    sc = make_scenario(reference={"kind": "step-x", "step": 1.0}, scenario={"duration": 0.5})
    r = fxtquad.simulate(sc, "indi")
    assert r.status.value == "completed"
    sf = np.column_stack([r.signals[n] for n in ("ax", "ay", "az")])
    held = np.vstack([r.inputs[:1], r.inputs[:-1]])  # the first step holds the first command (u0)
    np.testing.assert_allclose(sf[:, 2], held[:, 0] / PAPER.m, rtol=1e-13)
    np.testing.assert_allclose(sf[:, :2], 0.0, atol=1e-13)
    # the true acceleration in the world: R f_b - g e3 is what the plant integrated
    R = np.stack([_rot(*a) for a in r.attitude])
    acc = np.einsum("nij,nj->ni", R, sf) - [0.0, 0.0, PAPER.g]
    dv = np.diff(r.states[:, [DX, DY, DZ]], axis=0) / r.dt
    np.testing.assert_allclose(acc[1:-1], dv[1:], atol=2e-3 * np.max(np.abs(dv)) + 1e-9)


def test_other_laws_see_the_eq7_state_and_the_ideal_flight_logs_no_measurement():
    r = fxtquad.simulate(make_scenario(scenario={"duration": 0.1}), "pid")
    assert "ax" not in r.signals and "ax_meas" not in r.signals


def test_sensor_accelerometer_adds_bias_and_noise_after_the_state_noise():
    sens = Sensors(position_noise=0.01, rate_noise=0.02, accel_noise=0.3, accel_bias=[0.1, -0.2, 0.3])
    n, dt = 40, 1e-3
    y = RNG.normal(size=15)
    plain = sensor_block(sens, dt, n, y[:12], streams(5)["sensors"])
    accel = sensor_block(sens, dt, n, y[:12], streams(5)["sensors"], specific_force=y[12:])
    assert accel.signals[-3:] == ("ax_meas", "ay_meas", "az_meas") and len(plain.signals) == 12
    draws = streams(5)["sensors"]
    state_noise = draws.standard_normal((n + 1) * 12).reshape(n + 1, 12)
    accel_noise = draws.standard_normal((n + 1) * 3).reshape(n + 1, 3)
    s1, s2 = plain.state.copy(), accel.state.copy()
    o1, o2 = np.zeros(12), np.zeros(15)
    for k in range(n):
        plain.kernel(k, k * dt, y[:12], plain.params, s1, o1)
        accel.kernel(k, k * dt, y, accel.params, s2, o2)
        assert np.array_equal(o1, o2[:12])  # the accelerometer changes no number of the state's
        np.testing.assert_allclose(o2[12:], y[12:] + [0.1, -0.2, 0.3] + 0.3 * accel_noise[k], rtol=1e-15)
    assert np.array_equal(o1, y[:12] + sens.bias_vector()[:12] + sens.sigma_vector()[:12] * state_noise[n - 1])


def test_sensor_delay_applies_to_the_accelerometer_too():
    sc = make_scenario(reference={"kind": "step-x", "step": 1.0}, scenario={"duration": 0.3},
                       sensors={"delay": 0.005, "accel_bias": [0.0, 0.0, 0.5]})
    r = fxtquad.simulate(sc, "indi")
    true, meas = r.signals["az"], r.signals["az_meas"]
    np.testing.assert_array_equal(meas[5:], true[:-5] + 0.5)
    np.testing.assert_array_equal(meas[:5], true[0] + 0.5)
    assert [c for c, _, _ in r.columns][-6:] == ["ax", "ay", "az", "ax_meas", "ay_meas", "az_meas"]
    np.testing.assert_array_equal(r.column("az_meas"), meas)  # and so in timeseries.csv


def test_accelerometer_fields_are_validated():
    with pytest.raises(InputError, match="accel_noise"):
        make_scenario(sensors={"accel_noise": -1.0})


class _ReadsAccel(PythonController):
    name = "reads-accel"
    measured = ("ax", "ay", "az")

    def law(self, t, x, xc, r, vehicle):
        assert x.shape == (15,)
        return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)


class _ReadsOther(_ReadsAccel):
    name = "reads-other"
    measured = ("airspeed",)


def test_any_law_can_declare_the_measurements_it_reads():
    r = fxtquad.simulate(make_scenario(scenario={"duration": 0.05}), _ReadsAccel())
    assert r.status.value == "completed"
    np.testing.assert_allclose(r.signals["az"], PAPER.g, rtol=1e-14)
    with pytest.raises(InputError, match="airspeed"):
        fxtquad.simulate(make_scenario(scenario={"duration": 0.05}), _ReadsOther())
    with pytest.raises(ValueError, match=r"expected \(15,\)"):
        INDI().compute(0.0, np.zeros(12), np.zeros(INDI().state_size), np.zeros(REF_SIZE), PAPER)


# --- INDI -----------------------------------------------------------------------------------
def _hover_inputs(spec=(0.0, 0.0, PAPER.g)):
    x = np.zeros(15)
    x[12:] = spec
    return x, np.zeros(REF_SIZE)


def test_indi_moment_increment_is_filtered_moment_plus_inverse_effectiveness():
    """On the set-point with no attitude error and no rate, nu = 0: u_m = M_f - J alpha_f / k."""
    c = INDI()
    x, r = _hover_inputs()
    for _ in range(20):
        xc = np.zeros(c.state_size)
        xc[indi_mod.S.m:indi_mod.S.m + 3] = RNG.uniform(-1e-3, 1e-3, 3)
        xc[indi_mod.S.dw:indi_mod.S.dw + 3] = RNG.uniform(-2, 2, 3)
        u, _, _ = c.compute(0.0, x, xc, r, PAPER)
        J = np.array([PAPER.Jx, PAPER.Jy, PAPER.Jz])
        expected = xc[indi_mod.S.m:indi_mod.S.m + 3] - J * xc[indi_mod.S.dw:indi_mod.S.dw + 3] / PAPER.moment_gain
        np.testing.assert_allclose(u[1:], expected, rtol=1e-12, atol=1e-18)


def test_indi_thrust_vector_cancels_the_unexplained_acceleration():
    """F = m (g e3 - d_hat), d_hat = a_f - t_f: thrust and tilt from the estimate alone on the set-point."""
    c = INDI()
    x, r = _hover_inputs()
    d = np.array([0.4, -0.3, 0.5])
    xc = np.zeros(c.state_size)
    xc[indi_mod.S.a:indi_mod.S.a + 3] = d + 0.1
    xc[indi_mod.S.t:indi_mod.S.t + 3] = 0.1
    u, _, aux = c.compute(0.0, x, xc, r, PAPER)
    F = PAPER.m * (np.array([0.0, 0.0, PAPER.g]) - d)
    assert u[0] == pytest.approx(F[2], rel=1e-12)  # b3 = e3: the thrust is F's vertical part
    theta_d = math.atan2(F[0], F[2])
    phi_d = math.atan2(-F[1], math.hypot(F[0], F[2]))
    np.testing.assert_allclose(aux, [phi_d, theta_d], rtol=1e-12)


def test_indi_filters_measurement_and_input_through_the_same_second_order_filter():
    c = INDI()
    g = IndiGains()
    wn, z = g.filter_wn, g.filter_zeta
    for _ in range(20):
        x = np.zeros(15)
        x[[PHI, THETA, PSI]] = RNG.uniform(-0.5, 0.5, 3)
        x[[DPHI, DTHETA, DPSI]] = RNG.uniform(-1, 1, 3)
        x[12:] = RNG.uniform(-3, 3, 3) + [0, 0, 9.81]
        xc = RNG.uniform(-0.5, 0.5, c.state_size)
        xc[indi_mod.S.mu] += PAPER.m * PAPER.g
        r = np.zeros(REF_SIZE)
        u, dxc, _ = c.compute(0.0, x, xc, r, PAPER)
        R = _rot(x[PHI], x[THETA], x[PSI])
        mu = xc[indi_mod.S.mu:indi_mod.S.mu + 4]  # paper: no motor lag -> the model applies u itself
        mu = u if PAPER.actuators.time_constant == 0 else mu
        inputs = {"w": x[[DPHI, DTHETA, DPSI]], "m": mu[1:], "a": R @ x[12:] - [0, 0, PAPER.g],
                  "t": mu[0] / PAPER.m * R[:, 2] - [0, 0, PAPER.g]}
        for blk, v in inputs.items():
            i = getattr(indi_mod.S, blk)
            j = getattr(indi_mod.S, "d" + blk)
            np.testing.assert_allclose(dxc[i:i + 3], xc[j:j + 3], rtol=0, atol=0)
            np.testing.assert_allclose(dxc[j:j + 3], wn * wn * (v - xc[i:i + 3]) - 2 * z * wn * xc[j:j + 3],
                                       rtol=1e-12, atol=1e-12)


def test_indi_nominal_actuator_is_the_lagged_allocated_command():
    lagged = PRESETS["paper-limited"]
    c = INDI()
    x, r = _hover_inputs()
    xc = np.zeros(c.state_size)
    xc[indi_mod.S.mu:indi_mod.S.mu + 4] = [2.0, 0.001, -0.002, 0.0005]
    u, dxc, _ = c.compute(0.0, x, xc, r, lagged)
    tau = lagged.actuators.time_constant
    np.testing.assert_allclose(dxc[indi_mod.S.mu:indi_mod.S.mu + 4], (u - xc[indi_mod.S.mu:indi_mod.S.mu + 4]) / tau,
                               rtol=1e-12)
    f = fxtquad.plant.motor_forces_of(u, lagged.l)
    assert np.all(f >= -1e-12) and np.all(f <= lagged.actuators.force_max + 1e-12)  # feasible for the model


def test_indi_gains_follow_the_vehicle():
    g = IndiGains()
    ideal = indi_mod.bandwidths(g, PAPER)
    assert ideal["att"] == g.bw_att_max and ideal["pos"] == g.bw_pos_max
    lim = indi_mod.bandwidths(g, PRESETS["paper-limited"])
    a = fxtquad.control.fxt_sat.authority(PRESETS["paper-limited"])
    assert lim["att"] == pytest.approx(math.sqrt(g.att_share * a["roll"] / g.att_error))
    cf = indi_mod.bandwidths(g, PRESETS["crazyflie"])
    assert cf["att"] == pytest.approx(1.0 / (g.lag_margin * 0.072))  # the motor lag binds
    assert cf["pos"] == pytest.approx(cf["att"] / g.pos_ratio)


@pytest.mark.parametrize("condition", [
    {"disturbance": {"force": {"kind": "step", "start": 1.0, "value": [0.3, -0.2, 0.4]}}},
    {"model": {"mass_scale": 1.2, "inertia_scale": 0.8}},
])
def test_indi_removes_a_constant_disturbance_without_an_integrator(condition):
    sc = make_scenario(reference={"kind": "hover", "position": [0.0, 0.0, 1.0]}, scenario={"duration": 12.0},
                       initial={"position": [0.0, 0.0, 1.0]}, **condition)
    r = fxtquad.simulate(sc, "indi")
    assert r.status.value == "completed"
    err = np.linalg.norm(r.position[-1] - [0.0, 0.0, 1.0])
    assert err < 1e-6
    if "disturbance" in condition:
        # the estimate a_f - t_f is the external force over the model's mass
        names = r.controller_state_names
        a = np.array([r.controller_states[-1, names.index(f"acc_f_{k}")] for k in "xyz"])
        t = np.array([r.controller_states[-1, names.index(f"thrust_acc_f_{k}")] for k in "xyz"])
        np.testing.assert_allclose(a - t, np.array([0.3, -0.2, 0.4]) / PAPER.m, rtol=1e-6)


def test_indi_flies_every_real_motor_preset_on_the_spiral():
    for preset in ("paper-limited", "crazyflie", "hummingbird"):
        sc = fxtquad.load_scenario("spiral").with_changes(vehicle={"preset": preset}, scenario={"duration": 30.0})
        r = fxtquad.simulate(sc, "indi")
        assert r.status.value == "completed" and not r.metrics["failed"], preset
        assert math.degrees(r.metrics["max_tilt"]) < 40.0, preset


# --- L1-SE3 -----------------------------------------------------------------------------------
def test_l1_adaptation_is_deadbeat_for_the_euler_predictor():
    """With T = Ts the predictor error one period later is -T sigma, whatever it was (module docstring)."""
    c = L1SE3()
    g = c.gains
    T = g.adapt_period
    for _ in range(20):
        x = np.zeros(12)
        x[[PHI, THETA, PSI]] = RNG.uniform(-0.3, 0.3, 3)
        x[[DX, DY, DZ]] = RNG.uniform(-2, 2, 3)
        x[[DPHI, DTHETA, DPSI]] = RNG.uniform(-1, 1, 3)
        xc = np.zeros(c.state_size)
        e = RNG.uniform(-0.1, 0.1, 6)
        xc[l1_mod.S.v:l1_mod.S.v + 3] = x[[DX, DY, DZ]] + e[:3]
        xc[l1_mod.S.w:l1_mod.S.w + 3] = x[[DPHI, DTHETA, DPSI]] + e[3:]
        r = np.zeros(REF_SIZE)
        u, dxc, _ = c.compute(0.0, x, xc, r, PAPER)
        # the nominal model's rates at the applied input (paper: no lag, no limit -> mu = u)
        R = _rot(x[PHI], x[THETA], x[PSI])
        W = x[[DPHI, DTHETA, DPSI]]
        J = np.array([PAPER.Jx, PAPER.Jy, PAPER.Jz])
        f_nom = np.concatenate([u[0] / PAPER.m * R[:, 2] - [0, 0, PAPER.g],
                                (PAPER.moment_gain * u[1:] - np.cross(W, J * W)) / J])
        sigma = RNG.uniform(-1, 1, 6)  # the true system's extra rates
        z_next = np.concatenate([x[[DX, DY, DZ]], W]) + T * (f_nom + sigma)
        zhat_next = xc[:6] + T * dxc[:6]
        np.testing.assert_allclose(zhat_next - z_next, -T * sigma, atol=1e-12)


def test_l1_compensation_is_the_filtered_estimate():
    c = L1SE3()
    x = np.zeros(12)
    r = np.zeros(REF_SIZE)
    xc = np.zeros(c.state_size)
    xc[l1_mod.S.cf] = 0.05
    xc[l1_mod.S.cm2:l1_mod.S.cm2 + 3] = [1e-4, -2e-4, 3e-4]
    u, _, _ = c.compute(0.0, x, xc, r, PAPER)
    u_b, _, _ = make_controller("se3").compute(0.0, x, np.zeros(0), r, PAPER)
    np.testing.assert_allclose(u, u_b - [0.05, 1e-4, -2e-4, 3e-4], rtol=1e-12, atol=1e-18)


def test_l1_with_zero_estimates_is_se3():
    x = np.zeros(12)
    x[[X, Y, Z]] = [0.2, -0.1, 0.3]
    x[[PHI, THETA]] = [0.1, -0.05]
    r = np.zeros(REF_SIZE)
    c = L1SE3()
    u, _, aux = c.compute(0.0, x, np.zeros(c.state_size), r, PAPER)
    u_b, _, aux_b = make_controller("se3").compute(0.0, x, np.zeros(0), r, PAPER)
    np.testing.assert_array_equal(u, u_b)
    np.testing.assert_array_equal(aux, aux_b)


def test_l1_matched_only_leaves_a_horizontal_force_to_se3_and_unmatched_removes_it():
    """A 0.3 N force along x: se3 settles F / kx off; L1Quad's matched-only law too; with the
    unmatched compensation all but a share a_s Ts of it is cancelled.

    Steady state of the predictor: ``0 = sigma_hat - a_s z_tilde - sigma`` with
    ``sigma_hat = -(1 - a_s Ts)/Ts z_tilde`` gives ``sigma_hat = (1 - a_s Ts) sigma``: the estimate
    leaks the share ``a_s Ts`` of a constant uncertainty (L1Quad's exact law leaks
    ``1/(1 - c)``, ``c = exp(-a_s Ts)/(exp(-a_s Ts) - 1)``, the same to first order)."""
    sc = make_scenario(reference={"kind": "hover", "position": [0.0, 0.0, 1.0]}, scenario={"duration": 15.0},
                       initial={"position": [0.0, 0.0, 1.0]},
                       disturbance={"force": {"kind": "step", "start": 1.0, "value": [0.3, 0.0, 0.0]}})
    offset = 0.3 / fxtquad.control.SE3Gains().kx
    se3 = fxtquad.simulate(sc, "se3").position[-1, 0]
    matched = fxtquad.simulate(sc, L1SE3(L1SE3Gains(compensate_unmatched=False))).position[-1, 0]
    full = fxtquad.simulate(sc, "l1-se3").position[-1, 0]
    assert se3 == pytest.approx(offset, rel=1e-3)
    assert matched == pytest.approx(offset, rel=2e-2)
    leak = L1SE3Gains().a_s * L1SE3Gains().adapt_period
    assert full == pytest.approx(leak * offset, rel=1e-6)


def test_l1_removes_a_mass_error_in_altitude_but_the_leak():
    sc = make_scenario(reference={"kind": "hover", "position": [0.0, 0.0, 1.0]}, scenario={"duration": 10.0},
                       initial={"position": [0.0, 0.0, 1.0]}, model={"mass_scale": 1.2})
    se3 = fxtquad.simulate(sc, "se3").position[-1, 2] - 1.0
    l1 = fxtquad.simulate(sc, "l1-se3").position[-1, 2] - 1.0
    leak = L1SE3Gains().a_s * L1SE3Gains().adapt_period
    assert se3 > 0.1 and l1 == pytest.approx(leak * se3, rel=1e-3)


# --- tuning metadata --------------------------------------------------------------------------
@pytest.mark.parametrize("cls, skip", [(IndiGains, set()), (L1SE3Gains, {"adapt_period", "compensate_unmatched"})])
def test_every_tunable_gain_declares_a_range_around_its_default(cls, skip):
    own = set(cls.model_fields) - (set(fxtquad.control.SE3Gains.model_fields) if cls is L1SE3Gains else set())
    for name in own - skip:
        info = cls.model_fields[name]
        tune = (info.json_schema_extra or {}).get("tune")
        assert tune is not None, name
        assert set(tune) - {"limit"} == {"low", "high", "log"} and tune["low"] < tune["high"], name  # limit: a bound
        assert tune["low"] <= info.default <= tune["high"], name
        assert not tune["log"] or tune["low"] > 0, name


@pytest.mark.parametrize("name", ["indi", "fxt-ibs-sat"])
def test_laws_with_gains_from_the_vehicle_export_for_a_weak_vehicle(name):
    """describe_params perturbs the vehicle to name each parameter; the crazyflie's motors cannot lift
    a mass 5x its own, which these laws refuse: the export still names every vehicle-derived entry."""
    from fxtquad.codegen import generate
    from fxtquad.codegen.emit import describe_params

    ctrl = make_controller(name)
    exp = generate(ctrl, PRESETS["crazyflie"])
    labels = describe_params(ctrl, PRESETS["crazyflie"])
    assert any(lab.startswith("vehicle.m ") for lab in labels)
    assert f"#define {exp.name.upper()}_NX {ctrl.input_size}" in exp.header


class _HeldAt1ms(L1SE3):
    """l1-se3 as it flew before it followed the flight's period: adaptation built for 1 ms at any rate."""

    def with_period(self, period):
        return self


@pytest.mark.parametrize("rate", [200.0, 250.0, 500.0, 1000.0])
def test_l1_adapts_at_the_flights_controller_period_and_flies_a_force_step_at_every_rate(rate):
    """The docs say adapt_period follows the controller period: the law a flight gets is built for
    1/rate, and it holds a 0.3 N force step at every rate, where the 1-ms design diverges below 500 Hz."""
    sc = fxtquad.load_scenario("hover").with_changes(
        scenario={"duration": 6.0}, controller={"rate": rate},
        disturbance={"force": {"kind": "step", "start": 2.0, "value": [0.3, 0.0, 0.0]}})
    assert L1SE3().with_period(1.0 / rate).gains.adapt_period == 1.0 / rate
    flown = fxtquad.simulate(sc, "l1-se3")
    assert flown.status.value == "completed" and flown.metrics["x_rms"] < 0.02
    held = fxtquad.simulate(sc, _HeldAt1ms())
    if rate < 500.0:  # T/Ts >= 4 > 2: the 1-ms adaptation is unstable (module docstring of l1se3)
        assert held.status.value != "completed"
    else:
        assert held.status.value == "completed"
    if rate == 1000.0:  # at the default period the copy is the same law: the same flight, bit for bit
        assert held.metrics["x_rms"] == flown.metrics["x_rms"]


def test_l1_refuses_a_given_adapt_period_that_is_not_the_flights():
    with pytest.raises(InputError, match="adapt_period = 0.001 s, but this flight updates the controller every 0.004 s"):
        L1SE3(L1SE3Gains(adapt_period=1e-3)).with_period(0.004)
    same = L1SE3(L1SE3Gains(adapt_period=4e-3))
    assert same.with_period(0.004) is same
