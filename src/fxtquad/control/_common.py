"""Compiled building blocks shared by the controllers.

* :func:`thrust_and_attitude` -- the inverse solution (eq. 78, corrected: erratum E12):
  total thrust and desired roll/pitch from a desired acceleration.
* :func:`sigp` -- the smooth fixed-time power ``sig_eps(z)^a`` and its first two
  derivatives, finite everywhere (no division by an error).
* :func:`wrap` -- an angle error wrapped to [-pi, pi).
* :func:`clip`, :func:`cross` -- a scalar clipped to a band; the cross product of two 3-vectors.

Parameter vectors: every built-in controller's packed parameters start with the
nominal vehicle model, :data:`MODEL_SIZE` entries in this order:
``[m, g, Jx, Jy, Jz, moment_gain]``.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from .._jit import clip, jit_helper, sincos  # noqa: F401  (clip: a law helper too)

@jit_helper
def cross(a0, a1, a2, b0, b1, b2):
    """``a x b`` of two 3-vectors given by their components, as a 3-tuple."""
    return a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0


#: The nominal-model block: these Vehicle attributes, in this order, at the start of every
#: built-in controller's parameters; ``M.<name>`` is the index of each.
MODEL_FIELDS = ("m", "g", "Jx", "Jy", "Jz", "moment_gain")
M = namedtuple("ModelLayout", MODEL_FIELDS)(*range(len(MODEL_FIELDS)))
MODEL_SIZE = len(MODEL_FIELDS)

#: Lower bound on cos(phi)cos(theta) in the thrust law u1 = m (g + a_z)/(cos phi cos theta):
#: beyond ~78 deg of tilt the thrust stops growing instead of tending to infinity.
COS_TILT_FLOOR = 0.2


def model_vector(vehicle) -> np.ndarray:
    """The nominal-model block of a controller's parameters, shape (MODEL_SIZE,)."""
    return np.array([float(getattr(vehicle, name)) for name in MODEL_FIELDS])


@jit_helper
def wrap(a):
    """Angle wrapped to [-pi, pi) [rad]."""
    return a - 2.0 * math.pi * math.floor((a + math.pi) / (2.0 * math.pi))


@jit_helper
def limit_demand(fx, fy, fz, fz_min, tilt_max):
    """Bound a desired thrust vector: ``fz >= fz_min`` and a tilt atan(|(fx, fy)|/fz) <= tilt_max.

    Units are the caller's (specific force [m/s^2] or force [N]); the horizontal part
    is scaled down, keeping its direction.
    """
    if fz < fz_min:
        fz = fz_min
    h = math.sqrt(fx * fx + fy * fy)
    h_max = fz * math.tan(tilt_max)
    if h > h_max:
        k = h_max / h
        fx *= k
        fy *= k
    return fx, fy, fz


@jit_helper
def thrust_and_attitude(ax, ay, az, psi, phi, theta, m, g, tilt_max, fz_min):
    """Inverse solution: thrust and desired attitude for a desired acceleration.

    Parameters
    ----------
    ax, ay, az : float
        Desired world acceleration [m/s^2] (z up).
    psi : float
        Desired yaw [rad].
    phi, theta : float
        Current roll and pitch [rad] (the thrust law compensates the current tilt,
        as eq. 61 does).
    m, g : float
        Model mass [kg] and gravity [m/s^2].
    tilt_max : float
        Largest commanded tilt [rad]; the horizontal demand is scaled down to meet it.
    fz_min : float
        Smallest vertical specific force g + a_z [m/s^2] (keeps thrust upward).

    Returns
    -------
    u1 : float
        Total thrust [N].
    phi_d, theta_d : float
        Desired roll and pitch [rad], exact inverse of the corrected eq. 6
        (non-singular for every yaw, unlike the printed eq. 78).
    """
    ax, ay, fz = limit_demand(ax, ay, g + az, fz_min, tilt_max)
    s, c = sincos(psi)
    h_fwd = ax * c + ay * s
    h_lat = ax * s - ay * c
    theta_d = math.atan2(h_fwd, fz)
    phi_d = math.atan2(h_lat, math.sqrt(h_fwd * h_fwd + fz * fz))
    cc = sincos(phi)[1] * sincos(theta)[1]
    if cc < COS_TILT_FLOOR:
        cc = COS_TILT_FLOOR
    return m * fz / cc, phi_d, theta_d


@jit_helper
def sigp(z, a, eps):
    """Smooth signed power ``z (z^2 + eps^2)^((a-1)/2)`` and its derivatives.

    For ``|z| >> eps`` this is ``sig(z)^a = |z|^a sgn(z)``; near zero it is linear
    with slope ``eps^(a-1)``, so it and its first two derivatives are finite at
    ``z = 0`` exactly (eps > 0).

    Returns
    -------
    f, df, d2f : float
        Value and first and second derivatives with respect to z.
    """
    q = z * z + eps * eps
    h = 0.5 * (a - 1.0)
    qh = q**h
    f = z * qh
    df = qh + 2.0 * h * z * z * qh / q
    d2f = (6.0 * h * z * qh + 4.0 * h * (h - 1.0) * z * z * z * qh / q) / q
    return f, df, d2f
