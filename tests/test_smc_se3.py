"""Sliding-mode and SE(3) geometric controllers: their laws against closed forms.

Truth used here: the independent eq. 6 (``conftest.eq6_rhs``), SciPy's rotations,
finite differences of the desired rotation, and the sliding-mode law written out
again in NumPy.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import fxtquad
from fxtquad.control import PID
from fxtquad.control.se3 import SE3, SE3Gains, attitude_error, desired_attitude, zyx_angles, zyx_matrix
from fxtquad.control.smc import SMC, SMCGains, sat, smc_accel
from fxtquad.plant import PAPER, PRESETS
from fxtquad.reference import spiral

from conftest import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z, eq6_rhs, make_scenario

G = PAPER.g
M = PAPER.m


def mat(t9):
    return np.array(t9, dtype=float).reshape(3, 3)


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def vee(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def on_state(phi=0.0, theta=0.0, psi=0.0, rates=(0.0, 0.0, 0.0), pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0)):
    x = np.zeros(12)
    x[PHI], x[THETA], x[PSI] = phi, theta, psi
    x[DPHI], x[DTHETA], x[DPSI] = rates
    x[X], x[Y], x[Z] = pos
    x[DX], x[DY], x[DZ] = vel
    return x


# --- SE(3): geometry ----------------------------------------------------------------
ANGLES = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.0), (-1.2, 0.9, -2.5), (1.5, -1.5, 3.1), (0.01, 1.2, -0.4)]


@pytest.mark.parametrize("phi, theta, psi", ANGLES)
def test_rotation_is_zyx_and_thrust_axis_is_eq6(phi, theta, psi):
    R = mat(zyx_matrix(phi, theta, psi))
    ref = Rotation.from_euler("ZYX", [psi, theta, phi]).as_matrix()  # Rz(psi) Ry(theta) Rx(phi)
    np.testing.assert_allclose(R, ref, atol=1e-15)
    # eq. 6: with u1 = m the translational accelerations (plus gravity) are R e3
    xdot = eq6_rhs(on_state(phi, theta, psi), np.array([M, 0.0, 0.0, 0.0]), PAPER)
    np.testing.assert_allclose(R[:, 2], [xdot[DX], xdot[DY], xdot[DZ] + G], atol=1e-15)
    np.testing.assert_allclose(zyx_angles(zyx_matrix(phi, theta, psi)), (phi, theta, psi), atol=1e-12)


def test_attitude_error_is_zero_on_target_and_sine_of_angle_otherwise():
    Rd = zyx_matrix(0.3, -0.2, 1.0)
    eR, E = attitude_error(Rd, Rd)
    assert eR == (0.0, 0.0, 0.0) or np.max(np.abs(eR)) < 1e-16
    np.testing.assert_allclose(mat(E), np.eye(3), atol=1e-15)
    # R = Rd exp(a hat(n)): eR = sin(a) n (Lee et al., eq. 10 and below)
    n = np.array([0.2, -0.5, 0.7])
    n /= np.linalg.norm(n)
    for a in (1e-12, 0.1, 1.0, 2.5):
        R = mat(Rd) @ Rotation.from_rotvec(a * n).as_matrix()
        eR, _ = attitude_error(tuple(R.ravel()), Rd)
        np.testing.assert_allclose(eR, math.sin(a) * n, atol=1e-14)


def _force(t):
    """A smooth desired force [N] with analytic first and second derivatives, and a yaw."""
    F = np.array([0.8 * math.sin(1.3 * t), -0.6 * math.cos(0.9 * t), M * G + 0.5 * math.sin(2.0 * t)])
    dF = np.array([0.8 * 1.3 * math.cos(1.3 * t), 0.6 * 0.9 * math.sin(0.9 * t),
                   0.5 * 2.0 * math.cos(2.0 * t)])
    ddF = np.array([-0.8 * 1.69 * math.sin(1.3 * t), 0.6 * 0.81 * math.cos(0.9 * t),
                    -0.5 * 4.0 * math.sin(2.0 * t)])
    psi = (0.4 * math.sin(0.7 * t) + 0.3 * t, 0.28 * math.cos(0.7 * t) + 0.3, -0.196 * math.sin(0.7 * t))
    return F, dF, ddF, psi


def _desired(t):
    F, dF, ddF, psi = _force(t)
    Rd, Wd, dWd = desired_attitude(*F, *dF, *ddF, *psi, 0.0, 0.0, 1.0)
    return mat(Rd), np.array(Wd), np.array(dWd)


@pytest.mark.parametrize("t", [0.0, 0.7, 2.3])
def test_desired_rotation_follows_force_and_yaw(t):
    F, _, _, psi = _force(t)
    Rd, _, _ = _desired(t)
    np.testing.assert_allclose(Rd.T @ Rd, np.eye(3), atol=1e-14)
    assert np.linalg.det(Rd) == pytest.approx(1.0, abs=1e-14)
    np.testing.assert_allclose(Rd[:, 2], F / np.linalg.norm(F), atol=1e-15)
    np.testing.assert_allclose(Rd[:, 0], np.cross(Rd[:, 1], Rd[:, 2]), atol=1e-15)  # Rd = [b2 x b3, b2, b3]
    phi, theta, yaw = zyx_angles(tuple(Rd.ravel()))
    assert yaw == pytest.approx(psi[0], abs=1e-14)  # ZYX yaw of Rd is the reference yaw
    np.testing.assert_allclose(Rd, mat(zyx_matrix(phi, theta, yaw)), atol=1e-14)


@pytest.mark.parametrize("t", [0.0, 0.7, 2.3])
def test_desired_rates_match_finite_differences(t):
    h = 1e-5
    Rd, Wd, dWd = _desired(t)
    Rp, Wp, _ = _desired(t + h)
    Rm, Wm, _ = _desired(t - h)
    np.testing.assert_allclose(hat(Wd), Rd.T @ (Rp - Rm) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(dWd, (Wp - Wm) / (2 * h), atol=1e-7)
    assert np.max(np.abs(Wd)) > 0.1 and np.max(np.abs(dWd)) > 0.1  # the check is not vacuous


def test_desired_rotation_degenerate_cases_are_finite():
    # |F| = 0: b3d falls back to the given axis, no rate feed-forward from the force
    Rd, Wd, dWd = desired_attitude(0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 1.0, 1.0, 1.0, 0.5, 0.1, 0.0, 0.0, 0.0, 1.0)
    R = mat(Rd)
    assert np.all(np.isfinite(R)) and np.all(np.isfinite(Wd)) and np.all(np.isfinite(dWd))
    np.testing.assert_allclose(R[:, 2], [0.0, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(R, mat(zyx_matrix(0.0, 0.0, 0.5)), atol=1e-15)
    # b3d parallel to y_c = (-sin psi, cos psi, 0)
    for psi in (0.0, 0.8):
        F = 3.0 * np.array([-math.sin(psi), math.cos(psi), 0.0])
        Rd, Wd, dWd = desired_attitude(*F, 0.1, 0.2, 0.3, 0.0, 0.0, 0.0, psi, 0.2, 0.1, 0.0, 0.0, 1.0)
        R = mat(Rd)
        assert np.all(np.isfinite(R)) and np.all(np.isfinite(Wd)) and np.all(np.isfinite(dWd))
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-14)
        np.testing.assert_allclose(R[:, 2], F / 3.0, atol=1e-15)


# --- SE(3): the law -----------------------------------------------------------------
def test_se3_hover_thrust_is_mg_and_moments_zero():
    r = np.zeros(18)
    u, dxc, aux = SE3().compute(0.0, on_state(), np.zeros(0), r, PAPER)
    assert u[0] == pytest.approx(M * G, rel=1e-15)
    np.testing.assert_array_equal(u[1:], 0.0)
    np.testing.assert_array_equal(aux, 0.0)
    assert dxc.shape == (0,)


@pytest.mark.parametrize("preset", ["paper", "paper-physical"])
def test_se3_on_reference_reproduces_feedforward(preset):
    """On the reference (R = Rd, W = Wd), the plant's accelerations are a_d and dWd exactly.

    With W taken as the Euler rates, eq. 6 is J dW = moment_gain u - W x J W, so the
    law's moment M = J dWd + W x J W must come out through u = M / moment_gain.
    """
    vehicle = PRESETS[preset]
    r = np.zeros(18)
    r[0:3] = [1.0, -2.0, 3.0]
    r[3:6] = [0.5, 0.3, -0.2]
    r[6:9] = [1.5, -2.0, 0.7]
    r[9:12] = [0.8, 1.1, -0.5]
    r[12:15] = [-2.0, 0.4, 1.0]
    r[15:18] = [0.6, 0.4, -0.3]
    m = vehicle.m
    F = m * (r[6:9] + [0.0, 0.0, vehicle.g])
    Rd, Wd, dWd = desired_attitude(*F, *(m * r[9:12]), *(m * r[12:15]), *r[15:18], 0.0, 0.0, 1.0)
    phi, theta, psi = zyx_angles(Rd)
    x = on_state(phi, theta, psi, Wd, r[0:3], r[3:6])
    u, _, aux = SE3().compute(0.0, x, np.zeros(0), r, vehicle)
    np.testing.assert_allclose(aux, [phi, theta], atol=1e-15)
    assert u[0] == pytest.approx(np.linalg.norm(F), rel=1e-14)
    xdot = eq6_rhs(x, u, vehicle)
    np.testing.assert_allclose([xdot[DX], xdot[DY], xdot[DZ]], r[6:9], atol=1e-12)
    np.testing.assert_allclose([xdot[DPHI], xdot[DTHETA], xdot[DPSI]], dWd, atol=1e-9)


def test_se3_pd_on_attitude_error():
    """Away from the reference (no feed-forward), J dW = -kR eR - kW W (Euler rates as body rates)."""
    gains = SE3Gains()
    x = on_state(0.2, -0.1, 0.05, rates=(0.3, -0.4, 0.2))
    r = np.zeros(18)
    u, _, _ = SE3().compute(0.0, x, np.zeros(0), r, PAPER)
    R = mat(zyx_matrix(0.2, -0.1, 0.05))
    eR = 0.5 * vee(R - R.T)  # Rd = I at hover with yaw 0
    W = np.array([0.3, -0.4, 0.2])
    J = np.diag([PAPER.Jx, PAPER.Jy, PAPER.Jz])
    xdot = eq6_rhs(x, u, PAPER)
    np.testing.assert_allclose(J @ [xdot[DPHI], xdot[DTHETA], xdot[DPSI]], -gains.kR * eR - gains.kW * W,
                               atol=1e-13)
    assert u[0] == pytest.approx(M * G * R[2, 2], rel=1e-14)  # f = F . R e3


# --- sliding mode ---------------------------------------------------------------------
def test_saturation_and_reaching_term_are_bounded():
    lam, k, eta, phi_b = 1.5, 2.0, 0.3, 0.02
    for s in (-1e300, -5.0, -0.02, -1e-300, 0.0, 1e-12, 0.01, 0.02, 3.0, 1e300):
        assert -1.0 <= sat(s) <= 1.0
        assert sat(s) == (max(-1.0, min(1.0, s)))
    for e, de in [(0.0, 0.0), (1e-300, 0.0), (0.004, -0.001), (100.0, -3.0), (-0.5, 10.0)]:
        s = de + lam * e
        a = smc_accel(e, de, 0.25, lam, k, eta, phi_b)
        switching = a - (0.25 + lam * de + k * s)
        tol = 1e-15 * (abs(a) + 1.0)  # rounding of the subtraction above
        assert abs(switching) <= eta + tol
        if abs(s) <= phi_b:
            assert switching == pytest.approx(eta * s / phi_b, abs=tol)
        else:
            assert switching == pytest.approx(eta * math.copysign(1.0, s), abs=tol)


def test_smc_attitude_law_cancels_gyroscopic_terms():
    """Applying the SMC input to eq. 6 gives exactly the sliding-law angular accelerations."""
    gn = SMCGains()
    ctrl = SMC()
    r = spiral().evaluate(3.0)
    r[15:18] = [0.2, 0.1, -0.05]
    x = on_state(0.1, -0.05, 0.15, rates=(0.8, -1.1, 0.6), pos=r[0:3] + [0.2, -0.1, 0.05], vel=r[3:6] + 0.1)
    xc = np.array([0.01, -0.02])
    u, dxc, aux = ctrl.compute(0.0, x, xc, r, PAPER)
    rate_d = (aux - xc) / gn.tau_d
    np.testing.assert_allclose(dxc, rate_d, rtol=1e-15)

    def law(e, de, dd, lam, k, eta, phi_b):
        s = de + lam * e
        return dd + lam * de + k * s + eta * np.clip(s / phi_b, -1.0, 1.0)

    want = [law(aux[0] - x[PHI], rate_d[0] - x[DPHI], 0.0, gn.lam_att, gn.k_att, gn.eta_att, gn.phi_att),
            law(aux[1] - x[THETA], rate_d[1] - x[DTHETA], 0.0, gn.lam_att, gn.k_att, gn.eta_att, gn.phi_att),
            law(r[15] - x[PSI], r[16] - x[DPSI], r[17], gn.lam_yaw, gn.k_yaw, gn.eta_yaw, gn.phi_yaw)]
    xdot = eq6_rhs(x, u, PAPER)
    np.testing.assert_allclose([xdot[DPHI], xdot[DTHETA], xdot[DPSI]], want, rtol=1e-12, atol=1e-12)


def _chatter_share(u):
    """Share of steps at which each input's increment changes sign (1 = flips every step)."""
    d = np.diff(u, axis=0)
    return np.mean(np.sign(d[1:]) * np.sign(d[:-1]) < 0, axis=0)


def test_boundary_layer_width_controls_chattering():
    sc = make_scenario(duration=3.0, initial={"position": [0.05, -0.05, 0.02]})
    smooth = fxtquad.simulate(sc, SMC())
    eta_att = 2.0
    thin = fxtquad.simulate(sc, SMC(SMCGains(eta_att=eta_att, phi_att=1e-4)))
    late = smooth.t >= 2.0
    assert smooth.status == fxtquad.Status.COMPLETED and thin.status == fxtquad.Status.COMPLETED
    assert np.all(_chatter_share(smooth.inputs[late])[1:3] == 0.0)
    assert np.all(_chatter_share(thin.inputs[late])[1:3] > 0.9)
    # bounded: the switching part of the roll/pitch law never exceeds eta
    bound = PAPER.Jx * eta_att / PAPER.moment_gain
    assert 0.9 * bound < np.max(np.abs(thin.inputs[late, 1:3])) < 1.05 * bound
    for res in (smooth, thin):
        assert np.max(np.abs(res.states[late][:, [X, Y, Z]])) < 0.01


# --- both: contract edge cases, hover, spiral ----------------------------------------
CONTROLLERS = [SMC, SE3, lambda: SE3(SE3Gains(fz_min=0.0))]


@pytest.mark.parametrize("make", CONTROLLERS)
@pytest.mark.parametrize("err", [0.0, 1e-300, 1e-12, 100.0, -100.0])
@pytest.mark.parametrize("ang", [0.0, 1e-300, 1.5, -1.5])
def test_outputs_finite_for_extreme_errors(make, err, ang):
    ctrl = make()
    for r in (np.zeros(18), spiral().evaluate(1.0)):
        x = on_state(ang, -ang, 2 * ang, rates=(err, -err, ang), pos=r[0:3] + err, vel=r[3:6] - err)
        xc = np.full(ctrl.state_size, ang)
        u, dxc, aux = ctrl.compute(0.0, x, xc, r, PAPER)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(dxc)) and np.all(np.isfinite(aux))
        assert u.shape == (4,) and dxc.shape == (ctrl.state_size,) and aux.shape == (2,)
        assert u[0] >= 0.0
        u2, dxc2, aux2 = ctrl.python_twin().compute(0.0, x, xc, r, PAPER)
        np.testing.assert_allclose(u2, u, rtol=1e-12, atol=1e-12)


def test_se3_free_fall_reference_is_finite():
    """Desired force exactly zero (a_d = -g e3, fz_min = 0, on the reference)."""
    r = np.zeros(18)
    r[8] = -G
    u, _, aux = SE3(SE3Gains(fz_min=0.0)).compute(0.0, on_state(0.3, 0.2, 0.1), np.zeros(0), r, PAPER)
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(aux))
    assert u[0] == 0.0


@pytest.mark.parametrize("make", [SMC, SE3])
def test_hover_start_stays_exactly_on_setpoint(make):
    res = fxtquad.simulate("hover", make())
    assert res.status == fxtquad.Status.COMPLETED
    m = res.metrics
    assert max(m["x_max"], m["y_max"], m["z_max"], m["yaw_max"]) < 1e-12


def test_spiral_tracking_against_pid():
    pid = fxtquad.simulate("spiral", PID()).metrics
    out = {}
    for ctrl in (SMC(), SE3()):
        res = fxtquad.simulate("spiral", ctrl)
        assert res.status == fxtquad.Status.COMPLETED, res.message
        out[ctrl.name] = m = res.metrics
        assert m["x_rms_after"] < 1e-3 and m["y_rms_after"] < 1e-3 and m["z_rms_after"] < 1e-3
        assert m["max_commanded_tilt_after"] < math.radians(3.0)
        assert m["infeasible_share_after"] == 0.0
    for key in ("x_rms", "y_rms", "z_rms"):
        assert out["se3"][key] <= pid[key]
    assert out["smc"]["x_rms"] <= pid["x_rms"] and out["smc"]["y_rms"] <= pid["y_rms"]
