"""The controller contract.

A controller maps the sampled plant state, its own declared state and the
reference to the four eq. 5 inputs. Rules (tests/test_controller_contract.py runs
every registered controller through them):

1. ``compute(t, x, xc, r, vehicle)`` returns ``(u, dxc, aux)``: ``u`` shape (4,)
   [N, then the moment inputs of ``Vehicle.moment_model``], ``dxc`` shape
   ``(state_size,)`` the time derivative of the controller state, ``aux`` shape (2,)
   the desired roll and pitch [rad] (logged as ``phi_ref``, ``theta_ref``).
2. All memory (integrators, filters, differentiators) is in ``xc``; the simulator
   advances it, ``xc[k+1] = xc[k] + dt * dxc[k]``, in step with the zero-order-held
   input. A controller keeps no other mutable state.
3. Outputs are finite for every finite input, including errors of exactly zero.
4. Starting exactly on a set-point reference with zero controller state gives zero
   error for all time (no spurious drift).
5. ``x`` is the eq. 7 state (12,). A law that reads more of the vehicle declares it in
   :attr:`Controller.measured` (names of the plant's measurements, e.g. the specific force
   ``("ax", "ay", "az")`` an accelerometer reads): it then receives them after the eq. 7
   state, ``x`` of shape ``(12 + len(measured),)``, from the sensor when the scenario has one,
   else their true values. Every other law receives the 12 entries it always has.
6. A flight tells the controller its update period before it starts:
   ``with_period(h)`` [s] (``h = 1/[controller] rate``, or dt) returns the controller
   to fly. A law whose discretisation is built for its period (the implicit observer
   step of the ``-fxo`` laws, the adaptation law of ``l1-se3``, :attr:`Controller.period`)
   returns a copy built for ``h``;
   every other law returns itself.

Two kinds implement it:

* :class:`KernelController` -- built-ins: a numba kernel with the signature in
  :mod:`fxtquad._jit` plus packed float64 parameters; runs in the compiled loop.
* :class:`PythonController` -- plain Python: override :meth:`PythonController.law`;
  the engine's compiled loop calls it back at each control step
  (:mod:`fxtquad.simulation.pycall`).

A compiled law of one's own is a plain function made a controller by
:func:`fxtquad.control.kernel`; :func:`fxtquad.check_controller` runs any
controller through these rules.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
import numpy as np

from ..errors import InputError, validation_message
from ..params import pack_fields
from ..plant.vehicle import Vehicle

AUX_SIZE = 2
#: Entries of the eq. 7 state at the start of every controller's ``x`` (:mod:`fxtquad.layout`).
from ..layout import STATE_SIZE  # noqa: E402


class Controller(ABC):
    """Base of every controller (see module docstring for the contract)."""

    #: Registry name, e.g. ``"pid"``.
    name: str = "controller"
    #: Names of the declared state entries, one per element of ``xc``.
    state_names: tuple[str, ...] = ()
    #: Whether the law runs in the numba-compiled loop.
    compiled: bool = False
    #: The pydantic model of the law's gains (defaults defined there only), or None.
    gains_class = None
    #: Length of the auxiliary output ``aux`` (desired roll and pitch first).
    aux_size: int = 2
    #: How the controller was named when it is not a registered name (``"module:attr"``, set
    #: by :func:`fxtquad.control.make_controller`): what a written scenario calls it.
    spec: str | None = None
    # Which experiment flies a law, whether the contract lets it diverge, whether its C float
    # build is accurate and how the C rebuilds its initial_state are those modules' business
    # (experiments.paper.FIXED_TIME_CONTROLLERS, experiments.saturation.SAT_CONTROLLERS,
    # contract.MAY_DIVERGE, codegen.emit.FLOAT_UNSUPPORTED, codegen.recipes.RECIPES).
    #: Plant measurements the law reads after the eq. 7 state (rule 5), e.g. ``("ax", "ay", "az")``.
    measured: tuple[str, ...] = ()
    #: Solves an optimisation problem online (``mpc``, ``nmpc``): milliseconds per step, so the
    #: reproduction flies it only in its real-motor table, and ``export-c`` refuses it.
    solves_online: bool = False
    #: Fields of :attr:`gains_class` this law never reads (``fxt-bs``: its integral stage's);
    #: left out of its search space (:mod:`fxtquad.tuning.space`).
    unused_gains: tuple = ()

    @property
    def input_size(self) -> int:
        """Length of the ``x`` the law receives: 12, plus one per entry of :attr:`measured`."""
        return STATE_SIZE + len(self.measured)

    @classmethod
    def fixed_gains(cls) -> dict:
        """Gains fields this law sets itself, name -> value (``fxt-ibs``: ``integral = True``).

        A gains table (a scenario's ``[controller] gains``, ``--gains``) setting one of them to
        another value is refused by :meth:`make_gains`, never silently overridden.
        """
        return {}

    @classmethod
    def make_gains(cls, gains=None):
        """Validated gains: None (the defaults), an instance of :attr:`gains_class` or a mapping.

        Raises
        ------
        InputError
            Gains of another controller, an unknown name or a bad value; the message
            names the controller and the field.
        """
        from pydantic import ValidationError

        gc = cls.gains_class
        if gains is None:
            return gc() if gc is not None else None
        if gc is not None and isinstance(gains, gc):
            return gains
        if gc is None:
            raise InputError(f"controller {cls.name!r}: takes no gains")
        if not isinstance(gains, dict):
            raise InputError(f"controller {cls.name!r}: gains must be a {gc.__name__} or a table of its fields, "
                             f"got {type(gains).__name__}")
        for key, value in cls.fixed_gains().items():  # a table may not ask for what the law cannot do
            if key in gains and gains[key] != value:
                other = _law_fixing(gc, key, gains[key])
                hint = f"; controller {other!r} is the law with {key} = {gains[key]!r}" if other else ""
                raise InputError(f"controller {cls.name!r}: gains.{key}: fixed to {value!r} by this law "
                                 f"(got {gains[key]!r}){hint}")
        try:
            return gc(**gains)
        except ValidationError as err:
            raise InputError(validation_message(err, prefix=f"controller {cls.name!r}: gains")) from None
        except TypeError as err:  # non-string keys
            raise InputError(f"controller {cls.name!r}: gains: {err}") from None

    @property
    def state_size(self) -> int:
        """Length of the declared controller state ``xc``."""
        return len(self.state_names)

    def initial_state(self, x0: np.ndarray, r0: np.ndarray, vehicle: Vehicle) -> np.ndarray:
        """Controller state at t = 0; zeros unless a controller says otherwise."""
        return np.zeros(self.state_size)

    @property
    def period(self) -> float | None:
        """The update period [s] the law is discretised for, or None (it holds for any: rule 6)."""
        return None

    def with_period(self, period: float) -> "Controller":
        """The controller to fly with an update every ``period`` [s] (contract rule 6): itself here."""
        return self

    def _with_period_gain(self, field: str, period: float) -> "Controller":
        """A copy whose gain ``field`` [s] is ``period``, unless the gains give it (rule 6's copy).

        For a law whose discretisation is built for its update period. A given value that
        differs from the flight's is refused: the law would not be the one the flight runs.

        Raises
        ------
        InputError
            ``gains.<field>`` was given and differs from ``period``.
        """
        import copy

        if field in self.gains.model_fields_set:
            if getattr(self.gains, field) != period:
                raise InputError(f"controller {self.name!r}: gains.{field} = {getattr(self.gains, field):g} s, but "
                                 f"this flight updates the controller every {period:g} s: leave it unset or make "
                                 "them equal")
            return self
        other = copy.copy(self)
        other.gains = self.gains.model_copy(update={field: float(period)})
        return other

    @abstractmethod
    def compute(self, t: float, x: np.ndarray, xc: np.ndarray, r: np.ndarray, vehicle: Vehicle):
        """Evaluate the law once: returns ``(u, dxc, aux)`` (see the contract)."""


class KernelController(Controller):
    """A built-in controller: compiled kernel + packed parameters."""

    compiled = True
    #: set by subclasses as ``kernel = staticmethod(dispatcher)`` (compiled with CONTROLLER_SIG)
    kernel = None

    def params(self, vehicle: Vehicle) -> np.ndarray:
        """Packed float64 parameters: the nominal-model block, then the gains in field order.

        Indices come from :func:`fxtquad.params.field_layout` over :attr:`gains_class`.
        """
        from ._common import model_vector

        return np.concatenate([model_vector(vehicle), pack_fields(self.gains)])

    def compute(self, t, x, xc, r, vehicle):
        x = np.ascontiguousarray(x, float)
        if x.shape != (self.input_size,):  # a compiled kernel would read past a short x
            raise ValueError(f"controller {self.name!r}: x has shape {x.shape}, expected ({self.input_size},)"
                             + (f" (the eq. 7 state, then {', '.join(self.measured)})" if self.measured else ""))
        u = np.zeros(4)
        dxc = np.zeros(self.state_size)
        aux = np.zeros(AUX_SIZE)
        self.kernel(float(t), x, np.ascontiguousarray(xc, float),
                    np.ascontiguousarray(r, float), self.params(vehicle), u, dxc, aux)
        return u, dxc, aux

    def python_twin(self) -> "PythonController":
        """The same law run uncompiled (the kernel's Python source) on the Python path."""
        return _KernelAsPython(self)


class PythonController(Controller):
    """Base class for controllers written in plain Python.

    Override :meth:`law`; declare memory in ``state_names`` and return its
    derivative. The engine's compiled loop calls it back at each control step, at the
    cost of the law plus about a microsecond. Example::

        class PD(PythonController):
            name = "my-pd"
            def law(self, t, x, xc, r, vehicle):
                ...
                return u, np.zeros(0), np.array([phi_d, theta_d])
    """

    compiled = False

    @abstractmethod
    def law(self, t, x, xc, r, vehicle):
        """Return ``(u, dxc)`` or ``(u, dxc, aux)``; shapes as in the contract."""

    def compute(self, t, x, xc, r, vehicle):
        out = self.law(t, x, xc, r, vehicle)
        if len(out) == 2:
            u, dxc = out
            aux = np.full(AUX_SIZE, np.nan)
        else:
            u, dxc, aux = out
        return np.asarray(u, float), np.asarray(dxc, float), np.asarray(aux, float)


class _KernelAsPython(PythonController):
    def __init__(self, inner: KernelController):
        self.inner = inner
        self.name = inner.name + "[python]"
        self.state_names = inner.state_names
        self.measured = inner.measured

    def initial_state(self, x0, r0, vehicle):
        return self.inner.initial_state(x0, r0, vehicle)

    def law(self, t, x, xc, r, vehicle):
        u = np.zeros(4)
        dxc = np.zeros(self.state_size)
        aux = np.zeros(AUX_SIZE)
        self.inner.kernel.py_func(t, x, xc, r, self.inner.params(vehicle), u, dxc, aux)
        return u, dxc, aux


def _law_fixing(gains_class, key, value):
    """The registered law with ``gains_class`` that fixes ``key`` to ``value``, if any."""
    from . import REGISTRY

    return next((n for n, c in REGISTRY.items() if getattr(c, "gains_class", None) is gains_class
                 and hasattr(c, "fixed_gains") and c.fixed_gains().get(key, object()) == value), None)
