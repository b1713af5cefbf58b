"""A smooth extended state observer (ESO) of the lumped disturbance, and the input model of every observer.

Per channel (x, y, z, roll, pitch, yaw) the nominal model is ``y'' = v + d``: ``v`` the
acceleration the controller's own input produces on its nominal model (eq. 6, from the
*measured* attitude and rates and the input it applies), ``d`` everything else (external
force / m, torque / J, model error). From the measured rate ``w = y'`` the observer
estimates ``w``, ``d`` and ``d'`` (a third-order extended state observer)::

    e      = w - w_hat
    w_hat' = v + d_hat + 3 w0 psi(e)
    d_hat' = c_hat     + 3 w0^2 psi(e)
    c_hat' =               w0^3 psi(e)
    psi(e) = e (sqrt(eps) q^(-1/4) + q^(1/4) / sqrt(eps)) / 2,   q = e^2 + eps^2

``psi`` is ``(sig_eps^(1/2) + sig_eps^(3/2)) / 2`` in the regularised powers of fxt-ibs
(``sig_eps^a(e) = e q^((a-1)/2)``, finite with finite derivatives at e = 0), normalised so
that ``psi'(0) = 1`` and ``psi(e)/e >= 1`` everywhere: ``psi = e + psi_h(e)`` with
``e psi_h(e) >= 0``. So the observer is a linear ESO with a triple pole at ``-w0`` plus a
sector term growing like ``|e|^(3/2)``; its error decays exponentially, it is not
fixed-time (the uniform differentiators of Cruz-Zavala, Moreno & Fridman use the same two
powers in their first injection but ``phi1' phi1``, with a ``sign`` term, as the second:
that observer is :mod:`.fxo`).

Settling bound (docs/observer.md). In the scaled errors ``E = (e1, e2/w0, e3/w0^2)``
(``e2 = d - d_hat``, ``e3 = d' - c_hat``) and time ``s = w0 t`` the error dynamics are
``E' = A E - K psi_h(e1) + (0, 0, d''/w0^3)`` with ``A = [[-3,1,0],[-3,0,1],[-1,0,0]]``,
``K = (3, 3, 1)``. ``P = [[1,-1,1],[-1,2,-3],[1,-3,6]]`` satisfies ``P K = (1, 0, 0)`` and
``A'P + P A <= -P`` (the Kalman-Yakubovich-Popov certificate of the strictly positive-real
linear part, so the sector term only helps), hence ``V = E'P E`` obeys ``V' <= -w0 V`` for
every initial error and every odd ``psi_h`` with ``e psi_h(e) >= 0``, and
``|d - d_hat| <= sqrt(5 V) w0`` (``(P^-1)_22 = 5``). :func:`settling_bound` returns the
resulting time to enter a tolerance; :func:`residual_bound` the ultimate error for a
disturbance with bounded ``d''`` (a sine).

Units: the observer states are ``w_hat`` [m/s or rad/s], the disturbance estimate in force
or torque ``D_hat = s d_hat`` [N or N m] (``s`` = nominal mass or inertia) and its rate
[N/s or N m/s]: the logged ``dhat_*`` are states, in SI.

The nominal actuator lag (``Vehicle.actuators.time_constant`` of the controller's model) is
part of the input model: with ``tau > 0`` the applied input is the lagged command
``u_bar' = (u - u_bar)/tau`` (four more states), so the observer does not count the lag
as a disturbance (cancelling it would try to invert the lag).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_function, jit_helper, sincos
from ..actuators.motors import mix4, motor_forces4
from ..params import segments, tunable
from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA
from ._common import M

_P = dict(gt=0, allow_inf_nan=False)

#: Channels, in state order; translational channels first.
CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
#: Names of the logged disturbance estimates: force [N] world frame, then torque [N m]
#: (the result object logs every controller state of these names as a signal).
DHAT_NAMES = tuple(f"dhat_{c}" for c in CHANNELS)
#: The observer's declared states, in order: rate estimates, disturbance estimates (N, N m),
#: their rates (N/s, N m/s), the lagged input of the nominal actuator (eq. 5 inputs).
STATE_NAMES = (tuple(f"what_{c}" for c in CHANNELS) + DHAT_NAMES + tuple(f"dhat_rate_{c}" for c in CHANNELS)
               + tuple(f"ubar_{i}" for i in range(1, 5)))
#: Offsets within the observer's states.
S = segments("ObserverStates", [("what", 6), ("dhat", 6), ("rate", 6), ("ubar", 4)])
#: Measured rate of each channel in the eq. 7 state.
RATE_INDEX = (DX, DY, DZ, DPHI, DTHETA, DPSI)

#: Scaled Lyapunov matrix P of the error dynamics and (P^-1)_22, (P)_33 (module docstring).
LYAPUNOV_P = ((1.0, -1.0, 1.0), (-1.0, 2.0, -3.0), (1.0, -3.0, 6.0))
_PINV_22 = 5.0
_P_33 = 6.0


class ObserverGains(BaseModel):
    """Gains of the disturbance observer (defaults defined here only).

    Parameters
    ----------
    obs_bw_pos : float
        Linearised bandwidth w0 of the x, y, z channels [rad/s] (triple pole at -w0).
    obs_bw_att : float
        Linearised bandwidth w0 of the roll, pitch, yaw channels [rad/s].
    obs_eps_vel : float
        Regularisation width of the injection on velocity errors [m/s]: linear below it,
        ``|e|^(3/2)`` growth above.
    obs_eps_rate : float
        Same for angular-rate errors [rad/s].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    obs_bw_pos: float = Field(30.0, **_P, json_schema_extra=tunable(3.0, 300.0))
    obs_bw_att: float = Field(60.0, **_P, json_schema_extra=tunable(5.0, 500.0))
    obs_eps_vel: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))
    obs_eps_rate: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))


#: The nominal input model every observer block ends with: 1/m, 1/Jx, 1/Jy, 1/Jz [1/kg, 1/(kg m^2)],
#: 1/tau of the motor lag [1/s] (0: no lag), ``clip`` (1.0: the command is first clipped to the
#: nominal motors' limits, for a law that does not allocate itself), those limits [N] and the arm l [m].
IM = segments("InputModel", [("inv_m", 1), ("inv_jx", 1), ("inv_jy", 1), ("inv_jz", 1), ("inv_tau", 1),
                             ("clip", 1), ("force_min", 1), ("force_max", 1), ("l", 1)])

_GROUP_KEYS = ("l1", "l2", "l3", "ka", "kb", "eps")
#: Layout of the observer's parameter block: per group (pos, att) the injection gains
#: 3 w0, 3 w0^2, w0^3 and the injection's ka, kb, eps; then the input model (:data:`IM`).
OD = segments("ObserverLayout", [(f"{grp}_{k}", 1) for grp in ("pos", "att") for k in _GROUP_KEYS]
              + [("model", IM.size)])


def input_model_vector(vehicle, clip: bool) -> np.ndarray:
    """The input-model block (:data:`IM`) of the nominal ``vehicle``.

    ``clip``: clip the command to the nominal motors' limits before it drives the model
    (a law without allocation, whose commands the motors may cut; the cut is then not
    mistaken for a disturbance). Without limits the clip is off whatever ``clip`` says.
    """
    p = np.zeros(IM.size)
    p[IM.inv_m] = 1.0 / vehicle.m
    p[IM.inv_jx] = 1.0 / vehicle.Jx
    p[IM.inv_jy] = 1.0 / vehicle.Jy
    p[IM.inv_jz] = 1.0 / vehicle.Jz
    tau = vehicle.actuators.time_constant
    p[IM.inv_tau] = 1.0 / tau if tau > 0 else 0.0
    limited = vehicle.actuators.limited
    p[IM.clip] = 1.0 if (clip and limited) else 0.0
    p[IM.force_min] = float(vehicle.force_floor) if limited else -math.inf
    p[IM.force_max] = float(vehicle.force_limit) if limited else math.inf
    p[IM.l] = vehicle.l
    return p


def observer_gains_of(gains) -> ObserverGains:
    """The :class:`ObserverGains` part of a gains model that includes its fields."""
    return ObserverGains.model_construct(**{k: getattr(gains, k) for k in ObserverGains.model_fields})


def observer_vector(gains: ObserverGains, vehicle, clip: bool = False) -> np.ndarray:
    """The observer's parameter block, in :data:`OD` order, for the nominal ``vehicle``.

    ``clip``: see :func:`input_model_vector`.
    """
    p = np.zeros(OD.size)
    for grp, w0, eps in (("pos", gains.obs_bw_pos, gains.obs_eps_vel), ("att", gains.obs_bw_att, gains.obs_eps_rate)):
        vals = {"l1": 3.0 * w0, "l2": 3.0 * w0 * w0, "l3": w0 ** 3, "ka": 0.5 * math.sqrt(eps),
                "kb": 0.5 / math.sqrt(eps), "eps": eps}
        for k in _GROUP_KEYS:
            p[getattr(OD, f"{grp}_{k}")] = vals[k]
    p[OD.model:] = input_model_vector(vehicle, clip)
    return p


@jit_helper
def injection(e, ka, kb, eps):
    """``psi(e) = e (ka q^(-1/4) + kb q^(1/4))``, ``q = e^2 + eps^2`` (module docstring); finite at 0."""
    r = math.sqrt(math.sqrt(e * e + eps * eps))
    return e * (ka / r + kb * r)


@jit_function
def eso_channel(e, v, dh, dr, s, inv_s, g, b):
    """One channel: ``(w_hat', D_hat', D_hat'')`` for rate error ``e``, model acceleration ``v``,
    disturbance estimate ``dh`` (force/torque) and its rate ``dr``; ``s`` the mass or inertia,
    ``g[b + ...]`` the group's gains (``b`` = ``OD.pos_l1`` or ``OD.att_l1`` plus the block offset).
    """
    psi = injection(e, g[b + 3], g[b + 4], g[b + 5])
    return v + dh * inv_s + g[b] * psi, dr + s * g[b + 1] * psi, s * g[b + 2] * psi


@jit_helper
def model_accelerations(phi, theta, psi, dphi, dtheta, dpsi, u0, u1, u2, u3, g, pm):
    """Nominal eq. 6 (corrected, E1) accelerations of the six channels for applied inputs u.

    Measured attitude [rad] and rates [rad/s]; the nominal model block at ``g[0:MODEL_SIZE]``,
    the input model (:data:`IM`) at ``g[pm:]``. Returns ``(ax, ay, az, aphi, atheta, apsi)``
    [m/s^2, rad/s^2].
    """
    sphi, cphi = sincos(phi)
    sth, cth = sincos(theta)
    spsi, cpsi = sincos(psi)
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    a = u0 * g[pm + IM.inv_m]
    ax = (cphi * sth * cpsi + sphi * spsi) * a
    ay = (cphi * sth * spsi - sphi * cpsi) * a
    az = cphi * cth * a - g[M.g]
    aphi = (k * u1 + dtheta * dpsi * (jy - jz)) * g[pm + IM.inv_jx]
    ath = (k * u2 + dphi * dpsi * (jz - jx)) * g[pm + IM.inv_jy]
    apsi = (k * u3 + dphi * dtheta * (jx - jy)) * g[pm + IM.inv_jz]
    return ax, ay, az, aphi, ath, apsi


@jit_helper
def feasible_input(u0, u1, u2, u3, g, pm):
    """The command as the nominal motors apply it (before their lag).

    Unchanged unless the input model clips (``g[pm + IM.clip]``) and a motor force of
    eq. 5 leaves ``[force_min, force_max]``: then the forces are clipped (as the motors
    do) and mixed back into eq. 5 inputs. Returns ``(u0, u1, u2, u3)``.
    """
    if g[pm + IM.clip] > 0.5:
        lo = g[pm + IM.force_min]
        hi = g[pm + IM.force_max]
        arm = g[pm + IM.l]
        f0, f1, f2, f3 = motor_forces4(u0, u1, u2, u3, arm)
        if min(min(f0, f1), min(f2, f3)) < lo or max(max(f0, f1), max(f2, f3)) > hi:
            return mix4(min(max(f0, lo), hi), min(max(f1, lo), hi), min(max(f2, lo), hi), min(max(f3, lo), hi),
                        arm)
    return u0, u1, u2, u3


@jit_helper
def applied_input(u0, u1, u2, u3, b0, b1, b2, b3, g, pm):
    """The input the nominal actuator applies and the lag states' rates.

    The command is first made feasible (:func:`feasible_input`); with ``1/tau =
    g[pm + IM.inv_tau] > 0`` the applied input is the lag state ``b`` and
    ``b' = (u - b)/tau``; with no lag it is the (feasible) command and ``b' = 0``.
    Returns ``(a0, a1, a2, a3, db0, db1, db2, db3)``.
    """
    c0, c1, c2, c3 = feasible_input(u0, u1, u2, u3, g, pm)
    itau = g[pm + IM.inv_tau]
    if itau > 0.0:
        return b0, b1, b2, b3, (c0 - b0) * itau, (c1 - b1) * itau, (c2 - b2) * itau, (c3 - b3) * itau
    return c0, c1, c2, c3, 0.0, 0.0, 0.0, 0.0


@jit_function
def eso_update(x, xc, g, po, xo, u, dxc):
    """The observer's state derivatives: ``dxc[xo:xo + S.size]`` (module docstring).

    ``x`` is the measured state, ``xc[xo:]`` the observer's states (:data:`S`), ``g[po:]``
    its parameter block (:data:`OD`) after the nominal model at ``g[0:MODEL_SIZE]``, ``u``
    the eq. 5 input the law commands (lagged by the nominal motor lag when it has one).
    """
    pm = po + OD.model
    a0, a1, a2, a3, db0, db1, db2, db3 = applied_input(u[0], u[1], u[2], u[3], xc[xo + S.ubar], xc[xo + S.ubar + 1],
                                                       xc[xo + S.ubar + 2], xc[xo + S.ubar + 3], g, pm)
    mx, my, mz, mphi, mth, mpsi = model_accelerations(x[PHI], x[THETA], x[PSI], x[DPHI], x[DTHETA], x[DPSI],
                                                      a0, a1, a2, a3, g, pm)
    ow = xo + S.what
    od = xo + S.dhat
    oc = xo + S.rate
    obp = po + OD.pos_l1  # group offsets
    oba = po + OD.att_l1
    mass = g[M.m]
    im = g[pm + IM.inv_m]
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    dxc[ow], dxc[od], dxc[oc] = eso_channel(x[DX] - xc[ow], mx, xc[od], xc[oc], mass, im, g, obp)
    dxc[ow + 1], dxc[od + 1], dxc[oc + 1] = eso_channel(x[DY] - xc[ow + 1], my, xc[od + 1], xc[oc + 1], mass, im,
                                                     g, obp)
    dxc[ow + 2], dxc[od + 2], dxc[oc + 2] = eso_channel(x[DZ] - xc[ow + 2], mz, xc[od + 2], xc[oc + 2], mass, im,
                                                     g, obp)
    dxc[ow + 3], dxc[od + 3], dxc[oc + 3] = eso_channel(x[DPHI] - xc[ow + 3], mphi, xc[od + 3], xc[oc + 3], jx,
                                                     g[pm + IM.inv_jx], g, oba)
    dxc[ow + 4], dxc[od + 4], dxc[oc + 4] = eso_channel(x[DTHETA] - xc[ow + 4], mth, xc[od + 4], xc[oc + 4], jy,
                                                     g[pm + IM.inv_jy], g, oba)
    dxc[ow + 5], dxc[od + 5], dxc[oc + 5] = eso_channel(x[DPSI] - xc[ow + 5], mpsi, xc[od + 5], xc[oc + 5], jz,
                                                     g[pm + IM.inv_jz], g, oba)
    dxc[xo + S.ubar] = db0
    dxc[xo + S.ubar + 1] = db1
    dxc[xo + S.ubar + 2] = db2
    dxc[xo + S.ubar + 3] = db3


def settling_bound(gains: ObserverGains | None = None, *, channel: str = "pos", rate_error: float = 0.0,
                   disturbance_error: float = 1.0, disturbance_rate_error: float = 0.0,
                   tolerance: float = 0.02) -> float:
    """Time [s] after which ``|d - d_hat| <= tolerance`` for a disturbance with ``d'' = 0``.

    Valid for constant and ramp disturbances and after each step (counting from the step),
    for every initial observer error (no region restriction): from ``V' <= -w0 V``
    (module docstring), ``|e2(t)| <= w0 sqrt(5 V0) exp(-w0 t / 2)``. It grows with
    ``ln(initial error / tolerance)``: the observer is exponential, not fixed-time. The
    default gains' "2 % of a step of any size in 0.338 s" is this bound with
    ``rate_error = disturbance_rate_error = 0`` and ``tolerance = 0.02 * disturbance_error``.

    Parameters
    ----------
    gains : ObserverGains, optional
    channel : {"pos", "att"}
        Which bandwidth applies.
    rate_error : float
        Largest initial ``|w - w_hat|`` [m/s or rad/s] (0 when the observer starts on the
        measurement, as the controllers' ``initial_state`` does).
    disturbance_error : float
        Largest initial ``|d - d_hat|`` [m/s^2 or rad/s^2] (the step size after a step).
    disturbance_rate_error : float
        Largest initial ``|d' - c_hat|`` [m/s^3 or rad/s^3].
    tolerance : float
        Accepted ``|d - d_hat|`` [same unit as ``disturbance_error``], > 0.

    Returns
    -------
    float
        The bound [s]; 0 when the start already satisfies it.
    """
    gn = gains or ObserverGains()
    w0 = gn.obs_bw_pos if channel == "pos" else gn.obs_bw_att
    v0 = _worst_v0(rate_error, disturbance_error / w0, disturbance_rate_error / w0 ** 2)
    amp = w0 * math.sqrt(_PINV_22 * v0)
    if amp <= tolerance:
        return 0.0
    return 2.0 * math.log(amp / tolerance) / w0


def residual_bound(gains: ObserverGains | None = None, *, channel: str = "pos", accel_max: float = 1.0) -> float:
    """Ultimate bound of ``|d - d_hat|`` for ``|d''| <= accel_max`` (e.g. a sine: ``(2 pi f)^2 A``).

    From ``V' <= -w0 V + 2 sqrt(6 V) |d''| / w0^2`` (scaled), ``sqrt(V)`` ends below
    ``2 sqrt(6) |d''|max / w0^3``, so ``|d - d_hat| <= 2 sqrt(30) |d''|max / w0^2`` [unit of d].
    """
    gn = gains or ObserverGains()
    w0 = gn.obs_bw_pos if channel == "pos" else gn.obs_bw_att
    return 2.0 * math.sqrt(_PINV_22 * _P_33) * accel_max / w0 ** 2


def polyakov_bound(a: float, b: float, p: float, q: float) -> float:
    """Polyakov's (IEEE TAC 57(8), 2012) fixed-time bound [s] of ``x' = -a sig(x)^p - b sig(x)^q``.

    ``1/(a (1 - p)) + 1/(b (q - 1))`` for ``0 < p < 1 < q``; for comparison (the regularised
    ESO is exponentially, not finitely, convergent near zero, so its own bound is
    :func:`settling_bound`; the fixed-time observer's is :func:`fxtquad.control.fxo.settling_bound`).
    """
    if not (a > 0 and b > 0 and 0 < p < 1 < q):
        raise ValueError("polyakov_bound needs a, b > 0 and 0 < p < 1 < q")
    return 1.0 / (a * (1.0 - p)) + 1.0 / (b * (q - 1.0))


def _worst_v0(e1: float, e2: float, e3: float) -> float:
    """Largest ``E' P E`` over the box ``|E_i| <= (e1, e2, e3)`` (a convex form: a corner)."""
    p = np.array(LYAPUNOV_P)
    best = 0.0
    for s1 in (-1.0, 1.0):
        for s3 in (-1.0, 1.0):
            v = np.array([s1 * e1, e2, s3 * e3])
            best = max(best, float(v @ p @ v))
    return best


def observer_initial_state(x0: np.ndarray, u0: np.ndarray) -> np.ndarray:
    """The observer's states at t = 0: rates as measured, no disturbance, input at rest at ``u0``."""
    xo = np.zeros(S.size)
    xo[S.what:S.what + 6] = [x0[i] for i in RATE_INDEX]
    xo[S.ubar:S.ubar + 4] = u0
    return xo
