"""fxt-ibs / fxt-bs: the law's pieces against closed forms, and the issue's targets."""

from __future__ import annotations

import math

import numpy as np
import pytest

import fxtquad
from fxtquad.control.fxt import FxtBS, FxtGains, FxtIBS, fxt_channel, fxt_phi, lemma1_tmax, settling_bound
from fxtquad.metrics import settling_time, tracking_errors


@pytest.mark.parametrize("z", [-3.0, -0.2, -1e-3, 0.0, 1e-12, 0.05, 0.7, 40.0])
def test_phi_derivatives_match_finite_differences(z):
    k1, k2, eps = 1.3, 0.4, 0.05
    f, df, ddf = fxt_phi(z, k1, k2, eps)
    h = 1e-6 * max(1.0, abs(z))
    fp, dfp, _ = fxt_phi(z + h, k1, k2, eps)
    fm, dfm, _ = fxt_phi(z - h, k1, k2, eps)
    assert df == pytest.approx((fp - fm) / (2 * h), rel=1e-6, abs=1e-6)
    assert ddf == pytest.approx((dfp - dfm) / (2 * h), rel=1e-5, abs=1e-5)


def test_phi_is_the_fixed_time_power_away_from_zero_and_finite_at_zero():
    k1, k2, eps = 2.0, 0.5, 1e-4
    z = 3.0
    f, _, _ = fxt_phi(z, k1, k2, eps)
    assert f == pytest.approx(k1 * z ** 0.5 + k2 * z ** 1.5, rel=1e-7)
    f0, df0, ddf0 = fxt_phi(0.0, k1, k2, eps)
    assert f0 == 0.0 and math.isfinite(df0) and ddf0 == 0.0
    assert df0 == pytest.approx(k1 / math.sqrt(eps) + k2 * math.sqrt(eps))


def test_lemma1_bound_is_eq3():
    # V' <= -s V^(3/4) - d V^(5/4): eq. 3 with v3 = 4 gives pi*4/(2 sqrt(s d))
    k1, k2, n = 2.0, 0.3, 3
    s = 2 ** 0.5 * k1
    d = n ** -0.25 * 2 ** 1.25 * k2
    assert lemma1_tmax(k1, k2, n) == pytest.approx(math.pi * 4 / (2 * math.sqrt(s * d)))


def _chain_run(integral, e0, v0, t_end=20.0, dt=1e-4):
    """A pure double integrator y'' = v under one chain, Euler-integrated finely."""
    gn = FxtGains()
    y, yd, xi = -e0, -v0, 0.0  # reference is zero, so e = -y
    vs = []
    for _ in range(int(t_end / dt)):
        e, de = -y, -yd
        v, dxi = fxt_channel(e, de, 0.0, xi, gn.k1_xy, gn.k2_xy, gn.ki1_xy, gn.ki2_xy, gn.eps_pos, integral,
                             gn.band_pos, gn.cross_pos)
        vs.append((e, de, xi))
        y, yd, xi = y + dt * yd, yd + dt * v, xi + dt * dxi
    return np.array(vs)


@pytest.mark.parametrize("integral", [False, True])
def test_chain_lyapunov_function_never_increases(integral):
    """V = (z0^2 + z1^2 + lambda z2^2)/2 decreases along a double-integrator flight."""
    gn = FxtGains()
    traj = _chain_run(integral, e0=0.3, v0=0.0, t_end=8.0, dt=2e-4)
    lam = 1.0 / gn.cross_pos
    V = []
    for e, de, xi in traj:
        if integral:
            p0, dp0, _ = fxt_phi(xi, gn.ki1_xy, gn.ki2_xy, gn.eps_pos)
            z0, z1 = xi, e + p0
            extra = dp0 * e + xi
        else:
            z0, z1, extra = 0.0, e, 0.0
        p1, _, _ = fxt_phi(z1, gn.k1_xy, gn.k2_xy, gn.eps_pos)
        z2 = de + extra + p1
        V.append(0.5 * (z0 * z0 + z1 * z1 + lam * z2 * z2))
    V = np.array(V)
    assert np.all(np.diff(V) <= 1e-9 * V[0])
    assert V[-1] < 1e-6 * V[0]


def test_integral_action_rejects_a_constant_disturbance():
    """A constant acceleration disturbance leaves a steady error for fxt-bs and none for fxt-ibs."""
    gn = FxtGains()
    out = {}
    for integral in (False, True):
        y = yd = xi = 0.0
        dt = 1e-3
        for _ in range(int(40 / dt)):
            v, dxi = fxt_channel(-y, -yd, 0.0, xi, gn.k1_xy, gn.k2_xy, gn.ki1_xy, gn.ki2_xy, gn.eps_pos,
                                 integral, gn.band_pos, gn.cross_pos)
            y, yd, xi = y + dt * yd, yd + dt * (v + 0.5), xi + dt * dxi
        out[integral] = abs(y)
    assert out[False] > 1e-3
    assert out[True] < 1e-6


@pytest.fixture(scope="module")
def spiral_runs():
    return {c.name: fxtquad.simulate("spiral", c) for c in (FxtIBS(), FxtBS())}


def test_fxt_ibs_meets_the_spiral_targets(spiral_runs):
    m = spiral_runs["fxt-ibs"].metrics
    assert spiral_runs["fxt-ibs"].status.value == "completed"
    assert m["x_rms"] <= 0.032 and m["y_rms"] <= 0.035 and m["z_rms"] <= 0.002 and m["yaw_rms"] <= 1e-3
    assert m["max_commanded_tilt_after"] < math.radians(5.0)
    hover = fxtquad.plant.PAPER.hover_force
    assert m["motor_force_min_after"] >= 0.0 and m["motor_force_max_after"] <= 2 * hover
    assert m["infeasible_share_after"] == 0.0


def test_fxt_bs_completes_the_spiral_without_integral_states(spiral_runs):
    r = spiral_runs["fxt-bs"]
    assert r.status.value == "completed"
    assert r.controller_states.shape[1] == 4  # the command filter only
    assert r.metrics["x_rms"] < 0.05


@pytest.mark.parametrize("e0,direction", [(0.1, (1, 0, 0)), (10.0, (0, 1, 0)), (100.0, (1, 0, 0)),
                                          (100.0, (0, 0, 1)), (100.0, (0, 0, -1))])
def test_fixed_time_settling_stays_under_t_max(e0, direction):
    ctrl = FxtIBS()
    t_max = settling_bound(ctrl.gains)["position"]
    sc = fxtquad.load_scenario("hover").with_changes(
        scenario={"duration": 20.0}, output={"log_every": 10},
        initial={"position": [float(-e0 * d) for d in direction]})
    r = fxtquad.simulate(sc, ctrl)
    assert r.status.value == "completed"
    ts = settling_time(r.t, tracking_errors(r)[:, :3], 0.05)
    assert ts < min(t_max, 20.0)
