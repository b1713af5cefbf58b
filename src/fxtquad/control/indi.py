"""``indi``: cascaded incremental nonlinear dynamic inversion (INDI).

Two incremental loops, each inverting only the input's effect and replacing the rest of the
model with a measurement, as in Smeur, Chu & de Croon (JGCD 39(3), 2016: attitude INDI on
the angular acceleration), Smeur, de Croon & Chu (Control Engineering Practice 73, 2018:
cascaded INDI on the specific force) and Tal & Karaman (IEEE TCST 29(3), 2021: the
thrust-vector form used here)::

    outer   a_d = a_r + kp_pos (p_r - p) + kd_pos (v_r - v)                 desired acceleration
            F   = m (g e3 + t_f + a_d - a_f)                                desired thrust vector [N]
                = m (a_d + g e3 - d_hat),     d_hat = a_f - t_f             (bounded: tilt, fz_min)
            u1  = F . R e3,   R_d, W_d, dW_d from F, the reference jerk, snap and yaw (se3's)
    inner   nu  = -kp_att eR - kd_att (W - W_r) - (W x W_r - A_r)           desired angular acceleration
            u_m = M_f + J (nu - alpha_f) / moment_gain                      the increment on the moments
    u = allocate(u1, u_m)                                                   attitude first, nominal motors

``a_f`` is the filtered measured acceleration ``R f_b - g e3`` (f_b = the accelerometer's
``ax, ay, az``, the specific force in body axes), ``alpha_f`` the filtered angular
acceleration (the derivative state of the filter on the measured rates W), ``t_f`` and
``M_f`` the same filter applied to the acceleration the thrust explains, ``(mu_1/m) R e3 -
g e3``, and to the moment inputs ``mu_2..4`` that the nominal actuator applies (all
world-frame accelerations vanish in hover at rest, so the filters start at zero). Filtering the input with the very filter of its
measurement synchronises the two (Smeur et al. 2016, sec. III): the increment compares
an input and a response of the same age, and in steady state ``d_hat`` is exactly the
specific force the thrust does not explain (wind, drag, external force, a wrong mass or
a weak rotor), which the outer loop cancels without an integrator.

Nominal actuator (``[model]``): the command passes through the attitude-first allocation
of :func:`fxtquad.control.fxt_sat.allocate` on the model's motor limits (roll and pitch
first, then yaw, then thrust: the priority of Smeur, Hoppener & de Wagter, IMAV 2017), so it
is feasible for the nominal motors, and then through the model's first-order motor lag
``mu' = (u - mu) / tau`` (``mu = u`` without lag). The loop increments on ``mu``, not on
the command: a command the motors cannot follow yet is not counted twice.

Filters and discretisation: one second-order low-pass ``H(s) = wn^2 / (s^2 + 2 zeta wn s +
wn^2)`` per signal, as declared state (filtered value and its rate). The simulator
advances it by forward Euler at the controller period T (``xc += T dxc``), which makes it
a discrete filter ``H_T(z)``; measurement and input pass through the same ``H_T``, so the
synchronisation is exact for any T, and the filter is stable for ``wn T < 2 zeta`` (0.05
at the default 50 rad/s and 1 kHz; 0.25 at 200 Hz). The motor-lag model is advanced the
same way and needs ``T < 2 tau``.

Gains (:func:`derived_gains`): the loop bandwidths follow from the nominal vehicle by
fxt-ibs-sat's rule (docs/controllers.md), so one set of design ratios flies every preset.
State (28, :data:`STATE_NAMES`): each filter's value and rate for W, M, a and t (24), then
the 4 motor-lag states. It reads the specific force (``measured = ("ax", "ay", "az")``).
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, SPECIFIC_FORCE, THETA, X, Y, Z
from .._jit import jit_controller, jit_helper
from ..params import field_layout, pack_fields, segments, tunable
from ._common import M, MODEL_SIZE, model_vector
from .base import STATE_SIZE, KernelController
from .fxt_sat import allocate, authority
from .se3 import attitude_reference, desired_force, zyx_angles, zyx_matrix


class IndiGains(BaseModel):
    """Design choices of ``indi`` (defaults defined here only; the loop gains are derived).

    Attributes
    ----------
    att_share : float
        Share of the nominal roll/pitch angular acceleration at hover [1] the attitude loop
        may demand at the error ``att_error``.
    yaw_share : float
        The same for yaw [1].
    att_error : float
        Attitude error scale [rad]: the attitude bandwidth is at most ``sqrt(A_att / att_error)``.
    lag_margin : float
        The attitude bandwidth is at most ``1 / (lag_margin * tau)`` [1], tau the nominal motor lag.
    bw_att_max : float
        Largest attitude bandwidth [rad/s] (what unlimited, lag-free motors get).
    pos_ratio : float
        Position bandwidth = attitude bandwidth / pos_ratio [1].
    bw_pos_max : float
        Largest position bandwidth [rad/s].
    zeta_att, zeta_pos : float
        Damping of the attitude and position loops [1] (``kd = 2 zeta omega``, ``kp = omega^2``).
    tilt_max : float
        Largest commanded tilt [rad].
    tilt_ratio : float
        The commanded tilt is also at most ``tilt_ratio * A_att / omega_att^2`` [rad].
    fz_min : float
        Smallest vertical specific force of the demand [m/s^2] (thrust stays upward).
    filter_wn : float
        Natural frequency of the synchronisation filter [rad/s] (rates, moments, specific
        force and thrust vector alike).
    filter_zeta : float
        Its damping [1].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    att_share: float = Field(0.7, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.2, 1.0, log=False))
    yaw_share: float = Field(0.3, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.05, 1.0, log=False))
    att_error: float = Field(0.05, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.01, 0.3))
    lag_margin: float = Field(3.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(1.0, 10.0))
    bw_att_max: float = Field(20.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(5.0, 60.0))
    pos_ratio: float = Field(8.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(3.0, 20.0))
    bw_pos_max: float = Field(2.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.3, 6.0))
    zeta_att: float = Field(0.9, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.5, 1.5, log=False))
    zeta_pos: float = Field(0.9, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.5, 1.5, log=False))
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(math.radians(10.0), math.radians(60.0), log=False, limit=True))
    tilt_ratio: float = Field(4.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(1.0, 10.0))
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 5.0, limit=True))
    filter_wn: float = Field(50.0, gt=0, allow_inf_nan=False, json_schema_extra=tunable(10.0, 300.0))
    filter_zeta: float = Field(0.7, gt=0, allow_inf_nan=False, json_schema_extra=tunable(0.4, 1.2, log=False))


#: Index of each design choice in the packed parameters (after the model block).
G = field_layout(IndiGains, MODEL_SIZE)
#: The derived block that follows: loop gains, the tilt bound, the nominal motors.
D = segments("IndiDerived", [("kp_pos", 1), ("kd_pos", 1), ("kp_att", 1), ("kd_att", 1), ("kp_yaw", 1),
                             ("kd_yaw", 1), ("tilt_max", 1), ("l", 1), ("force_min", 1), ("force_max", 1),
                             ("itau", 1)])
#: Offset of the derived block.
OFF = MODEL_SIZE + len(G)
#: Measured rates W in the eq. 7 state (body rates = Euler rates, as eq. 6 and se3 take them).
RATE_INDEX = (DPHI, DTHETA, DPSI)
#: Offsets of the state blocks.
S = segments("IndiStates", [("w", 3), ("dw", 3), ("m", 3), ("dm", 3), ("a", 3), ("da", 3), ("t", 3), ("dt", 3),
                            ("mu", 4)])
_AXES = ("x", "y", "z")
_ANG = ("phi", "theta", "psi")
#: Declared state names, in :data:`S` order.
STATE_NAMES = (tuple(f"w_f_{a}" for a in _ANG) + tuple(f"alpha_f_{a}" for a in _ANG)
               + tuple(f"mu_f_{a}" for a in _ANG) + tuple(f"mu_f_rate_{a}" for a in _ANG)
               + tuple(f"acc_f_{a}" for a in _AXES) + tuple(f"acc_f_rate_{a}" for a in _AXES)
               + tuple(f"thrust_acc_f_{a}" for a in _AXES) + tuple(f"thrust_acc_f_rate_{a}" for a in _AXES)
               + tuple(f"mu_{i}" for i in range(1, 5)))


def bandwidths(gains: IndiGains, vehicle) -> dict:
    """Loop bandwidths [rad/s] and tilt bound [rad] from the nominal vehicle (the gain rule).

    ``A_att = att_share * min(roll, pitch)`` and ``A_yaw = yaw_share * yaw`` of
    :func:`fxtquad.control.fxt_sat.authority` (angular accelerations at hover);
    ``omega_att = min(sqrt(A_att / att_error), 1 / (lag_margin tau), bw_att_max)``, yaw
    alike; ``omega_pos = min(omega_att / pos_ratio, bw_pos_max)``;
    ``tilt = min(tilt_max, tilt_ratio A_att / omega_att^2)``.

    Raises
    ------
    InputError
        The nominal motors cannot hover the nominal mass.
    """
    a = authority(vehicle)
    tau = vehicle.actuators.time_constant
    lag_cap = 1.0 / (gains.lag_margin * tau) if tau > 0 else math.inf
    a_att = gains.att_share * min(a["roll"], a["pitch"])
    a_yaw = gains.yaw_share * a["yaw"]
    w_att = min(math.sqrt(a_att / gains.att_error), lag_cap, gains.bw_att_max)
    w_yaw = min(math.sqrt(a_yaw / gains.att_error), lag_cap, gains.bw_att_max)
    w_pos = min(w_att / gains.pos_ratio, gains.bw_pos_max)
    tilt = min(gains.tilt_max, gains.tilt_ratio * a_att / w_att ** 2)
    return {"att": w_att, "yaw": w_yaw, "pos": w_pos, "tilt_max": tilt, "authority": a}


def derived_vector(gains: IndiGains, vehicle) -> np.ndarray:
    """The derived block of the packed parameters, in :data:`D` order."""
    b = bandwidths(gains, vehicle)
    p = np.zeros(D.size)
    p[D.kp_pos] = b["pos"] ** 2
    p[D.kd_pos] = 2.0 * gains.zeta_pos * b["pos"]
    p[D.kp_att] = b["att"] ** 2
    p[D.kd_att] = 2.0 * gains.zeta_att * b["att"]
    p[D.kp_yaw] = b["yaw"] ** 2
    p[D.kd_yaw] = 2.0 * gains.zeta_att * b["yaw"]
    p[D.tilt_max] = b["tilt_max"]
    p[D.l] = vehicle.l
    act = vehicle.actuators
    p[D.force_min] = -math.inf if act.force_min is None else act.force_min
    p[D.force_max] = math.inf if act.force_max is None else act.force_max
    p[D.itau] = 1.0 / act.time_constant if act.time_constant > 0 else 0.0
    return p


@jit_helper
def lowpass2(v, vf, dvf, wn, zeta):
    """Rates of a second-order low-pass (unit DC gain) with value ``vf`` and rate ``dvf`` driven by ``v``."""
    return dvf, wn * wn * (v - vf) - 2.0 * zeta * wn * dvf


@jit_controller
def indi_kernel(t, x, xc, r, g, u, dxc, aux):
    """Cascaded INDI (module docstring); x = the eq. 7 state then the specific force (15,)."""
    m = g[M.m]
    gg = g[M.g]
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    wn = g[G.filter_wn]
    zf = g[G.filter_zeta]
    R = zyx_matrix(x[PHI], x[THETA], x[PSI])
    # outer loop: the disturbance the thrust does not explain, then the desired thrust vector
    d0 = xc[S.a] - xc[S.t]
    d1 = xc[S.a + 1] - xc[S.t + 1]
    d2 = xc[S.a + 2] - xc[S.t + 2]
    kp = m * g[OFF + D.kp_pos]
    kd = m * g[OFF + D.kd_pos]
    F0, F1, F2 = desired_force(x[X] - r[REF.x], x[Y] - r[REF.y], x[Z] - r[REF.z], x[DX] - r[REF.vx], x[DY] - r[REF.vy], x[DZ] - r[REF.vz],
                               r[REF.ax] - d0, r[REF.ay] - d1, r[REF.az] - d2, m, gg, kp, kd, g[OFF + D.tilt_max], g[G.fz_min])
    W0 = x[DPHI]
    W1 = x[DTHETA]
    W2 = x[DPSI]
    Rd, eR, wr, ar, c = attitude_reference(R, F0, F1, F2, m * r[REF.jx], m * r[REF.jy], m * r[REF.jz], m * r[REF.sx], m * r[REF.sy],
                                           m * r[REF.sz], r[REF.yaw], r[REF.yaw_rate], r[REF.yaw_acc], W0, W1, W2)
    # inner loop: desired angular acceleration, then the increment on the filtered moments
    kpa = g[OFF + D.kp_att]
    kda = g[OFF + D.kd_att]
    nu0 = -kpa * eR[0] - kda * (W0 - wr[0]) - (c[0] - ar[0])
    nu1 = -kpa * eR[1] - kda * (W1 - wr[1]) - (c[1] - ar[1])
    nu2 = -g[OFF + D.kp_yaw] * eR[2] - g[OFF + D.kd_yaw] * (W2 - wr[2]) - (c[2] - ar[2])
    m2 = xc[S.m] + jx * (nu0 - xc[S.dw]) / k
    m3 = xc[S.m + 1] + jy * (nu1 - xc[S.dw + 1]) / k
    m4 = xc[S.m + 2] + jz * (nu2 - xc[S.dw + 2]) / k
    f = F0 * R[2] + F1 * R[5] + F2 * R[8]
    u1 = f if f > 0.0 else 0.0
    u[0], u[1], u[2], u[3], _, _ = allocate(u1, m2, m3, m4, g[OFF + D.l], g[OFF + D.force_min],
                                            g[OFF + D.force_max])
    phi_d, theta_d, _ = zyx_angles(Rd)
    aux[0] = phi_d
    aux[1] = theta_d
    # the nominal actuator: what the motors apply (lagged command), and its lag states
    itau = g[OFF + D.itau]
    if itau > 0.0:
        mu0 = xc[S.mu]
        mu1 = xc[S.mu + 1]
        mu2 = xc[S.mu + 2]
        mu3 = xc[S.mu + 3]
        for i in range(4):
            dxc[S.mu + i] = (u[i] - xc[S.mu + i]) * itau
    else:
        mu0 = u[0]
        mu1 = u[1]
        mu2 = u[2]
        mu3 = u[3]
        for i in range(4):
            dxc[S.mu + i] = 0.0
    # the synchronisation filter, on measurements and inputs alike
    W = (W0, W1, W2)
    mus = (mu1, mu2, mu3)
    fb0 = x[STATE_SIZE]
    fb1 = x[STATE_SIZE + 1]
    fb2 = x[STATE_SIZE + 2]
    acc = (R[0] * fb0 + R[1] * fb1 + R[2] * fb2, R[3] * fb0 + R[4] * fb1 + R[5] * fb2,
           R[6] * fb0 + R[7] * fb1 + R[8] * fb2 - gg)
    tm = mu0 / m
    th = (tm * R[2], tm * R[5], tm * R[8] - gg)
    for i in range(3):
        dxc[S.w + i], dxc[S.dw + i] = lowpass2(W[i], xc[S.w + i], xc[S.dw + i], wn, zf)
        dxc[S.m + i], dxc[S.dm + i] = lowpass2(mus[i], xc[S.m + i], xc[S.dm + i], wn, zf)
        dxc[S.a + i], dxc[S.da + i] = lowpass2(acc[i], xc[S.a + i], xc[S.da + i], wn, zf)
        dxc[S.t + i], dxc[S.dt + i] = lowpass2(th[i], xc[S.t + i], xc[S.dt + i], wn, zf)


class INDI(KernelController):
    """Cascaded INDI on the angular acceleration and the specific force (module docstring).

    Parameters
    ----------
    gains : IndiGains, optional
        Design ratios; the loop gains follow from the nominal vehicle (:func:`bandwidths`).
    """

    name = "indi"
    kernel = staticmethod(indi_kernel)
    gains_class = IndiGains
    state_names = STATE_NAMES
    measured = SPECIFIC_FORCE

    def __init__(self, gains: IndiGains | None = None):
        self.gains = self.make_gains(gains)

    def params(self, vehicle) -> np.ndarray:
        """Packed parameters: model block, design ratios, then the derived block :data:`D`."""
        return np.concatenate([model_vector(vehicle), pack_fields(self.gains), derived_vector(self.gains, vehicle)])

    def initial_state(self, x0, r0, vehicle):
        """Filters at rest: on the measured rates, no moment, no acceleration measured or explained
        (hover at rest: no disturbance estimated yet); the motor-lag states at the first command.

        The first command does not depend on the rate filter's value (only on its rate), so
        it is computed with that filter at zero (what the exported C does, too).
        """
        xc = np.zeros(self.state_size)
        u, _, _ = self.compute(0.0, x0, xc, r0, vehicle)
        for i, j in enumerate(RATE_INDEX):
            xc[S.w + i] = x0[j]
        xc[S.mu:S.mu + 4] = u
        return xc
