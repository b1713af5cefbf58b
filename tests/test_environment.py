"""Wind, gusts, drag and disturbances checked against their standards and closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import special

import fxtquad
from fxtquad.environment import turbulence as tb
from fxtquad.environment.wind import Disturbance, Wind, environment_block
from fxtquad.plant import PAPER, state_vector
from fxtquad.plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PLANT_INPUT_SIZE, plant_params, quadrotor_rhs
from fxtquad.scenario import load_scenario
from fxtquad.blocks import sample_block
from fxtquad.simulation.random import streams

# A short turbulence time scale so that 8 x 500 s hold thousands of correlation times:
# h at the standard's 10 ft floor and a 50 m/s transport speed (T_u = 0.46 s, T_w = 0.06 s).
H, V = tb.H_MIN, 50.0


def _series(kind, dt, seconds=500.0, seeds=8, intensity="moderate"):
    w = Wind(mean=[0.0, 0.0, 0.0], turbulence=kind, intensity=intensity, altitude=H, airspeed=V)
    n = int(round(seconds / dt))
    return [sample_block(environment_block(w, Disturbance(), dt, n, streams(s)), n, dt)[:, :3] for s in range(seeds)]


def test_mil_f_8785c_low_altitude_scales():
    # h = 100 ft: L_w = 100 ft, L_u = 100/(0.177 + 0.0823)^1.2 ft; sigma_w = 0.1 W20
    sc = tb.low_altitude_scales(100 * tb.FT, "moderate")
    base = 0.177 + 0.000823 * 100
    assert sc.length[2] == pytest.approx(100 * tb.FT, rel=1e-12)
    assert sc.length[0] == sc.length[1] == pytest.approx(100 / base ** 1.2 * tb.FT, rel=1e-12)
    assert sc.sigma[2] == pytest.approx(0.1 * 30 * tb.KT, rel=1e-12)  # 30 kt at 20 ft
    assert sc.sigma[0] == pytest.approx(sc.sigma[2] / base ** 0.4, rel=1e-12)
    light, severe = tb.low_altitude_scales(10.0, "light"), tb.low_altitude_scales(10.0, "severe")
    assert severe.sigma[2] == pytest.approx(3 * light.sigma[2])
    assert tb.low_altitude_scales(10.0, 0.7).sigma[2] == 0.7  # a number is sigma_w itself
    assert tb.low_altitude_scales(0.5, "light") == tb.low_altitude_scales(tb.H_MIN, "light")  # 10 ft floor
    with pytest.raises(ValueError):
        tb.low_altitude_scales(400.0, "light")


@pytest.mark.parametrize("dt", [1e-3, 1e-2])
def test_dryden_sigma_and_correlation_time_are_the_standards_for_any_dt(dt):
    sc = tb.low_altitude_scales(H, "moderate")
    runs = _series("dryden", dt)
    sigma = np.sqrt(np.mean([np.mean(r ** 2, axis=0) for r in runs], axis=0))
    np.testing.assert_allclose(sigma, sc.sigma, rtol=0.05)
    for ax, expected in ((0, math.exp(-1)), (1, 0.5 * math.exp(-1)), (2, 0.5 * math.exp(-1))):
        lag = int(round(sc.length[ax] / V / dt))
        rho = np.mean([np.mean(r[:-lag, ax] * r[lag:, ax]) / np.mean(r[:, ax] ** 2) for r in runs])
        # u: e^-1 at L/V (first order); v, w: R(L)/sigma^2 = e^-1 (1 - 1/2) (MIL-F-8785C Dryden)
        assert rho == pytest.approx(expected, rel=0.10), (ax, rho)


def test_von_karman_sigma_and_u_correlation():
    sc = tb.low_altitude_scales(H, "severe")
    runs = _series("von-karman", 1e-3, intensity="severe")
    sigma = np.sqrt(np.mean([np.mean(r ** 2, axis=0) for r in runs], axis=0))
    np.testing.assert_allclose(sigma, sc.sigma, rtol=0.05)
    # exact von Karman u correlation at separation L: 2^(2/3)/Gamma(1/3) z^(1/3) K_1/3(z), z = L / (1.339 L)
    z = 1 / 1.339
    exact = 2 ** (2 / 3) / special.gamma(1 / 3) * z ** (1 / 3) * special.kv(1 / 3, z)
    lag = int(round(sc.length[0] / V / 1e-3))
    rho = np.mean([np.mean(r[:-lag, 0] * r[lag:, 0]) / np.mean(r[:, 0] ** 2) for r in runs])
    assert rho == pytest.approx(exact, rel=0.10)


def test_turbulence_is_stationary_from_the_start():
    # the filter state starts from its stationary distribution: the first second is as rough as any
    runs = _series("dryden", 1e-2, seconds=2.0, seeds=400)
    first = np.sqrt(np.mean([r[0] ** 2 for r in runs], axis=0))
    np.testing.assert_allclose(first, tb.low_altitude_scales(H, "moderate").sigma, rtol=0.15)


def test_turbulence_axes_follow_the_mean_wind():
    ax = tb.turbulence_axes([0.0, 3.0, 0.0])
    np.testing.assert_allclose(ax[:, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(ax[:, 2], [0, 0, 1])
    np.testing.assert_allclose(np.cross(ax[:, 0], ax[:, 1]), ax[:, 2], atol=1e-15)
    np.testing.assert_allclose(tb.turbulence_axes([0.0, 0.0, 0.0])[:, 0], [1, 0, 0])


def test_gust_is_a_full_one_minus_cosine():
    w = Wind(mean=[1.0, 0.0, 0.0], gusts=[{"start": 1.0, "duration": 2.0, "amplitude": [3.0, 0.0, -1.0]}])
    dt = 1e-3
    out = sample_block(environment_block(w, Disturbance(), dt, 4000, streams(0)), 4000, dt)
    t = np.arange(4000) * dt
    shape = np.where((t >= 1.0) & (t <= 3.0), 0.5 * (1 - np.cos(2 * np.pi * (t - 1.0) / 2.0)), 0.0)
    np.testing.assert_allclose(out[:, 0], 1.0 + 3.0 * shape, atol=1e-12)
    np.testing.assert_allclose(out[:, 2], -1.0 * shape, atol=1e-12)
    assert out[2000, 0] == pytest.approx(4.0)  # peak at mid-gust


@pytest.mark.parametrize("spec, expected", [
    ({"kind": "constant", "value": [0.1, -0.2, 0.3]}, lambda t: np.tile([0.1, -0.2, 0.3], (len(t), 1))),
    ({"kind": "step", "start": 0.5, "value": [0.3, 0.0, 0.0]},
     lambda t: np.outer(t >= 0.5, [0.3, 0.0, 0.0])),
    ({"kind": "sine", "amplitude": [0.0, 0.0, 0.001], "frequency": 0.5, "phase": 0.3},
     lambda t: np.outer(np.sin(2 * np.pi * 0.5 * t + 0.3), [0.0, 0.0, 0.001])),
])
def test_deterministic_disturbances(spec, expected):
    dt = 1e-3
    t = np.arange(2000) * dt
    for which, cols in (("force", slice(3, 6)), ("torque", slice(6, 9))):
        out = sample_block(environment_block(Wind(), Disturbance(**{which: spec}), dt, 2000, streams(0)), 2000, dt)
        np.testing.assert_allclose(out[:, cols], expected(t), atol=1e-15)


def test_noise_disturbance_std_and_correlation_time():
    dt, tau, n = 1e-3, 0.05, 400_000
    d = Disturbance(force={"kind": "noise", "std": [0.2, 0.0, 0.05], "tau": tau})
    f = sample_block(environment_block(Wind(), d, dt, n, streams(3)), n, dt)[:, 3:6]
    np.testing.assert_allclose(f.std(axis=0), [0.2, 0.0, 0.05], rtol=0.05)
    lag = int(tau / dt)
    assert np.mean(f[:-lag, 0] * f[lag:, 0]) / np.mean(f[:, 0] ** 2) == pytest.approx(math.exp(-1), rel=0.1)


def _rhs(x, uin, drag=(0.0, 0.0, 0.0), vehicle=PAPER, env=True):
    dx = np.zeros(12)
    quadrotor_rhs(0.0, np.ascontiguousarray(x, float), np.ascontiguousarray(uin, float),
                  plant_params(vehicle, drag, env), dx)
    return dx


def test_drag_and_external_force_and_torque_in_the_plant():
    m = PAPER.m
    hover = np.zeros(PLANT_INPUT_SIZE)
    hover[0] = m * PAPER.g
    # level, moving at 4 m/s along x in still air: F = -cx |v| v
    x = state_vector([0, 0, 0], [4.0, 0, 0], [0, 0, 0], [0, 0, 0])
    dx = _rhs(x, hover, drag=(0.01, 0.02, 0.03))
    assert dx[DX] == pytest.approx(-0.01 * 16 / m, rel=1e-14) and abs(dx[DZ]) < 1e-15
    # at rest in a 5 m/s wind along y: the air moves past at -5 m/s relative, drag pushes +y
    uin = hover.copy()
    uin[4:7] = [0.0, 5.0, 0.0]
    dx = _rhs(state_vector([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), uin, drag=(0.01, 0.02, 0.03))
    assert dx[DY] == pytest.approx(0.02 * 25 / m, rel=1e-14)
    # yawed 90 deg: body x is world y, so the wind along world y meets the body-x coefficient
    dx = _rhs(state_vector([0, 0, 0], [0, 0, 0], [0, 0, math.pi / 2], [0, 0, 0]), uin, drag=(0.01, 0.02, 0.03))
    assert dx[DY] == pytest.approx(0.01 * 25 / m, rel=1e-12)
    # external force (world) and torque (body) add F/m and tau/J
    uin = hover.copy()
    uin[7:13] = [0.3, -0.1, 0.2, 1e-3, -2e-3, 3e-3]
    dx = _rhs(state_vector([0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]), uin)
    np.testing.assert_allclose([dx[DX], dx[DY], dx[DZ]], np.array([0.3, -0.1, 0.2]) / m, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose([dx[DPHI], dx[DTHETA], dx[DPSI]],
                               [1e-3 / PAPER.Jx, -2e-3 / PAPER.Jy, 3e-3 / PAPER.Jz], rtol=1e-14)


def test_environment_off_is_eq6_bit_for_bit():
    rng = np.random.default_rng(1)
    for _ in range(100):
        x = rng.normal(size=12)
        u = rng.normal(size=PLANT_INPUT_SIZE)
        u[4:] = 0.0
        a, b = _rhs(x, u, env=False), _rhs(x, u[:4], env=False)
        assert np.array_equal(a, b)


def test_terminal_velocity_under_a_constant_push():
    # a 0.3 N push along x against drag 0.01 N/(m/s)^2 ends at v = sqrt(0.3/0.01) m/s
    sc = load_scenario("hover").with_changes(
        scenario={"duration": 60.0}, aero={"drag": [0.01, 0.01, 0.01]},
        disturbance={"force": {"kind": "constant", "value": [0.3, 0.0, 0.0]}})
    from fxtquad.control import PythonController

    class Thrust(PythonController):
        name = "hover-thrust"

        def law(self, t, x, xc, r, vehicle):
            return np.array([vehicle.m * vehicle.g, 0, 0, 0]), np.zeros(0)

    r = fxtquad.simulate(sc.with_changes(scenario={"duration": 20.0}), Thrust())
    assert r.column("dx")[-1] == pytest.approx(math.sqrt(0.3 / 0.01), rel=1e-3)
    np.testing.assert_allclose(r.column("fd_x"), 0.3)


def test_the_block_draws_noise_for_every_step_it_is_evaluated_at():
    """The engine evaluates the environment at steps 0..n (the last one too): the Python twin, which
    checks its indices, flies a flight with turbulence and a noise force, and equals the compiled one."""
    from fxtquad import simulate
    from fxtquad.scenario import load_scenario

    sc = load_scenario("windy-spiral").with_changes(
        scenario={"duration": 0.2}, disturbance={"force": {"kind": "noise", "std": [0.1, 0.1, 0.1], "tau": 0.05}})
    py = simulate(sc, "pid", python=True)
    comp = simulate(sc, "pid")
    assert py.status.value == comp.status.value == "completed"
    np.testing.assert_allclose(py.states, comp.states, rtol=1e-12, atol=1e-12)
    for name in ("wind_x", "wind_y", "wind_z", "fd_x", "fd_y", "fd_z"):
        np.testing.assert_allclose(py.signals[name], comp.signals[name], rtol=1e-12, atol=1e-12)
