"""Reference contract: what a reference supplies at time t.

A reference kernel ``ref(t, p, r)`` fills ``r`` (shape ``(REF_SIZE,)``) with the
desired flat outputs and their analytic derivatives:

====== ===========================================  ===========
slice  quantity                                      unit
====== ===========================================  ===========
0:3    position x, y, z                              m
3:6    velocity                                      m/s
6:9    acceleration                                  m/s^2
9:12   jerk                                          m/s^3
12:15  snap                                          m/s^4
15     yaw psi                                       rad
16     yaw rate                                      rad/s
17     yaw acceleration                              rad/s^2
====== ===========================================  ===========

Rules every reference obeys (tested by tests/test_references.py):

1. ``r`` is finite for every finite ``t >= 0``.
2. Each derivative slot is the time derivative of the slot before it (checked by
   finite differences).
3. The kernel is pure: the same ``t`` and ``p`` give the same ``r``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import ConfigDict

from ..blocks import Registry

from ..layout import ACC, JERK, POS, REF, REF_SIZE, SNAP, VEL, YAW, YAW_ACC, YAW_RATE  # noqa: F401  (the layout)


@dataclass(frozen=True)
class Reference:
    """A compiled reference kernel with its parameters.

    Attributes
    ----------
    kind : str
        Registry name (``spiral``, ``step-x``, ``hover``, ``waypoints``).
    kernel : numba dispatcher
        ``kernel(t, p, r)`` with the signature in :mod:`fxtquad._jit`.
    params : (n,) ndarray
        Packed float64 parameters the kernel reads.
    """

    kind: str
    kernel: object
    params: np.ndarray

    def evaluate(self, t: float) -> np.ndarray:
        """Reference vector at time ``t`` [s], shape ``(REF_SIZE,)``."""
        r = np.zeros(REF_SIZE)
        self.kernel(float(t), self.params, r)
        return r

    def initial_position(self) -> np.ndarray:
        """Reference position at t = 0 [m], shape (3,)."""
        return self.evaluate(0.0)[POS].copy()

    def initial_yaw(self) -> float:
        """Reference yaw at t = 0 [rad]."""
        return float(self.evaluate(0.0)[YAW])


#: Options every reference table shares: strict types, no unknown keys, immutable.
SPEC_CONFIG = ConfigDict(strict=True, extra="forbid", frozen=True)


@dataclass(frozen=True)
class ReferenceKind:
    """A registered reference: its scenario table and its builder.

    Attributes
    ----------
    spec : type
        The pydantic model of its ``[reference]`` table, with a ``kind: Literal[NAME]`` field
        (options and defaults defined there).
    build : callable
        ``build(spec, base_dir) -> Reference``; ``base_dir`` is the directory relative paths
        of the table are resolved against.
    """

    spec: type
    build: object


#: ``[reference] kind`` -> :class:`ReferenceKind`. A new reference is a kernel of the reference
#: signature plus one registration (before the scenario module is imported, which builds the
#: table union from this registry).
REFERENCES = Registry("reference.kind", "reference")


def register_reference(spec: type, build) -> None:
    """Register ``spec`` (its ``kind`` field's one literal value is the name) with its builder."""
    name = spec.model_fields["kind"].annotation.__args__[0]
    REFERENCES.register(name, ReferenceKind(spec, build), doc=(spec.__doc__ or "").strip().split("\n")[0])
