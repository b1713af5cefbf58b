"""``fxt-ibs`` and ``fxt-bs``: well-posed fixed-time (integral) backstepping.

Structure as in the paper (altitude -> horizontal virtual controls -> inverse
solution -> attitude), each channel a chain of errors driven by the smooth
fixed-time term

    Phi(z) = k1 sig_eps(z)^(1/2) + k2 sig_eps(z)^(3/2),
    sig_eps(z)^a = z (z^2 + eps^2)^((a-1)/2)

which equals ``k1 sig(z)^1/2 + k2 sig(z)^3/2`` for |z| >> eps, is linear with slope
``k1/sqrt(eps)`` near zero, and has finite first and second derivatives everywhere
(no division by an error; exponents 1/2, 3/2 make every power a square root).

Channel with integral action (``fxt-ibs``), for a second-order channel
``y'' = v`` with reference y_r and error ``e = y_r - y`` (declared state xi)::

    z0 = xi,                          xi' = w e     (w = 1 while |e| <= band, else 0)
    z1 = e + Phi0(z0)                               # e is the virtual control of xi
    alpha = y_r' + w (Phi0'(z0) e + z0) + Phi1(z1)  # desired rate, with cross term z0
    z2 = alpha - y'
    v  = alpha' + z1/lambda + Phi2(z2)              # alpha' analytic (Phi'' finite)

With V = (z0^2 + z1^2 + lambda z2^2)/2 the cross terms cancel and
``V' = -w z0 Phi0(z0) - z1 Phi1(z1) - lambda z2 Phi2(z2)``, so by Lemma 1 (eq. 3, v3 = 4)
every channel reaches the eps-neighbourhood of zero before T_max (docs/fxt-ibs.md
gives the bound for the default gains, :func:`settling_bound` computes it). At
steady state xi' = e = 0: a constant disturbance is rejected (integral action).
lambda = 1/cross_pos for the position chains, 1 for the attitude chains.
``fxt-bs`` drops stage 0 (z1 = e): the paper's "without integral" case.

Attitude references: desired roll and pitch come from the inverse solution; their
first two derivatives are taken from a declared second-order command filter (the
paper's suggested "instruction filter"), state (phi_f, dphi_f, theta_f, dtheta_f).
Yaw uses the reference's analytic yaw rate and acceleration.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller, jit_function, jit_helper
from ._common import M, MODEL_SIZE, thrust_and_attitude, wrap
from ..params import field_layout, segments, tunable
from .base import KernelController

_P = dict(gt=0, allow_inf_nan=False)


class FxtGains(BaseModel):
    """Gains of fxt-ibs / fxt-bs (defaults defined here only).

    For each channel group (horizontal position, altitude, roll/pitch, yaw): ``k1``
    (sig^1/2 term) and ``k2`` (sig^3/2 term) of stages 1 and 2, and ``ki1``, ``ki2``
    of the integral stage 0. ``eps`` is the smoothing width [m for position, rad for
    angles]. Command filter: natural frequency ``filter_wn`` [rad/s], damping
    ``filter_zeta``. ``tilt_max`` [rad] and ``fz_min`` [m/s^2] bound the inverse solution.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    integral: bool = True
    k1_xy: float = Field(2.5, **_P, json_schema_extra=tunable(0.1, 30.0))
    k2_xy: float = Field(0.1, **_P, json_schema_extra=tunable(0.005, 10.0))
    ki1_xy: float = Field(0.5, **_P, json_schema_extra=tunable(0.01, 10.0))
    ki2_xy: float = Field(0.5, **_P, json_schema_extra=tunable(0.01, 10.0))
    k1_z: float = Field(2.5, **_P, json_schema_extra=tunable(0.1, 30.0))
    k2_z: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 10.0))
    ki1_z: float = Field(0.5, **_P, json_schema_extra=tunable(0.01, 10.0))
    ki2_z: float = Field(0.5, **_P, json_schema_extra=tunable(0.01, 10.0))
    k1_att: float = Field(8.0, **_P, json_schema_extra=tunable(0.5, 200.0))
    k2_att: float = Field(8.0, **_P, json_schema_extra=tunable(0.5, 200.0))
    ki1_att: float = Field(1.0, **_P, json_schema_extra=tunable(0.01, 30.0))
    ki2_att: float = Field(1.0, **_P, json_schema_extra=tunable(0.01, 30.0))
    k1_yaw: float = Field(3.0, **_P, json_schema_extra=tunable(0.2, 100.0))
    k2_yaw: float = Field(3.0, **_P, json_schema_extra=tunable(0.2, 100.0))
    ki1_yaw: float = Field(1.0, **_P, json_schema_extra=tunable(0.01, 30.0))
    ki2_yaw: float = Field(1.0, **_P, json_schema_extra=tunable(0.01, 30.0))
    eps_pos: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))
    eps_att: float = Field(0.01, **_P, json_schema_extra=tunable(0.001, 0.1))
    filter_wn: float = Field(60.0, **_P, json_schema_extra=tunable(5.0, 300.0))
    filter_zeta: float = Field(0.9, **_P, json_schema_extra=tunable(0.4, 1.5, log=False))
    tilt_max: float = Field(math.radians(70.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(0.17, 1.4, log=False, limit=True))
    fz_min: float = Field(0.5, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 5.0, limit=True))
    band_pos: float = Field(0.5, **_P,
                            json_schema_extra=tunable(0.05, 5.0))  # m: integrate position errors only inside this band
    band_att: float = Field(0.1, **_P, json_schema_extra=tunable(0.01, 1.0))  # rad: same for attitude errors
    cross_pos: float = Field(0.1, **_P, json_schema_extra=tunable(0.01, 3.0))  # 1/lambda of the position chains [1/s^2]


#: Index of each gain in the packed parameters (after the model block), from FxtGains's fields.
G = field_layout(FxtGains, MODEL_SIZE)


@jit_helper
def fxt_phi(z, k1, k2, eps):
    """Phi(z) = k1 sig_eps^(1/2) + k2 sig_eps^(3/2) and its first two derivatives."""
    q = z * z + eps * eps
    r = math.sqrt(math.sqrt(q))  # q^(1/4)
    z2 = z * z
    # sig^(1/2): f = z q^-1/4 ; sig^(3/2): f = z q^1/4
    fa = z / r
    dfa = (1.0 - 0.5 * z2 / q) / r
    ddfa = (-1.5 * z + 1.25 * z2 * z / q) / (q * r)
    fb = z * r
    dfb = r * (1.0 + 0.5 * z2 / q)
    ddfb = r * (1.5 * z - 0.75 * z2 * z / q) / q
    return k1 * fa + k2 * fb, k1 * dfa + k2 * dfb, k1 * ddfa + k2 * ddfb


@jit_function
def fxt_channel(e, de, acc_ref, xi, k1, k2, ki1, ki2, eps, integral, band, cross):
    """One backstepping chain (module docstring): desired second derivative and xi'.

    ``cross`` = 1/lambda weighs the backstepping cross term: with
    V = (z0^2 + z1^2 + lambda z2^2)/2 the last stage is v = alpha' + z1/lambda + Phi2(z2).

    The integral stage is active (w = 1) only while |e| <= band (conditional
    integration); with w = 0 the chain is exactly the two-stage ``fxt-bs`` chain
    around the frozen offset Phi0(xi), and V' = -w z0 Phi0 - z1 Phi1 - z2 Phi2 either way.
    """
    w = 1.0 if (integral and abs(e) <= band) else 0.0
    if integral:
        p0, dp0, ddp0 = fxt_phi(xi, ki1, ki2, eps)
        z1 = e + p0
        dz1 = de + dp0 * w * e
        extra = w * (dp0 * e + xi)
        dextra = w * (ddp0 * e * e + dp0 * de + e)
    else:
        z1 = e
        dz1 = de
        extra = 0.0
        dextra = 0.0
    p1, dp1, _ = fxt_phi(z1, k1, k2, eps)
    z2 = de + extra + p1  # alpha - y'
    p2, _, _ = fxt_phi(z2, k1, k2, eps)
    return acc_ref + dextra + dp1 * dz1 + cross * z1 + p2, w * e


#: Names of the controller states: the integrals (integral action only), then the command filter.
_INTEGRALS = ("int_ex", "int_ey", "int_ez", "int_ephi", "int_etheta", "int_epsi")
_FILTER_STATES = ("phi_f", "dphi_f", "theta_f", "dtheta_f")


def state_layout(integral: bool, *blocks, name: str = "FxtStates"):
    """The controller-state layout of an fxt law and its state names, declared once.

    Parameters
    ----------
    integral : bool
        With the six integrals first (``fxt-ibs``) or without them (``fxt-bs``: the block
        ``integral`` has length 0).
    *blocks : (str, tuple of str)
        Further blocks after the command filter (the observer of the ``-do`` laws).
    name : str
        Name of the layout type.

    Returns
    -------
    layout : namedtuple
        ``layout.integral``, ``layout.filter``, ``layout.<block>``: first index of each
        block; ``layout.size`` the state size.
    names : tuple of str
        The state names, in layout order.
    """
    parts = (("integral", _INTEGRALS if integral else ()), ("filter", _FILTER_STATES)) + tuple(blocks)
    return segments(name, [(b, len(n)) for b, n in parts]), tuple(n for _, ns in parts for n in ns)


#: State layouts of fxt-ibs (with integrals) and fxt-bs (without): the kernels pick by the gains.
IBS, _ = state_layout(True)
BS, _ = state_layout(False)


@jit_function
def fxt_law(x, xc, r, g, dax, day, daz, dm1, dm2, dm3, u, dxc, aux):
    """The fxt-ibs / fxt-bs law (module docstring): writes ``u``, ``aux`` and its states' ``dxc``.

    ``dax, day, daz`` [m/s^2] are subtracted from the position chains' virtual controls
    (before the inverse solution), ``dm1, dm2, dm3`` [N m] from the demanded moments: a
    disturbance estimate (the ``-do`` laws), or zeros (the plain law: ``v - 0.0`` is
    ``v`` exactly, so the plain law's numbers do not move). State: :data:`IBS` or :data:`BS`.
    """
    integral = g[G.integral] > 0.5
    o = IBS.filter if integral else BS.filter  # offset of the command-filter states
    epsp = g[G.eps_pos]
    epsa = g[G.eps_att]
    ex = r[REF.x] - x[X]
    ey = r[REF.y] - x[Y]
    ez = r[REF.z] - x[Z]
    xi0 = xc[IBS.integral] if integral else 0.0
    xi1 = xc[IBS.integral + 1] if integral else 0.0
    xi2 = xc[IBS.integral + 2] if integral else 0.0
    cp = g[G.cross_pos]
    bp = g[G.band_pos]
    ba = g[G.band_att]
    ax, dxi0 = fxt_channel(ex, r[REF.vx] - x[DX], r[REF.ax], xi0, g[G.k1_xy], g[G.k2_xy], g[G.ki1_xy], g[G.ki2_xy], epsp,
                           integral, bp, cp)
    ay, dxi1 = fxt_channel(ey, r[REF.vy] - x[DY], r[REF.ay], xi1, g[G.k1_xy], g[G.k2_xy], g[G.ki1_xy], g[G.ki2_xy], epsp,
                           integral, bp, cp)
    az, dxi2 = fxt_channel(ez, r[REF.vz] - x[DZ], r[REF.az], xi2, g[G.k1_z], g[G.k2_z], g[G.ki1_z], g[G.ki2_z], epsp,
                           integral, bp, cp)
    ax = ax - dax
    ay = ay - day
    az = az - daz
    psi_d = r[REF.yaw]
    u1, phi_d, theta_d = thrust_and_attitude(ax, ay, az, psi_d, x[PHI], x[THETA], g[M.m], g[M.g],
                                             g[G.tilt_max], g[G.fz_min])
    # command filter on the desired roll and pitch
    wn = g[G.filter_wn]
    zw = 2.0 * g[G.filter_zeta] * wn
    phi_f = xc[o]
    dphi_f = xc[o + 1]
    th_f = xc[o + 2]
    dth_f = xc[o + 3]
    ddphi_f = wn * wn * (phi_d - phi_f) - zw * dphi_f
    ddth_f = wn * wn * (theta_d - th_f) - zw * dth_f
    # attitude chains
    ephi = phi_f - x[PHI]
    eth = th_f - x[THETA]
    epsi = wrap(psi_d - x[PSI])
    xi3 = xc[IBS.integral + 3] if integral else 0.0
    xi4 = xc[IBS.integral + 4] if integral else 0.0
    xi5 = xc[IBS.integral + 5] if integral else 0.0
    vphi, dxi3 = fxt_channel(ephi, dphi_f - x[DPHI], ddphi_f, xi3, g[G.k1_att], g[G.k2_att], g[G.ki1_att], g[G.ki2_att],
                             epsa, integral, ba, 1.0)
    vth, dxi4 = fxt_channel(eth, dth_f - x[DTHETA], ddth_f, xi4, g[G.k1_att], g[G.k2_att], g[G.ki1_att], g[G.ki2_att],
                            epsa, integral, ba, 1.0)
    vpsi, dxi5 = fxt_channel(epsi, r[REF.yaw_rate] - x[DPSI], r[REF.yaw_acc], xi5, g[G.k1_yaw], g[G.k2_yaw], g[G.ki1_yaw], g[G.ki2_yaw],
                             epsa, integral, ba, 1.0)
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    u[0] = u1
    u[1] = (jx * vphi - dm1 - (jy - jz) * x[DTHETA] * x[DPSI]) / k
    u[2] = (jy * vth - dm2 - (jz - jx) * x[DPHI] * x[DPSI]) / k
    u[3] = (jz * vpsi - dm3 - (jx - jy) * x[DPHI] * x[DTHETA]) / k
    aux[0] = phi_d
    aux[1] = theta_d
    if integral:
        dxc[IBS.integral] = dxi0
        dxc[IBS.integral + 1] = dxi1
        dxc[IBS.integral + 2] = dxi2
        dxc[IBS.integral + 3] = dxi3
        dxc[IBS.integral + 4] = dxi4
        dxc[IBS.integral + 5] = dxi5
    dxc[o] = dphi_f
    dxc[o + 1] = ddphi_f
    dxc[o + 2] = dth_f
    dxc[o + 3] = ddth_f


@jit_controller
def fxt_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs / fxt-bs law (:func:`fxt_law`, nothing subtracted); state :data:`IBS` or :data:`BS`."""
    fxt_law(x, xc, r, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, u, dxc, aux)


class FxtIBS(KernelController):
    """Fixed-time integral backstepping (``fxt-ibs``; module docstring).

    Parameters
    ----------
    gains : FxtGains, optional
    """

    name = "fxt-ibs"
    kernel = staticmethod(fxt_kernel)
    gains_class = FxtGains
    _integral = True

    @classmethod
    def fixed_gains(cls) -> dict:
        """``integral``: True for the integral law, False for its ``-bs`` sibling."""
        return {"integral": cls._integral}

    def __init__(self, gains: FxtGains | None = None):
        self.gains = self.make_gains(gains).model_copy(update={"integral": self._integral})
        self.layout, self.state_names = state_layout(self._integral)

    def initial_state(self, x0, r0, vehicle):
        """Integrators at zero; the command filter starts at the desired attitude, at rest."""
        xc = np.zeros(self.state_size)
        _, _, aux = self.compute(0.0, x0, xc, r0, vehicle)
        xc[self.layout.filter] = aux[0]
        xc[self.layout.filter + 2] = aux[1]
        return xc


class FxtBS(FxtIBS):
    """``fxt-bs``: :class:`FxtIBS` without the integral stage (the paper's "without integral")."""

    name = "fxt-bs"
    _integral = False
    unused_gains = tuple(n for n in FxtGains.model_fields if n.startswith(("ki1_", "ki2_", "band_")))


def lemma1_tmax(k1: float, k2: float, n: int) -> float:
    """T_max of Lemma 1 (eq. 3, v3 = 4) for an n-stage chain with gains k1, k2 [s].

    With V = sum z_i^2 / 2 and V' = -sum z_i Phi(z_i): z sig_eps(z)^(1/2) >=
    2^(-1/4) |z|^(3/2) for |z| >= eps and z sig_eps(z)^(3/2) >= |z|^(5/2); with
    sum |z_i|^(3/2) >= (2V)^(3/4) and sum |z_i|^(5/2) >= n^(-1/4) (2V)^(5/4),
    V' <= -s V^(3/4) - d V^(5/4), s = 2^(1/2) k1, d = n^(-1/4) 2^(5/4) k2, and
    T_max = pi v3 / (2 sqrt(s d)) = 2 pi / sqrt(s d).
    """
    s = 2 ** 0.5 * k1
    d = n ** -0.25 * 2 ** 1.25 * k2
    return 2 * math.pi / math.sqrt(s * d)


def settling_bound(gains: FxtGains | None = None) -> dict:
    """Settling-time bounds of Lemma 1 for every channel group [s].

    ``fxt-bs``: each channel is a 2-stage chain, T = lemma1_tmax(k1, k2, 2).
    ``fxt-ibs``: with conditional integration a channel first runs the 2-stage chain
    until |e| <= band (T_reach = lemma1_tmax(k1, k2, 2)), then the 3-stage chain with
    min gains (T_int = lemma1_tmax(min(k1, ki1), min(k2, ki2), 3)); T = T_reach + T_int.
    The cascade bound ``position`` adds the slower of the roll/pitch and yaw bounds to
    the slower of the horizontal and altitude bounds (time-scale argument: docs/fxt-ibs.md).
    """
    gn = gains or FxtGains()

    def group(k1, k2, ki1, ki2, cross):
        # stage 2 in the weighted coordinate sqrt(lambda) z2 has gains k1 l^(1/4), k2 l^(-1/4)
        lam = 1.0 / cross
        k1s = min(k1, k1 * lam ** 0.25)
        k2s = min(k2, k2 * lam ** -0.25)
        t = lemma1_tmax(k1s, k2s, 2)
        if gn.integral:
            t += lemma1_tmax(min(k1s, ki1), min(k2s, ki2), 3)
        return t

    out = {"position_xy": group(gn.k1_xy, gn.k2_xy, gn.ki1_xy, gn.ki2_xy, gn.cross_pos),
           "altitude": group(gn.k1_z, gn.k2_z, gn.ki1_z, gn.ki2_z, gn.cross_pos),
           "attitude": group(gn.k1_att, gn.k2_att, gn.ki1_att, gn.ki2_att, 1.0),
           "yaw": group(gn.k1_yaw, gn.k2_yaw, gn.ki1_yaw, gn.ki2_yaw, 1.0)}
    out["position"] = max(out["position_xy"], out["altitude"]) + max(out["attitude"], out["yaw"])
    return out
