"""Geometric tracking control on SE(3) (Lee, Leok & McClamroch, CDC 2010).

Lee et al. write the law for a z-down frame with thrust along -b3. Here z is up,
gravity is -g e3 and the thrust acts along +b3 = R e3, so with the position and
velocity errors ``ex = p - p_d``, ``ev = v - v_d`` (Lee's sign: actual minus desired)::

    F   = -kx ex - kv ev + m g e3 + m a_d              desired force [N]
    f   = F . R e3                                     thrust u1 [N]
    b3d = F / |F|
    Rd  = [b2d x b3d, b2d, b3d]
    eR  = vee(Rd^T R - R^T Rd) / 2,    eW = W - R^T Rd Wd
    M   = -kR eR - kW eW + W x J W - J (hat(W) R^T Rd Wd - R^T Rd dWd)

Mapping onto the paper's model (eq. 6). The plant integrates Euler-angle
accelerations directly, ``Jx phi_dd = moment_gain u2 + dtheta dpsi (Jy - Jz)`` etc.,
which are Euler's rigid-body equations ``J dW = M - W x J W`` with the body rates W
taken equal to the Euler rates (dphi, dtheta, dpsi): the simplified model's own
assumption. This controller makes the same identification, so

* R is built from the ZYX angles, ``R = Rz(psi) Ry(theta) Rx(phi)`` (its third
  column is eq. 6's corrected thrust direction, erratum E1);
* W = (dphi, dtheta, dpsi), and the moment maps to ``u_{2,3,4} = M / moment_gain``.

Choices where the paper of Lee et al. leaves room:

* b1d from the reference yaw. Lee et al. set ``b2d = b3d x b1c / |b3d x b1c|``
  with ``b1c = (cos psi_d, sin psi_d, 0)``, which makes the ZYX yaw of Rd differ
  from psi_d at second order in the tilt. Since yaw is measured as the ZYX angle
  psi, b1d is instead taken orthogonal to ``y_c = (-sin psi_d, cos psi_d, 0)``:
  ``b1d = y_c x b3d / |y_c x b3d|``, ``b2d = b3d x b1d`` (so still
  ``Rd = [b2d x b3d, b2d, b3d]``). Then Rd is exactly
  ``Rz(psi_d) Ry(theta_d) Rx(phi_d)`` and its yaw is psi_d.
* Wd and dWd (``hat(Wd) = Rd^T dRd/dt``) are computed analytically from the
  reference jerk and snap, differentiating only the feed-forward part of F
  (``dF = m jerk``, ``ddF = m snap``; the derivatives of the feedback terms are
  ignored, as in Mellinger & Kumar 2011), and from the reference yaw rate and
  acceleration. Both vanish on a hover reference.
* Safeguards, as in the PID's inverse solution: F's vertical component is at least
  ``m fz_min`` and its tilt from vertical at most ``tilt_max``, and the thrust
  ``f = F . R e3`` is floored at 0 (negative only with b3 more than 90 deg from F).
  Whenever F points upward within ``tilt_max`` and b3 is within 90 deg of it, the
  law is Lee et al.'s unchanged.
* Degenerate cases never divide by zero: if |F| vanishes (possible with
  ``fz_min = 0``), b3d is the current thrust axis and Wd has no tilt part; if b3d
  is parallel to y_c (a 90 deg desired roll), b1d is the heading direction x_c.

The auxiliary output is the ZYX roll and pitch of Rd.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller, jit_function, jit_helper, sincos
from ._common import M, MODEL_SIZE, cross, limit_demand
from ..params import field_layout, tunable
from .base import KernelController

#: |F| [N] and |y_c x b3d| below which the degenerate branches are taken.
_TINY = 1e-12
#: Floor on cos(phi_d), cos(theta_d) in the yaw part of Wd (finite at 90 deg; never
#: reached with tilt_max below ~87 deg).
_COS_FLOOR = 0.05


class SE3Gains(BaseModel):
    """Geometric-controller gains in Lee et al.'s physical units (defaults defined here only).

    ``kx`` [N/m], ``kv`` [N s/m], ``kR`` [N m/rad], ``kW`` [N m s/rad]; ``tilt_max``
    [rad] and ``fz_min`` [m/s^2] bound the desired force (see module docstring).
    The defaults are sized for Table 1's vehicle (m = 0.265 kg, Jx = Jy = 0.0104,
    Jz = 0.0208 kg m^2): position wn = 2.5 rad/s, damping 0.92 (kx/m = 6.0 1/s^2,
    kv/m = 4.5 1/s); roll/pitch wn = 19.6 rad/s, damping 0.91 (kR/Jx = 385 1/s^2,
    kW/Jx = 35.6 1/s); yaw, with twice the inertia, wn = 13.9 rad/s, damping 0.64.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    kx: float = Field(1.6, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.005, 50.0))     # N/m
    kv: float = Field(1.2, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.005, 30.0))    # N s/m
    kR: float = Field(4.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-4, 100.0))     # N m/rad
    kW: float = Field(0.37, ge=0, allow_inf_nan=False, json_schema_extra=tunable(1e-5, 20.0))   # N m s/rad
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(0.17, 1.4, log=False, limit=True))  # rad
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False,
                          json_schema_extra=tunable(0.2, 5.0, limit=True))  # m/s^2, least upward specific force


#: Index of each gain in the packed parameters (after the model block), from SE3Gains's fields.
G = field_layout(SE3Gains, MODEL_SIZE)


@jit_helper
def zyx_matrix(phi, theta, psi):
    """``R = Rz(psi) Ry(theta) Rx(phi)`` as a row-major 9-tuple (body -> world).

    Its columns are the body axes b1, b2, b3; b3 is eq. 6's (corrected) thrust direction.
    """
    sf, cf = sincos(phi)
    st, ct = sincos(theta)
    sp, cp = sincos(psi)
    return (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf,
            sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf,
            -st, ct * sf, ct * cf)


@jit_helper
def zyx_angles(R):
    """ZYX roll, pitch, yaw [rad] of a row-major rotation 9-tuple (pitch in [-pi/2, pi/2])."""
    phi = math.atan2(R[7], R[8])
    theta = math.atan2(-R[6], math.sqrt(R[0] * R[0] + R[3] * R[3]))
    psi = math.atan2(R[3], R[0])
    return phi, theta, psi


@jit_helper
def desired_force(ex0, ex1, ex2, ev0, ev1, ev2, a0, a1, a2, m, g, kx, kv, tilt_max, fz_min):
    """Lee et al.'s desired force, z up, within the tilt and upward-force bounds [N]."""
    f0 = -kx * ex0 - kv * ev0 + m * a0
    f1 = -kx * ex1 - kv * ev1 + m * a1
    f2 = -kx * ex2 - kv * ev2 + m * (a2 + g)
    return limit_demand(f0, f1, f2, m * fz_min, tilt_max)


@jit_function
def desired_attitude(F0, F1, F2, dF0, dF1, dF2, ddF0, ddF1, ddF2, psi, dpsi, ddpsi, c0, c1, c2):
    """Desired rotation and its body angular velocity and acceleration.

    Parameters
    ----------
    F0, F1, F2 : float
        Desired force [N] (world frame, z up).
    dF0..ddF2 : float
        Its first and second time derivatives [N/s, N/s^2].
    psi, dpsi, ddpsi : float
        Reference yaw [rad], rate [rad/s] and acceleration [rad/s^2].
    c0, c1, c2 : float
        Fallback b3d (the current thrust axis) used when |F| vanishes.

    Returns
    -------
    Rd : 9-tuple
        Row-major desired rotation, ``[b1d, b2d, b3d]`` as columns.
    Wd : 3-tuple
        Body angular velocity of Rd [rad/s], ``hat(Wd) = Rd^T dRd/dt``.
    dWd : 3-tuple
        Its time derivative [rad/s^2].
    """
    n = math.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
    if n > _TINY:
        b30 = F0 / n
        b31 = F1 / n
        b32 = F2 / n
    else:
        b30, b31, b32 = c0, c1, c2
    sp, cp = sincos(psi)
    # b1d orthogonal to y_c = (-sin psi, cos psi, 0): the ZYX yaw of Rd is psi
    v0, v1, v2 = cross(-sp, cp, 0.0, b30, b31, b32)
    nv = math.sqrt(v0 * v0 + v1 * v1 + v2 * v2)
    if nv > _TINY:
        b10 = v0 / nv
        b11 = v1 / nv
        b12 = v2 / nv
    else:  # b3d parallel to y_c: the heading x_c is orthogonal to it
        b10, b11, b12 = cp, sp, 0.0
    b20, b21, b22 = cross(b30, b31, b32, b10, b11, b12)
    Rd = (b10, b20, b30, b11, b21, b31, b12, b22, b32)
    # tilt part of Wd, dWd from db3d, ddb3d (feed-forward derivatives of F)
    if n > _TINY:
        p = b30 * dF0 + b31 * dF1 + b32 * dF2
        d0 = (dF0 - b30 * p) / n
        d1 = (dF1 - b31 * p) / n
        d2 = (dF2 - b32 * p) / n
        q = b30 * ddF0 + b31 * ddF1 + b32 * ddF2
        w = d0 * dF0 + d1 * dF1 + d2 * dF2
        dd0 = (ddF0 - b30 * (q + w) - 2.0 * d0 * p) / n
        dd1 = (ddF1 - b31 * (q + w) - 2.0 * d1 * p) / n
        dd2 = (ddF2 - b32 * (q + w) - 2.0 * d2 * p) / n
    else:
        d0 = d1 = d2 = dd0 = dd1 = dd2 = 0.0
    w1 = -(b20 * d0 + b21 * d1 + b22 * d2)
    w2 = b10 * d0 + b11 * d1 + b12 * d2
    # yaw part from the ZYX kinematics dpsi = (sin phi w2 + cos phi w3) / cos theta
    phi, theta, _ = zyx_angles(Rd)
    sf, cf = sincos(phi)
    st, ct = sincos(theta)
    if cf < _COS_FLOOR:
        cf = _COS_FLOOR
    if ct < _COS_FLOOR:
        ct = _COS_FLOOR
    w3 = (dpsi * ct - sf * w2) / cf
    dw1 = w3 * w2 - (b20 * dd0 + b21 * dd1 + b22 * dd2)
    dw2 = -w3 * w1 + (b10 * dd0 + b11 * dd1 + b12 * dd2)
    dphi = w1 + (sf * w2 + cf * w3) * st / ct
    dtheta = cf * w2 - sf * w3
    dw3 = (ddpsi * ct - dpsi * st * dtheta + w3 * sf * dphi - cf * dphi * w2 - sf * dw2) / cf
    return Rd, (w1, w2, w3), (dw1, dw2, dw3)


@jit_function
def attitude_error(R, Rd):
    """``eR = vee(Rd^T R - R^T Rd) / 2`` and ``E = Rd^T R`` (row-major 9-tuples)."""
    E00 = Rd[0] * R[0] + Rd[3] * R[3] + Rd[6] * R[6]
    E01 = Rd[0] * R[1] + Rd[3] * R[4] + Rd[6] * R[7]
    E02 = Rd[0] * R[2] + Rd[3] * R[5] + Rd[6] * R[8]
    E10 = Rd[1] * R[0] + Rd[4] * R[3] + Rd[7] * R[6]
    E11 = Rd[1] * R[1] + Rd[4] * R[4] + Rd[7] * R[7]
    E12 = Rd[1] * R[2] + Rd[4] * R[5] + Rd[7] * R[8]
    E20 = Rd[2] * R[0] + Rd[5] * R[3] + Rd[8] * R[6]
    E21 = Rd[2] * R[1] + Rd[5] * R[4] + Rd[8] * R[7]
    E22 = Rd[2] * R[2] + Rd[5] * R[5] + Rd[8] * R[8]
    eR = (0.5 * (E21 - E12), 0.5 * (E02 - E20), 0.5 * (E10 - E01))
    return eR, (E00, E01, E02, E10, E11, E12, E20, E21, E22)


@jit_function
def attitude_reference(R, F0, F1, F2, dF0, dF1, dF2, ddF0, ddF1, ddF2, psi, dpsi, ddpsi, W0, W1, W2):
    """The attitude targets of a desired force, in the body frame (shared by se3, l1-se3 and indi).

    Parameters as :func:`desired_attitude`'s, then the current rotation ``R`` (row-major
    9-tuple) and body rates ``W0, W1, W2`` [rad/s].

    Returns
    -------
    Rd : 9-tuple
        Desired rotation.
    eR : 3-tuple
        Attitude error ``vee(Rd^T R - R^T Rd) / 2``.
    wr, ar : 3-tuples
        ``R^T Rd Wd`` [rad/s] and ``R^T Rd dWd`` [rad/s^2], the desired rates and angular
        accelerations seen from the body.
    c : 3-tuple
        ``W x wr`` [rad/s^2] (``hat(W) R^T Rd Wd`` of Lee et al.'s moment).
    """
    Rd, Wd, dWd = desired_attitude(F0, F1, F2, dF0, dF1, dF2, ddF0, ddF1, ddF2, psi, dpsi, ddpsi, R[2], R[5], R[8])
    eR, E = attitude_error(R, Rd)
    # W_ref = R^T Rd Wd = E^T Wd, a_ref = R^T Rd dWd = E^T dWd
    wr0 = E[0] * Wd[0] + E[3] * Wd[1] + E[6] * Wd[2]
    wr1 = E[1] * Wd[0] + E[4] * Wd[1] + E[7] * Wd[2]
    wr2 = E[2] * Wd[0] + E[5] * Wd[1] + E[8] * Wd[2]
    ar0 = E[0] * dWd[0] + E[3] * dWd[1] + E[6] * dWd[2]
    ar1 = E[1] * dWd[0] + E[4] * dWd[1] + E[7] * dWd[2]
    ar2 = E[2] * dWd[0] + E[5] * dWd[1] + E[8] * dWd[2]
    c0, c1, c2 = cross(W0, W1, W2, wr0, wr1, wr2)
    return Rd, eR, (wr0, wr1, wr2), (ar0, ar1, ar2), (c0, c1, c2)


@jit_function
def geometric_moment(eR, wr, ar, c, W0, W1, W2, jx, jy, jz, kR, kW):
    """Lee et al.'s moment ``-kR eR - kW (W - wr) + W x J W - J (c - ar)`` [N m] (see :func:`attitude_reference`)."""
    g0, g1, g2 = cross(W0, W1, W2, jx * W0, jy * W1, jz * W2)  # W x J W
    M0 = -kR * eR[0] - kW * (W0 - wr[0]) + g0 - jx * (c[0] - ar[0])
    M1 = -kR * eR[1] - kW * (W1 - wr[1]) + g1 - jy * (c[1] - ar[1])
    M2 = -kR * eR[2] - kW * (W2 - wr[2]) + g2 - jz * (c[2] - ar[2])
    return M0, M1, M2


@jit_controller
def se3_kernel(t, x, xc, r, g, u, dxc, aux):
    """Geometric SE(3) tracking law of Lee, Leok and McClamroch (module docstring)."""
    m = g[M.m]
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    R = zyx_matrix(x[PHI], x[THETA], x[PSI])
    F0, F1, F2 = desired_force(x[X] - r[REF.x], x[Y] - r[REF.y], x[Z] - r[REF.z],
                               x[DX] - r[REF.vx], x[DY] - r[REF.vy], x[DZ] - r[REF.vz],
                               r[REF.ax], r[REF.ay], r[REF.az], m, g[M.g], g[G.kx], g[G.kv], g[G.tilt_max], g[G.fz_min])
    # body rates = Euler rates (the simplified model's assumption, see module docstring)
    W0 = x[DPHI]
    W1 = x[DTHETA]
    W2 = x[DPSI]
    Rd, eR, wr, ar, c = attitude_reference(R, F0, F1, F2, m * r[REF.jx], m * r[REF.jy], m * r[REF.jz], m * r[REF.sx], m * r[REF.sy],
                                           m * r[REF.sz], r[REF.yaw], r[REF.yaw_rate], r[REF.yaw_acc], W0, W1, W2)
    M0, M1, M2 = geometric_moment(eR, wr, ar, c, W0, W1, W2, jx, jy, jz, g[G.kR], g[G.kW])
    k = g[M.moment_gain]
    f = F0 * R[2] + F1 * R[5] + F2 * R[8]
    u[0] = f if f > 0.0 else 0.0  # rotors cannot pull: no thrust when b3 points away from F
    u[1] = M0 / k
    u[2] = M1 / k
    u[3] = M2 / k
    phi_d, theta_d, _ = zyx_angles(Rd)
    aux[0] = phi_d
    aux[1] = theta_d


class SE3(KernelController):
    """Lee-Leok-McClamroch geometric tracking control on the eq. 6 model (see module docstring).

    No controller state.

    Parameters
    ----------
    gains : SE3Gains, optional
        Defaults are :class:`SE3Gains`'s.
    """

    name = "se3"
    state_names = ()
    kernel = staticmethod(se3_kernel)
    gains_class = SE3Gains

    def __init__(self, gains: SE3Gains | None = None):
        self.gains = self.make_gains(gains)

