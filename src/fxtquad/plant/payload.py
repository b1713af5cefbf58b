"""A payload: a point mass attached to (or, with a negative mass, released from) the vehicle.

``[payload] mass`` [kg] at ``offset`` [m, body frame, from the vehicle's centre of mass] from
``start`` [s] on. The plant's parameters switch at the boundary of the first step at or after
``start`` (a scheduled change the engine applies: the plant block's event sets the switch
``L.on``; both plants, eq. 6 and the rigid body, have a payload variant of their right-hand
side, :func:`payload_params` packs it)::

    m'   = m + mass
    J'   = J + mass * (ry^2 + rz^2, rx^2 + rz^2, rx^2 + ry^2)     (principal axes kept)
    tau  = r x R^T (0, 0, -mass g)                               gravity torque, body frame

Neglected: the shift of the centre of mass (``mass r / m'``) and the products of inertia
``-mass rx ry`` etc. (both plants keep diagonal inertia). So the hover thrust a converged
integral law needs rises by exactly ``mass * g``. Logged as the signal ``payload_mass`` [kg]
(0 before ``start``).
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from ..blocks import jit_helper
from ..params import segments
from ..validation import Vec3Length, bounded_float

#: The payload part of a payload plant's parameters, after the plant's own (before) and its
#: payload-carrying copy (after): offset r (3) [m], weight mass * g [N], start [s], and the
#: switch ``on`` (0 before the payload's step, 1 from it: set by the block's event).
L = segments("PayloadLayout", [("r", 3), ("weight", 1), ("start", 1), ("on", 1)])
SIGNAL = "payload_mass"


@jit_helper
def gravity_torque(p, tail, fx, fy, fz):
    """``r x f`` [N m]: the payload's torque for its weight ``f`` in body axes [N], ``r`` from ``p[tail + L.r]``."""
    rx = p[tail + L.r]
    ry = p[tail + L.r + 1]
    rz = p[tail + L.r + 2]
    return ry * fz - rz * fy, rz * fx - rx * fz, rx * fy - ry * fx


class Payload(BaseModel):
    """``[payload]``: ``mass`` [kg] (< 0 releases), ``offset`` [m, body frame], ``start`` [s]."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)
    mass: bounded_float(-1e4, 1e4)
    offset: Vec3Length = Field(default_factory=lambda: [0.0, 0.0, 0.0])
    start: bounded_float(0.0, 1e7) = 0.0

    def inertia(self) -> np.ndarray:
        """(3,) added principal moments of inertia [kg m^2] (module docstring)."""
        rx, ry, rz = self.offset
        return self.mass * np.array([ry * ry + rz * rz, rx * rx + rz * rz, rx * rx + ry * ry])

    def check(self, vehicle) -> None:
        """Raise ``ValueError("mass: ...")`` if the vehicle's mass or an inertia would not stay positive."""
        if not vehicle.m + self.mass > 0.0:
            raise ValueError(f"mass: {self.mass} kg released from a {vehicle.m} kg vehicle leaves no mass")
        j = np.array([vehicle.Jx, vehicle.Jy, vehicle.Jz]) + self.inertia()
        if not np.all(j > 0.0):
            raise ValueError(f"mass: {self.mass} kg at {self.offset} m leaves a non-positive inertia {list(j)}")

    def mass_at(self, t) -> np.ndarray:
        """The payload's mass at step times ``t`` [s]: 0 before ``start``, ``mass`` from then on."""
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.start, self.mass, 0.0)


def payload_params(p: np.ndarray, index, payload: Payload, g: float) -> tuple:
    """A plant's parameters ``p`` before and after the payload, then :data:`L`'s entries; and the switch's event.

    ``index`` names where the plant keeps ``m``, ``Jx``, ``Jy``, ``Jz`` in ``p``
    (attributes of that name). Returns ``(params, events)``: ``events`` for the plant block
    (:attr:`fxtquad.blocks.Block.events`), ``L.on`` set to 1 from ``start``.
    """
    after = np.array(p, dtype=float)
    after[index.m] += payload.mass
    dj = payload.inertia()
    after[index.Jx] += dj[0]
    after[index.Jy] += dj[1]
    after[index.Jz] += dj[2]
    tail = np.zeros(L.size)
    tail[L.r:L.r + 3] = payload.offset
    tail[L.weight] = payload.mass * g
    tail[L.start] = payload.start
    return np.concatenate([p, after, tail]), ((payload.start, 2 * len(p) + L.on, 1.0),)
