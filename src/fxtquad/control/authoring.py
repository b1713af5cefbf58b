"""Writing a compiled controller: the :func:`kernel` decorator, parameter layouts, and the shared helpers.

A compiled law is a plain function in numba's subset with the controller signature::

    law(t, x, xc, r, g, u, dxc, aux)

``t`` [s]; ``x`` (12,) the measured eq. 7 state (indices :data:`fxtquad.plant.X` ...);
``xc`` the declared controller state; ``r`` (18,) the reference (indices :data:`REF`);
``g`` the packed parameters; it writes ``u`` (4,) (thrust [N], then the moment inputs of
:attr:`~fxtquad.plant.Vehicle.moment_model`), ``dxc`` (the derivative of ``xc``) and ``aux``
(2,) (the desired roll and pitch [rad]). :func:`kernel` turns it into a controller class
usable everywhere a built-in is (``simulate``, the CLI, campaigns, ``check-controller``,
``export-c``): the package packs ``g`` from the vehicle model and the gains model, in the
order :func:`layout` names, so the law reads ``g[P.m]``, ``g[P.kp]`` and never keeps an
index by hand::

    from pydantic import BaseModel, ConfigDict
    from fxtquad.control import kernel, layout, thrust_and_attitude

    class PDGains(BaseModel):
        model_config = ConfigDict(frozen=True, extra="forbid")
        kp: float = 2.0

    P = layout(PDGains)

    @kernel(layout=P, state_names=())
    def my_pd(t, x, xc, r, g, u, dxc, aux):
        ...

The helpers every law needs are compiled functions that inline into a kernel (and are
callable from Python too): :func:`thrust_and_attitude` (the inverse solution: thrust and
desired attitude from a desired acceleration), :func:`limit_demand`, :func:`sigp` (the smooth
signed power and its derivatives), :func:`wrap` (an angle to [-pi, pi)), :func:`sincos` and
:func:`atan2` (fdlibm's, bit-reproducible).
"""

from __future__ import annotations

import inspect
from collections import namedtuple

import numpy as np

from .._jit import atan2, jit_controller, sincos
from ..errors import InputError
from ..params import numeric_fields, pack_fields
from ..plant.vehicle import Vehicle
from ..layout import REF  # the reference layout, re-exported for law authors
from ._common import MODEL_FIELDS, limit_demand, sigp, thrust_and_attitude, wrap
from .base import AUX_SIZE, KernelController

#: The vehicle quantities packed at the start of ``g`` by default, in this order:
#: mass [kg], gravity [m/s^2], inertias [kg m^2], the eq. 6 moment gain [m or 1].
VEHICLE_FIELDS = MODEL_FIELDS



def _vehicle_quantity(name: str) -> bool:
    return name in Vehicle.model_fields or isinstance(getattr(Vehicle, name, None), property)


def layout(gains=None, vehicle=VEHICLE_FIELDS):
    """Where each parameter sits in a kernel's ``g``: the vehicle quantities, then the gains' numeric fields.

    Parameters
    ----------
    gains : pydantic model class, optional
        The law's gains (its numeric fields pack in declaration order, bools as 1.0/0.0;
        :func:`fxtquad.params.numeric_fields`).
    vehicle : sequence of str
        Quantities of the nominal :class:`~fxtquad.plant.Vehicle` (fields or properties),
        default :data:`VEHICLE_FIELDS`.

    Returns
    -------
    namedtuple
        ``P.<name>`` is the index of that quantity in ``g`` (a compile-time constant inside
        a kernel); ``P.gains_class`` and ``P.vehicle_fields`` say what it was made from.

    Raises
    ------
    InputError
        An unknown vehicle quantity, or a gain with the name of a vehicle quantity.
    """
    vehicle = tuple(vehicle)
    for n in vehicle:
        if not _vehicle_quantity(n):
            raise InputError(f"layout: {n!r} is not a fxtquad.plant.Vehicle field or property")
    names = list(vehicle) + (numeric_fields(gains) if gains is not None else [])
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"layout: gains field {dup[0]!r} has the name of a vehicle quantity; rename it")
    label = gains.__name__ if gains is not None else "Vehicle"
    cls = namedtuple(f"{label}Layout", names)
    cls.gains_class = gains
    cls.vehicle_fields = vehicle
    return cls(*range(len(names)))


class KernelLaw(KernelController):
    """A controller made by :func:`kernel` from a plain function (built-ins subclass ``KernelController``).

    Parameters
    ----------
    gains : gains model or mapping, optional
        Validated against :attr:`gains_class` (its defaults when omitted).
    """

    #: The parameter layout of ``g`` (:func:`layout`).
    layout = None

    def __init__(self, gains=None):
        self.gains = self.make_gains(gains)

    def params(self, vehicle) -> np.ndarray:
        """``g``: the vehicle quantities of :attr:`layout`, then the gains in field order."""
        values = []
        for n in type(self.layout).vehicle_fields:
            v = getattr(vehicle, n)
            if v is None:
                raise InputError(f"controller {self.name!r}: vehicle.{n} is not set for this vehicle")
            values.append(float(v))
        gains = pack_fields(self.gains) if self.gains is not None else np.zeros(0)
        return np.concatenate([np.array(values, dtype=float), gains])


def kernel(fn=None, *, gains=None, state_names=(), layout=None, vehicle=None, name: str | None = None,
           aux_size: int = AUX_SIZE):
    """Make a controller class from a law ``fn(t, x, xc, r, g, u, dxc, aux)`` in numba's subset.

    Use as ``@kernel(layout=P, state_names=(...))`` (or ``@kernel(gains=MyGains)``, or bare
    ``@kernel`` for a law without gains). Nothing compiles here: the law compiles, and is
    cached on disk, the first time a flight needs it.

    Parameters
    ----------
    fn : function
        The law (module docstring); its Python source is also what ``export-c`` translates.
    gains : pydantic model class, optional
        The gains model (frozen, ``extra="forbid"`` recommended): its defaults are the only
        definition of the law's gains.
    state_names : tuple of str
        One name per entry of ``xc`` (the law's declared memory).
    layout : namedtuple, optional
        A :func:`layout` (then ``gains`` and ``vehicle`` come from it); default
        ``layout(gains, vehicle)``.
    vehicle : sequence of str, optional
        Vehicle quantities packed into ``g`` (default :data:`VEHICLE_FIELDS`).
    name : str, optional
        The controller's name (results, tables); default the function's, ``_`` -> ``-``.
    aux_size : int
        Length of ``aux`` (desired roll and pitch first).

    Returns
    -------
    type
        A :class:`KernelLaw` subclass named like ``fn`` (``Cls()`` default gains,
        ``Cls(gains)``), with ``kernel`` (compiled), ``kernel.py_func`` (``fn``, the Python
        twin) and ``layout``. Register it (:func:`fxtquad.control.register`, an entry point)
        to call it by name.
    """
    if fn is not None and not callable(fn):
        raise TypeError("kernel: use @kernel or @kernel(gains=..., state_names=...)")

    def make(law):
        if not inspect.isfunction(law):
            raise TypeError(f"kernel: expected a function, got {type(law).__name__}")
        params = list(inspect.signature(law).parameters)
        if len(params) != 8:
            raise TypeError(f"kernel: {law.__name__} must take (t, x, xc, r, g, u, dxc, aux), takes {params}")
        lay = layout if layout is not None else _layout(gains, VEHICLE_FIELDS if vehicle is None else vehicle)
        lay_cls = type(lay)
        if not hasattr(lay_cls, "vehicle_fields"):
            raise TypeError("kernel: layout= takes what fxtquad.control.layout() returns")
        if layout is not None and (gains not in (None, lay_cls.gains_class) or vehicle is not None):
            raise TypeError("kernel: give layout= or gains=/vehicle=, not both")
        k = jit_controller(law)
        k.__qualname__ = f"{law.__qualname__}.kernel"  # how a pickled kernel is found again: the class's attribute
        ns = {"name": name or law.__name__.replace("_", "-"), "state_names": tuple(state_names),
              "gains_class": lay_cls.gains_class, "layout": lay, "aux_size": int(aux_size),
              "kernel": staticmethod(k), "__module__": law.__module__, "__qualname__": law.__qualname__,
              "__doc__": law.__doc__ or KernelLaw.__doc__}
        return type(law.__name__, (KernelLaw,), ns)

    return make(fn) if fn is not None else make


_layout = layout

__all__ = ["KernelLaw", "REF", "VEHICLE_FIELDS", "atan2", "kernel", "layout", "limit_demand", "sigp", "sincos",
           "thrust_and_attitude", "wrap"]
