"""Controllers: the contract (:mod:`.base`), the registry, and the built-in laws."""

from __future__ import annotations

from ..errors import InputError
from .base import Controller, KernelController, PythonController
from .fxt import FxtBS, FxtGains, FxtIBS
from .paper import PaperGains, PaperIntended, PaperLiteral
from .pid import PID, PIDGains
from .se3 import SE3, SE3Gains
from .smc import SMC, SMCGains

#: name -> zero-argument factory with the default gains (our headline controller first).
REGISTRY: dict[str, type] = {
    "fxt-ibs": FxtIBS,
    "fxt-bs": FxtBS,
    "paper-literal": PaperLiteral,
    "paper-intended": PaperIntended,
    "smc": SMC,
    "se3": SE3,
    "pid": PID,
}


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
           "SE3", "SE3Gains", "SMC", "SMCGains", "FxtBS", "FxtGains", "FxtIBS", "PaperGains", "PaperIntended", "PaperLiteral",
           "controller_names", "make_controller"]
