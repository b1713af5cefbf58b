"""An inner body-rate loop: collective thrust and body rates in, the eq. 5 inputs out.

What a policy that commands "collective thrust + body rates" (the interface of most flight
controllers, and of :mod:`fxtquad.envs`) flies through. The loop runs at every controller
step (in the environments: every engine step); a decision (thrust [N], body rates p, q, r
[rad/s]) arrives every ``hold`` controller steps, written into the last four entries of its
parameter vector (:data:`RL.setpoint`) from outside the compiled loop. The held decision is the
loop's declared state ``xc`` (``thrust_sp, p_sp, q_sp, r_sp``): at a decision step the kernel
flies the new set-point and sets ``dxc = (setpoint - xc) / period`` (so that the engine's
update ``xc += period * dxc`` holds it), in between it flies ``xc`` with ``dxc = 0``. A caller
that writes the parameters (a learning environment) and a controller that calls the kernel
with a fresh set-point at each decision (:class:`fxtquad.envs.PolicyController`) therefore fly
the same arithmetic.

The law (body rates ``w = (p, q, r)`` from the measured eq. 7 state by the ZYX kinematics,
``p = dphi - dpsi sin(theta)``, ``q = dtheta cos(phi) + dpsi sin(phi) cos(theta)``,
``r = -dtheta sin(phi) + dpsi cos(phi) cos(theta)``; nominal inertia ``J`` of the controller's
model)::

    tau = J K (w_d - w) + w x (J w)          (K = diag(k_roll_pitch, k_roll_pitch, k_yaw))
    u   = [thrust, tau / moment_gain]        (eq. 6's moment inputs; u1 = the commanded thrust)

On motors without lag and without saturation the rate dynamics become ``dw/dt = K (w_d - w)``:
a first-order loop whose bandwidth is K [rad/s] (time constant 1/K). With a motor lag ``tau_m``
the loop is second order, ``tau_m s^2 + s + K``, damped by ``zeta = 1 / (2 sqrt(K tau_m))``; the
gains are therefore capped at ``lag_ratio / tau_m`` (default 0.5: ``zeta >= 0.71``), which for the
``crazyflie`` (72 ms) gives K = 6.9 rad/s and for ``paper-limited`` (50 ms) K = 10 rad/s. The motor
forces are clipped by the actuator (no attitude-priority allocation): a set-point beyond what
the motors can give saturates.
"""

from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .._jit import jit_controller, sincos
from ..params import segments
from ..layout import DPHI, DPSI, DTHETA, PHI, THETA
from ._common import MODEL_SIZE, M, model_vector
from .base import KernelController

#: Parameter layout: the nominal model, the three loop gains [rad/s], the controller period
#: [s], the decision interval ``hold`` [controller steps], the set-point (thrust [N], p, q, r [rad/s]).
RL = segments("RateLoopLayout", [("model", MODEL_SIZE), ("kp", 3), ("period", 1), ("hold", 1), ("setpoint", 4)])
#: The declared state: the held set-point.
STATE_NAMES = ("thrust_sp", "p_sp", "q_sp", "r_sp")


class RateLoopGains(BaseModel):
    """Gains of the rate loop (module docstring).

    Attributes
    ----------
    k_roll_pitch : float
        Roll and pitch rate bandwidth K on lag-free motors [rad/s].
    k_yaw : float
        Yaw rate bandwidth [rad/s].
    lag_ratio : float
        With a motor lag ``tau_m`` [s], each K is capped at ``lag_ratio / tau_m``.
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)
    k_roll_pitch: float = Field(20.0, gt=0, le=1e4, allow_inf_nan=False)  # rad/s
    k_yaw: float = Field(10.0, gt=0, le=1e4, allow_inf_nan=False)  # rad/s
    lag_ratio: float = Field(0.5, gt=0, le=100.0, allow_inf_nan=False)

    def bandwidths(self, vehicle) -> np.ndarray:
        """(3,) loop gains K for roll, pitch, yaw [rad/s] on ``vehicle``'s motors (the lag cap applied)."""
        k = np.array([self.k_roll_pitch, self.k_roll_pitch, self.k_yaw])
        tau = vehicle.actuators.time_constant
        return np.minimum(k, self.lag_ratio / tau) if tau > 0 else k


@jit_controller
def rate_loop_kernel(t, x, xc, r, g, u, dxc, aux):
    """Track the body rates of the held set-point (module docstring); aux = nan (no attitude target)."""
    period = g[RL.period]
    hold = g[RL.hold]
    n = math.floor(t / period + 0.5)  # the controller step
    s = RL.setpoint
    fresh = n - hold * math.floor(n / hold) == 0.0
    for i in range(4):
        if fresh:
            u[i] = g[s + i]  # the set-point, flown now and held from the next step on
            dxc[i] = (g[s + i] - xc[i]) / period
        else:
            u[i] = xc[i]
            dxc[i] = 0.0
    sphi, cphi = sincos(x[PHI])
    sth, cth = sincos(x[THETA])
    p = x[DPHI] - x[DPSI] * sth
    q = x[DTHETA] * cphi + x[DPSI] * sphi * cth
    w = -x[DTHETA] * sphi + x[DPSI] * cphi * cth
    jx = g[M.Jx]
    jy = g[M.Jy]
    jz = g[M.Jz]
    k = g[M.moment_gain]
    # u holds the set-point (thrust, p, q, r) here; the moments replace the rates
    u[1] = (jx * g[RL.kp] * (u[1] - p) + (jz - jy) * q * w) / k
    u[2] = (jy * g[RL.kp + 1] * (u[2] - q) + (jx - jz) * w * p) / k
    u[3] = (jz * g[RL.kp + 2] * (u[3] - w) + (jy - jx) * p * q) / k
    aux[0] = math.nan  # no attitude target
    aux[1] = math.nan


class RateLoop(KernelController):
    """The rate loop as a controller of the flight (not registered: its set-point comes from a caller).

    Parameters
    ----------
    gains : RateLoopGains or mapping, optional
    period : float
        The controller period it runs at [s] (the scenario's ``dt`` when it runs every step).
    hold : int
        Decisions arrive every ``hold`` controller steps, from t = 0.
    """

    name = "rate-loop"
    gains_class = RateLoopGains
    state_names = STATE_NAMES
    kernel = staticmethod(rate_loop_kernel)

    def __init__(self, gains=None, period: float = 1e-3, hold: int = 1):
        self.gains = self.make_gains(gains)
        self._period = float(period)
        self.hold = int(hold)

    @property
    def period(self) -> float:
        """The controller period the hold counts in [s] (contract rule 6)."""
        return self._period

    def with_period(self, period: float) -> "RateLoop":
        """This loop for an update every ``period`` [s] (itself if it already is)."""
        return self if float(period) == self._period else RateLoop(self.gains, period, self.hold)

    @staticmethod
    def hover(vehicle) -> np.ndarray:
        """The hover set-point of ``vehicle``: thrust ``m g`` [N], zero body rates."""
        return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0])

    def initial_state(self, x0, r0, vehicle):
        """The held set-point before the first decision: hover (:meth:`hover`)."""
        return self.hover(vehicle)

    def params(self, vehicle) -> np.ndarray:
        """``[model, K (3), period, hold, set-point (4)]``; the set-point is hover until a caller writes one."""
        return np.concatenate([model_vector(vehicle), self.gains.bandwidths(vehicle), [self._period, float(self.hold)],
                               self.hover(vehicle)])


__all__ = ["RL", "RateLoop", "RateLoopGains", "rate_loop_kernel"]
