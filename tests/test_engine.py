"""Engine: RK4 order, zero-order hold, declared controller state, logging, statuses, paths agree."""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import fxtquad
from fxtquad import Status
from fxtquad.control import PID
from fxtquad.plant import PAPER, PRESETS

from conftest import (DPHI, DZ, PHI, THETA, Z, ConstantInput, ConstantKernel, FunctionInput, eq6_rhs,
                      make_scenario)

ARRAYS = ("t", "states", "references", "inputs", "motor_forces", "desired_attitude", "controller_states")


# --- RK4 is fourth order ----------------------------------------------------------------
@pytest.mark.parametrize("ctrl_cls", [ConstantInput, ConstantKernel])
def test_rk4_global_error_is_fourth_order(ctrl_cls):
    """Constant thrust plus three constant moments: gyroscopic coupling and the rotating
    thrust make every state nonlinear in t, so RK4's error is non-zero. Truth is an
    independent eq. 6 integrated by DOP853 at rtol 1e-13."""
    v = PRESETS["paper-physical"]
    u = np.array([1.2 * v.m * v.g, 0.02, 0.01, 0.005])
    T = 1.0
    truth = solve_ivp(lambda t, s: eq6_rhs(s, u, v), (0.0, T), np.zeros(12), method="DOP853",
                      rtol=1e-13, atol=1e-13).y[:, -1]
    assert np.all(np.abs(truth[[PHI, THETA, Z]]) > 0.1)  # the motion is far from trivial
    errs = []
    for dt in (0.02, 0.01, 0.005):
        r = fxtquad.simulate(make_scenario(duration=T, dt=dt, preset="paper-physical"), ctrl_cls(u))
        assert r.t[-1] == pytest.approx(T, abs=1e-12)
        errs.append(np.max(np.abs(r.states[-1] - truth)))
    errs = np.array(errs)
    assert errs[-1] > 1e-12  # error well above the reference solution's own error
    order = np.log2(errs[:-1] / errs[1:])
    assert np.all((order > 3.5) & (order < 4.5)), order
    assert errs[0] < 1e-6


# --- zero-order hold and the declared controller state -------------------------------------
def test_input_is_sampled_at_step_start_and_held():
    """u1 = m (g + c t_k) held over [t_k, t_k+1): z_k = c dt^3 (k-1) k (2k-1) / 12 exactly
    (a continuously applied c t would give c t^3 / 6 instead)."""
    v = PAPER
    c = 2.0
    dt = 0.1
    r = fxtquad.simulate(make_scenario(duration=2.0, dt=dt),
                         FunctionInput(lambda t, x: [v.m * (v.g + c * t), 0.0, 0.0, 0.0]))
    k = np.arange(len(r.t))
    np.testing.assert_allclose(r.states[:, DZ], c * dt**2 * k * (k - 1) / 2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.states[:, Z], c * dt**3 * (k - 1) * k * (2 * k - 1) / 12, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.inputs[:, 0], v.m * (v.g + c * r.t), rtol=1e-14)
    assert abs(r.states[-1, Z] - c * r.t[-1] ** 3 / 6) > 0.1  # genuinely distinguishable from no hold


def test_controller_state_advances_by_forward_euler():
    """xc_{k+1} = xc_k + dt dxc_k with dxc = [1, t]: xc = [k dt, dt^2 k (k-1) / 2]."""
    dt = 0.01
    v = PAPER
    ctrl = FunctionInput(lambda t, x: [v.m * v.g, 0, 0, 0], state_names=("a", "b"),
                         dfn=lambda t, xc: [1.0, t])
    r = fxtquad.simulate(make_scenario(duration=0.5, dt=dt), ctrl)
    k = np.arange(len(r.t))
    np.testing.assert_allclose(r.controller_states[:, 0], k * dt, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.controller_states[:, 1], dt**2 * k * (k - 1) / 2, rtol=1e-12, atol=1e-15)
    assert r.controller_state_names == ("a", "b")


def test_log_every_keeps_every_nth_step_and_the_last():
    u = [1.1 * PAPER.m * PAPER.g, 1e-4, -2e-4, 3e-4]
    full = fxtquad.simulate(make_scenario(duration=0.1, dt=0.01), ConstantKernel(u))
    thin = fxtquad.simulate(make_scenario(duration=0.1, dt=0.01, log_every=3), ConstantKernel(u))
    keep = [0, 3, 6, 9, 10]
    np.testing.assert_allclose(thin.t, np.array(keep) * 0.01, rtol=1e-15)
    for name in ARRAYS[1:]:
        assert np.array_equal(getattr(thin, name), getattr(full, name)[keep]), name


# --- compiled and pure-Python paths give the same numbers ----------------------------------
@pytest.fixture(scope="module")
def spiral5():
    return fxtquad.load_scenario("spiral").with_changes(scenario={"duration": 5.0})


def test_compiled_and_python_paths_agree(spiral5):
    a = fxtquad.simulate(spiral5, PID())
    b = fxtquad.simulate(spiral5, PID().python_twin())
    assert a.controller == "pid" and b.controller == "pid[python]"
    assert a.status is b.status is Status.COMPLETED
    assert len(a.t) == len(b.t) == 5001
    for name in ARRAYS:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name)
    # the comparison is not vacuous: the vehicle really flew
    assert np.ptp(a.states[:, 8]) > 1.0 and np.max(np.abs(a.inputs[:, 1])) > 0


def test_python_flag_forces_python_path(spiral5):
    sc = spiral5.with_changes(scenario={"duration": 1.0})
    a = fxtquad.simulate(sc, "pid")
    b = fxtquad.simulate(sc, "pid", python=True)
    for name in ARRAYS:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name)


# --- determinism ------------------------------------------------------------------------
@pytest.mark.parametrize("make", [PID, lambda: PID().python_twin()], ids=["compiled", "python"])
def test_same_inputs_give_bit_identical_outputs(spiral5, make):
    sc = spiral5.with_changes(scenario={"duration": 2.0})
    a = fxtquad.simulate(sc, make())
    b = fxtquad.simulate(sc, make())
    for name in ARRAYS:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.message == b.message
    assert json.dumps(a.metrics) == json.dumps(b.metrics)  # NaN-safe equality


# --- every run ends with a status -----------------------------------------------------------
def _time_in(message):
    m = re.search(r"t = ([0-9.eE+-]+) s", message)
    assert m, message
    return float(m.group(1))


def test_huge_moment_diverges_with_state_and_time():
    """dphi = alpha t exactly under a constant moment; it leaves the 1e5 rad/s box at a known step."""
    v = PAPER
    dt = 1e-3
    u2 = 1e8
    alpha = v.l * u2 / v.Jx
    r = fxtquad.simulate(make_scenario(duration=1.0, dt=dt), ConstantInput([0.0, u2, 0.0, 0.0]))
    k = math.floor(1e5 / (alpha * dt)) + 1
    assert r.status is Status.DIVERGED
    assert "dphi" in r.message and "out of bounds" in r.message
    assert _time_in(r.message) == pytest.approx(k * dt)
    assert r.fail_time == pytest.approx(k * dt)
    assert np.all(np.isfinite(r.states)) and r.t[-1] < r.fail_time
    assert isinstance(r.metrics, dict)


def test_tight_position_limit_ends_free_fall():
    """Free fall from z = 0 leaves |z| <= 1 m at t = sqrt(2/g), to the step."""
    dt = 1e-3
    sc = make_scenario(duration=2.0, dt=dt, limits={"position": 1.0})
    r = fxtquad.simulate(sc, ConstantKernel([0, 0, 0, 0]))
    assert r.status is Status.DIVERGED
    assert re.search(r": z went out of bounds", r.message), r.message
    assert r.fail_time == pytest.approx(math.ceil(math.sqrt(2 / PAPER.g) / dt) * dt)


def test_tight_angle_limit_in_a_scenario_file_ends_run(tmp_path):
    sc = fxtquad.load_scenario("step-x").with_changes(limits={"angle": 0.01})
    r = fxtquad.simulate(sc, "pid")
    assert r.status is Status.DIVERGED
    assert "theta went out of bounds" in r.message  # a step along x is flown by pitching
    assert 0 < r.fail_time < 1.0
    assert np.all(np.abs(r.states[:, THETA]) <= 0.01)


def test_overflowing_thrust_diverges_non_finite():
    r = fxtquad.simulate(make_scenario(duration=1.0, dt=1e-3), ConstantKernel([1e308, 0, 0, 0]))
    assert r.status is Status.DIVERGED
    assert "z went non-finite" in r.message and r.fail_time == pytest.approx(1e-3)


def test_controller_state_divergence_names_the_controller_state():
    ctrl = FunctionInput(lambda t, x: [PAPER.m * PAPER.g, 0, 0, 0], state_names=("acc",),
                         dfn=lambda t, xc: [1e15])
    r = fxtquad.simulate(make_scenario(duration=1.0, dt=1e-2), ctrl)
    assert r.status is Status.DIVERGED
    assert "controller.acc went out of bounds" in r.message
    assert r.fail_time == pytest.approx(0.01)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_control_is_a_status(bad):
    r = fxtquad.simulate(make_scenario(duration=1.0, dt=1e-2), ConstantInput([bad, 0, 0, 0]))
    assert r.status is Status.CONTROL_NON_FINITE
    assert r.fail_time == 0.0 and _time_in(r.message) == 0.0
    assert len(r.t) == 1


def test_non_finite_control_midway_keeps_the_flight_so_far():
    v = PAPER
    dt = 0.01

    def law(t, x):
        return [v.m * v.g, float("nan") if t >= 0.25 - 1e-12 else 1e-5, 0, 0]

    r = fxtquad.simulate(make_scenario(duration=1.0, dt=dt), FunctionInput(law))
    assert r.status is Status.CONTROL_NON_FINITE
    assert r.fail_time == pytest.approx(0.25) and _time_in(r.message) == pytest.approx(0.25)
    assert r.t[-1] == pytest.approx(0.25) and np.isnan(r.inputs[-1, 1])
    good = fxtquad.simulate(make_scenario(duration=0.25, dt=dt), ConstantInput([v.m * v.g, 1e-5, 0, 0]))
    np.testing.assert_array_equal(r.states, good.states)  # the rows before the failure are the real flight
    alpha = v.l * 1e-5 / v.Jx
    assert r.states[-1, DPHI] == pytest.approx(alpha * 0.25, rel=1e-12)


def test_pid_compiled_non_finite_model_is_a_status():
    """A compiled controller fed a NaN model parameter returns NaN: a status, not an exception."""
    bad_model = PAPER.model_construct(**{**PAPER.model_dump(), "m": float("nan")})
    r = fxtquad.simulate(make_scenario(duration=0.1, dt=0.01), "pid", model=bad_model)
    assert r.status is Status.CONTROL_NON_FINITE
