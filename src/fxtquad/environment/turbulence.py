"""Dryden and von Kármán turbulence, MIL-F-8785C low-altitude forms, calibrated.

Each of the three components (u along the mean wind, v lateral, w vertical) is a
linear shaping filter driven by white noise:

==========  =======================================  ==============================================
component   Dryden (exact rational spectrum)         von Kármán (rational approximation)
==========  =======================================  ==============================================
u           ``1 / (1 + T s)``                        ``(1 + 0.25 T s) / (1 + 1.357 T s + 0.1987 T^2 s^2)``
v, w        ``(1 + sqrt(3) T s) / (1 + T s)^2``      ``(1 + 2.7478 T s + 0.3398 T^2 s^2) /``
                                                     ``(1 + 2.9958 T s + 1.9754 T^2 s^2 + 0.1539 T^3 s^3)``
==========  =======================================  ==============================================

with ``T = L / V`` (scale length over airspeed: Taylor's frozen-turbulence
hypothesis). The forms and the von Kármán coefficients are those of MIL-F-8785C and
MIL-HDBK-1797 as documented for MathWorks' Aerospace Blockset ("Dryden Wind
Turbulence Model (Continuous)", "Von Karman Wind Turbulence Model (Continuous)").

Low altitude (h < 1000 ft), h in feet (MIL-F-8785C)::

    L_w = h,   L_u = L_v = h / (0.177 + 0.000823 h)^1.2
    sigma_w = 0.1 W20,   sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4

W20 is the wind speed at 20 ft: 15 kt (light), 30 kt (moderate), 45 kt (severe).
Below 10 ft the standard's forms are not defined; h is floored at 10 ft (3.048 m).

Calibration (what RotorPy's Dryden lacks, see docs/environment.md): every filter is
scaled so that its *stationary* output variance is exactly sigma^2 (for Dryden this is
the standard's own normalisation; the von Kármán rational approximations fall 3-4 %
short of it, which the scaling removes), and it is discretised *exactly*: over a step
dt the state moves by ``Phi = expm(A dt)`` and receives Gaussian noise of covariance
``P - Phi P Phi^T`` (P the stationary covariance). The sampled sequence is therefore
the continuous process sampled at dt -- the same sigma and correlation for any dt,
no sqrt(dt) scaling -- and the initial state is drawn from P, so the process is
stationary from t = 0.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..blocks import Registry, builder_of

#: Metres per foot.
FT = 0.3048
#: Metres per second per knot.
KT = 0.514444
#: W20 of the named intensities [kt] (MIL-F-8785C).
W20_KT = {"light": 15.0, "moderate": 30.0, "severe": 45.0}
#: Low-altitude forms hold for 10 ft <= h < 1000 ft [m].
H_MIN, H_MAX = 10 * FT, 1000 * FT
#: Largest filter order (von Kármán v and w); every axis is padded to it.
ORDER = 3

_VK_U = ((0.25, 1.0), (0.1987, 1.357, 1.0))
_VK_VW = ((0.3398, 2.7478, 1.0), (0.1539, 1.9754, 2.9958, 1.0))


@dataclass(frozen=True)
class TurbulenceScales:
    """Intensities [m/s] and scale lengths [m] of the three components (u, v, w)."""

    sigma: tuple
    length: tuple


def low_altitude_scales(altitude: float, intensity) -> TurbulenceScales:
    """MIL-F-8785C low-altitude intensities and scale lengths.

    Parameters
    ----------
    altitude : float
        Height above ground [m]; floored at 10 ft, must be below 1000 ft.
    intensity : {"light", "moderate", "severe"} or float
        A named level (W20 = 15/30/45 kt) or the vertical intensity sigma_w [m/s]
        directly (sigma_u = sigma_v follow from the standard's ratio).

    Returns
    -------
    TurbulenceScales
        ``sigma = (sigma_u, sigma_v, sigma_w)`` [m/s], ``length = (L_u, L_v, L_w)`` [m].
    """
    if not altitude < H_MAX:
        raise ValueError(f"altitude {altitude} m is above the low-altitude range (< {H_MAX:.1f} m)")
    h_ft = max(altitude, H_MIN) / FT
    base = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * W20_KT[intensity] * KT if isinstance(intensity, str) else float(intensity)
    sigma_uv = sigma_w / base ** 0.4
    l_w = h_ft * FT
    l_uv = h_ft / base ** 1.2 * FT
    return TurbulenceScales((sigma_uv, sigma_uv, sigma_w), (l_uv, l_uv, l_w))


def dryden(component: int, time_scale: float):
    """MIL-F-8785C Dryden forms: u ``1 / (T s + 1)``, v and w ``(sqrt(3) T s + 1) / (T s + 1)^2``."""
    t = time_scale
    if component == 0:
        return [1.0], [t, 1.0]
    return [math.sqrt(3.0) * t, 1.0], [t * t, 2.0 * t, 1.0]


def von_karman(component: int, time_scale: float):
    """MIL-F-8785C rational approximations of the von Kármán forms (u second order, v and w third)."""
    t = time_scale
    num, den = _VK_U if component == 0 else _VK_VW
    n = len(num) - 1
    d = len(den) - 1
    return ([c * t ** (n - i) for i, c in enumerate(num)], [c * t ** (d - i) for i, c in enumerate(den)])


#: Turbulence models, ``[wind] turbulence = NAME``: a shaping filter ``f(component, T) -> (num, den)``
#: of one velocity component (0 u, 1 v, 2 w) for the time scale T = L / V [s], coefficients in
#: descending powers of s, at most :data:`ORDER` poles. The filter is calibrated to the
#: component's intensity and discretised exactly by :func:`discrete_filter`; a new model is one
#: registered function (or an installed package's, entry-point group ``fxtquad.turbulence``).
TURBULENCE = Registry("wind.turbulence", "turbulence model", group="fxtquad.turbulence",
                      coerce=lambda name, value: builder_of(value, "wind.turbulence"))
TURBULENCE.register("dryden", dryden)
TURBULENCE.register("von-karman", von_karman)


def shaping_filter(kind: str, component: int, time_scale: float):
    """Numerator and denominator (descending powers of s) of one component's filter.

    Parameters
    ----------
    kind : str
        A :data:`TURBULENCE` model (``"dryden"``, ``"von-karman"``).
    component : int
        0 for u, 1 for v, 2 for w.
    time_scale : float
        T = L / V [s].
    """
    return TURBULENCE.get(kind)(component, time_scale)


def _state_space(num, den):
    from scipy import signal

    a, b, c, _ = signal.tf2ss(num, den)
    return a, b, c


def filter_order(kind: str, component: int) -> int:
    """Number of states of one component's filter (Dryden u 1, v/w 2; von Kármán u 2, v/w 3)."""
    return len(shaping_filter(kind, component, 1.0)[1]) - 1


@functools.lru_cache(maxsize=256)
def discrete_filter(kind: str, component: int, sigma: float, time_scale: float, dt: float):
    """Exact discretisation of one calibrated component (module docstring).

    Returns
    -------
    phi : (ORDER, ORDER) ndarray
        State transition over dt (zero-padded).
    noise : (ORDER, ORDER) ndarray
        Square root of the per-step noise covariance: ``s += noise @ n``, n ~ N(0, I).
    out : (ORDER,) ndarray
        Output row: the component is ``out @ s`` [m/s], with variance sigma^2.
    init : (ORDER, ORDER) ndarray
        Square root of the stationary covariance (initial state ``init @ n0``).

    Only the leading :func:`filter_order` columns of ``noise`` are non-zero. Results are
    cached (the arrays are shared: do not modify them).
    """
    from scipy import linalg

    a, b, c = _state_space(*shaping_filter(kind, component, time_scale))
    p = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    p = 0.5 * (p + p.T)
    var = float((c @ p @ c.T).item())
    c = c * (sigma / math.sqrt(var)) if sigma > 0 else c * 0.0
    phi = linalg.expm(a * dt)
    q = p - phi @ p @ phi.T
    n = a.shape[0]
    out = np.zeros(ORDER)
    out[:n] = c.ravel()
    pad = np.zeros((ORDER, ORDER))
    res = []
    for m in (phi, _sqrt_psd(0.5 * (q + q.T)), _sqrt_psd(p)):
        z = pad.copy()
        z[:n, :n] = m
        res.append(z)
    return res[0], res[1], out, res[2]


def _sqrt_psd(m):
    """A square root S of a symmetric positive semi-definite matrix, S S^T = m."""
    w, v = np.linalg.eigh(m)
    return v * np.sqrt(np.clip(w, 0.0, None))


def airspeed(mean, floor: float) -> float:
    """Transport speed of the frozen field: |mean wind| [m/s], at least ``floor``."""
    return max(float(np.linalg.norm(mean)), floor)


def turbulence_axes(mean) -> np.ndarray:
    """(3, 3) world-frame unit vectors of u, v, w as columns.

    u along the horizontal mean wind (world x if it has no horizontal part), w up,
    v = w x u completes the right-handed set.
    """
    h = np.array([mean[0], mean[1], 0.0], dtype=float)
    n = np.linalg.norm(h)
    eu = h / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    ew = np.array([0.0, 0.0, 1.0])
    ev = np.cross(ew, eu)
    return np.column_stack([eu, ev, ew])
