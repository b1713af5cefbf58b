"""Controllers: the contract (:mod:`.base`), the registry and plugins (:mod:`.plugins`), the built-in laws,
and the public way to write a compiled law (:mod:`.authoring`).

What a user of the package needs is here:

* :func:`make_controller` -- the controller a name (``"pid"``, a plugin's) or a
  ``"module:attr"`` reference means; every command resolves names through it (:func:`resolve`
  gives the factory alone). :func:`register` adds one; plugins come from the entry-point
  group ``fxtquad.controllers``.
* :class:`PythonController` -- a law in plain Python (:meth:`~PythonController.law`);
  :func:`kernel` -- a law in numba's subset, compiled, with its parameters packed by
  :func:`layout` from the vehicle and a gains model.
* :func:`thrust_and_attitude`, :func:`limit_demand`, :func:`sigp`, :func:`wrap`,
  :func:`sincos`, :func:`atan2` -- the compiled helpers the built-in laws share;
  :data:`REF` -- the reference layout; :class:`~fxtquad.plant.Vehicle`;
  :func:`~fxtquad.metrics.compute_metrics`.
* :func:`fxtquad.check_controller` (:mod:`fxtquad.contract`) -- the contract every built-in
  passes, run on any controller.
"""

from __future__ import annotations

from ..metrics import compute_metrics
from ..plant.vehicle import Vehicle
from .authoring import REF, VEHICLE_FIELDS, KernelLaw, atan2, kernel, layout, limit_demand, sigp, sincos, \
    thrust_and_attitude, wrap
from .base import Controller, KernelController, PythonController
from .fxt import FxtBS, FxtGains, FxtIBS
from .fxo import FxoGains
from .fxt_do import FxtDoGains, FxtFxoGains, FxtIBSDo, FxtIBSFxo, FxtIBSSatDo, FxtIBSSatFxo, FxtSatDoGains, \
    FxtSatFxoGains
from .fxt_sat import FxtBSSat, FxtIBSSat, FxtSatGains
from .cf_mellinger import CfMellinger, CfMellingerGains
from .cf_pid import CfPID, CfPIDGains
from .crazyflie import CrazyflieHardware
from .indi import INDI, IndiGains
from .l1se3 import L1SE3, L1SE3Gains
from .mpc import MPC, MPCGains
from .nmpc import MISSING_CASADI, NMPC, NMPCGains, casadi_available
from .observer import ObserverGains
from .paper import PaperGains, PaperIntended, PaperLiteral
from .pid import PID, PIDGains
from .plugins import (ENTRY_POINT_GROUP, REGISTRY, PluginWarning, builtin_names, controller_names, make_controller,
                      names_where, register, resolve, spec_of)
from .se3 import SE3, SE3Gains
from .smc import SMC, SMCGains

#: name -> factory ``factory(gains=None) -> Controller`` (a controller class; our headline controller first),
#: then the plugins (:mod:`.plugins`).
for _cls in (FxtIBS, FxtBS, FxtIBSSat, FxtBSSat, FxtIBSDo, FxtIBSSatDo, FxtIBSFxo, FxtIBSSatFxo, PaperLiteral,
             PaperIntended, SMC, SE3, PID, INDI, L1SE3, CfPID, CfMellinger, MPC):
    REGISTRY.register(_cls.name, _cls)
del _cls
if casadi_available():  # nmpc needs the extra; without it, asking for it says how to install it
    REGISTRY.register(NMPC.name, NMPC)
else:
    REGISTRY.failures[NMPC.name] = MISSING_CASADI


__all__ = ["CfMellinger", "CfMellingerGains", "CfPID", "CfPIDGains", "Controller", "CrazyflieHardware", "ENTRY_POINT_GROUP", "KernelController", "KernelLaw", "PythonController",
           "PluginWarning", "PID", "PIDGains", "REF", "REGISTRY", "VEHICLE_FIELDS", "Vehicle",
           "SE3", "SE3Gains", "MPC", "MPCGains", "NMPC", "NMPCGains", "INDI", "IndiGains", "L1SE3", "L1SE3Gains", "SMC", "SMCGains", "FxtBS", "FxtGains",
           "FxtIBS", "FxtBSSat", "FxtIBSSat", "FxtSatGains",
           "FxtDoGains", "FxtIBSDo", "FxtIBSSatDo", "FxtSatDoGains", "FxtFxoGains", "FxtIBSFxo", "FxtIBSSatFxo",
           "FxtSatFxoGains", "FxoGains", "ObserverGains", "PaperGains", "PaperIntended",
           "PaperLiteral", "atan2", "builtin_names", "compute_metrics", "controller_names",
           "kernel", "layout", "limit_demand", "make_controller", "names_where", "register", "resolve", "sigp",
           "sincos", "spec_of", "thrust_and_attitude", "wrap"]
