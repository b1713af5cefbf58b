"""A fixed-time disturbance observer with a consistent (implicit) discretisation (a reusable block).

Per channel (x, y, z, roll, pitch, yaw) the nominal model is ``y'' = v + d`` as for the
smooth observer (:mod:`.observer`: ``v`` from eq. 6 at the measured attitude and rates and
the applied input, ``d`` everything else). From the measured rate ``w = y'`` the observer
estimates ``w`` and ``d`` with the injections of the uniform robust exact differentiator of
Cruz-Zavala, Moreno & Fridman (IEEE TAC 56(11), 2011)::

    e      = w - w_hat
    w_hat' = v + d_hat + k1 phi1(e)
    d_hat' =               k2 phi2(e)
    phi1(e) = mu1 sig(e)^(1/2) + mu2 sig(e)^(3/2)
    phi2(e) = phi1'(e) phi1(e) = mu1^2/2 sign(e) + 2 mu1 mu2 e + 3/2 mu2^2 sig(e)^2

with ``k1 = 2``, ``k2 = 1`` (a double pole of the time-scaled linear part, below) and
``mu1 = K sqrt(eps) / T``, ``mu2 = K / (T sqrt(eps))``: ``T`` is the settling-time bound the
user asks for, ``eps`` the error where ``sig^(1/2)`` hands over to ``sig^(3/2)``, ``K`` the
constant :data:`WORST_CASE_CONSTANT`.

**Bound (continuous time, constant disturbance; docs/observer.md derives it).** With
``zeta = (phi1(e1), e2)`` (``e1 = w - w_hat``, ``e2 = d - d_hat``) and the time change
``dtau = phi1'(e1) dt`` the error dynamics are linear, ``dzeta/dtau = A zeta``,
``A = [[-2, 1], [-1, 0]]``, so every error reaches exactly zero after
``T(zeta0) = int_0^inf dtau / phi1'(e1(tau))``, and
``sup over every initial error of T(zeta0) = K / sqrt(mu1 mu2) = T``:
the estimate is exact after ``T`` whatever the initial estimation error (fixed time), and
the bound is the exact worst case (approached by errors that grow without limit).
:func:`settling_time` evaluates ``T(zeta0)`` for one initial error.

**Discretisation.** Explicit Euler of such terms chatters (the ``sign``) and diverges for
large errors (the ``|e|^2`` gain), see Polyakov, Efimov & Brogliato (SIAM J. Control
Optim. 57(1), 2019) on implicit, consistent discretisations of finite- and fixed-time
systems. Here the error dynamics are advanced by the implicit (backward) Euler step of
length ``h`` (the controller's period): at each call the stored prediction ``p`` of the
rate is corrected with the new measurement by solving

    e + h k1 phi1(e) + h^2 k2 phi2(e) = w - p        (unique: the left side is increasing)

(``e = 0`` with ``h^2 k2 phi2 = w - p`` when ``|w - p| <= h^2 k2 mu1^2 / 2``: the set-valued
sign), giving ``d_hat = q + h k2 phi2`` (``q`` the stored estimate) and ``w_hat = w - e``; the
law uses this ``d_hat``; the prediction for the next call is ``w_hat + h (v + d_hat)``. The
states ``(p, q)`` advance through the engine's update ``xc += h dxc`` with
``dxc = (v + d_hat + k1 phi1 + h k2 phi2, k2 phi2)``, which *is* that step. In terms of the
errors it is exactly the implicit Euler step of the continuous error dynamics (with the
disturbance averaged over the step). ``h`` is packed into the parameters: a flight sets it
to its own controller period (:meth:`~fxtquad.control.base.Controller.with_period`).

Units: the states are ``what_*`` [m/s, rad/s] (the prediction ``p``) and the estimates
``dhat_*`` [N, N m] (``q``, scaled by the nominal mass or inertia), then the lagged input
``ubar_1..4`` of the input model (:data:`fxtquad.control.observer.IM`).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_function, jit_helper
from ..params import segments, tunable
from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA
from ._common import M
from .observer import CHANNELS, DHAT_NAMES, IM, RATE_INDEX, applied_input, input_model_vector, model_accelerations

_P = dict(gt=0, allow_inf_nan=False)

#: ``K = max over beta of F(beta)``, ``F(beta) = int_R g(|beta s| e^-s) ds`` with
#: ``g(Z) = 2 rho / (1 + 3 rho^2)``, ``Z = rho + rho^3`` (docs/observer.md); recomputed by
#: :func:`worst_case_constant` (the tests check both agree).
WORST_CASE_CONSTANT = 4.03229228076090
#: The same maximum for an observer that starts on the measurement (``e1 = 0``) and any
#: disturbance error (a step): ``max over beta of int_0^inf g(beta tau e^-tau) dtau``.
STEP_CONSTANT = 3.51793401444496
#: Most Newton iterations of the implicit step (from an upper bound it converges
#: monotonically and quadratically: 5-8 iterations at double precision are measured).
NEWTON_MAX = 40

#: Declared states of the fixed-time observer: rate predictions, estimates (N, N m), lagged input.
STATE_NAMES = (tuple(f"what_{c}" for c in CHANNELS) + DHAT_NAMES + tuple(f"ubar_{i}" for i in range(1, 5)))
#: Offsets within its states.
SF = segments("FxoStates", [("what", 6), ("dhat", 6), ("ubar", 4)])


class FxoGains(BaseModel):
    """Gains of the fixed-time disturbance observer (defaults defined here only).

    Parameters
    ----------
    fxo_time_pos : float
        Settling-time bound T of the x, y, z estimates [s]: after T the estimate of a
        constant disturbance is exact, from every initial estimation error (module docstring).
    fxo_time_att : float
        Same for roll, pitch, yaw [s].
    fxo_eps_vel : float
        Velocity error where the injection turns from ``sig^(1/2)`` to ``sig^(3/2)`` [m/s].
    fxo_eps_rate : float
        Same for angular-rate errors [rad/s].
    fxo_period : float
        Control period h the implicit step is built for [s], where no flight sets it: a
        flight replaces it with its own controller period (``1/[controller] rate``, or dt)
        unless it is given, and refuses a given one that differs; ``compute()`` outside a
        flight and ``export-c`` use it as it is.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    fxo_time_pos: float = Field(0.3, **_P, json_schema_extra=tunable(0.03, 3.0))
    fxo_time_att: float = Field(0.3, **_P, json_schema_extra=tunable(0.03, 3.0))
    fxo_eps_vel: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))
    fxo_eps_rate: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))
    fxo_period: float = Field(1e-3, gt=0, le=1.0, allow_inf_nan=False, json_schema_extra={"tune": False})


_GROUP_KEYS = ("a1", "a2", "b0", "b1", "b2", "c0", "c1", "c2", "c3", "c4", "h", "inv_h2")
#: Layout of the observer's parameter block: per group (pos, att) ``k1 mu1``, ``k1 mu2``
#: (the first injection), ``k2 mu1^2/2``, ``2 k2 mu1 mu2``, ``3/2 k2 mu2^2`` (the second), the
#: coefficients of the implicit step in ``sqrt|e|`` (:func:`implicit_step`), h and 1/h^2;
#: then the input model (:data:`fxtquad.control.observer.IM`).
FD = segments("FxoLayout", [(f"{grp}_{k}", 1) for grp in ("pos", "att") for k in _GROUP_KEYS]
              + [("model", IM.size)])
#: Offsets of a group's entries from its first.
FC = segments("FxoGroup", [(k, 1) for k in _GROUP_KEYS])


def fxo_gains_of(gains) -> FxoGains:
    """The :class:`FxoGains` part of a gains model that includes its fields."""
    return FxoGains.model_construct(**{k: getattr(gains, k) for k in FxoGains.model_fields})


def injection_gains(time: float, eps: float) -> tuple[float, float]:
    """``(mu1, mu2)`` of the injections for the settling bound ``time`` [s] and width ``eps``."""
    return WORST_CASE_CONSTANT * math.sqrt(eps) / time, WORST_CASE_CONSTANT / (time * math.sqrt(eps))


def fxo_vector(gains: FxoGains, vehicle, clip: bool = False) -> np.ndarray:
    """The observer's parameter block, in :data:`FD` order, for the nominal ``vehicle``.

    ``clip``: see :func:`fxtquad.control.observer.input_model_vector`.
    """
    p = np.zeros(FD.size)
    h = gains.fxo_period
    for grp, time, eps in (("pos", gains.fxo_time_pos, gains.fxo_eps_vel),
                           ("att", gains.fxo_time_att, gains.fxo_eps_rate)):
        m1, m2 = injection_gains(time, eps)
        b0, b1, b2 = 0.5 * m1 * m1, 2.0 * m1 * m2, 1.5 * m2 * m2  # k2 = 1
        vals = {"a1": 2.0 * m1, "a2": 2.0 * m2, "b0": b0, "b1": b1, "b2": b2,  # k1 = 2
                "c0": h * h * b0, "c1": 2.0 * h * m1, "c2": 1.0 + h * h * b1, "c3": 2.0 * h * m2, "c4": h * h * b2,
                "h": h, "inv_h2": 1.0 / (h * h)}
        for k in _GROUP_KEYS:
            p[getattr(FD, f"{grp}_{k}")] = vals[k]
    p[FD.model:] = input_model_vector(vehicle, clip)
    return p


@jit_helper
def implicit_step(innov, g, b):
    """One channel's implicit Euler correction (module docstring) for the innovation ``w - p``.

    ``g[b + FC.<key>]`` holds the group's coefficients. Solves
    ``e + h k1 phi1(e) + h^2 k2 phi2(e) = innov`` for ``e``: with ``x = sqrt|e|`` the left side
    is ``sign(e) (c4 x^4 + c3 x^3 + c2 x^2 + c1 x + c0)``, increasing in ``x``; ``|innov| <= c0``
    gives ``e = 0`` and the selection ``h^2 k2 phi2 = innov`` of the sign.

    Returns
    -------
    e, f1, f2 : float
        The corrected error ``w - w_hat``, ``k1 phi1(e)`` and ``k2 phi2(e)`` (the selection at 0).
    """
    c0 = g[b + FC.c0]
    mag = abs(innov)
    if not mag > c0:
        return 0.0, 0.0, innov * g[b + FC.inv_h2]
    rest = mag - c0
    c1 = g[b + FC.c1]
    c2 = g[b + FC.c2]
    c3 = g[b + FC.c3]
    c4 = g[b + FC.c4]
    # each term alone bounds the root from above; from there Newton on the convex,
    # increasing polynomial decreases monotonically to the root
    x = min(min(rest / c1, math.sqrt(rest / c2)), math.sqrt(math.sqrt(rest / c4)))
    for _ in range(NEWTON_MAX):
        val = (((c4 * x + c3) * x + c2) * x + c1) * x - rest
        slope = ((4.0 * c4 * x + 3.0 * c3) * x + 2.0 * c2) * x + c1
        nxt = x - val / slope
        if not nxt < x:
            break
        x = nxt
    sgn = 1.0 if innov > 0.0 else -1.0
    r = x * x
    f1 = sgn * x * (g[b + FC.a1] + g[b + FC.a2] * r)  # k1 phi1(e), e = sgn x^2
    f2 = sgn * (g[b + FC.b0] + (g[b + FC.b1] + g[b + FC.b2] * r) * r)  # k2 phi2(e)
    return sgn * r, f1, f2


@jit_function
def fxo_channel(w, p, q, s, inv_s, g, b):
    """One channel's correction: ``(D_hat, dp_partial, dq)`` from the measured rate ``w``.

    ``p`` the stored rate prediction, ``q`` the stored estimate [N or N m], ``s`` the mass
    or inertia. ``D_hat = q + s h k2 phi2`` is the corrected estimate; ``dq = s k2 phi2`` and
    ``dp_partial = D_hat / s + k1 phi1 + h k2 phi2`` are the state rates (the model
    acceleration is added to ``dp`` once the law's input is known: :func:`fxo_predict`).
    """
    _, f1, f2 = implicit_step(w - p, g, b)
    dq = s * f2
    dh = q + g[b + FC.h] * dq
    return dh, dh * inv_s + f1 + g[b + FC.h] * f2, dq


@jit_function
def fxo_correct(x, xc, g, pf, xo, dxc):
    """Correct all six channels with the measured rates (first half of the kernel's observer).

    ``xc[xo:]`` the observer's states (:data:`SF`), ``g[pf:]`` its block (:data:`FD`).
    Writes the observer's ``dxc`` but for the model accelerations and returns the six
    corrected estimates ``(Fx, Fy, Fz, Mx, My, Mz)`` [N, N m] the law subtracts.
    """
    ow = xo + SF.what
    od = xo + SF.dhat
    bp = pf + FD.pos_a1
    ba = pf + FD.att_a1
    pm = pf + FD.model
    mass = g[M.m]
    im = g[pm + IM.inv_m]
    d0, dxc[ow], dxc[od] = fxo_channel(x[DX], xc[ow], xc[od], mass, im, g, bp)
    d1, dxc[ow + 1], dxc[od + 1] = fxo_channel(x[DY], xc[ow + 1], xc[od + 1], mass, im, g, bp)
    d2, dxc[ow + 2], dxc[od + 2] = fxo_channel(x[DZ], xc[ow + 2], xc[od + 2], mass, im, g, bp)
    d3, dxc[ow + 3], dxc[od + 3] = fxo_channel(x[DPHI], xc[ow + 3], xc[od + 3], g[M.Jx], g[pm + IM.inv_jx], g, ba)
    d4, dxc[ow + 4], dxc[od + 4] = fxo_channel(x[DTHETA], xc[ow + 4], xc[od + 4], g[M.Jy], g[pm + IM.inv_jy], g, ba)
    d5, dxc[ow + 5], dxc[od + 5] = fxo_channel(x[DPSI], xc[ow + 5], xc[od + 5], g[M.Jz], g[pm + IM.inv_jz], g, ba)
    return d0, d1, d2, d3, d4, d5


@jit_function
def fxo_predict(x, xc, g, pf, xo, u, dxc):
    """Second half: the model accelerations of the input ``u`` the law commands, into ``dxc``."""
    pm = pf + FD.model
    ow = xo + SF.what
    ob = xo + SF.ubar
    a0, a1, a2, a3, db0, db1, db2, db3 = applied_input(u[0], u[1], u[2], u[3], xc[ob], xc[ob + 1], xc[ob + 2],
                                                       xc[ob + 3], g, pm)
    mx, my, mz, mphi, mth, mpsi = model_accelerations(x[PHI], x[THETA], x[PSI], x[DPHI], x[DTHETA], x[DPSI],
                                                      a0, a1, a2, a3, g, pm)
    dxc[ow] = dxc[ow] + mx
    dxc[ow + 1] = dxc[ow + 1] + my
    dxc[ow + 2] = dxc[ow + 2] + mz
    dxc[ow + 3] = dxc[ow + 3] + mphi
    dxc[ow + 4] = dxc[ow + 4] + mth
    dxc[ow + 5] = dxc[ow + 5] + mpsi
    dxc[ob] = db0
    dxc[ob + 1] = db1
    dxc[ob + 2] = db2
    dxc[ob + 3] = db3


def fxo_initial_state(x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """The observer's states at t = 0: rates as measured, no disturbance, input at rest at ``u0``."""
    xo = np.zeros(SF.size)
    xo[SF.what:SF.what + 6] = [x0[i] for i in RATE_INDEX]
    xo[SF.ubar:SF.ubar + 4] = u0
    return xo


# --- the bound ------------------------------------------------------------------------------
def _rho(z: float) -> float:
    """The root ``rho >= 0`` of ``rho + rho^3 = |z|`` (Cardano's one real root, ``c - 1/(3c)``).

    ``c = cbrt(q + sqrt(q^2 + 1/27))``, ``q = |z|/2``; the second cube root of Cardano's
    formula is ``-1/(3c)`` (their product is ``-1/3``), which avoids its cancellation.
    """
    q = 0.5 * abs(z)
    if q == 0.0:
        return 0.0
    c = float(np.cbrt(q + math.sqrt(q * q + 1.0 / 27.0)))
    r = c - 1.0 / (3.0 * c)
    for _ in range(2):  # Newton polishes the small roots, where c - 1/(3c) cancels
        r -= (r + r * r * r - 2.0 * q) / (1.0 + 3.0 * r * r)
    return r


def scaled_rate(z: float) -> float:
    """``g(Z) = 2 rho / (1 + 3 rho^2)``, ``rho + rho^3 = |Z|``: ``1/phi1'`` in units of ``1/sqrt(mu1 mu2)``."""
    r = _rho(z)
    return 2.0 * r / (1.0 + 3.0 * r * r)


def _quad(f, a, b, points=()):
    import warnings

    from scipy import integrate

    pts = sorted(p for p in points if a < p < b)
    with warnings.catch_warnings():  # the requested 1e-11 is below what roundoff lets quad certify
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        return integrate.quad(f, a, b, points=pts or None, limit=400, epsabs=1e-13, epsrel=1e-11)[0]


def worst_case_integral(beta: float) -> float:
    """``F(beta) = int_R g(|beta s| e^-s) ds`` (docs/observer.md): every trajectory's scaled time is below it."""
    f = lambda s: scaled_rate(beta * abs(s) * math.exp(-s))  # noqa: E731
    return _quad(f, -60.0, 0.0) + _quad(f, 0.0, 60.0, (1.0,))


def worst_case_constant() -> tuple[float, float]:
    """``(K, beta*)``: the maximum of :func:`worst_case_integral` and where it is reached."""
    from scipy import optimize

    res = optimize.minimize_scalar(lambda lb: -worst_case_integral(10.0 ** lb), bounds=(-2.0, 3.0),
                                   method="bounded", options={"xatol": 1e-10})
    return -res.fun, 10.0 ** res.x


def settling_bound(gains: FxoGains | None = None, channel: str = "pos") -> float:
    """Worst-case settling time [s] of the continuous-time estimate of a constant disturbance.

    ``K / sqrt(mu1 mu2)`` over every initial error: by construction of the gains
    (:func:`injection_gains`) it is the asked ``fxo_time_pos`` / ``fxo_time_att``.
    """
    gn = gains or FxoGains()
    time, eps = (gn.fxo_time_pos, gn.fxo_eps_vel) if channel == "pos" else (gn.fxo_time_att, gn.fxo_eps_rate)
    m1, m2 = injection_gains(time, eps)
    return WORST_CASE_CONSTANT / math.sqrt(m1 * m2)


def settling_time(rate_error: float, disturbance_error: float, gains: FxoGains | None = None,
                  channel: str = "pos") -> float:
    """Exact continuous-time settling time [s] from one initial error (constant disturbance).

    ``T = int_0^inf dtau / phi1'(e1(tau))`` along ``zeta(tau) = exp(A tau) zeta0``
    (module docstring), for the initial ``e1 = w - w_hat`` [m/s or rad/s] and
    ``e2 = d - d_hat`` [m/s^2 or rad/s^2].
    """
    gn = gains or FxoGains()
    time, eps = (gn.fxo_time_pos, gn.fxo_eps_vel) if channel == "pos" else (gn.fxo_time_att, gn.fxo_eps_rate)
    m1, m2 = injection_gains(time, eps)
    r = math.sqrt(abs(rate_error))
    z1 = math.copysign(m1 * r + m2 * r ** 3, rate_error)
    a, b = z1, disturbance_error - z1  # zeta1(tau) = e^-tau (a + b tau)
    z0 = m1 * math.sqrt(eps)  # phi1 = z0 (rho + rho^3), rho = sqrt(|e1| / eps)
    f = lambda tau: scaled_rate(math.exp(-tau) * (a + b * tau) / z0)  # noqa: E731
    points = [1.0 - a / b, -a / b] if b != 0.0 else []
    top = 60.0 + 2.0 * math.log1p(abs(a / z0) + abs(b / z0))
    return _quad(f, 0.0, top, points) / math.sqrt(m1 * m2)
