"""Rotor faults, payloads and input delay, each checked against its definition.

* ``[faults]``: after ``start`` the force of a faulty motor is exactly ``efficiency`` times
  what the same motor would give without the fault, and 1x before;
* ``[payload]``: the hover thrust a converged integral law needs rises by ``mass * g``, and an
  off-centre payload's gravity torque is what the moment command balances;
* ``[actuators] delay``: the command the motors get at step k is the one the controller gave
  at step ``k - delay/dt`` (the first one before that), bit for bit;
* off, each costs nothing: the kernels are the ones without it, so no bit moves.
"""

from __future__ import annotations

import numpy as np
import pytest

from fxtquad import simulate
from fxtquad.actuators.motors import (Actuators, Faults, actuator_block, delay_line, fault_kernel, ideal_kernel,
                                      motor_forces_of, motor_kernel)
from fxtquad.errors import InputError
from fxtquad.plant.quadrotor import quadrotor_rhs
from fxtquad.plant.rigid_body import rigid_body_rhs
from fxtquad.scenario.config import parse_scenario
from fxtquad.simulation import engine
from fxtquad.simulation.flight import wire
from fxtquad.simulation.simulate import prepare


def _scenario(**tables):
    data = {"scenario": {"duration": 2.0}, "vehicle": {"preset": "hummingbird"},
            "reference": {"kind": "step-x", "step": 0.5}, "initial": {"position": [0.0, 0.0, 0.0]}}
    data.update(tables)
    return parse_scenario(data)


# --- faults --------------------------------------------------------------------------------------
@pytest.mark.parametrize("tau", [0.0, 0.02])
def test_fault_scales_each_faulty_motor_force_by_exactly_the_efficiency(tau):
    rng = np.random.default_rng(5)
    act = Actuators(force_min=0.0, force_max=3.0, time_constant=tau)
    l, dt = 0.17, 1e-3
    faults = Faults(motors=[2, 4], efficiency=0.6, start=0.05)
    u0 = np.array([4.9, 0.0, 0.0, 0.0])
    healthy = actuator_block(act, l, u0, dt)
    faulty = actuator_block(act, l, u0, dt, faults)
    assert faulty.kernel is fault_kernel and healthy.kernel is motor_kernel and faulty.update is None
    for k in range(120):  # the parameters of successive steps (the fault is an event of the block)
        t = k * dt
        cmd = rng.normal(size=4) * [2.0, 0.1, 0.1, 0.05] + [4.9, 0, 0, 0]
        xa = np.clip(motor_forces_of(cmd, l) + rng.normal(size=4) * 0.1, 0, 3) if tau else np.zeros(0)
        out = {}
        for name, b in (("healthy", healthy), ("faulty", faulty)):
            uin, dxa, sig = np.zeros(13), np.zeros(b.state.size), np.zeros(len(b.signals))
            b.kernel(t, xa.copy(), cmd, b.params_at(k, dt), uin, dxa, sig)
            out[name] = (sig, dxa)
        sh, sf = out["healthy"][0], out["faulty"][0]
        eff = np.array([1.0, 0.6, 1.0, 0.6]) if t >= 0.05 else np.ones(4)
        assert np.array_equal(sf[8:12], eff)
        assert np.array_equal(sf[:4], sh[:4])  # the command is the same
        assert np.array_equal(sf[4:8], eff * sh[4:8])  # the delivered force: exactly efficiency x
        assert np.array_equal(out["faulty"][1], out["healthy"][1])  # the lag itself is not faulty


def test_fault_in_a_flight_is_logged_and_held_from_its_first_step():
    sc = _scenario(faults={"motors": [1], "efficiency": 0.7, "start": 0.5})
    res = simulate(sc, "fxt-ibs-sat")
    eff1 = res.signals["eff_1"]
    on = res.t >= 0.5
    assert np.all(eff1[on] == 0.7) and np.all(eff1[~on] == 1.0)
    assert all(np.all(res.signals[f"eff_{i}"] == 1.0) for i in (2, 3, 4))
    # hummingbird motors lag: the delivered force is the lag state times eff; the no-lag case above pins the product
    assert res.metrics["recovery_time"] == res.metrics["recovery_time"]  # the fault is an event (not nan)


# --- delay ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("preset", ["hummingbird", "paper-physical"])  # lagged and ideal motors
def test_delayed_command_reaches_the_motors_exactly_delay_over_dt_steps_later(preset):
    d = 7
    sc = _scenario(vehicle={"preset": preset}, actuators={"delay": d * 1e-3})
    res = simulate(sc, "pid")
    u = res.inputs  # what the controller commanded at each step (log_every = 1)
    l = res.vehicle.l
    fcmd = res.motor_commands  # eq. 5 inverted of what the motors were given
    for k in range(len(res.t)):
        src = u[k - d] if k >= d else u[0]
        assert np.array_equal(fcmd[k], motor_forces_of(src, l)), k


def test_delay_in_segments_is_bit_for_bit_one_flight():
    from fxtquad.simulation.stepper import Stepper

    sc = _scenario(actuators={"delay": 0.012}).resolved()
    _, ctrl, flight, _ = prepare(sc, "fxt-ibs-sat")
    one = engine.run(flight, sc.n_steps, 1)
    again = engine.run(flight, sc.n_steps, 1)  # the same flight twice: its delay line starts afresh
    st = Stepper(flight, sc.n_steps, 1)
    for kp in (3, 250, 1001, None):
        st.advance(kp)
    seg = st.result()
    for a, b, c in zip(one[4:], again[4:], seg[4:]):
        assert np.array_equal(a, b) and np.array_equal(a, c)


def test_a_delay_line_advances_once_per_step_when_the_plant_measurements_call_the_actuator_too():
    """indi reads the specific force: the engine evaluates the plant (and the actuator) once more per step."""
    d = 5
    sc = _scenario(vehicle={"preset": "crazyflie"}, actuators={"delay": d * 1e-3})
    res = simulate(sc, "indi")
    u, fcmd, l = res.inputs, res.motor_commands, res.vehicle.l
    for k in range(len(res.t)):
        assert np.array_equal(fcmd[k], motor_forces_of(u[k - d] if k >= d else u[0], l)), k


def test_the_engine_never_writes_the_flights_parameters_and_a_second_run_is_the_first():
    sc = _scenario(actuators={"delay": 0.003}, faults={"motors": [3], "efficiency": 0.5, "start": 0.2},
                   payload={"mass": 0.05, "start": 0.4}).resolved()
    _, _, flight, _ = prepare(sc, "fxt-ibs-sat")
    before = [a.copy() for a in engine.flight_arrays(flight)]
    sched = engine.event_schedule(flight)
    # the payload's switch (plant), then the fault's efficiency (actuator), at their first steps
    assert sched[:, engine.EV_STEP].tolist() == [200.0, 400.0]
    assert sched[:, engine.EV_TARGET].tolist() == [engine.E_ACTUATOR, engine.E_PLANT]
    one, two = engine.run(flight, sc.n_steps, 1), engine.run(flight, sc.n_steps, 1)
    for a, b in zip(before, engine.flight_arrays(flight)):
        assert np.array_equal(a, b)
    for a, b in zip(one[4:-1], two[4:-1]):
        assert np.array_equal(a, b)


# --- payload -------------------------------------------------------------------------------------
@pytest.mark.parametrize("plant", ["paper-eq6", "rigid-body"])
def test_hover_thrust_rises_by_exactly_the_payload_weight_and_its_torque_is_balanced(plant):
    mp, rx = 0.08, 0.02
    base = {"scenario": {"duration": 40.0}, "vehicle": {"preset": "paper-physical"}, "plant": {"model": plant},
            "reference": {"kind": "hover"}}
    plain = simulate(parse_scenario(base), "fxt-ibs")
    loaded = simulate(parse_scenario(base | {"payload": {"mass": mp, "offset": [rx, 0.0, 0.0], "start": 1.0}}),
                      "fxt-ibs")
    g, m = plain.vehicle.g, plain.vehicle.m
    u1_plain, u1_loaded = plain.inputs[-1, 0], loaded.inputs[-1, 0]
    assert u1_plain == pytest.approx(m * g, rel=1e-9)
    assert u1_loaded - u1_plain == pytest.approx(mp * g, rel=1e-7)
    # the gravity torque of a mass at +x about body y is +rx*mp*g... balanced by u3 (moment gain 1: physical)
    assert loaded.inputs[-1, 2] == pytest.approx(-rx * mp * g, rel=1e-6)
    assert np.array_equal(loaded.signals["payload_mass"], np.where(loaded.t >= 1.0, mp, 0.0))


def test_a_payload_before_its_start_changes_nothing():
    base = {"scenario": {"duration": 1.0}, "vehicle": {"preset": "hummingbird"}, "reference": {"kind": "hover"}}
    a = simulate(parse_scenario(base), "fxt-ibs-sat")
    b = simulate(parse_scenario(base | {"payload": {"mass": 0.1, "start": 5.0}}), "fxt-ibs-sat")
    assert np.array_equal(a.states, b.states) and np.array_equal(a.inputs, b.inputs)


@pytest.mark.parametrize("plant", ["paper-eq6", "rigid-body"])
def test_a_payload_switches_at_the_boundary_of_its_first_step(plant):
    """Between two step times the start does not matter: 1.00031 s is the step at 1.001 s, bit for bit;
    the plant's parameters are the unloaded ones over the whole step before (RK4 stages included)."""
    def fly(start):
        return simulate(_scenario(plant={"model": plant}, payload={"mass": 0.05, "offset": [0.02, 0.0, 0.0],
                                                                    "start": start}), "fxt-ibs-sat")

    odd, aligned, unloaded = fly(1.00031), fly(1.001), fly(5.0)
    assert np.array_equal(odd.states, aligned.states) and np.array_equal(odd.inputs, aligned.inputs)
    k = 1001  # the first step with the payload: every step before it is the unloaded flight's
    assert np.array_equal(odd.states[:k + 1], unloaded.states[:k + 1])
    assert not np.array_equal(odd.states[k + 1], unloaded.states[k + 1])
    assert np.array_equal(odd.signals["payload_mass"], np.where(np.arange(len(odd.t)) >= k, 0.05, 0.0))


# --- off: nothing changes ------------------------------------------------------------------------
def test_conditions_that_are_off_use_the_kernels_without_them():
    for preset, kern in (("paper", ideal_kernel), ("hummingbird", motor_kernel)):
        sc = parse_scenario({"vehicle": {"preset": preset}, "reference": {"kind": "hover"}}).resolved()
        f = wire(sc, prepare(sc, "pid")[1])
        assert f.actuator.kernel is kern and f.actuator.update is None and f.actuator.events == ()
        assert f.plant.kernel is quadrotor_rhs and f.plant.events == () and engine.event_schedule(f).shape == (0, 4)
    sc = parse_scenario({"plant": {"model": "rigid-body"}, "reference": {"kind": "hover"}}).resolved()
    assert wire(sc, prepare(sc, "pid")[1]).plant.kernel is rigid_body_rhs


@pytest.mark.parametrize("tables, field", [
    ({"faults": {"motors": [5], "efficiency": 0.5}}, "faults"),
    ({"faults": {"motors": [1, 1], "efficiency": 0.5}}, "faults"),
    ({"faults": {"motors": [1], "efficiency": 1.5}}, "faults.efficiency"),
    ({"faults": {"motors": [], "efficiency": 0.5}}, "faults.motors"),
    ({"actuators": {"delay": 0.0015}}, "actuators.delay"),
    ({"actuators": {"delay": -0.01}}, "actuators.delay"),
    ({"payload": {"mass": -1.0}}, "payload.mass"),
    ({"payload": {"mass": 0.1, "offset": [0.0, 0.0]}}, "payload.offset"),
])
def test_bad_condition_values_are_one_line_errors(tables, field):
    with pytest.raises(InputError) as err:
        _scenario(**tables)
    msg = str(err.value)
    assert field in msg and "\n" not in msg
