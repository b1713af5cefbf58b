"""``fxt-ibs-sat`` and ``fxt-bs-sat``: fixed-time integral backstepping that knows its motors.

The chain of :mod:`.fxt` (stage 0 integral, stage 1 virtual rate, stage 2 acceleration),
with the input bounds of the controller's nominal model designed in, following the
bounded-control backstepping of Teel (1992, nested saturations) and the command-filtered
backstepping of Farrell, Polycarpou, Sharma & Dong (IEEE TAC 54(6), 2009), with the
fixed-time terms of fxt-ibs inside the bounds (docs/fxt-ibs.md, "Saturation-aware law")::

    z0 = xi,                        xi' = w e
    z1 = e + Phi0(z0)
    s1 = sat(Phi1(z1), L1)                          # bounded virtual rate
    alpha = y_r' + w (Phi0'(z0) e + z0) + s1
    z2 = alpha - y'
    v  = alpha' + c z1 + sat(Phi2(z2), L2)          # bounded stage-2 term
    sat(p, L) = p / sqrt(1 + (p/L)^2)               # smooth, odd, |sat| < L, slope 1 at 0

Conditional integration extended to saturation: ``w = 1`` only while ``|e| <= band``
*and* stage 1 is inside its bound (``|Phi1| <= L1``); the position integrators also stop
while the tilt limit or the thrust allocation cuts the demand, the attitude integrators
while the allocation cuts the moments.

Attitude-first allocation (:func:`allocate`): the four motor forces of the demanded eq. 5
inputs are made to fit ``[force_min, force_max]`` of the nominal model by (1) scaling
roll/pitch moments down (direction kept) only if their differential alone does not fit,
(2) cutting the yaw moment to what is left, (3) moving the collective thrust into the
remaining interval. The motors then never clip a command the controller believes it gave.

Gains from the vehicle (:func:`derived_gains`, docs/fxt-ibs.md): every stage's
``k1, k2, eps`` and bound follow from a bandwidth and an error scale, the attitude
bandwidth from the available angular acceleration and the motor lag, the position
bandwidth a fixed fraction of it; so the same :class:`FxtSatGains` fly every preset.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..layout import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, REF, THETA, X, Y, Z
from .._jit import jit_controller, jit_function, jit_helper, sincos
from ..errors import InputError
from ..params import field_layout, pack_fields, segments, tunable
from ._common import COS_TILT_FLOOR, M, MODEL_SIZE, limit_demand, model_vector, wrap
from .base import KernelController
from .fxt import BS, IBS, FxtIBS, fxt_phi, lemma1_tmax, state_layout

_P = dict(gt=0, allow_inf_nan=False)


class FxtSatGains(BaseModel):
    """Design choices of fxt-ibs-sat / fxt-bs-sat (defaults defined here only).

    The law's gains are not set by hand: :func:`derived_gains` computes them from the
    nominal vehicle with these dimensionless ratios and scales.

    Parameters
    ----------
    integral : bool
        With the integral stage (``fxt-ibs-sat``) or without (``fxt-bs-sat``).
    att_share : float
        Share of the available roll/pitch angular acceleration [1] the attitude chain may demand.
    yaw_share : float
        Share of the available yaw angular acceleration [1] the yaw chain may demand.
    thrust_share : float
        Share of the full collective thrust [1] the altitude chain may demand (the rest is
        kept for attitude).
    att_error : float
        Attitude error scale E_att [rad]: the error at which the fixed-time term reaches
        ``omega * E``; the attitude bandwidth is at most ``sqrt(A_att / E_att)``.
    pos_error : float
        Position error scale E_pos [m].
    lag_margin : float
        The attitude bandwidth is at most ``1/(lag_margin * time_constant)`` [1].
    bw_att_max : float
        Largest attitude bandwidth [rad/s].
    pos_ratio : float
        Position bandwidth = attitude bandwidth / pos_ratio [1].
    bw_pos_max : float
        Largest position bandwidth [rad/s].
    stage2_ratio, integral_ratio : float
        Bandwidth of stage 2 and of the integral stage relative to stage 1 [1].
    cross_ratio : float
        Cross-term weight c = 1/lambda = cross_ratio * omega^2 [1].
    band_ratio : float
        Conditional-integration band = band_ratio * E [1].
    rate_max_att : float
        Largest virtual roll/pitch/yaw rate beyond the reference's [rad/s].
    speed_max_xy, speed_max_z : float
        Largest virtual horizontal and vertical speed beyond the reference's [m/s].
    tilt_max : float
        Largest commanded tilt [rad].
    tilt_ratio : float
        The commanded tilt is also at most ``tilt_ratio * A_att / omega_att^2`` [rad] (the
        angle the attitude chain slews within its bandwidth; binding on weak vehicles).
    fz_min : float
        Smallest vertical specific force [m/s^2] (thrust stays upward).
    filter_ratio : float
        Outer bandwidth of the attitude command filter = filter_ratio * attitude bandwidth [1].
    filter_inner : float
        Inner (rate) bandwidth of the command filter / its outer bandwidth [1].
    filter_share : float
        The command filter's angular acceleration is bounded by A_f = filter_share * A_att and
        its rate by A_f / (outer bandwidth) [1] (a magnitude- and rate-limited command filter,
        Farrell et al. 2009, built from nested saturations, Teel 1992).
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    integral: bool = True
    att_share: float = Field(0.7, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.2, 1.0, log=False))
    yaw_share: float = Field(0.3, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.05, 1.0, log=False))
    thrust_share: float = Field(0.8, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.3, 1.0, log=False))
    att_error: float = Field(0.05, **_P, json_schema_extra=tunable(0.005, 0.5))
    pos_error: float = Field(0.2, **_P, json_schema_extra=tunable(0.02, 2.0))
    lag_margin: float = Field(3.0, **_P, json_schema_extra=tunable(1.0, 10.0))
    bw_att_max: float = Field(20.0, **_P, json_schema_extra=tunable(2.0, 100.0))
    pos_ratio: float = Field(8.0, **_P, json_schema_extra=tunable(2.0, 30.0))
    bw_pos_max: float = Field(2.0, **_P, json_schema_extra=tunable(0.2, 10.0))
    stage2_ratio: float = Field(2.0, **_P, json_schema_extra=tunable(0.5, 8.0))
    integral_ratio: float = Field(0.25, **_P, json_schema_extra=tunable(0.02, 2.0))
    cross_ratio: float = Field(0.1, **_P, json_schema_extra=tunable(0.01, 2.0))
    band_ratio: float = Field(2.5, **_P, json_schema_extra=tunable(0.5, 20.0))
    rate_max_att: float = Field(3.0, **_P, json_schema_extra=tunable(0.5, 20.0, limit=True))
    speed_max_xy: float = Field(5.0, **_P, json_schema_extra=tunable(0.5, 20.0, limit=True))
    speed_max_z: float = Field(3.0, **_P, json_schema_extra=tunable(0.5, 10.0, limit=True))
    tilt_max: float = Field(math.radians(35.0), gt=0, lt=math.pi / 2, allow_inf_nan=False,
                            json_schema_extra=tunable(0.17, 1.4, log=False, limit=True))
    tilt_ratio: float = Field(4.0, **_P, json_schema_extra=tunable(1.0, 20.0))
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False, json_schema_extra=tunable(0.2, 5.0, limit=True))
    filter_ratio: float = Field(1.0, **_P, json_schema_extra=tunable(0.3, 5.0))
    filter_inner: float = Field(4.0, **_P, json_schema_extra=tunable(1.0, 10.0))
    filter_share: float = Field(1.0, gt=0, le=1, allow_inf_nan=False, json_schema_extra=tunable(0.2, 1.0, log=False))


#: Index of each design choice in the packed parameters (after the model block).
G = field_layout(FxtSatGains, MODEL_SIZE)

#: Channel groups and the per-group derived parameters (see :func:`derived_gains`).
GROUPS = ("xy", "z", "att", "yaw")
CHANNEL_KEYS = ("ka1", "ka2", "eps1", "kb1", "kb2", "eps2", "ki1", "ki2", "eps0", "band", "L1", "L2", "cross",
                "iL1", "iL2")  # iL = 1/L (0 for no bound): the kernel multiplies instead of dividing
#: Offsets of a channel's entries from its first (``g[o + C.ka1]``), derived from CHANNEL_KEYS.
C = segments("ChannelLayout", [(k, 1) for k in CHANNEL_KEYS])
#: Layout of the derived block that follows the gains.
D = segments("FxtSatDerived", [(f"{g}_{k}", 1) for g in GROUPS for k in CHANNEL_KEYS]
             + [("l", 1), ("force_min", 1), ("force_max", 1), ("filter_wn", 1), ("filter_iacc", 1), ("filter_irate", 1),
                ("tilt_max", 1)])
#: Offset of the derived block in the packed parameters.
OFF = MODEL_SIZE + len(G)


def authority(vehicle) -> dict:
    """Available accelerations of the nominal vehicle at hover, from its motor limits.

    The limits are the model's motors' own (``[model] force_min/force_max``, default the
    plant's); a missing one of a limited pair is the feasibility limit
    (:attr:`~fxtquad.plant.Vehicle.force_limit`, twice hover by default) or 0. Unlimited
    motors give infinite authority: the law then has no input bound to respect and its
    bandwidths are the caps ``bw_att_max``, ``bw_pos_max``.

    Parameters
    ----------
    vehicle : Vehicle
        The controller's nominal model.

    Returns
    -------
    dict
        ``force_min``, ``force_max``, ``hover`` [N]; ``headroom`` [N] per motor at hover
        (the smaller of up and down); ``roll``, ``pitch``, ``yaw`` [rad/s^2] the angular
        acceleration with all of it used differentially; ``up``, ``down`` [m/s^2] the
        vertical acceleration with all motors at a limit.

    Raises
    ------
    InputError
        The nominal motors cannot hover the nominal mass.
    """
    if vehicle.actuators.limited:
        fmin = float(vehicle.force_floor)
        fmax = float(vehicle.force_limit)
    else:  # unlimited motors: nothing to design around, the bandwidth caps govern
        fmin, fmax = -math.inf, math.inf
    hover = vehicle.hover_force
    head = min(fmax - hover, hover - fmin)
    if not head > 0.0:
        raise InputError(f"model.force_max: the nominal motors ({fmin:g}-{fmax:g} N) cannot hover "
                         f"{vehicle.m:g} kg (needs {hover:.4g} N each with headroom)")
    k = vehicle.moment_gain * vehicle.l
    return {"force_min": fmin, "force_max": fmax, "hover": hover, "headroom": head,
            "roll": 2.0 * head * k / vehicle.Jx, "pitch": 2.0 * head * k / vehicle.Jy,
            "yaw": 4.0 * head * k / vehicle.Jz,
            "up": 4.0 * fmax / vehicle.m - vehicle.g, "down": vehicle.g - 4.0 * fmin / vehicle.m}


def _stage(omega, scale):
    """k1, k2, eps of Phi with Phi(scale) ~= omega*scale and slope 1.25*omega at zero."""
    return omega * math.sqrt(scale) / 2.0, omega / (2.0 * math.sqrt(scale)), scale / 4.0


def _channel(gn, omega, scale, band_scale, rate_max, acc_max):
    ka1, ka2, eps1 = _stage(omega, scale)
    w2 = gn.stage2_ratio * omega
    kb1, kb2, eps2 = _stage(w2, omega * scale)
    w0 = gn.integral_ratio * omega
    ki1, ki2, eps0 = _stage(w0, scale / w0)
    l1 = min(rate_max, acc_max / omega)
    return {"omega": omega, "ka1": ka1, "ka2": ka2, "eps1": eps1, "kb1": kb1, "kb2": kb2, "eps2": eps2,
            "ki1": ki1, "ki2": ki2, "eps0": eps0, "band": gn.band_ratio * band_scale, "L1": l1, "L2": acc_max,
            "cross": gn.cross_ratio * omega * omega}


def derived_gains(gains: FxtSatGains, vehicle) -> dict:
    """Every stage's gains and bounds from the nominal vehicle (the gain-scaling rule).

    Rule (docs/fxt-ibs.md): ``A_att = att_share * min(roll, pitch)`` of :func:`authority`;
    ``omega_att = min(sqrt(A_att/att_error), 1/(lag_margin tau), bw_att_max)``;
    ``omega_pos = min(omega_att/pos_ratio, bw_pos_max)``; yaw like attitude with
    ``yaw_share``. Each stage's fixed-time term has ``Phi(E) ~= omega E``; stage 1 is
    bounded by ``L1 = min(rate/speed max, L2/omega)``, stage 2 by ``L2`` = the channel's
    acceleration share (horizontal: ``g tan(tilt_max)``; vertical: the smaller of up and
    down with ``thrust_share``).

    Returns
    -------
    dict
        ``{group: {omega, ka1, ka2, eps1, kb1, kb2, eps2, ki1, ki2, eps0, band, L1, L2, cross}}``
        for xy, z, att, yaw (SI units of each chain), and ``authority``, ``filter_wn`` [rad/s].
    """
    a = authority(vehicle)
    tau = vehicle.actuators.time_constant
    a_att = gains.att_share * min(a["roll"], a["pitch"])
    a_yaw = gains.yaw_share * a["yaw"]
    lag_cap = 1.0 / (gains.lag_margin * tau) if tau > 0 else math.inf
    w_att = min(math.sqrt(a_att / gains.att_error), lag_cap, gains.bw_att_max)
    w_yaw = min(math.sqrt(a_yaw / gains.att_error), lag_cap, gains.bw_att_max)
    w_pos = min(w_att / gains.pos_ratio, gains.bw_pos_max)
    up = 4.0 * a["force_max"] * gains.thrust_share / vehicle.m - vehicle.g
    a_z = min(up, a["down"] * gains.thrust_share)
    if not a_z > 0.0:
        raise InputError("controller.gains.thrust_share: leaves no upward acceleration on the nominal vehicle")
    tilt = min(gains.tilt_max, gains.tilt_ratio * a_att / w_att ** 2)
    a_xy = vehicle.g * math.tan(tilt)
    out = {"xy": _channel(gains, w_pos, gains.pos_error, gains.pos_error, gains.speed_max_xy, a_xy),
           "z": _channel(gains, w_pos, gains.pos_error, gains.pos_error, gains.speed_max_z, a_z),
           "att": _channel(gains, w_att, gains.att_error, gains.att_error, gains.rate_max_att, a_att),
           "yaw": _channel(gains, w_yaw, gains.att_error, gains.att_error, gains.rate_max_att, a_yaw)}
    out["authority"] = a
    out["filter_wn"] = gains.filter_ratio * w_att
    out["filter_acc"] = gains.filter_share * a_att
    out["filter_rate"] = out["filter_acc"] / out["filter_wn"]
    out["tilt_max"] = tilt
    return out


def derived_vector(gains: FxtSatGains, vehicle) -> np.ndarray:
    """The derived block of the packed parameters, in :data:`D` order."""
    d = derived_gains(gains, vehicle)
    p = np.zeros(D.size)
    for grp in GROUPS:
        ch = dict(d[grp], iL1=1.0 / d[grp]["L1"], iL2=1.0 / d[grp]["L2"])
        for k in CHANNEL_KEYS:
            p[getattr(D, f"{grp}_{k}")] = ch[k]
    p[D.l] = vehicle.l
    p[D.force_min] = d["authority"]["force_min"]
    p[D.force_max] = d["authority"]["force_max"]
    p[D.filter_wn] = d["filter_wn"]
    p[D.filter_iacc] = 1.0 / d["filter_acc"]
    p[D.filter_irate] = 1.0 / d["filter_rate"]
    p[D.tilt_max] = d["tilt_max"]
    return p


@jit_helper
def bsat(p, inv_lim):
    """Smooth bound ``p / sqrt(1 + (p/L)^2)`` and its derivative, given ``inv_lim = 1/L``.

    ``|value| < L``, slope 1 at 0, every derivative finite; ``inv_lim = 0`` is no bound.
    """
    q = p * inv_lim
    r = 1.0 / math.sqrt(1.0 + q * q)
    return p * r, r * r * r


@jit_function
def sat_channel(e, de, acc_ref, xi, g, o, integral):
    """One saturated chain (module docstring); ``g[o + C.<key>]`` holds its :data:`CHANNEL_KEYS`.

    Returns the demanded second derivative and xi'.
    """
    ka1 = g[o + C.ka1]
    ka2 = g[o + C.ka2]
    eps1 = g[o + C.eps1]
    kb1 = g[o + C.kb1]
    kb2 = g[o + C.kb2]
    eps2 = g[o + C.eps2]
    band = g[o + C.band]
    l1 = g[o + C.L1]
    cross = g[o + C.cross]
    il1 = g[o + C.iL1]
    il2 = g[o + C.iL2]
    if integral:
        p0, dp0, ddp0 = fxt_phi(xi, g[o + C.ki1], g[o + C.ki2], g[o + C.eps0])
    else:
        p0 = 0.0
        dp0 = 0.0
        ddp0 = 0.0
    z1 = e + p0
    f1, df1, _ = fxt_phi(z1, ka1, ka2, eps1)
    s1, ds = bsat(f1, il1)
    w = 1.0 if (integral and abs(e) <= band and abs(f1) <= l1) else 0.0
    dz1 = de + dp0 * w * e
    extra = w * (dp0 * e + xi)
    dextra = w * (ddp0 * e * e + dp0 * de + e)
    z2 = de + extra + s1
    f2, _, _ = fxt_phi(z2, kb1, kb2, eps2)
    s2, _ = bsat(f2, il2)
    return acc_ref + dextra + ds * df1 * dz1 + cross * z1 + s2, w * e


@jit_helper
def allocate(u1, u2, u3, u4, l, fmin, fmax):
    """Attitude-first allocation of eq. 5 inputs into ``[fmin, fmax]`` per motor.

    Returns
    -------
    u1, u2, u3, u4 : float
        Feasible inputs [N, N m].
    cut_att, cut_thrust : float
        1.0 where the moments or the thrust were changed, else 0.0 (floats keep the returned
        tuple homogeneous, as the C export needs).
    """
    a = u2 / l  # F4 - F2
    b = u3 / l  # F3 - F1
    c = u4 / l  # F4 + F2 - F1 - F3
    width = fmax - fmin
    cut_att = 0.0
    if max(abs(a), abs(b)) > width:  # roll/pitch differential alone does not fit: scale it, keep its direction
        k = width / max(abs(a), abs(b))
        a *= k
        b *= k
        u2 *= k
        u3 *= k
        cut_att = 1.0
    c_max = 2.0 * width - abs(a) - abs(b)  # exact: force spread = max(|a|, |b|, (|a| + |b| + |c|)/2)
    if abs(c) > c_max:
        c = c_max if c > 0 else -c_max
        u4 = c * l
        cut_att = 1.0
    d1 = -0.25 * c - 0.5 * b
    d3 = -0.25 * c + 0.5 * b
    d2 = 0.25 * c - 0.5 * a
    d4 = 0.25 * c + 0.5 * a
    dmin = min(min(d1, d2), min(d3, d4))
    dmax = max(max(d1, d2), max(d3, d4))
    lo = 4.0 * (fmin - dmin)
    hi = 4.0 * (fmax - dmax)
    cut_thrust = 0.0
    if u1 < lo:
        u1 = lo
        cut_thrust = 1.0
    elif u1 > hi:
        u1 = hi
        cut_thrust = 1.0
    return u1, u2, u3, u4, cut_att, cut_thrust


@jit_function
def fxt_sat_law(x, xc, r, g, dax, day, daz, dm1, dm2, dm3, u, dxc, aux):
    """The fxt-ibs-sat / fxt-bs-sat law (module docstring): writes ``u``, ``aux`` and its states' ``dxc``.

    ``dax, day, daz`` [m/s^2] are subtracted from the position chains' demands before the
    tilt limit, ``dm1, dm2, dm3`` [N m] from the demanded moments before the allocation (a
    disturbance estimate, or zeros for the plain law, whose numbers ``v - 0.0 = v`` keeps).
    State: the fxt laws' (:data:`fxtquad.control.fxt.IBS` or ``BS``).
    """
    integral = g[G.integral] > 0.5
    o = IBS.filter if integral else BS.filter
    xi0 = xc[IBS.integral] if integral else 0.0
    xi1 = xc[IBS.integral + 1] if integral else 0.0
    xi2 = xc[IBS.integral + 2] if integral else 0.0
    ax, dxi0 = sat_channel(r[REF.x] - x[X], r[REF.vx] - x[DX], r[REF.ax], xi0, g, OFF + D.xy_ka1, integral)
    ay, dxi1 = sat_channel(r[REF.y] - x[Y], r[REF.vy] - x[DY], r[REF.ay], xi1, g, OFF + D.xy_ka1, integral)
    az, dxi2 = sat_channel(r[REF.z] - x[Z], r[REF.vz] - x[DZ], r[REF.az], xi2, g, OFF + D.z_ka1, integral)
    ax = ax - dax
    ay = ay - day
    az = az - daz
    mm = g[M.m]
    gg = g[M.g]
    # tilt and upward-thrust limits of the inverse solution (eq. 78, corrected: E12)
    fx, fy, fz = limit_demand(ax, ay, gg + az, g[G.fz_min], g[OFF + D.tilt_max])
    cut_xy = fx != ax or fy != ay
    cut_z = fz != gg + az
    psi_d = r[REF.yaw]
    s, c = sincos(psi_d)
    h_fwd = fx * c + fy * s
    h_lat = fx * s - fy * c
    theta_d = math.atan2(h_fwd, fz)
    phi_d = math.atan2(h_lat, math.sqrt(h_fwd * h_fwd + fz * fz))
    cc = sincos(x[PHI])[1] * sincos(x[THETA])[1]
    if cc < COS_TILT_FLOOR:
        cc = COS_TILT_FLOOR
    u1 = mm * fz / cc
    # rate- and magnitude-limited command filter on the desired roll and pitch
    wn = g[OFF + D.filter_wn]
    wi = g[G.filter_inner] * wn
    ia = g[OFF + D.filter_iacc]  # 1/A_f
    ir = g[OFF + D.filter_irate]  # 1/R_f
    phi_f = xc[o]
    dphi_f = xc[o + 1]
    th_f = xc[o + 2]
    dth_f = xc[o + 3]
    ddphi_f = bsat(wi * (bsat(wn * (phi_d - phi_f), ir)[0] - dphi_f), ia)[0]
    ddth_f = bsat(wi * (bsat(wn * (theta_d - th_f), ir)[0] - dth_f), ia)[0]
    xi3 = xc[IBS.integral + 3] if integral else 0.0
    xi4 = xc[IBS.integral + 4] if integral else 0.0
    xi5 = xc[IBS.integral + 5] if integral else 0.0
    vphi, dxi3 = sat_channel(phi_f - x[PHI], dphi_f - x[DPHI], ddphi_f, xi3, g, OFF + D.att_ka1, integral)
    vth, dxi4 = sat_channel(th_f - x[THETA], dth_f - x[DTHETA], ddth_f, xi4, g, OFF + D.att_ka1, integral)
    vpsi, dxi5 = sat_channel(wrap(psi_d - x[PSI]), r[REF.yaw_rate] - x[DPSI], r[REF.yaw_acc], xi5, g, OFF + D.yaw_ka1, integral)
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    m2 = (jx * vphi - dm1 - (jy - jz) * x[DTHETA] * x[DPSI]) / k
    m3 = (jy * vth - dm2 - (jz - jx) * x[DPHI] * x[DPSI]) / k
    m4 = (jz * vpsi - dm3 - (jx - jy) * x[DPHI] * x[DTHETA]) / k
    u[0], u[1], u[2], u[3], cut_att, cut_thrust = allocate(u1, m2, m3, m4, g[OFF + D.l], g[OFF + D.force_min],
                                                           g[OFF + D.force_max])
    aux[0] = phi_d
    aux[1] = theta_d
    if integral:
        # conditional integration extended to saturation: no integration while the demand is cut
        dxc[IBS.integral] = 0.0 if cut_xy else dxi0
        dxc[IBS.integral + 1] = 0.0 if cut_xy else dxi1
        dxc[IBS.integral + 2] = 0.0 if (cut_z or cut_thrust > 0.5) else dxi2
        dxc[IBS.integral + 3] = 0.0 if cut_att > 0.5 else dxi3
        dxc[IBS.integral + 4] = 0.0 if cut_att > 0.5 else dxi4
        dxc[IBS.integral + 5] = 0.0 if cut_att > 0.5 else dxi5
    dxc[o] = dphi_f
    dxc[o + 1] = ddphi_f
    dxc[o + 2] = dth_f
    dxc[o + 3] = ddth_f


@jit_controller
def fxt_sat_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs-sat / fxt-bs-sat law (:func:`fxt_sat_law`, nothing subtracted)."""
    fxt_sat_law(x, xc, r, g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, u, dxc, aux)


class FxtIBSSat(KernelController):
    """Saturation-aware fixed-time integral backstepping (``fxt-ibs-sat``; module docstring).

    Parameters
    ----------
    gains : FxtSatGains, optional
        Design ratios; the stage gains follow from the nominal vehicle (:func:`derived_gains`).
    """

    name = "fxt-ibs-sat"
    kernel = staticmethod(fxt_sat_kernel)
    gains_class = FxtSatGains
    _integral = True

    @classmethod
    def fixed_gains(cls) -> dict:
        """``integral``: True for the integral law, False for its ``-bs`` sibling."""
        return {"integral": cls._integral}

    def __init__(self, gains: FxtSatGains | None = None):
        self.gains = self.make_gains(gains).model_copy(update={"integral": self._integral})
        self.layout, self.state_names = state_layout(self._integral)

    def params(self, vehicle) -> np.ndarray:
        """Packed parameters: model block, design ratios, then the derived block :data:`D`."""
        return np.concatenate([model_vector(vehicle), pack_fields(self.gains), derived_vector(self.gains, vehicle)])

    #: Integrators at zero; the command filter starts at the desired attitude, at rest
    #: (the same layout and start as fxt-ibs, so the same function).
    initial_state = FxtIBS.initial_state


class FxtBSSat(FxtIBSSat):
    """``fxt-bs-sat``: :class:`FxtIBSSat` without the integral stage."""

    name = "fxt-bs-sat"
    _integral = False
    unused_gains = ("integral_ratio", "band_ratio")


def _region_error(ch) -> float:
    """Largest |z1| [m or rad] with |Phi1(z1)| <= L1/2 (stage 1 well inside its bound)."""
    lo, hi = 0.0, 1e6
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        f = fxt_phi.py_func(mid, ch["ka1"], ch["ka2"], ch["eps1"])[0]
        lo, hi = (mid, hi) if f <= 0.5 * ch["L1"] else (lo, mid)
    return lo


def settling_bound_sat(gains: FxtSatGains | None = None, vehicle=None) -> dict:
    """Settling-time bounds of the saturated chains [s] and the region where they hold.

    Inside the region Omega (every stage term at most half its bound, no allocation cut)
    ``sat(p, L) >= p * 2/sqrt(5)``, so Lemma 1 holds with the gains scaled by 2/sqrt(5):
    ``T_group = lemma1_tmax`` of the scaled stage gains, summed over the stages as in
    :func:`fxtquad.control.fxt.settling_bound`. From outside Omega the position error
    first shrinks at least at ``L1_xy/sqrt(5)`` (stage 1 at half bound or more), so the
    settling time from an initial error e0 is at most ``reach(e0) + T`` with
    ``reach(e0) = max(0, e0 - e_Omega) sqrt(5) / L1_xy`` (docs/fxt-ibs.md).

    Parameters
    ----------
    gains : FxtSatGains, optional
    vehicle : Vehicle, optional
        Nominal model; default ``paper-limited``.

    Returns
    -------
    dict
        ``position_xy``, ``altitude``, ``attitude``, ``yaw``, ``position`` [s] (in Omega);
        ``region_xy``, ``region_z`` [m] (e_Omega), ``reach_speed_xy``, ``reach_speed_z`` [m/s].
    """
    from ..plant.vehicle import PRESETS

    gn = gains or FxtSatGains()
    veh = vehicle if vehicle is not None else PRESETS["paper-limited"]
    d = derived_gains(gn, veh)
    q = 2.0 / math.sqrt(5.0)

    def group(ch):
        # stage 2 in the weighted coordinate sqrt(lambda) z2: gains k lambda^(+-1/4), lambda = 1/cross
        lam = 1.0 / ch["cross"]
        k1 = q * min(ch["ka1"], ch["kb1"] * lam ** 0.25)
        k2 = q * min(ch["ka2"], ch["kb2"] * lam ** -0.25)
        t = lemma1_tmax(k1, k2, 2)
        if gn.integral:
            t += lemma1_tmax(min(k1, q * ch["ki1"]), min(k2, q * ch["ki2"]), 3)
        return t

    out = {"position_xy": group(d["xy"]), "altitude": group(d["z"]), "attitude": group(d["att"]),
           "yaw": group(d["yaw"])}
    out["position"] = max(out["position_xy"], out["altitude"]) + max(out["attitude"], out["yaw"])
    out["region_xy"] = _region_error(d["xy"])
    out["region_z"] = _region_error(d["z"])
    out["reach_speed_xy"] = d["xy"]["L1"] / math.sqrt(5.0)
    out["reach_speed_z"] = d["z"]["L1"] / math.sqrt(5.0)
    return out


def settling_curve_bound(e0: float, direction, bound: dict) -> float:
    """Stated settling bound [s] from an initial position error ``e0`` [m] along a unit ``direction``."""
    dx = math.hypot(direction[0], direction[1]) * e0
    dz = abs(direction[2]) * e0
    reach = max(max(0.0, dx - bound["region_xy"]) / bound["reach_speed_xy"],
                max(0.0, dz - bound["region_z"]) / bound["reach_speed_z"])
    return reach + bound["position"]
