"""Controllers: the contract (:mod:`.base`), the registry, and the built-in laws."""

from __future__ import annotations

from ..errors import InputError
from .base import Controller, KernelController, PythonController
from .pid import PID, PIDGains

#: name -> zero-argument factory with the default gains.
REGISTRY: dict[str, type] = {"pid": PID}


def controller_names() -> list[str]:
    """Registered controller names."""
    return list(REGISTRY)


def make_controller(name: str) -> Controller:
    """A registered controller with its default gains.

    Raises
    ------
    InputError
        Unknown name.
    """
    try:
        return REGISTRY[name]()
    except KeyError:
        raise InputError(f"controller: unknown controller {name!r}; choose one of {', '.join(REGISTRY)}") from None


__all__ = ["Controller", "KernelController", "PythonController", "PID", "PIDGains", "REGISTRY",
           "controller_names", "make_controller"]
