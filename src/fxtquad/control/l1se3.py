"""``l1-se3``: the geometric ``se3`` law with an L1 adaptive augmentation.

In the style of Wu et al., "L1Quad: L1 adaptive augmentation of geometric control for
agile quadrotors with performance guarantees" (arXiv 2302.07208): the baseline command
``u_b`` is :mod:`.se3`'s, unchanged; an L1 adaptive element adds ``u_ad``, built from a
state predictor, a piecewise-constant adaptation law and low-pass filters, so that
estimation (fast) is decoupled from compensation (band-limited). With ``z = (v, W)``
(world velocity, body rates; W = the Euler rates, as eq. 6 and se3 take them)::

    predictor   v_hat' = (mu_1/m) R e3 - g e3 + sigma_v - a_s (v_hat - v)
                W_hat' = J^-1 (k mu_m - W x J W) + sigma_W - a_s (W_hat - W)
    adaptation  sigma = -(1 - a_s Ts)/Ts (z_hat - z)          every controller period
    filters     c_f = C_f[m R e3 . sigma_v]                    thrust (matched), first order
                c_p = C_f[m sigma_v - (m R e3 . sigma_v) R e3]  perpendicular force (unmatched)
                c_M = C_M[J sigma_W / k]                       moments (matched), second order
    command     u_1 = f_b - c_f,  u_2..4 = M_b / k - c_M,  and se3's desired force uses
                a_r - c_p / m  when ``compensate_unmatched`` (else it is se3's exactly)

``mu`` is what the nominal actuator applies (``[model]``: the command's motor forces clipped
to the model's limits, then its first-order lag), so neither a known lag nor a known
limit is mistaken for an uncertainty. ``k`` is the moment gain of eq. 6.

The adaptation law. L1Quad's is ``sigma(iTs) = -Phi(Ts)^-1 exp(As Ts) z_tilde(iTs)`` with
``Phi = As^-1 (exp(As Ts) - I)``, ``As = -a_s I``: the estimate that brings the predictor
error back to zero in one sample of the *exactly* discretised predictor. This
predictor is declared state and advanced by forward Euler (``xc += T dxc``), so the law
here is the one of that discretisation (``Phi -> Ts``, ``exp(As Ts) -> 1 - a_s Ts``); with
the controller period ``T = Ts`` the predictor error obeys ``z_tilde[k+1] = -T sigma[k]``
exactly (deadbeat, whatever sigma), as L1Quad's does for its own discretisation. With
``T != Ts`` it contracts by ``1 - T/Ts`` per period: stable for ``T < 2 Ts``.

Deviation from L1Quad (a gain, default on): L1Quad compensates the matched uncertainty
only (thrust along R e3 and the three moments); the force perpendicular to the thrust (the
"unmatched" part: drag and wind on a hovering vehicle) is estimated but left to the
baseline, which has no integral action. ``compensate_unmatched`` subtracts its filtered
estimate from se3's desired force, so the attitude tilts against it; off, the law is
L1Quad's structure. docs/controllers.md lists which guarantees survive here.
"""

from __future__ import annotations

import numpy as np
from pydantic import ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller
from ..actuators.motors import mix4, motor_forces4
from ..params import field_layout, pack_fields, segments, tunable
from ._common import M, MODEL_SIZE, clip, cross, model_vector
from .base import KernelController
from .se3 import SE3Gains, attitude_reference, desired_force, geometric_moment, zyx_angles, zyx_matrix


class L1SE3Gains(SE3Gains):
    """Gains of ``l1-se3``: :class:`~fxtquad.control.se3.SE3Gains` (the baseline, defaults there)
    and the L1 element's (defaults defined here only).

    Attributes
    ----------
    a_s : float
        Predictor pole [1/s] (``As = -a_s I``).
    adapt_period : float
        Ts of the piecewise-constant adaptation law [s]: the controller period it is
        designed for (deadbeat at T = Ts, stable for T < 2 Ts). Not a tuning knob: a
        flight sets it to its controller period (:meth:`L1SE3.with_period`) unless it is given.
    cutoff_force : float
        Bandwidth of the first-order filter C_f on the force estimates [rad/s].
    cutoff_moment : float
        Bandwidth of each of the two first-order stages of C_M on the moments [rad/s].
    compensate_unmatched : bool
        Subtract the filtered force estimate perpendicular to the thrust from the desired
        force (off: L1Quad's matched-only compensation).
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    a_s: float = Field(5.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.5, 50.0))
    adapt_period: float = Field(1e-3, gt=0, le=1.0, allow_inf_nan=False, json_schema_extra={"tune": False})
    cutoff_force: float = Field(20.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(2.0, 100.0))
    cutoff_moment: float = Field(20.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(2.0, 100.0))
    compensate_unmatched: bool = True


#: Index of each gain in the packed parameters (after the model block).
G = field_layout(L1SE3Gains, MODEL_SIZE)
#: The nominal-actuator block that follows the gains.
D = segments("L1Actuator", [("l", 1), ("force_min", 1), ("force_max", 1), ("itau", 1)])
OFF = MODEL_SIZE + len(G)
#: Offsets of the declared states.
S = segments("L1States", [("v", 3), ("w", 3), ("mu", 4), ("cf", 1), ("cp", 3), ("cm1", 3), ("cm2", 3)])
_AX = ("x", "y", "z")
_ANG = ("phi", "theta", "psi")
STATE_NAMES = (tuple(f"v_hat_{a}" for a in _AX) + tuple(f"w_hat_{a}" for a in _ANG)
               + tuple(f"mu_{i}" for i in range(1, 5)) + ("c_thrust",) + tuple(f"c_perp_{a}" for a in _AX)
               + tuple(f"c_moment1_{a}" for a in _ANG) + tuple(f"c_moment_{a}" for a in _ANG))
#: Measured velocity and rates (the predicted state z) in the eq. 7 state.
Z_INDEX = (DX, DY, DZ, DPHI, DTHETA, DPSI)


def actuator_vector(vehicle) -> np.ndarray:
    """The nominal actuator block: arm [m], motor-force limits [N] (+-inf unset), 1/lag [1/s] (0: none)."""
    act = vehicle.actuators
    return np.array([vehicle.l, -np.inf if act.force_min is None else act.force_min,
                     np.inf if act.force_max is None else act.force_max,
                     1.0 / act.time_constant if act.time_constant > 0 else 0.0])


@jit_controller
def l1se3_kernel(t, x, xc, r, g, u, dxc, aux):
    """se3 + L1 augmentation (module docstring); state in :data:`S` order (20 entries)."""
    m = g[M.m]
    gg = g[M.g]
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    R = zyx_matrix(x[PHI], x[THETA], x[PSI])
    # baseline: se3, with the unmatched force estimate subtracted from its demand if asked
    im = 1.0 / m
    un = 1.0 if g[G.compensate_unmatched] > 0.5 else 0.0
    F0, F1, F2 = desired_force(x[X] - r[REF.x], x[Y] - r[REF.y], x[Z] - r[REF.z], x[DX] - r[REF.vx], x[DY] - r[REF.vy], x[DZ] - r[REF.vz],
                               r[REF.ax] - un * xc[S.cp] * im, r[REF.ay] - un * xc[S.cp + 1] * im,
                               r[REF.az] - un * xc[S.cp + 2] * im, m, gg, g[G.kx], g[G.kv], g[G.tilt_max], g[G.fz_min])
    W0 = x[DPHI]
    W1 = x[DTHETA]
    W2 = x[DPSI]
    Rd, eR, wr, ar, c = attitude_reference(R, F0, F1, F2, m * r[REF.jx], m * r[REF.jy], m * r[REF.jz], m * r[REF.sx], m * r[REF.sy],
                                           m * r[REF.sz], r[REF.yaw], r[REF.yaw_rate], r[REF.yaw_acc], W0, W1, W2)
    M0, M1, M2 = geometric_moment(eR, wr, ar, c, W0, W1, W2, jx, jy, jz, g[G.kR], g[G.kW])
    f = F0 * R[2] + F1 * R[5] + F2 * R[8] - xc[S.cf]
    u[0] = f if f > 0.0 else 0.0
    u[1] = M0 / k - xc[S.cm2]
    u[2] = M1 / k - xc[S.cm2 + 1]
    u[3] = M2 / k - xc[S.cm2 + 2]
    phi_d, theta_d, _ = zyx_angles(Rd)
    aux[0] = phi_d
    aux[1] = theta_d
    # the nominal actuator: motor forces clipped to the model's limits, mixed, then lagged
    l = g[OFF + D.l]
    lo = g[OFF + D.force_min]
    hi = g[OFF + D.force_max]
    f1, f2, f3, f4 = motor_forces4(u[0], u[1], u[2], u[3], l)
    a0, a1, a2, a3 = mix4(clip(f1, lo, hi), clip(f2, lo, hi), clip(f3, lo, hi), clip(f4, lo, hi), l)
    itau = g[OFF + D.itau]
    if itau > 0.0:
        dxc[S.mu] = (a0 - xc[S.mu]) * itau
        dxc[S.mu + 1] = (a1 - xc[S.mu + 1]) * itau
        dxc[S.mu + 2] = (a2 - xc[S.mu + 2]) * itau
        dxc[S.mu + 3] = (a3 - xc[S.mu + 3]) * itau
        a0 = xc[S.mu]
        a1 = xc[S.mu + 1]
        a2 = xc[S.mu + 2]
        a3 = xc[S.mu + 3]
    else:
        for i in range(4):
            dxc[S.mu + i] = 0.0
    # predictor errors and the piecewise-constant adaptation law
    a_s = g[G.a_s]
    ts = g[G.adapt_period]
    kad = (1.0 - a_s * ts) / ts
    ev0 = xc[S.v] - x[DX]
    ev1 = xc[S.v + 1] - x[DY]
    ev2 = xc[S.v + 2] - x[DZ]
    ew0 = xc[S.w] - W0
    ew1 = xc[S.w + 1] - W1
    ew2 = xc[S.w + 2] - W2
    sv0 = -kad * ev0
    sv1 = -kad * ev1
    sv2 = -kad * ev2
    sw0 = -kad * ew0
    sw1 = -kad * ew1
    sw2 = -kad * ew2
    # predictor
    g0, g1, g2 = cross(W0, W1, W2, jx * W0, jy * W1, jz * W2)  # W x J W
    tm = a0 * im
    dxc[S.v] = tm * R[2] + sv0 - a_s * ev0
    dxc[S.v + 1] = tm * R[5] + sv1 - a_s * ev1
    dxc[S.v + 2] = tm * R[8] - gg + sv2 - a_s * ev2
    dxc[S.w] = (k * a1 - g0) / jx + sw0 - a_s * ew0
    dxc[S.w + 1] = (k * a2 - g1) / jy + sw1 - a_s * ew1
    dxc[S.w + 2] = (k * a3 - g2) / jz + sw2 - a_s * ew2
    # low-pass filtered compensation: matched thrust, unmatched force (world), matched moments
    wf = g[G.cutoff_force]
    wm = g[G.cutoff_moment]
    sf = m * (R[2] * sv0 + R[5] * sv1 + R[8] * sv2)
    dxc[S.cf] = wf * (sf - xc[S.cf])
    dxc[S.cp] = wf * (m * sv0 - sf * R[2] - xc[S.cp])
    dxc[S.cp + 1] = wf * (m * sv1 - sf * R[5] - xc[S.cp + 1])
    dxc[S.cp + 2] = wf * (m * sv2 - sf * R[8] - xc[S.cp + 2])
    sm0 = jx * sw0 / k
    sm1 = jy * sw1 / k
    sm2 = jz * sw2 / k
    dxc[S.cm1] = wm * (sm0 - xc[S.cm1])
    dxc[S.cm1 + 1] = wm * (sm1 - xc[S.cm1 + 1])
    dxc[S.cm1 + 2] = wm * (sm2 - xc[S.cm1 + 2])
    dxc[S.cm2] = wm * (xc[S.cm1] - xc[S.cm2])
    dxc[S.cm2 + 1] = wm * (xc[S.cm1 + 1] - xc[S.cm2 + 1])
    dxc[S.cm2 + 2] = wm * (xc[S.cm1 + 2] - xc[S.cm2 + 2])


class L1SE3(KernelController):
    """se3 with an L1 adaptive augmentation (module docstring).

    Parameters
    ----------
    gains : L1SE3Gains, optional
        se3's gains and the L1 element's.
    """

    name = "l1-se3"
    kernel = staticmethod(l1se3_kernel)
    gains_class = L1SE3Gains
    state_names = STATE_NAMES

    def __init__(self, gains: L1SE3Gains | None = None):
        self.gains = self.make_gains(gains)

    @property
    def period(self) -> float:
        """The controller period [s] the adaptation law is built for (``gains.adapt_period``)."""
        return self.gains.adapt_period

    def with_period(self, period: float) -> "L1SE3":
        """This law built for a flight that updates it every ``period`` [s] (contract rule 6).

        A copy with ``adapt_period = period`` unless the gains give it; a given one that
        differs is refused (the adaptation would not be deadbeat at the flight's period).

        Raises
        ------
        InputError
            ``gains.adapt_period`` was given and differs from ``period``.
        """
        return self._with_period_gain("adapt_period", period)

    def params(self, vehicle) -> np.ndarray:
        """Packed parameters: model block, gains, then the nominal actuator block :data:`D`."""
        return np.concatenate([model_vector(vehicle), pack_fields(self.gains), actuator_vector(vehicle)])

    def initial_state(self, x0, r0, vehicle):
        """Predictor on the measured velocity and rates, no uncertainty estimated, the motor-lag
        states at the first command (computed with the predictor at zero: it does not enter u)."""
        xc = np.zeros(self.state_size)
        u, _, _ = self.compute(0.0, x0, xc, r0, vehicle)
        for i, j in enumerate(Z_INDEX):
            xc[S.v + i] = x0[j]
        xc[S.mu:S.mu + 4] = u
        return xc
