"""The block contract: what a block of a flight is, the kernel signatures, and the registry of each slot.

A flight is a fixed diagram, reference -> sensor -> controller -> actuator -> plant,
with the environment (wind, external force and torque) feeding the plant; each
block is a compiled kernel of its kind's signature, its packed parameters, its own
state and the names of the signals it logs. The engine
(:mod:`fxtquad.simulation.engine`) only advances time; what each block does is in its
package, which imports this module (and nothing above it):

=============  =========================================  ================================
block          package                                    state
=============  =========================================  ================================
plant          :mod:`fxtquad.plant`                       continuous (RK4)
actuator       :mod:`fxtquad.actuators`                   continuous (RK4), motor lag; and
                                                          discrete, once per step (a delay line)
environment    :mod:`fxtquad.environment`                 discrete, once per step
sensor         :mod:`fxtquad.sensors`                     discrete, once per step
controller     :mod:`fxtquad.control`                     declared, at the controller rate
reference      :mod:`fxtquad.reference`                   none (a function of time)
=============  =========================================  ================================

Kernel signatures (compiled on first use, :mod:`fxtquad._jit`)::

    plant        rhs(t, x, uin, p, dx)                :data:`PLANT_SIG`
    output map   out(x, p, y)                         :data:`OUTPUT_SIG`
    projection   proj(x, p)                           :data:`PROJECT_SIG`
    measurement  meas(x, dx, p, m)                    :data:`MEASURE_SIG`
    actuator     act(t, xa, cmd, p, uin, dxa, sig)    :data:`ACTUATOR_SIG`
    discrete     blk(k, t, y, p, s, out)              :data:`DISCRETE_SIG` (environment, sensor,
                                                      an actuator's once-per-step update)
    controller   ctrl(t, x, xc, r, g, u, dxc, aux)    :data:`CONTROLLER_SIG`
    reference    ref(t, p, r)                         :data:`REFERENCE_SIG`

Each slot has a :class:`Registry` of named builders, and the wiring
(:func:`fxtquad.simulation.flight.wire`) looks blocks up there: a new wind model, sensor,
plant or reference is a kernel plus a registered builder; neither the engine nor the
wiring changes.

Parameters are read-only for the kernels. What changes during a flight is either a state the
engine holds (continuous, integrated; or discrete, updated once per step) or a scheduled
change: a block's :attr:`Block.events` say, in seconds, which of its parameters take which
value from when (a rotor fault, a payload attached or released), and the engine applies them
at the boundary of the first step at or after that time (:func:`first_step`), on its own
working copy of the parameters.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import types as _types

from ._jit import (ACTUATOR_FN, ACTUATOR_SIG, CONTROLLER_FN, CONTROLLER_SIG, DISCRETE_FN, DISCRETE_SIG,
                   MEASURE_FN, MEASURE_SIG, OPTIONS, OUTPUT_FN, OUTPUT_SIG, PLANT_FN, PLANT_SIG, PROJECT_FN,
                   PROJECT_SIG, REFERENCE_FN, REFERENCE_SIG, Kernel, jit_actuator, jit_controller, jit_discrete,
                   jit_helper, jit_measure, jit_output, jit_plant, jit_project, jit_reference, kernel)
from .errors import InputError


@dataclass(frozen=True)
class Block:
    """One wired block.

    Attributes
    ----------
    name : str
        What it is (``"motors"``, ``"wind"``, ...), for messages.
    kernel : Kernel
        Of its kind's signature; ``kernel.py_func`` is its Python twin.
    params : (n,) ndarray
        Packed float64 parameters the kernel reads.
    state : (m,) ndarray
        Initial state (continuous for an actuator, discrete for environment and sensor).
    signals : tuple of str
        Names of the logged outputs, in the order the kernel writes them.
    state_names : tuple of str
        Names of the state entries (for divergence messages).
    events : tuple of (float, int, float)
        Scheduled changes of ``params``: ``(time [s], index, value)``, ``params[index] = value``
        from the first step at or after ``time`` on (:func:`first_step`), applied by the engine
        at that step's boundary, in this order among events of the same step. A plant's or an actuator's
        only (an environment or a sensor changes in time through its own once-per-step kernel); empty for most.
    update : Kernel or None
        An actuator's discrete update (signature ``DISCRETE_SIG``), called by the engine once per
        step, after the controller: ``update(k, t, u, params, discrete, cmd)`` turns the command
        ``u`` into the command ``cmd`` the actuator kernel receives over the step (a delay line),
        advancing the discrete state. None: the actuator receives ``u`` itself.
    discrete : (q,) ndarray
        The initial discrete state of ``update`` (empty without one), held by the engine.
    """

    name: str
    kernel: object
    params: np.ndarray
    state: np.ndarray
    signals: tuple = ()
    state_names: tuple = field(default=())
    events: tuple = ()
    update: object = None
    discrete: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def params_at(self, k: int, dt: float) -> np.ndarray:
        """A copy of ``params`` as the engine holds them during step ``k`` of ``dt`` [s] (:attr:`events` applied)."""
        p = np.array(self.params, dtype=float)
        for time, index, value in self.events:
            if first_step(time, dt) <= k:
                p[int(index)] = value
        return p


def first_step(time: float, dt: float) -> int:
    """The first step k whose time ``k * dt`` (as the engine computes it) is >= ``time`` [s] (0 for time <= 0)."""
    k = max(0, math.floor(time / dt) - 1)
    while k * dt < time:
        k += 1
    return k


@dataclass(frozen=True)
class PlantBlock(Block):
    """A plant: right-hand side ``kernel``, its output map, and the limit group of each state.

    Attributes
    ----------
    output : Kernel
        The output map (eq. 7 state from the plant state), signature ``OUTPUT_SIG``.
    project : Kernel
        Called on the state after every step when ``needs_project`` (signature ``PROJECT_SIG``).
    state_is_output : bool
        True when the plant state is the eq. 7 state itself (the map is skipped).
    groups : tuple of str
        ``[limits]`` group of each state: position, velocity, angle or rate.
    columns : tuple of (str, int)
        Time-series columns the plant adds to the eq. 7 ones: name and index in its state
        (none when its state is the eq. 7 state).
    singular : str
        Where the output map is undefined, for the ``output-non-finite`` message.
    measure : Kernel
        The measurement map (signature ``MEASURE_SIG``): extra measured outputs computed
        from the state and its derivative, e.g. an accelerometer's specific force.
    measurements : tuple of str
        Names of the entries ``measure`` writes (in order); the engine evaluates them only for
        a flight whose controller reads them (:attr:`fxtquad.control.base.Controller.measured`).
    time_signals : tuple of (str, callable)
        Signals that are functions of time alone (a payload's mass): ``fn(t) -> values``
        over the logged times, added to the result's signals after the flight.
    """

    output: object = None
    state_is_output: bool = True
    groups: tuple = ()
    project: object = None
    needs_project: bool = False
    columns: tuple = ()
    singular: str = ""
    measure: object = None
    measurements: tuple = ()
    time_signals: tuple = ()


@jit_discrete
def null_discrete(k, t, y, p, s, out):
    """A discrete block that does nothing (the engine skips it; it fills the slot)."""


@jit_project
def null_project(x, p):
    """A projection that does nothing (plants whose state needs none)."""


@jit_measure
def null_measure(x, dx, p, m):
    """A measurement map that measures nothing (the engine never calls it: ``flags[F_MEAS] = 0``)."""


def null_block(name: str) -> Block:
    """An inactive environment or sensor."""
    return Block(name, null_discrete, np.zeros(0), np.zeros(0))


def _sample(kern, p, s, y, n, dt, out):
    width = out.shape[1]
    o = np.zeros(width)
    for k in range(n):
        kern(k, k * dt, y, p, s, o)
        for i in range(width):
            out[k, i] = o[i]


_sample_compiled = kernel(_sample, _types.void(DISCRETE_FN, _types.float64[::1], _types.float64[::1],
                                               _types.float64[::1], _types.int64, _types.float64,
                                               _types.float64[:, ::1]), **OPTIONS)


def sample_block(block: Block, n: int, dt: float, y=None, width: int | None = None) -> np.ndarray:
    """Run a discrete block alone for ``n`` steps and return its outputs, shape (n, width).

    The block's own kernel and state are used (the state array is copied), exactly as
    the engine calls it; ``y`` is the (constant) input it sees, zeros by default. For
    checking a wind model or a sensor against its standard without flying.
    """
    y = np.zeros(12) if y is None else np.ascontiguousarray(y, dtype=float)
    width = width if width is not None else len(block.signals)
    out = np.empty((n, width))
    _sample_compiled(block.kernel, block.params, block.state.copy(), y, int(n), float(dt), out)
    return out


# --- registries ---------------------------------------------------------------------
@dataclass(frozen=True)
class Entry:
    """One registered name: what it builds, and where it comes from."""

    name: str
    value: object
    source: str
    doc: str = ""
    #: What it declares it can do beyond the slot's contract (a plant: ``"payload"``; a sensor
    #: model: ``"specific_force"``): the value's ``capabilities`` attribute, or given at registration.
    capabilities: frozenset = frozenset()
    #: What was registered (``value`` is it as the registry's ``coerce`` stored it).
    given: object = None


class PluginWarning(UserWarning):
    """A plugin could not be loaded (the message is one line; the plugin is skipped)."""


def builder_of(value, slot: str = "builder"):
    """The block builder ``value`` stands for: a function, or a class or instance with a ``build`` callable.

    So a registry of builders takes any of the three, and reads the declared ``capabilities``
    from the class or instance it was given.

    Raises
    ------
    InputError
        ``value`` is none of those.
    """
    build = getattr(value, "build", None)
    if callable(build):
        return build
    if callable(value) and not isinstance(value, type):
        return value
    raise InputError(f"{slot}: a builder must be a function, or a class or instance with a 'build' method, "
                     f"got {type(value).__name__} {value!r:.60}")


class Registry:
    """The named entries of one slot (plants, references, sensors, controllers, ...).

    Names are unique: registering a taken name is refused with one line naming both
    sources (the built-in ``fxtquad`` or a plugin), unless ``replace=True``. Lookups of
    unknown names raise :class:`~fxtquad.errors.InputError` listing the choices. It reads
    like a mapping: ``name in reg``, ``reg[name]`` (the value), iteration over names.

    Parameters
    ----------
    slot : str
        Where the names are given, for messages (``"plant.model"``, ``"controller"``, ...).
    what : str, optional
        What an entry is, for messages (default: the last part of ``slot``).
    group : str, optional
        The entry-point group whose entries (``name = "module:attr"``, in an installed package's
        ``[project.entry-points."GROUP"]``) are registered on first use, as their package's;
        one that fails to load is skipped with one line (:class:`PluginWarning`), the others work.
    coerce : callable, optional
        ``coerce(name, value) -> value`` applied to what is registered (e.g. :func:`builder_of`: a
        builder given as a function, a class or an instance); raises InputError to refuse it.
    """

    #: Every registry made, in creation order (:meth:`with_groups`).
    _all: list = []

    def __init__(self, slot: str, what: str | None = None, group: str | None = None, coerce=None):
        self.slot = slot
        self.what = what or slot.split(".")[-1]
        self.group = group
        self.coerce = coerce
        self._entries: dict[str, Entry] = {}
        self.failures: dict[str, str] = {}
        self._plugins = "pending" if group else "done"
        Registry._all.append(self)

    @classmethod
    def with_groups(cls) -> list:
        """Every registry that has an entry-point group (what an installed package can add to)."""
        return [r for r in cls._all if r.group]

    def load_plugins(self) -> None:
        """Register the entries of the entry-point group, once (see :meth:`reset_plugins`)."""
        if self._plugins != "pending":
            return
        self._plugins = "loading"
        try:
            from importlib.metadata import entry_points

            for ep in entry_points(group=self.group):
                dist = getattr(ep, "dist", None)
                where = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
                source = f"{where} (entry point {ep.value})"
                try:
                    value = ep.load()
                    if self._entries.get(ep.name) is None or self._entries[ep.name].given is not value:
                        self.register(ep.name, value, source=source)
                except Exception as err:  # noqa: BLE001 - a broken plugin must not break the rest
                    import warnings

                    from .errors import one_line

                    why = (str(err).removeprefix(f"{self.slot}: ") if isinstance(err, InputError)
                           else f"{type(err).__name__}: {err}")
                    msg = one_line(f"{self.what} plugin {ep.name!r} from {source} skipped: {why}")
                    self.failures[ep.name] = msg
                    warnings.warn(msg, PluginWarning, stacklevel=2)
        finally:
            self._plugins = "done"

    def reset_plugins(self) -> None:
        """Forget the entries the group registered and their failures; they load again on next use (tests)."""
        if not self.group:
            return
        for e in list(self._entries.values()):
            if "(entry point " in e.source:
                self._entries.pop(e.name, None)
        self.failures.clear()
        self._plugins = "pending"

    def register(self, name: str, value, *, source: str = "fxtquad", doc: str = "", replace: bool = False,
                 capabilities=None):
        """Add ``name`` -> ``value``; returns ``value`` (usable as a decorator's body).

        ``capabilities`` (default: the value's ``capabilities`` attribute, if any) is what the entry
        declares it can do (:meth:`can`), never guessed from its signature.

        Raises
        ------
        InputError
            ``name`` is not a non-empty string, or is taken (and ``replace`` is false).
        """
        if not isinstance(name, str) or not name.strip():
            raise InputError(f"{self.slot}: a name must be a non-empty string, got {name!r}")
        old = self._entries.get(name)
        if old is not None and not replace:
            raise InputError(f"{self.slot}: {name!r} from {source} collides with {name!r} from {old.source}")
        caps = frozenset(getattr(value, "capabilities", ()) if capabilities is None else capabilities)
        doc = doc or (getattr(value, "__doc__", "") or "").strip().split("\n")[0]
        stored = self.coerce(name, value) if self.coerce is not None else value
        self._entries[name] = Entry(name, stored, source, doc, caps, value)
        return value

    def known(self, name):
        """``name`` if it is registered (a pydantic field validator's body).

        Raises
        ------
        ValueError
            ``"unknown <what> <name>; choose one of ..."`` (pydantic puts the field's path before it).
        """
        if name not in self:
            raise ValueError(f"unknown {self.what} {name!r}; choose one of {', '.join(self)}")
        return name

    def can(self, name, capability: str) -> bool:
        """Whether the entry ``name`` declares ``capability`` (see :meth:`entry` for unknown names)."""
        return capability in self.entry(name).capabilities

    def require(self, name, capability: str, field: str, does: str) -> None:
        """Refuse a scenario that asks ``name`` for a ``capability`` it does not declare.

        Raises
        ------
        InputError
            ``"<field>: the <what> <name> <does> (it does not declare the '<capability>' capability)"``.
        """
        if not self.can(name, capability):
            raise InputError(f"{field}: the {self.what} {name!r} {does} (it does not declare the {capability!r} "
                             "capability)")

    def unregister(self, name: str) -> None:
        """Remove ``name`` (no error if absent)."""
        self._entries.pop(name, None)

    def entry(self, name) -> Entry:
        """The :class:`Entry` of ``name``.

        Raises
        ------
        InputError
            Unknown name (the message lists the registered ones).
        """
        self.load_plugins()
        if name not in self._entries and name in self.failures:
            raise InputError(self.failures[name])
        try:
            return self._entries[name]
        except (KeyError, TypeError):
            raise InputError(f"{self.slot}: unknown {self.what} {name!r}; choose one of "
                             f"{', '.join(self._entries)}") from None

    def get(self, name):
        """The value registered under ``name`` (see :meth:`entry`)."""
        return self.entry(name).value

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        self.load_plugins()
        return list(self._entries)

    def entries(self) -> list[Entry]:
        """Registered entries, in registration order."""
        self.load_plugins()
        return list(self._entries.values())

    def source(self, name: str) -> str:
        """Where ``name`` comes from."""
        return self.entry(name).source

    def __contains__(self, name) -> bool:
        self.load_plugins()
        try:
            return name in self._entries
        except TypeError:
            return False

    def __getitem__(self, name):
        self.load_plugins()
        return self._entries[name].value

    def __iter__(self):
        self.load_plugins()
        return iter(list(self._entries))

    def __len__(self) -> int:
        self.load_plugins()
        return len(self._entries)

    def items(self):
        """``(name, value)`` pairs, in registration order."""
        self.load_plugins()
        return [(e.name, e.value) for e in self._entries.values()]

    def values(self):
        """Registered values, in registration order."""
        return [e.value for e in self._entries.values()]

    def __repr__(self) -> str:
        return f"Registry({self.slot!r}: {', '.join(self._entries)})"


__all__ = [
    "OPTIONS", "kernel", "ACTUATOR_FN", "ACTUATOR_SIG", "Block", "CONTROLLER_FN", "CONTROLLER_SIG", "DISCRETE_FN", "DISCRETE_SIG",
    "Entry", "Kernel", "builder_of", "first_step", "MEASURE_FN", "MEASURE_SIG", "OUTPUT_FN", "OUTPUT_SIG", "PLANT_FN", "PLANT_SIG", "PROJECT_FN", "PROJECT_SIG", "PlantBlock",
    "REFERENCE_FN", "REFERENCE_SIG", "Registry", "jit_actuator", "jit_controller", "jit_discrete", "jit_helper",
    "jit_measure", "jit_output", "jit_plant", "jit_project", "jit_reference", "null_block", "null_discrete",
    "null_measure", "null_project",
    "sample_block",
]
