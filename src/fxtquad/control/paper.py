"""The paper's controller, eqs. 10-78: ``paper-literal`` and ``paper-intended``.

Every channel (roll, pitch, yaw, altitude, x, y) follows the same printed pattern;
for the roll channel (eqs. 10-22), with e = x_1d - x_1 and I = int e dt::

    alpha_1 = x_1d' + (S(e) + e^4 + S(I) + I^4 + k e I) / e                (eq. 14)
    e_1     = alpha_1 - x_2                                                 (eq. 16)
    u_2     = (sgn(e_1)/e_1 + e_1^3 - alpha_1' + x_4 x_6 a_1) / b_1         (eq. 22)

``paper-literal`` takes every equation as printed (S = sgn, the sgn(e)/e terms,
the signs of eq. 22, eq. 78 dividing by sin(psi)); ``paper-intended`` applies the
fixes listed in docs/paper-errata.md (S = |.|, sgn(e)/e -> sgn(e), eq. 22's signs
as eqs. 35/48, eq. 78 without the division by sin psi). Both divide by the error
(eq. 14 cannot avoid it: the integral terms must be produced through e); the
smallest regularisation that makes the laws computable is used,
``1/v -> v/(v^2 + eps)`` with eps = 1e-6 (units of v squared), for every division
by a quantity that vanishes in normal flight (e, e_1, sin psi, cos(phi_d) sin psi, u1), and
``arcsin`` arguments are clipped to [-1, 1].

The paper does not say how alpha' or the desired-angle rates are obtained; here
each comes from a declared first-order filter (the paper's "instruction filter"),
``w' = (v - w)/tau`` and ``v' ~ (v - w)/tau``, tau = ``filter_tau``. The paper gives
no gains: all printed coefficients are 1 and the integral weights k default to 1.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller, jit_function, jit_helper, sincos
from ._common import M, MODEL_SIZE
from ..params import field_layout
from .base import KernelController


class PaperGains(BaseModel):
    """The few free constants of the paper's law (defaults defined here only).

    ``k`` is the integral weight of every channel (eqs. 11, 26, 39, 52, 65;
    [1/s^2]); ``eps`` the regularisation of 1/v; ``filter_tau`` [s] the time constant
    of the filters that supply alpha' and the desired-angle rates.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    literal: bool = True
    integral: bool = True
    k: float = Field(1.0, ge=0, allow_inf_nan=False)
    eps: float = Field(1e-6, gt=0, allow_inf_nan=False)
    filter_tau: float = Field(0.02, gt=0, allow_inf_nan=False)


#: Index of each gain in the packed parameters (after the model block), from PaperGains's fields.
G = field_layout(PaperGains, MODEL_SIZE)
# channel order in the state: roll, pitch, yaw, altitude, x, y
N_CH = 6


@jit_helper
def inv(v, eps):
    """Regularised 1/v = v / (v^2 + eps): finite at v = 0."""
    return v / (v * v + eps)


@jit_helper
def sgn(v):
    """sgn(v) with sgn(0) = 0."""
    return 1.0 if v > 0.0 else (-1.0 if v < 0.0 else 0.0)


@jit_helper
def first_stage(e, integ, yd_dot, k, literal, use_int, eps):
    """alpha of eqs. 14/29/42/55/68: yd' + (S(e) + e^4 + S(I) + I^4 + k e I)/e."""
    if literal:
        n = sgn(e) + e ** 4
        if use_int:
            n += sgn(integ) + integ ** 4 + k * e * integ
    else:
        n = abs(e) + e ** 4
        if use_int:
            n += abs(integ) + integ ** 4 + k * e * integ
    return yd_dot + n * inv(e, eps)


@jit_helper
def second_stage(e1, literal, eps):
    """The printed sgn(e1)/e1 + e1^3 (literal) or the intended sgn(e1) + e1^3."""
    if literal:
        return sgn(e1) * inv(e1, eps) + e1 ** 3
    return sgn(e1) + e1 ** 3


@jit_function
def channel(e, integ, yd_dot, y_dot, alpha_f, k, literal, use_int, eps, tau):
    """One printed channel: virtual-control error, filtered alpha' and the second-stage term.

    Returns ``(e_2, alpha', T(e_2))`` with ``e_2 = alpha - y'`` (eqs. 16, 31, 44, 57, 70) and
    ``T`` the bracket of eqs. 22, 35, 48, 61, 74 without alpha' (see :func:`second_stage`).
    """
    alpha = first_stage(e, integ, yd_dot, k, literal, use_int, eps)
    e2 = alpha - y_dot
    return e2, (alpha - alpha_f) / tau, second_stage(e2, literal, eps)


@jit_helper
def clip1(v):
    """v clipped to [-1, 1] (the arcsin arguments of eq. 78, erratum E13)."""
    return -1.0 if v < -1.0 else (1.0 if v > 1.0 else v)


@jit_controller
def paper_kernel(t, x, xc, r, g, u, dxc, aux):
    """Eqs. 10-78, literal or intended (module docstring); channel order roll, pitch, yaw, z, x, y."""
    literal = g[G.literal] > 0.5
    use_int = g[G.integral] > 0.5
    k = g[G.k]
    eps = g[G.eps]
    tau = g[G.filter_tau]
    m = g[M.m]
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    kk = g[M.moment_gain]
    a1 = (jy - jz) / jx
    a2 = (jz - jx) / jy
    a3 = (jx - jy) / jz
    b1 = kk / jx
    b2 = kk / jy
    b3 = kk / jz
    of = N_CH if use_int else 0  # alpha filters (6), then the phi_d, theta_d filters (2)
    # ---- altitude (eqs. 51-61) ------------------------------------------
    ez = r[REF.z] - x[Z]
    _, dal4, t4 = channel(ez, xc[3] if use_int else 0.0, r[REF.vz], x[DZ], xc[of + 3], k, literal, use_int, eps, tau)
    cc = math.cos(x[PHI]) * math.cos(x[THETA])
    u1 = (dal4 + g[M.g] + t4) * m / cc  # cc > 0 below 90 deg of tilt
    # ---- horizontal (eqs. 64-77) ----------------------------------------
    ex = r[REF.x] - x[X]
    _, dal5, t5 = channel(ex, xc[4] if use_int else 0.0, r[REF.vx], x[DX], xc[of + 4], k, literal, use_int, eps, tau)
    ux = (dal5 + t5) * m * inv(u1, eps)
    ey = r[REF.y] - x[Y]
    _, dal6, t6 = channel(ey, xc[5] if use_int else 0.0, r[REF.vy], x[DY], xc[of + 5], k, literal, use_int, eps, tau)
    uy = (dal6 + t6) * m * inv(u1, eps)
    # ---- inverse solution (eq. 78) --------------------------------------
    spsi, cpsi = sincos(x[PSI])  # eq. 78 uses the measured yaw x_5
    phi_d = math.asin(clip1(ux * spsi - uy * cpsi))
    sphd, cphd = sincos(phi_d)
    if literal:
        theta_d = math.asin(clip1((uy + sphd * cpsi) * inv(cphd * spsi, eps)))
    else:
        theta_d = math.asin(clip1((ux * cpsi + uy * spsi) * inv(cphd, eps)))
    dphi_d = (phi_d - xc[of + 6]) / tau
    dtheta_d = (theta_d - xc[of + 7]) / tau
    # ---- attitude (eqs. 10-48) ------------------------------------------
    ephi = phi_d - x[PHI]
    _, dal1, t1 = channel(ephi, xc[0] if use_int else 0.0, dphi_d, x[DPHI], xc[of + 0], k, literal, use_int,
                           eps, tau)
    if literal:  # eq. 22 as printed: -alpha_1' + x4 x6 a1
        u2 = (t1 - dal1 + x[DTHETA] * x[DPSI] * a1) / b1
    else:  # solved from eq. 21, as eqs. 35 and 48 are
        u2 = (t1 + dal1 - x[DTHETA] * x[DPSI] * a1) / b1
    eth = theta_d - x[THETA]
    _, dal2, t2 = channel(eth, xc[1] if use_int else 0.0, dtheta_d, x[DTHETA], xc[of + 1], k, literal, use_int,
                           eps, tau)
    u3 = (t2 + dal2 - x[DPHI] * x[DPSI] * a2) / b2
    epsi = r[REF.yaw] - x[PSI]
    _, dal3, t3 = channel(epsi, xc[2] if use_int else 0.0, r[REF.yaw_rate], x[DPSI], xc[of + 2], k, literal, use_int,
                           eps, tau)
    u4 = (t3 + dal3 - x[DPHI] * x[DTHETA] * a3) / b3
    u[0] = u1
    u[1] = u2
    u[2] = u3
    u[3] = u4
    aux[0] = phi_d
    aux[1] = theta_d
    if use_int:
        dxc[0] = ephi
        dxc[1] = eth
        dxc[2] = epsi
        dxc[3] = ez
        dxc[4] = ex
        dxc[5] = ey
    dxc[of + 0] = dal1
    dxc[of + 1] = dal2
    dxc[of + 2] = dal3
    dxc[of + 3] = dal4
    dxc[of + 4] = dal5
    dxc[of + 5] = dal6
    dxc[of + 6] = dphi_d
    dxc[of + 7] = dtheta_d


_INT_NAMES = ("int_ephi", "int_etheta", "int_epsi", "int_ez", "int_ex", "int_ey")
_FILTER_NAMES = ("alpha1_f", "alpha2_f", "alpha3_f", "alpha4_f", "alpha5_f", "alpha6_f", "phi_d_f", "theta_d_f")


class PaperLaw(KernelController):
    """The paper's law (module docstring); ``literal`` and ``integral`` pick the variant.

    Parameters
    ----------
    gains : PaperGains, optional
    """

    kernel = staticmethod(paper_kernel)
    gains_class = PaperGains

    def __init__(self, gains: PaperGains | None = None, *, literal: bool | None = None,
                 integral: bool | None = None, name: str | None = None):
        gn = self.make_gains(gains)
        upd = {k: v for k, v in (("literal", literal), ("integral", integral)) if v is not None}
        self.gains = gn.model_copy(update=upd) if upd else gn
        base = "paper-literal" if self.gains.literal else "paper-intended"
        self.name = name or (base if self.gains.integral else base + "-no-integral")
        self.state_names = (_INT_NAMES if self.gains.integral else ()) + _FILTER_NAMES


    def initial_state(self, x0, r0, vehicle):
        """Integrals at zero; every filter starts at its input (no derivative kick at t = 0).

        The filters feed each other (alpha_5 -> u_x -> theta_d -> alpha_2), so the
        consistent start is found by a few fixed-point passes w <- v.
        """
        xc = np.zeros(self.state_size)
        of = N_CH if self.gains.integral else 0
        for _ in range(8):
            _, dxc, _ = self.compute(0.0, x0, xc, r0, vehicle)
            xc[of:] += self.gains.filter_tau * dxc[of:]
        return xc


class PaperLiteral(PaperLaw):
    """``paper-literal``: eqs. 10-78 as printed, minimally regularised."""

    name = "paper-literal"

    def __init__(self, gains: PaperGains | None = None, **kw):
        super().__init__(gains, literal=True, **kw)


class PaperIntended(PaperLaw):
    """``paper-intended``: the reading the authors evidently meant (docs/paper-errata.md)."""

    name = "paper-intended"

    def __init__(self, gains: PaperGains | None = None, **kw):
        super().__init__(gains, literal=False, **kw)
