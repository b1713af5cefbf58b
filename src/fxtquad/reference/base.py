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
from ..errors import InputError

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


def _kind_of(spec) -> str | None:
    """The one literal value of a table model's ``kind`` field, or None."""
    field = getattr(spec, "model_fields", {}).get("kind")
    args = getattr(getattr(field, "annotation", None), "__args__", ())
    return args[0] if len(args) == 1 and isinstance(args[0], str) else None


def _as_kind(name: str, value) -> ReferenceKind:
    """A registered reference as a :class:`ReferenceKind`: given so, or as its table model with a ``build``."""
    if not isinstance(value, ReferenceKind):
        build = getattr(value, "build", None)
        if not (isinstance(value, type) and callable(build)):
            raise InputError(f"reference.kind: {name!r} must be a ReferenceKind or a [reference] table model with a "
                             f"'build(spec, base_dir)' method, got {type(value).__name__}")
        value = ReferenceKind(value, build)
    kind = _kind_of(value.spec)
    if kind != name:
        raise InputError(f"reference.kind: {name!r} is registered with a table whose kind field is "
                         f"{'Literal[' + repr(kind) + ']' if kind else 'not one literal string'}; they must agree")
    return value


#: ``[reference] kind`` -> :class:`ReferenceKind`. A new reference is a kernel of the reference
#: signature plus one registration (:func:`register_reference`), or an installed package's entry
#: point in the group ``fxtquad.references`` (a :class:`ReferenceKind`, or a table model with a
#: ``build(spec, base_dir)`` static or class method); the scenario's ``[reference]`` union follows
#: the registry (:func:`fxtquad.scenario.config.parse_scenario`).
REFERENCES = Registry("reference.kind", "reference", group="fxtquad.references", coerce=_as_kind)


def register_reference(spec: type, build, *, replace: bool = False) -> None:
    """Register ``spec`` (its ``kind`` field's one literal value is the name) with its builder."""
    REFERENCES.register(_kind_of(spec), ReferenceKind(spec, build), doc=(spec.__doc__ or "").strip().split("\n")[0],
                        replace=replace)
