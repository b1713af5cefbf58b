"""The environment block: wind (mean + turbulence + gusts) and external force/torque.

Once per step k (t = k dt) the block writes, held over the step::

    out[0:3]  wind velocity at the vehicle, world frame [m/s]
              = mean + Rt @ (u, v, w) + sum of 1-cosine gusts(t)
    out[3:6]  external force, world frame [N]
    out[6:9]  external torque, body frame [N m]

then advances its discrete states: the turbulence shaping filters
(:mod:`.turbulence`, exact discretisation) and, for ``noise`` disturbances, a
first-order Gauss-Markov process. ``Rt`` holds the u, v, w axes
(:func:`~.turbulence.turbulence_axes`). The air-relative velocity, and so the drag,
is the plant's business (it knows its body axes): see ``[aero]``.

Gust (``start``, ``duration``, ``amplitude``), the full 1-cosine shape::

    g(t) = amplitude / 2 * (1 - cos(2 pi (t - start) / duration)),  start <= t <= start + duration

(the discrete gust of MIL-F-8785C is the rising half of this, held at its peak; the
full shape, as in CS-25.341, returns to the mean wind, so the recovery from it can be
measured).

Disturbance kinds (force and torque alike, per axis): ``constant`` (value),
``step`` (value from ``start`` on), ``sine`` (amplitude sin(2 pi frequency t + phase)),
``noise`` (zero-mean Gauss-Markov with standard deviation ``std`` and correlation
time ``tau``, exactly discretised, stationary from t = 0).
"""

from __future__ import annotations

import math
from typing import Annotated, Literal, Union

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from .._jit import sincos
from ..layout import ENV_FORCE, ENV_NAMES, ENV_SIZE, ENV_TORQUE, ENV_WIND
from ..blocks import Block, jit_discrete, jit_helper
from ..validation import bounded_float, vec3, zeros3
from ..params import segments
from . import turbulence as tb

_STRICT = ConfigDict(strict=True, extra="forbid", frozen=True)
# Physical ranges (docs/scenarios.md): beyond any quadrotor's weather, within float64's comfort.
Speed3 = vec3(-1e3, 1e3)  # m/s
Load3 = vec3(-1e6, 1e6)  # N or N m
Time = bounded_float(0.0, 1e7)  # s
Duration = bounded_float(gt=0.0, le=1e7)  # s
#: Most gusts a flight may have.
MAX_GUSTS = 16
#: Floor on the airspeed that carries the frozen turbulence field past the vehicle [m/s].
AIRSPEED_FLOOR = 1.0
#: Output layout of the block.
WIND, FORCE, TORQUE = slice(ENV_WIND, ENV_WIND + 3), slice(ENV_FORCE, ENV_FORCE + 3), slice(ENV_TORQUE, ENV_TORQUE + 3)
OUT_SIZE = ENV_SIZE
SIGNALS = ENV_NAMES


class Gust(BaseModel):
    """One 1-cosine gust: ``start`` [s], ``duration`` [s], peak ``amplitude`` (3,) [m/s, world]."""

    model_config = _STRICT
    start: Time
    duration: Duration
    amplitude: Speed3


class Wind(BaseModel):
    """Wind at the vehicle (module docstring).

    Parameters
    ----------
    mean : list of 3 floats
        Mean wind, world frame, z up [m/s].
    turbulence : str
        ``"none"`` or a registered model (:data:`~.turbulence.TURBULENCE`: ``"dryden"``, ``"von-karman"``).
    intensity : {"light", "moderate", "severe"} or float
        W20 = 15/30/45 kt, or the vertical intensity sigma_w [m/s] (see
        :func:`~.turbulence.low_altitude_scales`).
    altitude : float
        Height above ground [m] that sets the scale lengths (10 ft to 1000 ft).
    airspeed : float or None
        Speed that carries the frozen field past the vehicle [m/s], 1e-3 to 1e3; default
        ``max(|mean|, AIRSPEED_FLOOR)``.
    gusts : list of Gust
    """

    model_config = _STRICT
    mean: Speed3 = zeros3()
    turbulence: str = "none"  # "none" or a model of turbulence.TURBULENCE
    intensity: Union[Literal["light", "moderate", "severe"], Annotated[float, Field(ge=0, le=100.0, allow_inf_nan=False)]] = "moderate"
    altitude: float = Field(10.0, gt=0, lt=tb.H_MAX, allow_inf_nan=False)
    airspeed: float | None = Field(None, ge=1e-3, le=1e3, allow_inf_nan=False)  # below 1 mm/s L/V overflows
    gusts: list[Gust] = Field(default_factory=list, max_length=MAX_GUSTS)

    @field_validator("turbulence")
    @classmethod
    def _turbulence(cls, v):
        if v != "none" and v not in tb.TURBULENCE:
            raise ValueError(f"unknown turbulence model {v!r}; choose one of none, {', '.join(tb.TURBULENCE)}")
        return v

    @field_validator("intensity", mode="before")
    @classmethod
    def _intensity(cls, v):
        # one message for every bad value (the union's own errors would name its branches)
        if isinstance(v, str) and v in tb.W20_KT:
            return v
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and 0.0 <= v <= 100.0:
            return float(v)
        raise ValueError("must be 'light', 'moderate', 'severe' or sigma_w in m/s from 0 to 100")

    @property
    def active(self) -> bool:
        """Whether any wind blows."""
        return any(v != 0.0 for v in self.mean) or self.turbulence != "none" or bool(self.gusts)

    def transport_speed(self) -> float:
        """Airspeed V of the frozen-turbulence hypothesis [m/s]."""
        return self.airspeed if self.airspeed is not None else tb.airspeed(self.mean, AIRSPEED_FLOOR)


class Constant(BaseModel):
    """A constant disturbance ``value`` (3,)."""

    model_config = _STRICT
    kind: Literal["constant"]
    value: Load3


class Step(BaseModel):
    """``value`` (3,) from ``start`` [s] on, zero before."""

    model_config = _STRICT
    kind: Literal["step"]
    start: Time = 0.0
    value: Load3


class Sine(BaseModel):
    """``amplitude (3,) sin(2 pi frequency t + phase)``; frequency [Hz], phase [rad]."""

    model_config = _STRICT
    kind: Literal["sine"]
    amplitude: Load3
    frequency: bounded_float(0.0, 1e4)
    phase: bounded_float(-1e4, 1e4) = 0.0


class Noise(BaseModel):
    """Zero-mean Gauss-Markov noise: standard deviation ``std`` (3,), correlation time ``tau`` [s]."""

    model_config = _STRICT
    kind: Literal["noise"]
    std: vec3(0.0, 1e6)
    tau: bounded_float(gt=0.0, le=1e4) = 0.1


DisturbanceSpec = Annotated[Union[Constant, Step, Sine, Noise], Field(discriminator="kind")]
#: Tags of the disturbance union (left out of error locations).
DISTURBANCE_TAGS = {"constant", "step", "sine", "noise"}


class Disturbance(BaseModel):
    """External ``force`` (world frame, N) and ``torque`` (body frame, N m); either may be omitted."""

    model_config = _STRICT
    force: DisturbanceSpec | None = None
    torque: DisturbanceSpec | None = None

    @property
    def active(self) -> bool:
        """Whether any disturbance acts."""
        return self.force is not None or self.torque is not None


class Aero(BaseModel):
    """Quadratic drag on the air-relative velocity in body axes, ``drag`` (3,) [N/(m/s)^2].

    ``F_b = -drag * |v_b| * v_b`` per axis, v_b the air-relative velocity in body axes
    (RotorPy's parasitic-drag form, rotorpy/vehicles/multirotor.py).
    """

    model_config = _STRICT
    drag: vec3(0.0, 1e3) = zeros3()

    @property
    def active(self) -> bool:
        """Whether any drag acts."""
        return any(v != 0.0 for v in self.drag)


# --------------------------------------------------------------------- kernel
_KINDS = {"constant": 1, "step": 2, "sine": 3, "noise": 4}
#: One disturbance's parameters (force or torque).
D = segments("DisturbanceLayout", [("kind", 1), ("start", 1), ("value", 3), ("frequency", 1), ("phase", 1),
                                   ("gm_a", 1), ("gm_b", 3)])
#: The environment's parameters; appended after ``E.size``: the random numbers, at the ``*_noise_at`` offsets.
E = segments("EnvironmentLayout", [
    ("mean", 3), ("n_gusts", 1), ("gusts", 5 * MAX_GUSTS), ("turb", 1), ("orders", 3), ("axes", 9),
    ("phi", 3 * tb.ORDER * tb.ORDER), ("noise", 3 * tb.ORDER * tb.ORDER), ("out", 3 * tb.ORDER),
    ("turb_noise_at", 1), ("force", D.size), ("force_noise_at", 1), ("torque", D.size), ("torque_noise_at", 1)])
#: Environment state: turbulence filter states (3 axes x ORDER), then the force and torque noise states.
ST_TURB = 0
ST_FORCE = 3 * tb.ORDER
ST_TORQUE = ST_FORCE + 3
STATE_SIZE = ST_TORQUE + 3


@jit_helper
def _disturbance(k, t, p, at, noise_at, s, st, out, o):
    """One disturbance (force at out[3:6] or torque at out[6:9]); advances its noise state."""
    kind = int(p[at + D.kind])
    for i in range(3):
        v = 0.0
        if kind == 1:
            v = p[at + D.value + i]
        elif kind == 2:
            if t >= p[at + D.start]:
                v = p[at + D.value + i]
        elif kind == 3:
            v = p[at + D.value + i] * sincos(2.0 * math.pi * p[at + D.frequency] * t + p[at + D.phase])[0]
        elif kind == 4:
            v = s[st + i]
            s[st + i] = p[at + D.gm_a] * v + p[at + D.gm_b + i] * p[noise_at + 3 * k + i]
        out[o + i] = v


@jit_discrete
def environment_kernel(k, t, y, p, s, out):
    """One step of the environment (module docstring); y (the true state) is unused here."""
    o = tb.ORDER
    for i in range(3):
        out[i] = p[E.mean + i]
    for g in range(int(p[E.n_gusts])):
        b = E.gusts + 5 * g
        start = p[b]
        dur = p[b + 1]
        if start <= t <= start + dur:
            h = 0.5 * (1.0 - math.cos(2.0 * math.pi * (t - start) / dur))
            for i in range(3):
                out[i] += h * p[b + 2 + i]
    if p[E.turb] > 0.0:
        o0 = int(p[E.orders])
        o1 = int(p[E.orders + 1])
        o2 = int(p[E.orders + 2])
        nb = int(p[E.turb_noise_at]) + k * (o0 + o1 + o2)  # one normal per filter state and step
        for ax in range(3):
            c = 0.0
            for i in range(o):
                c += p[E.out + ax * o + i] * s[ST_TURB + ax * o + i]
            for i in range(3):
                out[i] += p[E.axes + 3 * i + ax] * c
        for ax in range(3):
            base = ax * o
            m = E.phi + ax * o * o
            q = E.noise + ax * o * o
            s0 = s[ST_TURB + base]
            s1 = s[ST_TURB + base + 1]
            s2 = s[ST_TURB + base + 2]
            na = o0 if ax == 0 else (o1 if ax == 1 else o2)
            n0 = p[nb]
            n1 = p[nb + 1] if na > 1 else 0.0
            n2 = p[nb + 2] if na > 2 else 0.0
            nb += na
            for i in range(o):
                r = 3 * i
                s[ST_TURB + base + i] = (p[m + r] * s0 + p[m + r + 1] * s1 + p[m + r + 2] * s2
                                         + p[q + r] * n0 + p[q + r + 1] * n1 + p[q + r + 2] * n2)
    _disturbance(k, t, p, E.force, int(p[E.force_noise_at]), s, ST_FORCE, out, 3)
    _disturbance(k, t, p, E.torque, int(p[E.torque_noise_at]), s, ST_TORQUE, out, 6)


def _pack_disturbance(spec, dt):
    z = np.zeros(D.size)
    if spec is None:
        return z
    z[D.kind] = _KINDS[spec.kind]
    if spec.kind == "step":
        z[D.start] = spec.start
    if spec.kind in ("constant", "step"):
        z[D.value:D.value + 3] = spec.value
    if spec.kind == "sine":
        z[D.value:D.value + 3] = spec.amplitude
        z[D.frequency] = spec.frequency
        z[D.phase] = spec.phase
    if spec.kind == "noise":
        a = math.exp(-dt / spec.tau)
        z[D.gm_a] = a
        z[D.gm_b:D.gm_b + 3] = np.asarray(spec.std) * math.sqrt(1.0 - a * a)
    return z


def environment_block(wind: Wind, disturbance: Disturbance, dt: float, n_steps: int, rngs):
    """The wired environment block.

    Parameters
    ----------
    wind : Wind
    disturbance : Disturbance
    dt : float
        Step [s].
    n_steps : int
        Steps of the flight.
    rngs : dict of numpy.random.Generator
        Streams ``"turbulence"``, ``"force"``, ``"torque"`` (see :mod:`fxtquad.simulation.random`).

    Returns
    -------
    Block
        Signals ``wind_x..z, fd_x..z, td_x..z``.
    """
    p = np.zeros(E.size)
    p[E.mean:E.mean + 3] = wind.mean
    p[E.n_gusts] = len(wind.gusts)
    for g, gust in enumerate(wind.gusts):
        b = E.gusts + 5 * g
        p[b] = gust.start
        p[b + 1] = gust.duration
        p[b + 2:b + 5] = gust.amplitude
    state = np.zeros(STATE_SIZE)
    extra = []
    at = E.size
    if wind.turbulence != "none":
        p[E.turb] = 1.0
        p[E.axes:E.axes + 9] = tb.turbulence_axes(wind.mean).ravel()
        sc = tb.low_altitude_scales(wind.altitude, wind.intensity)
        v = wind.transport_speed()
        rng = rngs["turbulence"]
        o = tb.ORDER
        for ax in range(3):
            phi, noise, out, init = tb.discrete_filter(wind.turbulence, ax, sc.sigma[ax], sc.length[ax] / v, dt)
            p[E.orders + ax] = tb.filter_order(wind.turbulence, ax)
            p[E.phi + ax * o * o:E.phi + (ax + 1) * o * o] = phi.ravel()
            p[E.noise + ax * o * o:E.noise + (ax + 1) * o * o] = noise.ravel()
            p[E.out + ax * o:E.out + (ax + 1) * o] = out
            state[ST_TURB + ax * o:ST_TURB + (ax + 1) * o] = init @ rng.standard_normal(o)
        p[E.turb_noise_at] = at
        # one normal per filter state and step, steps 0..n_steps: the engine evaluates the block at the
        # last step too (its state update there is never used, but must read numbers that exist)
        extra.append(rng.standard_normal((n_steps + 1) * int(p[E.orders:E.orders + 3].sum())))
        at += extra[-1].size
    for name, spec, seg, st, noise_at in (("force", disturbance.force, E.force, ST_FORCE, E.force_noise_at),
                                          ("torque", disturbance.torque, E.torque, ST_TORQUE, E.torque_noise_at)):
        p[seg:seg + D.size] = _pack_disturbance(spec, dt)
        if spec is not None and spec.kind == "noise":
            rng = rngs[name]
            state[st:st + 3] = np.asarray(spec.std) * rng.standard_normal(3)
            p[noise_at] = at
            extra.append(rng.standard_normal((n_steps + 1) * 3))
            at += extra[-1].size
    return Block("environment", environment_kernel, np.concatenate([p] + extra), state, SIGNALS)


def noise_size(wind: Wind, disturbance: Disturbance, n_steps: int) -> int:
    """How many random numbers the block draws for a flight of ``n_steps`` (memory check)."""
    steps = n_steps + 1  # the block is evaluated at steps 0..n_steps
    n = steps * sum(tb.filter_order(wind.turbulence, ax) for ax in range(3)) if wind.turbulence != "none" else 0
    for spec in (disturbance.force, disturbance.torque):
        if spec is not None and spec.kind == "noise":
            n += steps * 3
    return n
