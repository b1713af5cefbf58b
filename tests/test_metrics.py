"""Metrics on hand-made signals whose statistics are known in closed form."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import fxtquad
from fxtquad.metrics import (commanded_tilt, compute_metrics, control_effort, error_stats, infeasible_share,
                             settling_time, tilt, tracking_errors)
from fxtquad.metrics.core import tilt_angle
from fxtquad.plant import PAPER, get_vehicle
from fxtquad.simulation import SimulationResult, Status

from conftest import PHI, PSI, THETA, X, Y, Z


def fake_result(t, states=None, refs=None, inputs=None, forces=None, att=None, vehicle=PAPER):
    """A real SimulationResult around hand-made arrays (zeros unless given)."""
    n = len(t)
    return SimulationResult(
        t=np.asarray(t, float),
        states=np.zeros((n, 12)) if states is None else states,
        references=np.zeros((n, 18)) if refs is None else refs,
        inputs=np.zeros((n, 4)) if inputs is None else inputs,
        motor_forces=np.zeros((n, 4)) if forces is None else forces,
        desired_attitude=np.zeros((n, 2)) if att is None else att,
        controller_states=np.zeros((n, 0)), status=Status.COMPLETED, message="", dt=float(t[1] - t[0]),
        controller="fake", scenario=None, vehicle=vehicle)


# --- error statistics ---------------------------------------------------------------
def test_sine_error_statistics():
    """e = A sin(2 pi t / P) over 5 whole periods, sampled uniformly on [0, 5P) with the
    peaks on the grid: RMS = A/sqrt2 (exact for uniform samples of whole periods),
    MAE = 2A/pi (to O(1/N^2)), max = A."""
    A, P = 0.7, 2.0
    n = 40000
    t = np.arange(n) * (5 * P / n)
    refs = np.zeros((n, 18))
    refs[:, 1] = A * np.sin(2 * np.pi * t / P)  # y reference; the vehicle sits at 0
    m = compute_metrics(fake_result(t, refs=refs))
    assert m["y_rms"] == pytest.approx(A / math.sqrt(2), rel=1e-12)
    assert m["y_mae"] == pytest.approx(2 * A / math.pi, rel=1e-6)
    assert m["y_max"] == pytest.approx(A, rel=1e-12)
    for ax in ("x", "z", "yaw"):
        assert m[f"{ax}_rms"] == m[f"{ax}_mae"] == m[f"{ax}_max"] == 0.0


def test_error_sign_is_reference_minus_actual():
    t = np.linspace(0, 1, 11)
    states = np.zeros((11, 12))
    states[:, X], states[:, Y], states[:, Z] = 1.0, 2.0, 3.0
    refs = np.zeros((11, 18))
    refs[:, 0] = 4.0
    e = tracking_errors(fake_result(t, states=states, refs=refs))
    np.testing.assert_array_equal(e[0], [3.0, -2.0, -3.0, 0.0])


def test_yaw_error_is_wrapped():
    t = np.linspace(0, 1, 5)
    states = np.zeros((5, 12))
    refs = np.zeros((5, 18))
    refs[:, 15] = math.pi - 0.1
    states[:, PSI] = -math.pi + 0.1  # 0.2 rad apart across the cut, not 2 pi - 0.2
    m = compute_metrics(fake_result(t, states=states, refs=refs))
    e = tracking_errors(fake_result(t, states=states, refs=refs))
    np.testing.assert_allclose(e[:, 3], -0.2, atol=1e-12)
    assert m["yaw_max"] == pytest.approx(0.2, abs=1e-12)
    # a whole turn of yaw is no error at all
    states[:, PSI] = refs[:, 15] + 2 * math.pi
    assert compute_metrics(fake_result(t, states=states, refs=refs))["yaw_max"] < 1e-12


def test_after_statistics_exclude_the_transient():
    t = np.linspace(0, 20, 2001)
    refs = np.zeros((len(t), 18))
    refs[:, 0] = np.where(t < 10.0, 5.0, 0.25)
    m = compute_metrics(fake_result(t, refs=refs), transient=10.0)
    assert m["x_max"] == 5.0
    assert m["x_max_after"] == m["x_mae_after"] == m["x_rms_after"] == 0.25
    m2 = compute_metrics(fake_result(t, refs=refs), transient=30.0)
    assert math.isnan(m2["x_rms_after"])  # empty window: NaN, not an exception
    assert m["duration"] == 20.0 and m["transient"] == 10.0


def test_error_stats_of_known_vector():
    s = error_stats(np.array([3.0, -4.0]))
    assert s == {"rms": pytest.approx(math.sqrt(12.5)), "mae": 3.5, "max": 4.0}
    assert all(math.isnan(v) for v in error_stats(np.array([])).values())


# --- settling time ---------------------------------------------------------------------
def test_settling_time_of_exponential_decay():
    """|e| = e0 exp(-t/tau) enters |e| <= tol at tau ln(e0/tol); on a grid, at the first sample after."""
    tau, e0, tol, dt = 0.5, 1.0, 0.02, 1e-3
    t = np.arange(0, 10 + dt / 2, dt)
    e = e0 * np.exp(-t / tau)
    ts = settling_time(t, e, tol)
    exact = tau * math.log(e0 / tol)
    assert exact <= ts < exact + dt + 1e-12
    # through compute_metrics: a step along x decaying toward the reference
    refs = np.zeros((len(t), 18))
    refs[:, 0] = 1.0
    states = np.zeros((len(t), 12))
    states[:, X] = 1.0 - e
    m = compute_metrics(fake_result(t, states=states, refs=refs), tol=tol)
    assert m["settling_time_x"] == ts
    assert m["settling_time_position"] == ts
    assert m["settling_time_y"] == 0.0  # never left the band


def test_settling_time_uses_the_last_exit_and_the_norm():
    t = np.arange(10.0)
    e = np.array([1, 0, 0, 1, 0, 0, 0, 0, 0, 0.0])  # leaves the band again at t = 3
    assert settling_time(t, e, 0.5) == 4.0
    assert settling_time(t, e * 0.1, 0.5) == 0.0
    assert settling_time(t, np.r_[e[:-1], 1.0], 0.5) == math.inf  # ends outside
    # (N, 3): Euclidean norm, each axis inside 0.5 but together outside
    e3 = np.zeros((10, 3))
    e3[:6] = 0.4
    assert settling_time(t, e3, 0.5) == 6.0


# --- attitude ----------------------------------------------------------------------------
@pytest.mark.parametrize("phi, theta, want", [(0.3, 0.0, 0.3), (0.0, -0.4, 0.4),
                                              (math.pi / 4, math.pi / 4, math.pi / 3)])
def test_tilt_closed_form(phi, theta, want):
    t = np.linspace(0, 1, 4)
    states = np.zeros((4, 12))
    states[:, PHI], states[:, THETA] = phi, theta
    states[:, PSI] = 1.0  # yaw does not tilt the thrust axis
    att = np.tile([phi, theta], (4, 1))
    res = fake_result(t, states=states, att=att)
    np.testing.assert_allclose(tilt(res), want, rtol=1e-12)
    np.testing.assert_allclose(commanded_tilt(res), want, rtol=1e-12)
    assert compute_metrics(res)["max_tilt"] == pytest.approx(want, rel=1e-12)


def test_tilt_is_the_c_librarys_cos_and_acos_on_every_machine():
    # numpy's cos/arccos are dispatched by CPU (AVX-512 SIMD code on some machines) and may differ
    # from libm's in the last bit; the metric takes libm's, as the compiled loop does
    rng = np.random.default_rng(3)
    a = np.concatenate([rng.uniform(-4, 4, 2000), [0.0, -0.0, math.pi, 1e300, math.inf, math.nan]])
    b = np.concatenate([rng.uniform(-4, 4, 2000), [math.pi, 0.0, math.pi, 0.5, 0.0, 0.0]])
    got = tilt_angle(a, b)
    want = [math.acos(min(max(math.cos(x) * math.cos(y), -1.0), 1.0)) if math.isfinite(x) else math.nan
            for x, y in zip(a, b)]
    np.testing.assert_array_equal(got, want)
    # a strided column, as tilt() passes it
    states = np.zeros((5, 12))
    states[:, PHI], states[:, THETA] = a[:5], b[:5]
    res = fake_result(np.linspace(0, 1, 5), states=states)
    np.testing.assert_array_equal(tilt(res), want[:5])
    with pytest.raises(ValueError, match="differ in shape"):
        tilt_angle(a[:3], b[:4])


# --- motor forces ------------------------------------------------------------------------
def test_infeasible_share_counts_rows():
    fmax = 1.0
    f = np.full((10, 4), 0.5)
    f[1, 2] = -1e-9        # below zero
    f[4, 0] = 1.0 + 1e-9   # above the limit
    f[7, :] = [-1, 2, 0.5, 0.5]  # both in one row: still one row
    f[8, :] = [0.0, 1.0, 0.0, 1.0]  # on the limits: feasible
    assert infeasible_share(f, fmax) == pytest.approx(0.3, abs=1e-15)
    assert infeasible_share(np.full((3, 4), 0.5), fmax) == 0.0


def test_infeasible_share_counts_non_finite_forces():
    """A NaN motor force (the last row of a control-non-finite run) is not a feasible force."""
    f = np.full((4, 4), 0.5)
    f[3, 1] = np.nan
    assert infeasible_share(f, 1.0) == pytest.approx(0.25)


def test_force_metrics_use_the_vehicle_limit():
    v = get_vehicle("paper", motor_force_max=2.0)
    t = np.linspace(0, 20, 201)
    f = np.full((201, 4), 1.0)
    f[t < 10, 3] = 2.5  # infeasible only during the transient
    m = compute_metrics(fake_result(t, forces=f, vehicle=v), transient=10.0)
    assert m["motor_force_limit"] == 2.0
    assert m["infeasible_share"] == pytest.approx(100 / 201)
    assert m["infeasible_share_after"] == 0.0
    assert m["motor_force_max"] == 2.5 and m["motor_force_max_after"] == 1.0
    assert m["motor_force_min"] == 1.0
    # default limit: twice the hover force
    assert compute_metrics(fake_result(t, forces=f))["motor_force_limit"] == pytest.approx(PAPER.m * PAPER.g / 2)


def test_control_effort_and_input_rms():
    t = np.linspace(0, 4, 41)
    f = np.tile([1.0, 2.0, 3.0, 4.0], (41, 1))
    inputs = np.zeros((41, 4))
    inputs[:, 0] = 3.0
    inputs[:, 1] = np.where(np.arange(41) % 2 == 0, 1.0, -1.0)
    res = fake_result(t, forces=f, inputs=inputs)
    assert control_effort(res) == pytest.approx((1 + 4 + 9 + 16) * 4.0, rel=1e-12)
    m = compute_metrics(res)
    assert m["u1_rms"] == pytest.approx(3.0) and m["u2_rms"] == pytest.approx(1.0) and m["u3_rms"] == 0.0
    assert m["thrust_min"] == m["thrust_max"] == 3.0


# --- on a real run ---------------------------------------------------------------------------
def test_metrics_of_real_run_are_json_and_consistent(tmp_path):
    sc = fxtquad.load_scenario("step-x").with_changes(scenario={"duration": 3.0})
    r = fxtquad.simulate(sc, "pid")
    m = r.metrics
    e = tracking_errors(r)
    assert m["x_max"] == pytest.approx(1.0)  # the step starts 1 m away
    assert m["x_rms"] == pytest.approx(float(np.sqrt(np.mean(e[:, 0] ** 2))))
    assert m["max_tilt"] == pytest.approx(float(np.max(tilt(r))))
    json.loads(json.dumps(m))
