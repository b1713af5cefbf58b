"""Plant: Table 1, eq. 5 mixer, eq. 6 dynamics against closed forms and an independent eq. 6."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import fxtquad
from fxtquad.errors import InputError
from fxtquad.plant import PAPER, PRESETS, get_vehicle, mixer, motor_forces_of, quadrotor_rhs, state_vector
from fxtquad.plant.quadrotor import STATE_NAMES

from conftest import (DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z, ConstantInput,
                      ConstantKernel, eq6_rhs, make_scenario)


def rhs(s, u, vehicle):
    out = np.zeros(12)
    quadrotor_rhs(0.0, np.ascontiguousarray(s, float), np.ascontiguousarray(u, float), vehicle.pack(), out)
    return out


# --- Table 1 ------------------------------------------------------------------------
def test_paper_preset_is_table_1():
    assert (PAPER.m, PAPER.Jx, PAPER.Jy, PAPER.Jz, PAPER.l) == (0.265, 0.0104, 0.0104, 0.0208, 0.0103)
    assert PAPER.g == 9.81
    assert PRESETS["paper"].moment_model == "paper-eq6"
    assert PRESETS["paper"].moment_gain == PAPER.l
    phys = PRESETS["paper-physical"]
    assert phys.moment_model == "physical" and phys.moment_gain == 1.0
    assert (phys.m, phys.Jx, phys.Jy, phys.Jz, phys.l) == (PAPER.m, PAPER.Jx, PAPER.Jy, PAPER.Jz, PAPER.l)
    assert PAPER.hover_force == pytest.approx(0.265 * 9.81 / 4, rel=1e-15)
    assert PAPER.force_limit == pytest.approx(0.265 * 9.81 / 2, rel=1e-15)
    assert get_vehicle("paper", motor_force_max=3.0).force_limit == 3.0


@pytest.mark.parametrize("over, field", [({"m": -1.0}, "vehicle.m"), ({"Jx": float("nan")}, "vehicle.Jx"),
                                         ({"l": 0.0}, "vehicle.l"), ({"g": float("inf")}, "vehicle.g"),
                                         ({"mass": 1.0}, "vehicle.mass"),
                                         ({"moment_model": "x"}, "vehicle.moment_model")])
def test_invalid_vehicle_override_names_field(over, field):
    with pytest.raises(InputError) as info:
        get_vehicle("paper", **over)
    msg = str(info.value)
    assert msg.startswith(field + ":") and "\n" not in msg


def test_unknown_preset():
    with pytest.raises(InputError, match=r"^vehicle\.preset: unknown preset 'nope'"):
        get_vehicle("nope")


# --- eq. 6 right-hand side ----------------------------------------------------------
angles = st.floats(-3.0, 3.0)
rates = st.floats(-20.0, 20.0)


@settings(max_examples=200, deadline=None)
@given(att=st.tuples(angles, angles, angles), w=st.tuples(rates, rates, rates),
       u=st.tuples(st.floats(0, 10), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
       preset=st.sampled_from(sorted(PRESETS)))
def test_rhs_matches_independent_eq6(att, w, u, preset):
    v = PRESETS[preset]
    s = state_vector([1.0, -2.0, 3.0], [0.5, -0.25, 0.125], att, w)
    got = rhs(s, u, v)
    want = eq6_rhs(s, np.array(u), v)
    np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-12)


def test_state_vector_layout_is_eq7():
    s = state_vector([1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12])
    assert STATE_NAMES == ("phi", "dphi", "theta", "dtheta", "psi", "dpsi", "z", "dz", "x", "dx", "y", "dy")
    expect = {"x": 1, "y": 2, "z": 3, "dx": 4, "dy": 5, "dz": 6, "phi": 7, "theta": 8, "psi": 9,
              "dphi": 10, "dtheta": 11, "dpsi": 12}
    assert [s[i] for i in range(12)] == [expect[n] for n in STATE_NAMES]


def test_y_equation_sign_corrected():
    """Erratum E1: positive roll at psi = 0 accelerates toward -y (printed eq. 6 says +y)."""
    v = PAPER
    hover = [v.m * v.g, 0, 0, 0]
    phi = 0.1
    d = rhs(state_vector([0, 0, 0], [0, 0, 0], [phi, 0, 0], [0, 0, 0]), hover, v)
    assert d[DY] == pytest.approx(-math.sin(phi) * v.g, rel=1e-14)
    assert d[DX] == pytest.approx(0.0, abs=1e-15)
    # psi = pi/2: positive pitch accelerates toward +y, positive roll toward +x
    th = 0.1
    d = rhs(state_vector([0, 0, 0], [0, 0, 0], [0, th, math.pi / 2], [0, 0, 0]), hover, v)
    assert d[DY] == pytest.approx(math.sin(th) * v.g, rel=1e-14)
    assert d[DX] == pytest.approx(0.0, abs=1e-15)
    d = rhs(state_vector([0, 0, 0], [0, 0, 0], [phi, 0, math.pi / 2], [0, 0, 0]), hover, v)
    assert d[DX] == pytest.approx(math.sin(phi) * v.g, rel=1e-14)
    assert abs(d[DY]) < 1e-15


def test_y_sign_through_engine():
    """A vehicle held at positive roll, thrust set to keep z still, drifts to -y as 0.5 a_y t^2."""
    v = PAPER
    phi = 0.05
    u1 = v.m * v.g / math.cos(phi)  # keeps z still: cos(phi) u1 / m = g
    sc = make_scenario(duration=1.0, dt=0.01, initial={"attitude": [phi, 0.0, 0.0]})
    r = fxtquad.simulate(sc, ConstantInput([u1, 0, 0, 0]))
    assert r.status is fxtquad.Status.COMPLETED
    t = r.t
    ay = -math.sin(phi) * u1 / v.m  # attitude is constant (no moment, no rates)
    np.testing.assert_allclose(r.states[:, Y], 0.5 * ay * t**2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.states[:, Z], 0.0, atol=1e-12)
    np.testing.assert_allclose(r.states[:, X], 0.0, atol=1e-15)
    assert r.states[-1, Y] < -0.2


# --- closed-form motions through the engine ----------------------------------------
@pytest.mark.parametrize("ctrl_cls", [ConstantInput, ConstantKernel])
def test_hover_equilibrium_stays_put(ctrl_cls):
    v = PAPER
    p0 = [1.0, -2.0, 3.0]
    sc = make_scenario(duration=10.0, dt=1e-3, initial={"position": p0, "attitude": [0.0, 0.0, 0.3]})
    r = fxtquad.simulate(sc, ctrl_cls([v.m * v.g, 0.0, 0.0, 0.0]))
    assert r.status is fxtquad.Status.COMPLETED and r.t[-1] == pytest.approx(10.0)
    expect = state_vector(p0, [0, 0, 0], [0, 0, 0.3], [0, 0, 0])
    assert np.max(np.abs(r.states - expect)) < 1e-9
    np.testing.assert_allclose(r.motor_forces, v.m * v.g / 4, rtol=1e-14)


@pytest.mark.parametrize("ctrl_cls", [ConstantInput, ConstantKernel])
def test_free_fall(ctrl_cls):
    g = PAPER.g
    z0 = 5.0
    sc = make_scenario(duration=2.0, dt=1e-2, initial={"position": [0.7, -0.4, z0], "velocity": [0.0, 0.0, 0.0]})
    r = fxtquad.simulate(sc, ctrl_cls([0.0, 0.0, 0.0, 0.0]))
    t = r.t
    np.testing.assert_allclose(r.states[:, Z], z0 - 0.5 * g * t**2, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(r.states[:, DZ], -g * t, rtol=1e-12, atol=1e-12)
    assert np.all(r.states[:, X] == 0.7) and np.all(r.states[:, Y] == -0.4)
    assert np.all(r.states[:, [PHI, THETA, PSI, DPHI, DTHETA, DPSI, DX, DY]] == 0.0)


def test_free_fall_with_initial_velocity_is_a_parabola():
    g = PAPER.g
    v0 = np.array([1.0, -2.0, 3.0])
    sc = make_scenario(duration=1.0, dt=0.05, initial={"position": [0.0, 0.0, 0.0], "velocity": list(v0)})
    r = fxtquad.simulate(sc, ConstantKernel([0, 0, 0, 0]))
    t = r.t
    np.testing.assert_allclose(r.states[:, X], v0[0] * t, atol=1e-12)
    np.testing.assert_allclose(r.states[:, Y], v0[1] * t, atol=1e-12)
    np.testing.assert_allclose(r.states[:, Z], v0[2] * t - 0.5 * g * t**2, atol=1e-12)


@pytest.mark.parametrize("preset, gain", [("paper", PAPER.l), ("paper-physical", 1.0)])
@pytest.mark.parametrize("axis, state, ustate, inertia", [
    (1, PHI, DPHI, "Jx"), (2, THETA, DTHETA, "Jy"), (3, PSI, DPSI, "Jz")])
def test_constant_moment_gives_quadratic_angle(preset, gain, axis, state, ustate, inertia):
    """phi(t) = 0.5 (k u2 / Jx) t^2 with k = l (paper-eq6, erratum E3 as printed) or k = 1."""
    v = PRESETS[preset]
    u = np.zeros(4)
    u[axis] = 1e-4
    sc = make_scenario(duration=1.0, dt=0.01, preset=preset)
    r = fxtquad.simulate(sc, ConstantInput(u))
    alpha = gain * u[axis] / getattr(v, inertia)
    t = r.t
    np.testing.assert_allclose(r.states[:, state], 0.5 * alpha * t**2, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(r.states[:, ustate], alpha * t, rtol=1e-12, atol=1e-15)
    others = [i for i in (PHI, THETA, PSI, DPHI, DTHETA, DPSI) if i not in (state, ustate)]
    assert np.all(r.states[:, others] == 0.0)


def test_moment_models_differ_by_l():
    """The two presets fly the same u2 with angular accelerations in the ratio l : 1."""
    out = {}
    for preset in ("paper", "paper-physical"):
        r = fxtquad.simulate(make_scenario(duration=0.5, dt=0.01, preset=preset), ConstantKernel([0, 1e-4, 0, 0]))
        out[preset] = r.states[-1, PHI]
    assert out["paper"] / out["paper-physical"] == pytest.approx(PAPER.l, rel=1e-12)


# --- eq. 5 mixer -----------------------------------------------------------------------
def test_mixer_matches_eq5_by_hand():
    u = mixer([1.0, 2.0, 3.0, 4.0], 0.5)
    # u1 = sum, u2 = (F4 - F2) l, u3 = (F3 - F1) l, u4 = (F4 + F2 - F1 - F3) l
    np.testing.assert_allclose(u, [10.0, 1.0, 1.0, 1.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(motor_forces_of([10.0, 1.0, 1.0, 1.0], 0.5), [1.0, 2.0, 3.0, 4.0], atol=1e-15)


forces = st.floats(-50.0, 50.0, allow_nan=False)
arms = st.floats(1e-3, 2.0)


@settings(max_examples=300, deadline=None)
@given(f=st.tuples(forces, forces, forces, forces), l=arms)
def test_mixer_round_trip_forces(f, l):
    back = motor_forces_of(mixer(f, l), l)
    np.testing.assert_allclose(back, f, rtol=1e-12, atol=1e-11)


@settings(max_examples=300, deadline=None)
@given(u=st.tuples(st.floats(0, 100), st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)), l=arms)
def test_mixer_round_trip_inputs(u, l):
    again = mixer(motor_forces_of(u, l), l)
    np.testing.assert_allclose(again, u, rtol=1e-12, atol=1e-11)


def test_engine_logs_eq5_motor_forces():
    u = np.array([3.0, 0.002, -0.001, 0.0005])
    r = fxtquad.simulate(make_scenario(duration=0.05, dt=0.01), ConstantKernel(u))
    np.testing.assert_allclose(r.motor_forces, np.tile(motor_forces_of(u, PAPER.l), (len(r.t), 1)), rtol=1e-14)
    np.testing.assert_allclose(mixer(r.motor_forces[0], PAPER.l), u, rtol=1e-12)
