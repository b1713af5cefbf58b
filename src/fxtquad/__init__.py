"""fxtquad: quadrotor trajectory-tracking control, the fixed-time integral backstepping
paper reproduced and corrected, and a benchmark of controllers on the same vehicle.

Layout: :mod:`.plant` (vehicle, eq. 6), :mod:`.control` (contract + laws),
:mod:`.reference` (eq. 79 and friends), :mod:`.simulation` (compiled engine, result),
:mod:`.metrics`, :mod:`.scenario` (TOML), :mod:`.experiments` (paper reproduction),
:mod:`.reporting` (figures, HTML), :mod:`.cli`.

A controller of one's own: :class:`PythonController` (plain Python) or
:func:`fxtquad.control.kernel` (compiled), checked by :func:`check_controller`, named by
:func:`register` or an entry point, built by :func:`make_controller` (docs/controllers.md).
"""

from .lifeline import quiet_start as _quiet_start

_quiet_start()  # the `fxtquad` command: a Ctrl-C during these imports exits quietly (fxtquad.lifeline)

from .errors import InputError  # noqa: E402
from .scenario import Scenario, load_scenario  # noqa: E402
from .simulation import SimulationResult, Status, simulate  # noqa: E402
from .control import (KernelController, PythonController, Vehicle, compute_metrics, make_controller,  # noqa: E402
                      register)
from .contract import check_controller  # noqa: E402

__version__ = "0.5.0"

__all__ = ["InputError", "KernelController", "PythonController", "Scenario", "SimulationResult", "Status", "Vehicle",
           "check_controller", "compute_metrics", "load_scenario", "make_controller", "register", "simulate",
           "__version__"]
