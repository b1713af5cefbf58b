"""The full rigid-body quadrotor: 6-DoF Newton-Euler with a unit quaternion.

Eq. 6 of the paper is a design model: it integrates Euler-angle accelerations as
if the Euler rates were body rates. This plant is the vehicle itself (equations,
frames and conventions in docs/rigid-body.md).

State ``x`` (13,), world frame ENU-like with z up, gravity along -z::

    x = [x, y, z,  vx, vy, vz,  qw, qx, qy, qz,  p, q, r]

position [m], world velocity [m/s], the Hamilton unit quaternion (scalar first)
rotating body vectors into the world (any non-zero quaternion is read as ``q/|q|``),
and the body angular velocity [rad/s].

Input ``uin`` (13,)::

    uin[0:4]   = u1..u4, the eq. 5 inputs actually applied
    uin[4:7]   = wind velocity at the vehicle, world frame [m/s]
    uin[7:10]  = external force, world frame [N]
    uin[10:13] = external torque, body frame [N m]

Dynamics::

    m dv/dt = u1 R e3 - m g e3 + R F_drag + F_ext
    dq/dt   = 0.5 q (x) [0, w]
    J dw/dt = tau - w x J w - w x (h e3) + tau_ext
    tau     = (k u2, k u3, k_yaw u4),  k = Vehicle.moment_gain,
              k_yaw = moment_gain * kappa / l    (kappa = Vehicle.yaw_torque_ratio)
    F_drag  = -c * |v_b| * v_b (elementwise c),  v_b = R^T (v - wind)

With ``kappa = l`` the yaw authority is eq. 6's. The rotor momentum
``h = J_r (Om1 - Om2 + Om3 - Om4)`` (rotors 1 and 3 spin about +z, the sign that
makes ``u4`` a positive yaw torque) uses ``Om_i = sqrt(max(F_i, 0) / k_f)`` with the
motor forces ``F_i`` from inverting eq. 5; it is evaluated only when ``J_r > 0``.
Wind, drag, external force and torque are read only when the ``environment`` flag
is set: with it off, ``uin[4:13]`` is never read and the result is bit for bit that
of the plant without an environment.

Integration: the engine's RK4 on the 13 states, the quaternion included as a plain
4-vector (its derivative is exactly tangent to the unit sphere, so RK4 drifts off
it only at O(dt^5) per step); :func:`rigid_body_normalise` is the per-step projection (the engine calls it) that
puts it back on the sphere. The rotation matrix uses ``2 / |q|^2`` so that it is a
rotation even between renormalisations.

Output map: :func:`rigid_body_output` gives the eq. 7 state the controllers read
(ZYX Euler angles and Euler-angle rates); the rates are NaN where
``cos(theta) < COS_PITCH_MIN`` (pitch within 0.057 deg of +-90 deg), or where the pitch
at its present rate would reach that band within ``pitch_horizon`` (two steps in a
flight, so that a fast loop cannot step over the band), which the engine reports as the
status ``output-non-finite``, with a message naming the singularity.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import atan2
from ..blocks import PlantBlock, jit_measure, jit_output, jit_plant, jit_project
from ..errors import InputError
from ..params import field_layout, pack_fields
from . import quadrotor as _eq7
from .payload import L as PL
from .payload import SIGNAL as PAYLOAD_SIGNAL
from .payload import gravity_torque, payload_params
from .vehicle import Vehicle

# --- state, input and output layout ------------------------------------------------------
X, Y, Z, VX, VY, VZ, QW, QX, QY, QZ, P, Q, R = range(13)
STATE_SIZE = 13
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "qw", "qx", "qy", "qz", "p", "q", "r")
#: Time-series columns the rigid-body plant adds to the eq. 7 ones, with their state index.
EXTRA_COLUMNS = (("qw", QW), ("qx", QX), ("qy", QY), ("qz", QZ), ("p", P), ("q", Q), ("r", R))
#: ``[limits]`` group of each state (the engine's divergence box): a unit quaternion's
#: entries never exceed 1, so for them the group only matters for the non-finite check.
STATE_GROUPS = ("position",) * 3 + ("velocity",) * 3 + ("angle",) * 4 + ("rate",) * 3
INPUT_SIZE = 13
U_SLICE, WIND_SLICE, FORCE_SLICE, TORQUE_SLICE = slice(0, 4), slice(4, 7), slice(7, 10), slice(10, 13)
#: Size of the output (the eq. 7 state, order of :data:`fxtquad.plant.quadrotor.STATE_NAMES`).
OUTPUT_SIZE = _eq7.STATE_SIZE

#: Below this |cos(pitch)| the Euler rates are reported as NaN (pitch within
#: acos(1e-3) = 89.943 deg of level, i.e. 0.057 deg of +-90 deg): there the
#: kinematics ``dpsi = (q sin phi + r cos phi) / cos theta`` amplify body rates by
#: more than 1000 and roll and yaw stop being separately defined.
COS_PITCH_MIN = 1e-3
#: Below this ``||q|^2 - 1|`` the normalisation uses its first-order form (error ~3 d^2 / 8 < 1e-16).
_NEWTON_BAND = 1e-8

_NonNeg = Field(ge=0, allow_inf_nan=False)
_Pos = Field(gt=0, allow_inf_nan=False)


class RigidBodyParams(BaseModel):
    """Parameters of the rigid-body plant; packed in field order by :meth:`pack`.

    Build it with :meth:`from_vehicle`. The index of every field in the packed
    vector is :data:`PARAM_INDEX` (``PARAM_INDEX.<field>``, derived from this class by
    :func:`fxtquad.params.field_layout`, never kept by hand).

    Parameters
    ----------
    m : float
        Mass [kg].
    g : float
        Gravitational acceleration [m/s^2].
    Jx, Jy, Jz : float
        Principal moments of inertia [kg m^2] (body axes are principal axes).
    moment_gain : float
        Torque about body x (y) per unit u2 (u3) [m or 1]: ``Vehicle.moment_gain``.
    yaw_gain : float
        Torque about body z per unit u4: ``moment_gain * kappa / l``.
    l : float
        Arm length [m], to recover motor forces from u (eq. 5) for the rotor speeds.
    rotor_inertia : float
        Spin-axis inertia of one rotor [kg m^2]; 0 turns the gyroscopic term off.
    inv_thrust_coefficient : float
        ``1 / k_f`` [rad^2/(N s^2)]; rotor speed ``Om_i = sqrt(F_i / k_f)``; 0 when unused.
    environment : bool
        Whether wind, drag, external force and torque (``uin[4:13]``) act.
    cx, cy, cz : float
        Quadratic drag coefficients along the body axes [N/(m/s)^2] (RotorPy's
        parasitic drag, rotorpy/vehicles/multirotor.py): ``F_b = -c |v_b| v_b``.
    pitch_horizon : float
        Look-ahead of the output map's singularity check [s] (the engine's wiring sets
        ``PITCH_HORIZON_STEPS * dt``): the Euler rates are NaN as soon as the pitch, at its
        present rate, would reach the band ``cos(theta) < COS_PITCH_MIN`` within it, so a
        fast loop through +-90 deg cannot step over the band unseen. 0: the band alone.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    m: float = _Pos
    g: float = _Pos
    Jx: float = _Pos
    Jy: float = _Pos
    Jz: float = _Pos
    moment_gain: float = _Pos
    yaw_gain: float = _Pos
    l: float = _Pos
    rotor_inertia: float = _NonNeg
    inv_thrust_coefficient: float = _NonNeg
    environment: bool = False
    cx: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    cy: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    cz: float = Field(default=0.0, ge=0, allow_inf_nan=False)
    pitch_horizon: float = Field(default=0.0, ge=0, allow_inf_nan=False)

    @classmethod
    def from_vehicle(cls, vehicle: Vehicle, **environment) -> "RigidBodyParams":
        """Plant parameters of ``vehicle``; ``environment`` sets ``environment``, ``cx``, ``cy``, ``cz``, ``pitch_horizon``.

        Parameters
        ----------
        vehicle : Vehicle
            Mass, inertia, moment model, arm, torque ratio, rotor inertia, k_f.
        **environment
            Optional ``environment`` (bool), drag coefficients ``cx, cy, cz`` [N/(m/s)^2]
            and ``pitch_horizon`` [s].

        Returns
        -------
        RigidBodyParams

        Raises
        ------
        InputError
            An unknown or invalid environment entry; the message names it (``plant.<field>``).
        """
        from pydantic import ValidationError

        from ..errors import validation_message

        unknown = sorted(set(environment) - {"environment", "cx", "cy", "cz", "pitch_horizon"})
        if unknown:
            raise InputError(f"plant.{unknown[0]}: not an environment parameter; "
                             "choose environment, cx, cy, cz or pitch_horizon")
        kf = vehicle.thrust_coefficient
        try:
            return cls(m=vehicle.m, g=vehicle.g, Jx=vehicle.Jx, Jy=vehicle.Jy, Jz=vehicle.Jz,
                       moment_gain=vehicle.moment_gain,
                       yaw_gain=vehicle.moment_gain * vehicle.yaw_torque_ratio / vehicle.l,
                       l=vehicle.l, rotor_inertia=vehicle.rotor_inertia,
                       inv_thrust_coefficient=(1.0 / kf) if (kf is not None and vehicle.rotor_inertia > 0) else 0.0,
                       **environment)
        except ValidationError as err:
            raise InputError(validation_message(err, prefix="plant")) from None

    def pack(self) -> np.ndarray:
        """The float64 vector the compiled kernels read, shape ``(len(PARAM_INDEX),)``."""
        return pack_fields(self)


#: Index of every field in :meth:`RigidBodyParams.pack`'s vector (``PARAM_INDEX.m``, ...).
PARAM_INDEX = field_layout(RigidBodyParams)
PARAM_SIZE = len(PARAM_INDEX)
_M, _G = PARAM_INDEX.m, PARAM_INDEX.g
_JX, _JY, _JZ = PARAM_INDEX.Jx, PARAM_INDEX.Jy, PARAM_INDEX.Jz
_KM, _KYAW, _L = PARAM_INDEX.moment_gain, PARAM_INDEX.yaw_gain, PARAM_INDEX.l
_JR, _IKF = PARAM_INDEX.rotor_inertia, PARAM_INDEX.inv_thrust_coefficient
_ENV = PARAM_INDEX.environment
_CX, _CY, _CZ = PARAM_INDEX.cx, PARAM_INDEX.cy, PARAM_INDEX.cz
_HORIZON = PARAM_INDEX.pitch_horizon


def plant_params(vehicle: Vehicle, **environment) -> np.ndarray:
    """Packed rigid-body parameters of ``vehicle`` (``RigidBodyParams.from_vehicle(...).pack()``).

    Parameters
    ----------
    vehicle : Vehicle
    **environment
        ``environment`` (bool), ``cx``, ``cy``, ``cz`` [N/(m/s)^2].

    Returns
    -------
    (PARAM_SIZE,) ndarray of float64
    """
    return RigidBodyParams.from_vehicle(vehicle, **environment).pack()


# --- kernels -----------------------------------------------------------------------------
@jit_plant
def rigid_body_rhs(t, x, uin, p, dx):
    """Newton-Euler right-hand side ``dx = f(x, uin)`` (module docstring); t is unused.

    Shapes: x (13,), uin (13,), p (PARAM_SIZE,), dx (13,) out. Units as in the module docstring.
    """
    qw = x[QW]
    qx = x[QX]
    qy = x[QY]
    qz = x[QZ]
    wp = x[P]
    wq = x[Q]
    wr = x[R]
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)  # rotation of q/|q| even if |q| != 1
    # third column of R: the thrust direction b3 in the world
    r02 = s * (qx * qz + qw * qy)
    r12 = s * (qy * qz - qw * qx)
    r22 = 1.0 - s * (qx * qx + qy * qy)
    m = p[_M]
    a = uin[0] / m
    ax = r02 * a
    ay = r12 * a
    az = r22 * a - p[_G]
    tx = p[_KM] * uin[1]
    ty = p[_KM] * uin[2]
    tz = p[_KYAW] * uin[3]
    jr = p[_JR]
    if jr > 0.0:
        # motor forces from eq. 5 inverted, then rotor speeds F = k_f Om^2
        l = p[_L]
        s24 = 0.5 * (uin[0] + uin[3] / l)
        s13 = 0.5 * (uin[0] - uin[3] / l)
        d42 = uin[1] / l
        d31 = uin[2] / l
        ikf = p[_IKF]
        om1 = math.sqrt(max(0.5 * (s13 - d31), 0.0) * ikf)
        om2 = math.sqrt(max(0.5 * (s24 - d42), 0.0) * ikf)
        om3 = math.sqrt(max(0.5 * (s13 + d31), 0.0) * ikf)
        om4 = math.sqrt(max(0.5 * (s24 + d42), 0.0) * ikf)
        h = jr * (om1 - om2 + om3 - om4)  # rotor angular momentum along body +z
        tx -= h * wq  # -(w x h e3) = (-h q, h p, 0)
        ty += h * wp
    if p[_ENV] != 0.0:
        r00 = 1.0 - s * (qy * qy + qz * qz)
        r01 = s * (qx * qy - qw * qz)
        r10 = s * (qx * qy + qw * qz)
        r11 = 1.0 - s * (qx * qx + qz * qz)
        r20 = s * (qx * qz - qw * qy)
        r21 = s * (qy * qz + qw * qx)
        e0 = x[VX] - uin[4]
        e1 = x[VY] - uin[5]
        e2 = x[VZ] - uin[6]
        b0 = r00 * e0 + r10 * e1 + r20 * e2  # v_b = R^T (v - wind)
        b1 = r01 * e0 + r11 * e1 + r21 * e2
        b2 = r02 * e0 + r12 * e1 + r22 * e2
        nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
        f0 = -p[_CX] * nb * b0
        f1 = -p[_CY] * nb * b1
        f2 = -p[_CZ] * nb * b2
        ax += (r00 * f0 + r01 * f1 + r02 * f2 + uin[7]) / m
        ay += (r10 * f0 + r11 * f1 + r12 * f2 + uin[8]) / m
        az += (r20 * f0 + r21 * f1 + r22 * f2 + uin[9]) / m
        tx += uin[10]
        ty += uin[11]
        tz += uin[12]
    dx[X] = x[VX]
    dx[Y] = x[VY]
    dx[Z] = x[VZ]
    dx[VX] = ax
    dx[VY] = ay
    dx[VZ] = az
    # q' = 0.5 q (x) [0, w]
    dx[QW] = -0.5 * (qx * wp + qy * wq + qz * wr)
    dx[QX] = 0.5 * (qw * wp + qy * wr - qz * wq)
    dx[QY] = 0.5 * (qw * wq + qz * wp - qx * wr)
    dx[QZ] = 0.5 * (qw * wr + qx * wq - qy * wp)
    jx = p[_JX]
    jy = p[_JY]
    jz = p[_JZ]
    # Euler's equations: J w' = tau - w x J w
    dx[P] = (tx + (jy - jz) * wq * wr) / jx
    dx[Q] = (ty + (jz - jx) * wr * wp) / jy
    dx[R] = (tz + (jx - jy) * wp * wq) / jz


@jit_plant
def rigid_body_payload_rhs(t, x, uin, p, dx):
    """The rigid body carrying a payload from its start (:mod:`.payload`): the parameters switch,
    the payload's gravity torque ``r x R^T (0, 0, -mass g)`` adds to Euler's equations.

    p = [rigid-body parameters before (PARAM_SIZE), after, payload.L entries].
    """
    tail = 2 * PARAM_SIZE
    if p[tail + PL.on] == 0.0:  # before the payload's step (its event sets the switch)
        rigid_body_rhs(t, x, uin, p[:PARAM_SIZE], dx)
        return
    q = p[PARAM_SIZE:tail]
    rigid_body_rhs(t, x, uin, q, dx)
    qw = x[QW]
    qx = x[QX]
    qy = x[QY]
    qz = x[QZ]
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    w = p[tail + PL.weight]
    fx = -w * s * (qx * qz - qw * qy)  # -w times the third row of R
    fy = -w * s * (qy * qz + qw * qx)
    fz = -w * (1.0 - s * (qx * qx + qy * qy))
    tx, ty, tz = gravity_torque(p, tail, fx, fy, fz)
    dx[P] += tx / q[_JX]
    dx[Q] += ty / q[_JY]
    dx[R] += tz / q[_JZ]


@jit_output
def rigid_body_output(x, p, y):
    """The eq. 7 state y (12,) from the rigid-body state x (13,): ZYX angles [rad], Euler rates [rad/s].

    Euler rates are NaN where ``cos(theta) < COS_PITCH_MIN``, or where the pitch, at its
    present rate, would get there within ``pitch_horizon`` (module docstring).
    """
    qw = x[QW]
    qx = x[QX]
    qy = x[QY]
    qz = x[QZ]
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    r00 = 1.0 - s * (qy * qy + qz * qz)
    r10 = s * (qx * qy + qw * qz)
    r20 = s * (qx * qz - qw * qy)
    r21 = s * (qy * qz + qw * qx)
    r22 = 1.0 - s * (qx * qx + qy * qy)
    ct = math.sqrt(r21 * r21 + r22 * r22)  # cos(theta) >= 0, accurate near +-90 deg
    st = -r20
    phi = atan2(r21, r22)  # _jit.atan2: libm's to 1 ulp, about half the cost
    theta = atan2(st, ct)
    psi = atan2(r10, r00)
    y[_eq7.PHI] = phi
    y[_eq7.THETA] = theta
    y[_eq7.PSI] = psi
    ict = 1.0 / ct  # inf at exactly +-90 deg: then the band below catches it first
    sf = r21 * ict  # sin(phi), cos(phi) of phi = atan2(r21, r22), without a sin/cos call
    cf = r22 * ict
    wq = x[Q]
    wr = x[R]
    dtheta = wq * cf - wr * sf
    closing = dtheta if theta >= 0.0 else -dtheta  # > 0: the pitch moves toward +-90 deg
    margin = 0.5 * math.pi - abs(theta) - COS_PITCH_MIN  # rad left before the band (|theta| small: ~ it)
    if ct < COS_PITCH_MIN or (closing > 0.0 and closing * p[_HORIZON] >= margin):
        y[_eq7.DPHI] = math.nan
        y[_eq7.DTHETA] = math.nan
        y[_eq7.DPSI] = math.nan
    else:
        a = wq * sf + wr * cf
        y[_eq7.DPHI] = x[P] + a * st * ict
        y[_eq7.DTHETA] = dtheta
        y[_eq7.DPSI] = a * ict
    y[_eq7.X] = x[X]
    y[_eq7.Y] = x[Y]
    y[_eq7.Z] = x[Z]
    y[_eq7.DX] = x[VX]
    y[_eq7.DY] = x[VY]
    y[_eq7.DZ] = x[VZ]


@jit_measure
def rigid_body_specific_force(x, dx, p, m):
    """Specific force in body axes [m/s^2], ``R^T (dv/dt + g e3)``, from the state x and its derivative dx (13,)."""
    qw = x[QW]
    qx = x[QX]
    qy = x[QY]
    qz = x[QZ]
    s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
    a0 = dx[VX]
    a1 = dx[VY]
    a2 = dx[VZ] + p[_G]
    m[0] = (1.0 - s * (qy * qy + qz * qz)) * a0 + s * (qx * qy + qw * qz) * a1 + s * (qx * qz - qw * qy) * a2
    m[1] = s * (qx * qy - qw * qz) * a0 + (1.0 - s * (qx * qx + qz * qz)) * a1 + s * (qy * qz + qw * qx) * a2
    m[2] = s * (qx * qz + qw * qy) * a0 + s * (qy * qz - qw * qx) * a1 + (1.0 - s * (qx * qx + qy * qy)) * a2


@jit_project
def rigid_body_normalise(x, p):
    """Put the quaternion of x (13,) back on the unit sphere, in place (the engine's per-step projection).

    After one RK4 step ``|q|^2 = 1 + d`` with ``|d|`` ~ 1e-15; then the scale
    ``1 / sqrt(1 + d) = 1 - d/2 + O(d^2)`` is ``1.5 - 0.5 |q|^2`` to far below rounding
    (no square root or division on the hot path); larger deviations are divided out exactly.
    """
    n2 = x[QW] * x[QW] + x[QX] * x[QX] + x[QY] * x[QY] + x[QZ] * x[QZ]
    d = n2 - 1.0
    if abs(d) < _NEWTON_BAND:
        c = 1.0 - 0.5 * d
    else:
        c = 1.0 / math.sqrt(n2)
    x[QW] *= c
    x[QX] *= c
    x[QY] *= c
    x[QZ] *= c




#: Steps of look-ahead of the singularity check in a flight (``pitch_horizon = steps * dt``).
PITCH_HORIZON_STEPS = 2
#: Why the output map can fail (the engine's "output-non-finite" status names it).
SINGULAR_MESSAGE = (f"the ZYX Euler attitude of the rigid body is singular at pitch = +-90 deg "
                    f"(reached, or due within {PITCH_HORIZON_STEPS} steps at the present pitch rate): "
                    "the eq. 7 state the controllers read is undefined there")


def rigid_body_plant(vehicle: Vehicle, y0, drag=(0.0, 0.0, 0.0), environment: bool = False, dt: float = 0.0,
                     payload=None):
    """The rigid-body plant as a wired block (state 13, eq. 7 output 12, quaternion renormalised each step).

    Parameters
    ----------
    vehicle : Vehicle
    y0 : (12,) array_like
        Initial eq. 7 state; the plant starts at :func:`state_from_eq7` of it.
    drag : (3,) array_like
        Quadratic drag coefficients along the body axes [N/(m/s)^2].
    environment : bool
        Compute wind, drag and external force/torque (off: ``uin[4:13]`` is never read).
    dt : float
        Integration step [s]; the singularity check looks ``PITCH_HORIZON_STEPS * dt`` ahead.
    payload : Payload, optional
        A point mass from its start on (:mod:`.payload`); without one the kernel is the rigid body alone.

    Returns
    -------
    PlantBlock
    """
    c = [float(v) for v in drag]
    params = plant_params(vehicle, environment=bool(environment), cx=c[0], cy=c[1], cz=c[2],
                          pitch_horizon=PITCH_HORIZON_STEPS * float(dt))
    kern, signals, events = rigid_body_rhs, (), ()
    if payload is not None:
        params, events = payload_params(params, PARAM_INDEX, payload, vehicle.g)
        kern, signals = rigid_body_payload_rhs, ((PAYLOAD_SIGNAL, payload.mass_at),)
    return PlantBlock("rigid-body", kern, params, state_from_eq7(y0), state_names=STATE_NAMES,
                      output=rigid_body_output, state_is_output=False, groups=STATE_GROUPS,
                      project=rigid_body_normalise, needs_project=True, columns=EXTRA_COLUMNS,
                      singular=SINGULAR_MESSAGE, measure=rigid_body_specific_force,
                      measurements=_eq7.SPECIFIC_FORCE, time_signals=signals, events=events)


# --- Python helpers ----------------------------------------------------------------------
def state_from_eq7(s) -> np.ndarray:
    """Rigid-body state (13,) from an eq. 7 state (12,): the inverse of :func:`rigid_body_output`.

    Parameters
    ----------
    s : (12,) array_like
        Eq. 7 state (order of :data:`fxtquad.plant.quadrotor.STATE_NAMES`): ZYX angles
        [rad], their rates [rad/s], positions [m], velocities [m/s].

    Returns
    -------
    (13,) ndarray
        ``[x, y, z, vx, vy, vz, qw, qx, qy, qz, p, q, r]`` with ``q = qz(psi) qy(theta) qx(phi)``
        and body rates ``p = dphi - sin(theta) dpsi``,
        ``q = cos(phi) dtheta + sin(phi) cos(theta) dpsi``,
        ``r = -sin(phi) dtheta + cos(phi) cos(theta) dpsi``.
    """
    s = np.asarray(s, dtype=float)
    phi, theta, psi = s[_eq7.PHI], s[_eq7.THETA], s[_eq7.PSI]
    dphi, dtheta, dpsi = s[_eq7.DPHI], s[_eq7.DTHETA], s[_eq7.DPSI]
    x = np.zeros(STATE_SIZE)
    x[[X, Y, Z]] = s[[_eq7.X, _eq7.Y, _eq7.Z]]
    x[[VX, VY, VZ]] = s[[_eq7.DX, _eq7.DY, _eq7.DZ]]
    x[QW:QZ + 1] = quaternion_from_euler(phi, theta, psi)
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    x[P] = dphi - st * dpsi
    x[Q] = cf * dtheta + sf * ct * dpsi
    x[R] = -sf * dtheta + cf * ct * dpsi
    return x


def eq7_from_state(x) -> np.ndarray:
    """The eq. 7 state (12,) of a rigid-body state (13,) (Python convenience around the output map).

    Parameters
    ----------
    x : (13,) array_like
        Rigid-body state.

    Returns
    -------
    (12,) ndarray
        Eq. 7 state; Euler rates NaN where ``cos(theta) < COS_PITCH_MIN``.
    """
    y = np.zeros(OUTPUT_SIZE)
    rigid_body_output(np.ascontiguousarray(x, dtype=float), np.zeros(PARAM_SIZE), y)
    return y


def quaternion_from_euler(phi: float, theta: float, psi: float) -> np.ndarray:
    """Unit quaternion ``[qw, qx, qy, qz]`` of ``R = Rz(psi) Ry(theta) Rx(phi)`` (ZYX angles [rad]).

    Returns
    -------
    (4,) ndarray
    """
    cf, sf = math.cos(0.5 * phi), math.sin(0.5 * phi)
    ct, st = math.cos(0.5 * theta), math.sin(0.5 * theta)
    cp, sp = math.cos(0.5 * psi), math.sin(0.5 * psi)
    return np.array([cp * ct * cf + sp * st * sf,
                     cp * ct * sf - sp * st * cf,
                     cp * st * cf + sp * ct * sf,
                     sp * ct * cf - cp * st * sf])


def rotation_matrix(q) -> np.ndarray:
    """Rotation matrix (3, 3), body -> world, of a quaternion ``[qw, qx, qy, qz]`` (normalised here).

    Returns
    -------
    (3, 3) ndarray
    """
    qw, qx, qy, qz = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)],
        [2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)],
        [2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)]])


def attitude_difference(q1, q2) -> float:
    """Rotation angle [rad] of ``q1^-1 q2``, in [0, pi] (sign of either quaternion irrelevant).

    Parameters
    ----------
    q1, q2 : (4,) array_like
        Quaternions ``[qw, qx, qy, qz]`` (normalised here).

    Returns
    -------
    float
    """
    a = np.asarray(q1, dtype=float) / np.linalg.norm(q1)
    b = np.asarray(q2, dtype=float) / np.linalg.norm(q2)
    # q1^-1 q2 = conj(a) (x) b
    w = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3]
    v = np.array([a[0] * b[1] - a[1] * b[0] - a[2] * b[3] + a[3] * b[2],
                  a[0] * b[2] + a[1] * b[3] - a[2] * b[0] - a[3] * b[1],
                  a[0] * b[3] - a[1] * b[2] + a[2] * b[1] - a[3] * b[0]])
    return float(2.0 * math.atan2(np.linalg.norm(v), abs(w)))
