"""A flight flown in segments (pause, look, act, resume) is the flight flown in one call."""

from __future__ import annotations

import numpy as np
import pytest

from fxtquad.control import make_controller
from fxtquad.control.external import ExternalCommand
from fxtquad.scenario import load_scenario
from fxtquad.simulation import engine
from fxtquad.simulation.flight import wire
from fxtquad.simulation.stepper import Stepper


def _flight(name="windy-spiral", law="fxt-ibs", duration=3.0, **changes):
    sc = load_scenario(name).with_changes(scenario={"duration": duration}, **changes).resolved()
    return sc, wire(sc, make_controller(law))


def _fly_in_segments(flight, n, every, segment):
    st = Stepper(flight, n, 1)
    k = 0
    while st.advance(k) == engine.STATUS_PAUSED:
        assert st.k == k
        k += segment * every
    return st.result()


@pytest.mark.parametrize("case", [
    ("windy-spiral", "fxt-ibs", {}),  # wind, turbulence, gust, drag, 200 Hz delayed noisy sensor
    ("spiral", "pid", {"vehicle": {"preset": "paper-limited"}}),  # motor lag (actuator state)
    ("spiral", "smc", {"controller": {"rate": 250.0}}),  # a controller slower than the plant
    ("windy-spiral", "indi", {"plant": {"model": "rigid-body"}}),  # the specific force, through the sensor
    ("spiral", "indi", {"vehicle": {"preset": "crazyflie"}, "controller": {"rate": 500.0}}),  # true, lagged
    # a delay line (the actuator's discrete state) and scheduled changes between step times
    ("spiral", "indi", {"vehicle": {"preset": "crazyflie"}, "actuators": {"delay": 0.004},
                        "faults": {"motors": [1], "efficiency": 0.8, "start": 1.0005},
                        "payload": {"mass": 0.005, "start": 2.0003}}),
])
@pytest.mark.parametrize("segment", [1, 7])
def test_segments_are_bit_identical_to_one_call(case, segment):
    name, ctrl, changes = case
    sc, f = _flight(name, ctrl, **changes)
    n = sc.n_steps
    one = engine.run(f, n, 1)
    seg = _fly_in_segments(f, n, int(f.flags[engine.F_CTRL_EVERY]), segment)
    assert seg.status == one.status and seg.steps == one.steps and seg.error == one.error == ""
    for a, b in zip(seg[4:-1], one[4:-1]):  # the logged arrays (the last field is the law's error)
        assert a.shape == b.shape
        assert np.array_equal(a, b, equal_nan=True)


def test_a_diverging_flight_ends_the_same_way_in_segments():
    sc, f = _flight("spiral", "paper-literal", duration=1.0)
    one = engine.run(f, sc.n_steps, 1)
    seg = _fly_in_segments(f, sc.n_steps, 1, 3)
    assert one.status == engine.STATUS_DIVERGED
    assert (seg.status, seg.steps, seg.fail_index) == (one.status, one.steps, one.fail_index)
    assert seg.fail_value == one.fail_value


def test_the_flight_arrays_are_left_untouched():
    sc, f = _flight(duration=0.5)
    x0, se = f.x0.copy(), f.environment.state.copy()
    st = Stepper(f, sc.n_steps, 1)
    st.advance(0)
    st.advance(100)
    st.advance(None)
    assert np.array_equal(f.x0, x0) and np.array_equal(f.environment.state, se)


def test_a_pause_shows_what_the_controller_would_see():
    sc, f = _flight(duration=0.5)
    one = engine.run(f, sc.n_steps, 1)
    st = Stepper(f, sc.n_steps, 1)
    for k in (0, 37, 250):
        assert st.advance(k) == engine.STATUS_PAUSED
        assert st.t == k * sc.scenario.dt
        # the sensor output logged at step k (signals end with the sensor's 12 columns) is what the pause shows
        assert np.array_equal(st.measurement, one.S[k, -12:])
        assert np.array_equal(st.reference, one.R[k])
        assert np.array_equal(st.output, one.X[k])


def test_a_python_law_commanding_through_the_pauses_matches_the_compiled_law():
    """ExternalCommand + the law's Python twin at every pause flies the compiled law's flight."""
    sc = load_scenario("windy-spiral").with_changes(scenario={"duration": 2.0}).resolved()
    law = make_controller("pid")
    ref = engine.run(wire(sc, law), sc.n_steps, 1)
    model = sc.build_model(sc.build_vehicle())
    ext = ExternalCommand(law.state_names, law.initial_state(None, None, model))
    f = wire(sc, ext, model)
    st = Stepper(f, sc.n_steps, 1)
    g = law.params(model)
    u, dxc, aux = np.zeros(4), np.zeros(law.state_size), np.zeros(2)
    k = 0
    while st.advance(k) == engine.STATUS_PAUSED:
        law.kernel.py_func(st.t, st.measurement.copy(), st.xc.copy(), st.reference.copy(), g, u, dxc, aux)
        st.command[:] = np.concatenate([u, dxc, aux])
        k += 1
    out = st.result()
    assert out.status == ref.status and out.steps == ref.steps
    np.testing.assert_allclose(out.X, ref.X, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.U, ref.U, rtol=1e-12, atol=1e-12)


def test_pause_steps_must_be_control_steps_after_the_current_one():
    sc, f = _flight("spiral", "smc", duration=0.5, controller={"rate": 250.0})
    st = Stepper(f, sc.n_steps, 1)
    with pytest.raises(ValueError, match="multiple of the controller period"):
        st.advance(3)
    st.advance(8)
    with pytest.raises(ValueError):
        st.advance(8)
