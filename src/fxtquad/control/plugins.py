"""Which controller a name means: the registry, plugins, and ``module:attr``.

Every place that takes a controller name -- ``simulate()``, ``fxtquad run/campaign/export-c/
check-controller`` (and ``bench``/``tune``), ``[controller] name`` in a scenario,
``[campaign] controllers`` -- resolves it through :func:`make_controller` (or
:func:`resolve`, which returns the factory without building it). A name is one of:

* a **registered name** (``"pid"``): the built-ins, plus whatever :func:`register` added at
  run time, plus the **plugins** of installed packages, found through the entry-point group
  :data:`ENTRY_POINT_GROUP` (``[project.entry-points."fxtquad.controllers"]`` in a package's
  ``pyproject.toml``: ``my-law = "my_package.law:MyLaw"``). Plugins are loaded the first
  time any name is looked up (never at ``import fxtquad``);
* a **reference** ``"module:attr"`` (``"my_law:MyLaw"``, ``"pkg.sub:make"``; also
  ``"path/to/my_law.py:MyLaw"``): the attribute is imported on the spot, without packaging.
  The current directory (for a file: its directory) is searched after ``sys.path``.

A factory is a :class:`~fxtquad.control.base.Controller` subclass, or any callable
``factory(gains=None) -> Controller``. Rules:

1. Names are unique. Registering a taken name (by a built-in, a plugin or an earlier
   :func:`register`) is refused with one line naming both sources; registering the same
   factory twice under one name is a no-op. A name may not contain ``":"``.
2. A plugin that fails to load (its module raises on import, its attribute is missing, it
   is no controller factory, its name is taken) is skipped and reported in one line
   (a :class:`PluginWarning`, and ``fxtquad list``); the other plugins and the built-ins work.
   Asking for it by name raises :class:`~fxtquad.errors.InputError` with that line.
3. A ``module:attr`` controller whose ``name`` is a registered name of another factory is
   refused (its results would be labelled as that controller's).
4. A user's module may not end the process while it is imported: ``sys.exit()`` and
   ``os._exit()`` called at import fail the import (one line) instead of ending the command
   with a status that looks like success. :func:`probe_import` goes further (what
   ``check-controller`` does): it imports the module in a child process first, so that any
   way of ending the process (a signal, ``os.abort``) is reported rather than suffered.
"""

from __future__ import annotations

import importlib
import inspect
import os
import subprocess
import sys
import warnings
from pathlib import Path

from ..blocks import PluginWarning, Registry
from ..errors import InputError, one_line
from ..lifeline import ExitRefused, exit_refused
from .base import Controller

#: The entry-point group a package registers its controllers in.
ENTRY_POINT_GROUP = "fxtquad.controllers"
#: Source of the controllers that ship with fxtquad.
BUILTIN = "fxtquad"


def _describe(err: BaseException) -> str:
    if isinstance(err, ExitRefused):
        return one_line(str(err))
    return one_line(f"{type(err).__name__}: {err}")


def user_import(module: str):
    """``importlib.import_module(module)`` for a user's module: ``os._exit`` at import raises
    :class:`~fxtquad.lifeline.ExitRefused` (``sys.exit`` raises ``SystemExit`` as usual; callers
    catch both)."""
    with exit_refused("the module, while being imported,"):
        return importlib.import_module(module)


#: How long :func:`probe_import` waits for the child's import [s].
PROBE_SECONDS = 300.0
_PROBE_OK = "fxtquad-import-finished"


def probe_import(spec: str) -> None:
    """Import the module of the reference ``spec`` in a child process; refuse one whose import ends it.

    The child imports the module as :func:`resolve` would (same search path) and prints a
    marker when the import returned or raised; a child that exits without the marker (the
    module called ``os._exit``, killed its process, aborted) or that hangs for
    :data:`PROBE_SECONDS` means the module cannot be imported safely. An import that merely
    raises is left to the caller's own import, which names the exception.

    Raises
    ------
    InputError
        The import ended (or hung) the child process.
    """
    module, folder = _reference_module(spec)
    code = ("import importlib, sys\n"
            "sys.path.append(sys.argv[2])\n"
            "try:\n    importlib.import_module(sys.argv[1])\n"
            "except BaseException:\n    pass\n"
            f"print({_PROBE_OK!r}, flush=True)\n")
    try:
        done = subprocess.run([sys.executable, "-c", code, module, folder], capture_output=True, text=True,
                              timeout=PROBE_SECONDS, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        raise InputError(f"controller: {spec!r}: importing {module!r} did not finish in {PROBE_SECONDS:g} s "
                         "(tried in a child process)") from None
    if _PROBE_OK not in done.stdout.splitlines():
        how = (f"exit status {done.returncode}" if done.returncode >= 0
               else f"signal {-done.returncode}")
        raise InputError(f"controller: {spec!r}: importing {module!r} ended the process ({how}) before the "
                         "import finished (tried in a child process); a module must not exit when imported")


class ControllerRegistry(Registry):
    """The controllers' :class:`~fxtquad.blocks.Registry`, which loads the plugins on first use.

    Reads like the other registries (``name in REGISTRY``, ``REGISTRY[name]``, iteration
    over names in registration order: built-ins first, then plugins). :attr:`failures`
    maps the name of each plugin that failed to load to its one-line report.
    """

    def __init__(self):
        super().__init__("controller", group=ENTRY_POINT_GROUP)
        self.failures: dict[str, str] = {}
        self._plugins = "pending"  # -> "loading" -> "done"

    # -- plugins ------------------------------------------------------------------------
    def load_plugins(self) -> None:
        """Load the entry-point plugins, once (later calls do nothing; see :meth:`reset_plugins`)."""
        if self._plugins != "pending":
            return
        self._plugins = "loading"
        try:
            from importlib.metadata import entry_points

            for ep in entry_points(group=ENTRY_POINT_GROUP):
                self._load_entry_point(ep)
        finally:
            self._plugins = "done"

    def _load_entry_point(self, ep) -> None:
        dist = getattr(ep, "dist", None)
        where = f"{dist.name} {dist.version}" if dist is not None else "an installed package"
        source = f"{where} (entry point {ep.value})"
        try:
            with exit_refused("the module, while being imported,"):
                loaded = ep.load()
            factory = _as_factory(loaded, ep.value)
            old = self._entries.get(ep.name)
            if old is not None and old.value is factory:
                return  # the plugin's module registered itself under this name while loading
            if old is not None:
                msg = f"controller: {ep.name!r} from {source} collides with {ep.name!r} from {old.source}; skipped"
            else:
                self.register(ep.name, factory, source=source)
                return
        except BaseException as err:  # noqa: BLE001 - a broken plugin must not break the rest
            if isinstance(err, KeyboardInterrupt):
                raise
            what = str(err).removeprefix("controller: ") if isinstance(err, InputError) else _describe(err)
            msg = f"controller plugin {ep.name!r} from {source} skipped: {what}"
        msg = one_line(msg)
        self.failures[ep.name] = msg
        warnings.warn(msg, PluginWarning, stacklevel=2)

    def reset_plugins(self) -> None:
        """Forget every non-built-in entry and every failure; plugins load again on next use (tests)."""
        for e in list(self._entries.values()):
            if e.source != BUILTIN:
                self.unregister(e.name)
        self.failures.clear()
        self._plugins = "pending"

    # -- the Registry interface, with the plugins loaded ---------------------------------
    def register(self, name, value, *, source: str = BUILTIN, doc: str = "", replace: bool = False):
        """Add ``name`` -> ``value`` (see :func:`register`)."""
        if isinstance(name, str) and ":" in name:
            raise InputError(f"controller: a name may not contain ':' ({name!r}; 'module:attr' is a reference)")
        if source != BUILTIN:
            self.load_plugins()
            old = self._entries.get(name)
            if old is not None and old.value is value and not replace:
                return value
        return super().register(name, value, source=source, doc=doc, replace=replace)

    def entry(self, name):
        self.load_plugins()
        if name not in self._entries and name in self.failures:
            raise InputError(self.failures[name])
        return super().entry(name)

    def names(self):
        self.load_plugins()
        return super().names()

    def entries(self):
        self.load_plugins()
        return super().entries()

    def items(self):
        self.load_plugins()
        return super().items()

    def values(self):
        self.load_plugins()
        return super().values()

    def __contains__(self, name):
        self.load_plugins()
        return super().__contains__(name)

    def __getitem__(self, name):
        self.load_plugins()
        return super().__getitem__(name)

    def __iter__(self):
        self.load_plugins()
        return super().__iter__()

    def __len__(self):
        self.load_plugins()
        return super().__len__()


#: Every controller by name: the built-ins (registered by :mod:`fxtquad.control`), then plugins.
REGISTRY = ControllerRegistry()


def _as_factory(obj, where: str):
    """``obj`` as a controller factory, or :class:`InputError` saying why it is none."""
    if isinstance(obj, Controller):  # an instance: the factory that returns it (with its own gains)
        inst = obj

        def factory(gains=None):
            if gains is not None:
                return type(inst)(gains)
            return inst

        factory.__qualname__ = factory.__name__ = f"<instance {where}>"
        factory.__module__ = getattr(type(inst), "__module__", "")
        return factory
    if inspect.isclass(obj):
        if not issubclass(obj, Controller):
            raise InputError(f"{where} is the class {obj.__name__}, not a fxtquad.control.Controller subclass")
        if inspect.isabstract(obj):
            missing = ", ".join(sorted(obj.__abstractmethods__))
            raise InputError(f"{where}: {obj.__name__} does not define {missing}")
        return obj
    if callable(obj):
        return obj
    raise InputError(f"{where} is a {type(obj).__name__}, not a controller class or factory")


def register(name: str, factory, *, source: str | None = None, replace: bool = False):
    """Make ``factory`` a controller known by ``name`` everywhere (CLI, scenario and campaign files).

    Parameters
    ----------
    name : str
        The registry name (no ``":"``).
    factory : Controller subclass or callable
        ``factory()`` builds the controller with its default gains, ``factory(gains)`` with
        validated ones (what :meth:`Controller.make_gains` accepts).
    source : str, optional
        Where it comes from, for ``fxtquad list`` and messages; default: the factory's
        ``module:qualname``.
    replace : bool
        Replace an existing entry instead of refusing it.

    Returns
    -------
    The factory (so that ``register`` can decorate a class: ``register("x", cls)``).

    Raises
    ------
    InputError
        The name is taken by another factory (one line naming both sources), or ``factory``
        is not a controller class or callable.
    """
    where = source or _reference_of(factory) or repr(factory)
    fac = _as_factory(factory, where)
    REGISTRY.register(name, fac, source=where, replace=replace)
    return factory


def _reference_of(obj) -> str | None:
    mod, qual = getattr(obj, "__module__", None), getattr(obj, "__qualname__", None)
    return f"{mod}:{qual}" if mod and qual else None


def _reference_module(spec: str) -> tuple[str, str]:
    """``(module, folder)`` of a reference: the module's name and the folder searched after ``sys.path``."""
    module, _, attr = spec.partition(":")
    if not module or not attr:
        raise InputError(f"controller: {spec!r}: a reference is 'module:attr' (e.g. 'my_law:MyLaw')")
    if module.endswith(".py") or os.sep in module or "/" in module:
        path = Path(module)
        if not path.is_file():
            raise InputError(f"controller: {spec!r}: no such file {module!r}")
        return path.stem, str(path.resolve().parent)
    return module, os.getcwd()  # as `python -m` does; after everything already on the path


def _import_reference(spec: str):
    """The object ``"module:attr"`` (or ``"path/file.py:attr"``) names."""
    module, folder = _reference_module(spec)
    attr = spec.partition(":")[2]
    if folder not in sys.path:
        sys.path.append(folder)
    try:
        obj = user_import(module)
    except BaseException as err:  # noqa: BLE001 - whatever the user's module raises: one line
        if isinstance(err, KeyboardInterrupt):
            raise
        raise InputError(f"controller: {spec!r}: cannot import {module!r}: {_describe(err)}") from None
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise InputError(f"controller: {spec!r}: {module!r} has no attribute {attr!r}") from None
    return obj


def is_reference(name) -> bool:
    """Whether ``name`` is a ``module:attr`` reference rather than a registered name."""
    return isinstance(name, str) and ":" in name


def resolve(name: str):
    """The factory a controller name or ``module:attr`` reference means (see the module docstring).

    Raises
    ------
    InputError
        Unknown name (the message lists the registered ones), a plugin that failed to load,
        or a reference that cannot be imported or is no controller factory.
    """
    if is_reference(name):
        return _as_factory(_import_reference(name), name)
    return REGISTRY.get(name)


def make_controller(name: str, gains=None, *, vehicle: str = "paper") -> Controller:
    """The controller a name or ``module:attr`` reference means, with its default gains or the given ones.

    This is the one function every command resolves a controller through.

    Parameters
    ----------
    name : str
        Registry name (``"pid"``, a plugin's) or ``"module:attr"``.
    gains : mapping, gains model or str, optional
        Validated against the controller's gains class (unknown names refused); ``"tuned"``
        (or ``"tuned:OBJECTIVE"``) takes the shipped tuned set for ``vehicle``
        (:mod:`fxtquad.control.tuned`).
    vehicle : str
        Vehicle preset whose tuned set ``"tuned"`` means.

    Returns
    -------
    Controller
        Built by the factory; one whose own ``name`` is not ``name`` (a reference, a plugin
        registered under another name) remembers ``name`` as ``spec``: what a written
        scenario's ``[controller] name`` then says, so that it flies again.

    Raises
    ------
    InputError
        Unknown name, bad gains, no shipped tuned set, a factory that fails or returns no
        controller, or a reference whose controller's ``name`` is another registered controller's.
    """
    factory = resolve(name)
    from .tuned import is_tuned_ref
    from .tuned import resolve as resolve_tuned

    if is_tuned_ref(gains):
        gains = resolve_tuned(gains, name, vehicle)
    try:
        ctrl = factory(gains) if gains is not None else factory()
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001 - a user factory's failure is their input's
        raise InputError(f"controller {name!r}: building it failed: {_describe(err)}") from None
    if not isinstance(ctrl, Controller):
        raise InputError(f"controller {name!r}: its factory returned a {type(ctrl).__name__}, "
                         "not a fxtquad.control.Controller")
    if is_reference(name):
        taken = ctrl.name in REGISTRY and not _builds(REGISTRY.get(ctrl.name), ctrl)
        if taken:
            raise InputError(f"controller: {ctrl.name!r} from {name} collides with {ctrl.name!r} from "
                             f"{REGISTRY.source(ctrl.name)}")
    if ctrl.name != name:
        ctrl.spec = name  # registered (or referenced) under another name than its own: that name builds it
    return ctrl


def _builds(factory, ctrl) -> bool:
    return factory is type(ctrl) or (inspect.isclass(factory) and isinstance(ctrl, factory))


def spec_of(ctrl: Controller) -> str:
    """The name that builds ``ctrl`` again: its ``module:attr`` reference if it came from one, else its name."""
    return getattr(ctrl, "spec", None) or ctrl.name


def controller_names() -> list[str]:
    """Registered controller names: built-ins first, then plugins."""
    return list(REGISTRY)


def builtin_names() -> list[str]:
    """The controllers that ship with fxtquad, in registration order (what the reproduction flies).

    Loads no plugin.
    """
    return [e.name for e in Registry.entries(REGISTRY) if e.source == BUILTIN]


def names_where(attribute: str, names=None) -> list[str]:
    """The names among ``names`` (default: the built-ins) whose controller class sets ``attribute`` true.

    A selection by a class attribute (e.g. a flag of one's own plugins); the experiments keep
    their own lists of the laws they fly.
    """
    if names is None:
        return [e.name for e in Registry.entries(REGISTRY) if e.source == BUILTIN and getattr(e.value, attribute, False)]
    return [n for n in names if getattr(resolve(n), attribute, False)]


def plugin_factories(names) -> tuple:
    """``(name, factory)`` of the non-built-in registered names among ``names`` (to send to worker processes)."""
    return tuple((n, REGISTRY.get(n)) for n in names
                 if not is_reference(n) and n in REGISTRY and REGISTRY.source(n) != BUILTIN)


def check_sendable(factories) -> None:
    """Raise :class:`InputError` (one line) unless every ``(name, factory)`` pickles (to reach worker processes).

    A factory pickles by reference when it is defined at the top level of an importable module.
    """
    import pickle

    for name, factory in factories:
        try:
            pickle.dumps(factory)
        except Exception as err:  # noqa: BLE001 - pickle raises several types
            raise InputError(f"controller {name!r} ({REGISTRY.source(name)}): cannot be sent to worker processes "
                             f"({_describe(err)}); define its factory at the top level of a module, or fly "
                             "with one worker") from None


def adopt(factories) -> None:
    """Register ``(name, factory)`` pairs a parent process sent, unless this process has them already."""
    for name, factory in factories:
        if name not in REGISTRY:
            REGISTRY.register(name, factory, source=f"{_reference_of(factory)} (from the parent process)")


__all__ = ["BUILTIN", "ENTRY_POINT_GROUP", "ControllerRegistry", "PluginWarning", "REGISTRY", "adopt",
           "builtin_names", "check_sendable", "probe_import", "user_import",
           "controller_names", "is_reference", "make_controller", "names_where", "plugin_factories", "register",
           "resolve", "spec_of"]
