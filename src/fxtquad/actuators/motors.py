"""Motors: eq. 5 mixing, force limits and first-order lag.

The controller's four eq. 5 inputs ``u`` are a command. The actuator block turns them
into motor-force commands (eq. 5 inverted), clips each to ``[force_min, force_max]``,
passes them through a first-order lag (the motor forces are then continuous states,
integrated by RK4 together with the plant) and mixes the actual forces back into the
inputs the plant receives (eq. 5 forward)::

    f_cmd = eq5^-1(u)                       logged as f1_cmd..f4_cmd
    f_sat = clip(f_cmd, force_min, force_max)
    f'    = (f_sat - f) / time_constant     (f = f_sat when time_constant = 0)
    uin   = eq5(f)                          actual forces logged as f1..f4

Eq. 5: ``u1 = F1+F2+F3+F4, u2 = (F4-F2) l, u3 = (F3-F1) l, u4 = (F4+F2-F1-F3) l``.

With no limit and no lag (:class:`Actuators` defaults: the paper's ideal motors) the
block is :func:`ideal_kernel`: the plant receives ``u`` itself, bit for bit, and the
forces are only logged.

Input delay and rotor faults (``[actuators] delay``, ``[faults]``; off by default, and then
the kernels above run unchanged)::

    u_d(k) = u(k - d)                       d = delay / dt steps; u(0) before step d
    f_cmd  = eq5^-1(u_d)  ...  as above, then
    f      = eff(k) * f_lag                 eff_i = efficiency for the faulty motors from
                                            the first step with t_k >= start, else 1

so a delayed command reaches the motors exactly ``d`` steps later, and after ``start`` the
force of a faulty motor is exactly ``efficiency`` times what it would have been (logged as
``eff_1..eff_4``, :func:`fault_kernel`). Both are held over a step, RK4 stages included, and
neither lives in the kernels: the delay line is the block's discrete state
(:attr:`~fxtquad.blocks.Block.discrete`, a ring of ``d + 1`` commands that starts full of
u(0)), which the engine holds and advances once per step with :func:`delay_line`
(:attr:`~fxtquad.blocks.Block.update`); a fault is a scheduled change of the efficiencies in
the parameters (:attr:`~fxtquad.blocks.Block.events`), which the engine applies at the
boundary of its first step.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .._jit import clip as _clip
from ..blocks import Block, jit_actuator, jit_discrete, jit_helper
from ..params import segments

#: Length of a command and of the applied inputs (eq. 5 inputs; :mod:`fxtquad.layout`).
from ..layout import INPUT_SIZE  # noqa: E402
#: Largest input delay [s].
MAX_DELAY = 10.0


class Actuators(BaseModel):
    """Per-motor limits and lag; ``None`` limits and zero lag are ideal motors.

    Parameters
    ----------
    force_min, force_max : float or None
        Motor-force limits [N]; commands are clipped to ``[force_min, force_max]``.
    time_constant : float
        First-order lag of each motor force [s]; 0 means none.
    delay : float
        Input latency between the controller and the motors [s], a whole number of steps
        (module docstring); 0 means none.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    force_min: float | None = Field(None, ge=-1e8, le=1e8, allow_inf_nan=False)
    force_max: float | None = Field(None, ge=-1e8, le=1e8, allow_inf_nan=False)
    time_constant: float = Field(0.0, ge=0, le=10.0, allow_inf_nan=False)
    delay: float = Field(0.0, ge=0, le=MAX_DELAY, allow_inf_nan=False)  # s, a whole number of steps

    @model_validator(mode="after")
    def _ordered(self):
        if self.force_min is not None and self.force_max is not None and self.force_max <= self.force_min:
            raise ValueError(f"force_max ({self.force_max} N) must exceed force_min ({self.force_min} N)")
        return self

    @property
    def ideal(self) -> bool:
        """True for unlimited motors without lag or delay (the paper's vehicle)."""
        return self.force_min is None and self.force_max is None and self.time_constant == 0.0 and self.delay == 0.0

    def delay_steps(self, dt: float) -> int:
        """The delay in steps of ``dt`` [s].

        Raises
        ------
        ValueError
            ``"delay: ..."`` when it is not a whole number of steps.
        """
        d = self.delay / dt
        if abs(d - round(d)) > 1e-6:
            raise ValueError(f"delay: {self.delay} s is not a whole number of steps of dt ({dt} s)")
        return int(round(d))

    @property
    def limited(self) -> bool:
        """True when either force limit is set."""
        return self.force_min is not None or self.force_max is not None


class Faults(BaseModel):
    """Loss of effectiveness of some motors from a time on (``[faults]``, module docstring).

    Parameters
    ----------
    motors : list of int
        Motor numbers, 1-based (eq. 5's F1..F4), distinct.
    efficiency : float
        Share of its force a faulty motor still delivers [-], 0 (dead) to 1 (healthy).
    start : float
        Time the fault appears [s].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    motors: list[int] = Field(min_length=1, max_length=4)
    efficiency: float = Field(ge=0.0, le=1.0, allow_inf_nan=False)
    start: float = Field(0.0, ge=0.0, le=1e7, allow_inf_nan=False)

    @model_validator(mode="after")
    def _motors(self):
        if any(m not in (1, 2, 3, 4) for m in self.motors):
            raise ValueError(f"motors: numbers are 1 to 4 (got {self.motors})")
        if len(set(self.motors)) != len(self.motors):
            raise ValueError(f"motors: numbers must be distinct (got {self.motors})")
        return self

    def efficiencies(self) -> np.ndarray:
        """(4,) efficiency of each motor once the fault is on."""
        e = np.ones(4)
        e[[m - 1 for m in self.motors]] = self.efficiency
        return e


#: Actuator parameter layout (every kernel reads the arm first).
A = segments("ActuatorLayout", [("l", 1), ("force_min", 1), ("force_max", 1), ("time_constant", 1)])
#: The parameters of motors with a delay or faults: :data:`A`'s, then the delay in steps (what
#: :func:`delay_line` reads) and each motor's efficiency (what :func:`fault_kernel` reads; 1 until
#: the fault's event sets it).
D = segments("DelayFaultLayout", [("base", A.size), ("delay", 1), ("eff", 4)])


def actuator_params(actuators: Actuators, arm: float) -> np.ndarray:
    """Packed parameters for the kernels: ``[l, force_min, force_max, time_constant]`` (-inf/inf when unset)."""
    p = np.zeros(A.size)
    p[A.l] = arm
    p[A.force_min] = -math.inf if actuators.force_min is None else actuators.force_min
    p[A.force_max] = math.inf if actuators.force_max is None else actuators.force_max
    p[A.time_constant] = actuators.time_constant
    return p


@jit_helper
def motor_forces4(u0, u1, u2, u3, l):
    """Invert eq. 5: motor forces ``(F1, F2, F3, F4)`` [N] from the four inputs and arm l [m]."""
    s24 = 0.5 * (u0 + u3 / l)  # F2 + F4
    s13 = 0.5 * (u0 - u3 / l)  # F1 + F3
    d42 = u1 / l  # F4 - F2
    d31 = u2 / l  # F3 - F1
    return 0.5 * (s13 - d31), 0.5 * (s24 - d42), 0.5 * (s13 + d31), 0.5 * (s24 + d42)


@jit_helper
def mix4(f1, f2, f3, f4, l):
    """Eq. 5 forward: ``(u1, u2, u3, u4)`` from motor forces F1..F4 [N] and arm l [m]."""
    return f1 + f2 + f3 + f4, (f4 - f2) * l, (f3 - f1) * l, (f4 + f2 - f1 - f3) * l


@jit_helper
def motor_forces(u, l, f):
    """Invert eq. 5 into ``f`` (4,) [N] from ``u`` (4,) (array form of :func:`motor_forces4`)."""
    f[0], f[1], f[2], f[3] = motor_forces4(u[0], u[1], u[2], u[3], l)


@jit_helper
def _clip_lag(f0, f1, f2, f3, lo, hi, tau, xa, dxa):
    """Clip four force commands [N] to ``[lo, hi]`` and lag them by ``tau`` [s]: the actual forces.

    With ``tau > 0`` the forces are the lag states ``xa`` and their rates go into ``dxa``.
    """
    s0 = _clip(f0, lo, hi)
    s1 = _clip(f1, lo, hi)
    s2 = _clip(f2, lo, hi)
    s3 = _clip(f3, lo, hi)
    if tau > 0.0:
        dxa[0] = (s0 - xa[0]) / tau
        dxa[1] = (s1 - xa[1]) / tau
        dxa[2] = (s2 - xa[2]) / tau
        dxa[3] = (s3 - xa[3]) / tau
        return xa[0], xa[1], xa[2], xa[3]
    return s0, s1, s2, s3


@jit_actuator
def ideal_kernel(t, xa, cmd, p, uin, dxa, sig):
    """Ideal motors: the plant gets ``cmd`` unchanged; sig = the eq. 5 forces F1..F4 [N]."""
    for i in range(4):
        uin[i] = cmd[i]
    sig[0], sig[1], sig[2], sig[3] = motor_forces4(cmd[0], cmd[1], cmd[2], cmd[3], p[A.l])


@jit_actuator
def motor_kernel(t, xa, cmd, p, uin, dxa, sig):
    """Clipped, lagged motors (module docstring); xa = actual forces when lagged.

    sig = ``[f1_cmd..f4_cmd, f1..f4]`` [N].
    """
    l = p[A.l]
    lo = p[A.force_min]
    hi = p[A.force_max]
    tau = p[A.time_constant]
    f0, f1, f2, f3 = motor_forces4(cmd[0], cmd[1], cmd[2], cmd[3], l)
    sig[0] = f0
    sig[1] = f1
    sig[2] = f2
    sig[3] = f3
    s0, s1, s2, s3 = _clip_lag(f0, f1, f2, f3, lo, hi, tau, xa, dxa)
    sig[4] = s0
    sig[5] = s1
    sig[6] = s2
    sig[7] = s3
    uin[0], uin[1], uin[2], uin[3] = mix4(s0, s1, s2, s3, l)


@jit_actuator
def fault_kernel(t, xa, cmd, p, uin, dxa, sig):
    """Clipped, lagged motors whose forces are scaled by their efficiencies ``p[D.eff:]`` (module docstring).

    sig = ``[f1_cmd..f4_cmd, f1..f4, eff_1..eff_4]``. The efficiencies are 1 until the fault's
    event (:attr:`~fxtquad.blocks.Block.events`) sets them: ``1.0 * f`` is ``f``, bit for bit.
    """
    l = p[A.l]
    lo = p[A.force_min]
    hi = p[A.force_max]
    tau = p[A.time_constant]
    f0, f1, f2, f3 = motor_forces4(cmd[0], cmd[1], cmd[2], cmd[3], l)
    sig[0] = f0
    sig[1] = f1
    sig[2] = f2
    sig[3] = f3
    s0, s1, s2, s3 = _clip_lag(f0, f1, f2, f3, lo, hi, tau, xa, dxa)
    e0 = p[D.eff]
    e1 = p[D.eff + 1]
    e2 = p[D.eff + 2]
    e3 = p[D.eff + 3]
    s0 = e0 * s0
    s1 = e1 * s1
    s2 = e2 * s2
    s3 = e3 * s3
    sig[8] = e0
    sig[9] = e1
    sig[10] = e2
    sig[11] = e3
    sig[4] = s0
    sig[5] = s1
    sig[6] = s2
    sig[7] = s3
    uin[0], uin[1], uin[2], uin[3] = mix4(s0, s1, s2, s3, l)


@jit_discrete
def delay_line(k, t, u, p, s, cmd):
    """The input delay: ``cmd = u(k - d)`` (``u(0)`` before step d), ``d = p[D.delay]`` steps.

    ``s`` is the ring of the last ``d + 1`` commands (the block's discrete state, full of u(0) at
    the start); the engine calls this once per step, after the controller, with its command ``u``.
    """
    n = int(p[D.delay]) + 1
    w = 4 * (k - (k // n) * n)  # k % n
    for i in range(4):
        s[w + i] = u[i]
    j = k - n + 1
    r = 4 * (j - (j // n) * n)  # j % n; j < 0 reads u(0), still in the ring
    for i in range(4):
        cmd[i] = s[r + i]


def mixer(forces, l):
    """Eq. 5 forward: inputs ``u`` (4,) from motor forces ``[F1..F4]`` [N], arm ``l`` [m]."""
    f1, f2, f3, f4 = np.asarray(forces, dtype=float)
    return np.array(mix4.py_func(f1, f2, f3, f4, float(l)))


def motor_forces_of(u, l) -> np.ndarray:
    """Motor forces [N] for one input vector (Python convenience around :func:`motor_forces4`)."""
    u = np.asarray(u, dtype=float)
    return np.array(motor_forces4.py_func(u[0], u[1], u[2], u[3], float(l)))


def lag_state(actuators: Actuators, arm: float, u0) -> np.ndarray:
    """The state lagged motors start from: the forces of the first command, clipped to the limits.

    Parameters
    ----------
    actuators : Actuators
    arm : float
        Eq. 5 arm l [m].
    u0 : (..., 4) array_like
        First commands (eq. 5 inputs), one per row.

    Returns
    -------
    (..., 4) ndarray, or (..., 0) for motors without lag
        Motor forces [N].
    """
    u = np.asarray(u0, dtype=float)
    if actuators.time_constant <= 0:
        return np.zeros(u.shape[:-1] + (0,))
    p = actuator_params(actuators, arm)
    f = np.stack(motor_forces4.py_func(u[..., 0], u[..., 1], u[..., 2], u[..., 3], float(arm)), axis=-1)
    return np.clip(f, p[A.force_min], p[A.force_max])


FORCE_NAMES = ("f1", "f2", "f3", "f4")
COMMAND_NAMES = ("f1_cmd", "f2_cmd", "f3_cmd", "f4_cmd")
EFFICIENCY_NAMES = ("eff_1", "eff_2", "eff_3", "eff_4")


def actuator_block(actuators: Actuators, arm: float, u0, dt: float = 1e-3, faults: Faults | None = None):
    """The wired actuator block for a flight.

    Parameters
    ----------
    actuators : Actuators
    arm : float
        Eq. 5 arm l [m] of the flown vehicle.
    u0 : (4,) array_like
        The controller's first command; lagged motors start at its clipped forces (no
        start-up transient from the motors themselves), a delay line starts full of it.
    dt : float
        Step [s] (the delay in steps).
    faults : Faults, optional
        Motors that lose effectiveness (from ``faults.start``: the block's events).

    Returns
    -------
    Block
        Ideal motors: signals ``f1..f4``; otherwise ``f1_cmd..f4_cmd, f1..f4`` (and
        ``eff_1..eff_4`` with faults) and, with a lag, four continuous states (the actual
        forces).

    Raises
    ------
    ValueError
        A delay that is not a whole number of steps.
    """
    p = actuator_params(actuators, arm)
    if actuators.ideal and faults is None:
        return Block("ideal-motors", ideal_kernel, p, np.zeros(0), FORCE_NAMES)
    state = lag_state(actuators, arm, u0)
    names = tuple(f"motor.{n}" for n in FORCE_NAMES[:len(state)])
    if actuators.delay == 0.0 and faults is None:
        return Block("motors", motor_kernel, p, state, COMMAND_NAMES + FORCE_NAMES, state_names=names)
    d = actuators.delay_steps(dt)
    ext = np.zeros(D.size)
    ext[:A.size] = p
    ext[D.delay] = d
    ext[D.eff:D.eff + 4] = 1.0
    kern, signals, events = motor_kernel, COMMAND_NAMES + FORCE_NAMES, ()
    if faults is not None:
        kern, signals = fault_kernel, signals + EFFICIENCY_NAMES
        events = tuple((faults.start, D.eff + i, float(e)) for i, e in enumerate(faults.efficiencies()) if e != 1.0)
    line = {} if d == 0 else {"update": delay_line, "discrete": np.tile(np.asarray(u0, dtype=float), d + 1)}
    return Block("motors", kern, ext, state, signals, state_names=names, events=events, **line)
