"""A full-state sensor with an accelerometer: noise and bias per group, sample-and-hold, transport delay.

What the controller sees instead of the true eq. 7 state y (a motion-capture system
or a state estimator's output, modelled at its output)::

    y_meas(t_k) = y(t_j - delay) + bias + sigma * n_j,   j = the last sample instant <= k

When the flight's controller reads the specific force (an accelerometer: INDI), the plant's
true specific force ``f_b`` (body axes, every force but gravity, over m; the plant's
measurement ``ax, ay, az``) follows y, and the sensor treats it as a fourth group,
``accel``: the same sampling, delay and hold, its own noise and bias, logged as
``ax_meas, ay_meas, az_meas``. Its noise is drawn after the state's from the same stream,
so adding the accelerometer changes no other number of the flight.

Samples are taken every ``1 / rate`` seconds (a whole number of steps) and held until
the next one; ``delay`` (a whole number of steps) shifts what is sampled into the past
(before one delay has elapsed the sensor reports the initial state). The noise n_j is
standard normal, one draw per sample and state entry, from the sensor's own random
stream (:mod:`fxtquad.simulation.random`). Groups: position [m], velocity [m/s],
attitude [rad], rates [rad/s] (angle rates as in eq. 7), accel [m/s^2] (body axes).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..blocks import Block, Registry, builder_of, jit_discrete
from ..validation import vec3, zeros3
from ..params import segments
from ..layout import (ACCEL_SIZE, DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, SENSOR_SIZE,  # noqa: F401
                      SPECIFIC_FORCE, STATE_NAMES, STATE_SIZE, THETA, X, Y, Z)

NonNeg = Field(0.0, ge=0, le=1e3, allow_inf_nan=False)
Bias3 = vec3(-1e3, 1e3)  # m, m/s, rad, rad/s or m/s^2
#: Entries of the accelerometer group (after the eq. 7 state) and the most entries a sensor reads.
MAX_SIZE = SENSOR_SIZE

#: eq. 7 indices of each group, in x, y, z / roll, pitch, yaw order.
GROUPS = {"position": (X, Y, Z), "velocity": (DX, DY, DZ), "attitude": (PHI, THETA, PSI),
          "rate": (DPHI, DTHETA, DPSI)}


#: ``[sensors] model`` -> builder ``build(sensors, dt, n_steps, y0, rng) -> Block`` (arguments as
#: :func:`sensor_block`'s; a builder that also measures the specific force takes the keyword
#: ``specific_force``, asked for only when the controller reads it). ``"state"`` (the default)
#: is this module's sensor of the eq. 7 state and the accelerometer.
#: Sensor models by name; an installed package adds its own under the entry-point group
#: ``fxtquad.sensors`` (a builder of the signature of :func:`sensor_block`, returning a Block).
SENSORS = Registry("sensors.model", "sensor model", group="fxtquad.sensors",
                   coerce=lambda name, value: builder_of(value, "sensors.model"))
#: The sensor model a ``[sensors]`` table without ``model`` means.
DEFAULT_SENSOR = "state"


class Sensors(BaseModel):
    """Sensor model (module docstring). Units: Hz, s, then the group's SI unit.

    Parameters
    ----------
    model : str
        A builder of :data:`SENSORS` (default ``"state"``: noise, bias, sample-and-hold, delay).
    rate : float or None
        Sample rate [Hz]; ``None`` samples every step. 1/(rate dt) must be whole.
    delay : float
        Transport delay [s], a whole number of steps.
    position_noise, velocity_noise, attitude_noise, rate_noise : float
        1-sigma Gaussian noise per entry [m, m/s, rad, rad/s].
    position_bias, velocity_bias, attitude_bias, rate_bias : list of 3 floats
        Constant offsets [same units].
    accel_noise : float
        1-sigma noise of each specific-force entry [m/s^2] (read only when the controller
        reads the specific force).
    accel_bias : list of 3 floats
        Accelerometer offsets, body axes [m/s^2].
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)
    model: str = DEFAULT_SENSOR

    rate: float | None = Field(None, gt=0, le=1e7, allow_inf_nan=False)
    delay: float = Field(0.0, ge=0, le=10.0, allow_inf_nan=False)
    position_noise: float = NonNeg
    velocity_noise: float = NonNeg
    attitude_noise: float = NonNeg
    rate_noise: float = NonNeg
    position_bias: Bias3 = zeros3()
    velocity_bias: Bias3 = zeros3()
    attitude_bias: Bias3 = zeros3()
    rate_bias: Bias3 = zeros3()
    accel_noise: float = NonNeg
    accel_bias: Bias3 = zeros3()

    @field_validator("model")
    @classmethod
    def _known_model(cls, v):
        return SENSORS.known(v)

    def check_steps(self, dt: float) -> tuple[int, int]:
        """Sample period and delay in steps of ``dt``.

        Raises
        ------
        ValueError
            ``"<field>: ..."`` when the period or the delay is not a whole number of steps.
        """
        every = 1
        if self.rate is not None:
            period = self.rate * dt
            n = 1.0 / period if period > 0.0 else float("inf")
            if not n <= 1e15:  # inf too: round() of it cannot be an int
                raise ValueError(f"rate: {self.rate} Hz is too low (one sample every {n:g} steps of dt)")
            if n < 1.0 - 1e-9:
                raise ValueError(f"rate: {self.rate} Hz is above the simulation rate 1/dt ({1.0 / dt:g} Hz)")
            if abs(n - round(n)) > 1e-6:
                raise ValueError(f"rate: {self.rate} Hz must divide 1/dt ({1.0 / dt:g} Hz); "
                                 f"the sample period is {n:.6g} steps")
            every = int(round(n))
        d = self.delay / dt
        if abs(d - round(d)) > 1e-6:
            raise ValueError(f"delay: {self.delay} s is not a whole number of steps of dt ({dt} s)")
        return every, int(round(d))

    def sigma_vector(self) -> np.ndarray:
        """(15,) noise sigma per eq. 7 entry, then per specific-force entry."""
        s = np.zeros(MAX_SIZE)
        for group, idx in GROUPS.items():
            s[list(idx)] = getattr(self, f"{group}_noise")
        s[STATE_SIZE:] = self.accel_noise
        return s

    def bias_vector(self) -> np.ndarray:
        """(15,) bias per eq. 7 entry, then per specific-force entry."""
        b = np.zeros(MAX_SIZE)
        for group, idx in GROUPS.items():
            b[list(idx)] = getattr(self, f"{group}_bias")
        b[STATE_SIZE:] = self.accel_bias
        return b

    def draws(self, n_steps: int, accelerometer: bool = False) -> int:
        """Random numbers the sensor draws over ``n_steps`` steps (every step: the check is the scenario's)."""
        return (n_steps + 1) * (STATE_SIZE + (ACCEL_SIZE if accelerometer and self.accel_noise > 0 else 0))


#: Parameter layout: sample period and delay in steps, the number of entries read (12, or
#: 15 with the accelerometer), where the accelerometer's noise starts, sigma and bias per
#: entry; the pre-drawn noise follows (the state's, then the accelerometer's when its
#: sigma is not 0).
S = segments("SensorLayout", [("every", 1), ("delay", 1), ("n", 1), ("accel_at", 1), ("sigma", MAX_SIZE),
                              ("bias", MAX_SIZE)])
#: Sensor state layout: the held measurement (n entries), then the ring buffer of the
#: ``delay + 1`` past inputs (n entries each).
HOLD = 0


@jit_discrete
def sensor_kernel(k, t, y, p, s, out):
    """Advance the sensor one step (module docstring); out = the held measurement (12 or 15,)."""
    n = int(p[S.n])
    ring = HOLD + n
    every = int(p[S.every])
    delay = int(p[S.delay])
    src = ring
    if delay > 0:
        slots = delay + 1
        w = ring + (k % slots) * n
        for i in range(n):
            s[w + i] = y[i]
        src = ring + ((k - delay) % slots) * n
    else:
        for i in range(n):
            s[ring + i] = y[i]
    if k % every == 0:
        sample = k // every
        j = S.size + sample * STATE_SIZE
        for i in range(STATE_SIZE):
            s[HOLD + i] = s[src + i] + p[S.bias + i] + p[S.sigma + i] * p[j + i]
        if n > STATE_SIZE:  # the accelerometer; its noise after every sample's state noise
            ja = int(p[S.accel_at]) + sample * ACCEL_SIZE
            for i in range(STATE_SIZE, n):
                v = s[src + i] + p[S.bias + i]
                if p[S.sigma + i] > 0.0:
                    v += p[S.sigma + i] * p[ja + i - STATE_SIZE]
                s[HOLD + i] = v
    for i in range(n):
        out[i] = s[HOLD + i]


def sensor_block(sensors: Sensors, dt: float, n_steps: int, y0, rng, specific_force=None):
    """The wired sensor block.

    Parameters
    ----------
    sensors : Sensors
    dt : float
        Step [s].
    n_steps : int
        Steps of the flight.
    y0 : (12,) array_like
        True eq. 7 state at t = 0 (fills the delay line).
    rng : numpy.random.Generator
        The sensor's stream (one standard normal per sample and entry; the accelerometer's
        after all of the state's).
    specific_force : (3,) array_like, optional
        With the accelerometer: the true specific force at t = 0 [m/s^2] (body axes; fills
        the delay line). None: no accelerometer (the controller does not read it).

    Returns
    -------
    Block
        Signals ``<state>_meas`` for the 12 eq. 7 entries, then ``ax_meas, ay_meas, az_meas``
        with the accelerometer.
    """
    every, delay = sensors.check_steps(dt)
    n_samples = n_steps // every + 1
    noise = rng.standard_normal(n_samples * STATE_SIZE)
    accel = specific_force is not None
    n = MAX_SIZE if accel else STATE_SIZE
    extra = [rng.standard_normal(n_samples * ACCEL_SIZE)] if accel and sensors.accel_noise > 0 else []
    head = [float(every), float(delay), float(n), float(S.size + noise.size)]
    p = np.concatenate([head, sensors.sigma_vector(), sensors.bias_vector(), noise] + extra)
    first = np.asarray(y0, dtype=float)
    if accel:
        first = np.concatenate([first, np.asarray(specific_force, dtype=float)])
    state = np.concatenate([np.zeros(n), np.tile(first, delay + 1)])
    names = STATE_NAMES + (SPECIFIC_FORCE if accel else ())
    return Block("sensors", sensor_kernel, p, state, tuple(f"{n}_meas" for n in names))


SENSORS.register(DEFAULT_SENSOR, sensor_block, capabilities={"specific_force"})
