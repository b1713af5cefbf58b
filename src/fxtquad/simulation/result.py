"""The one result object of a simulation, and how it is written to disk."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from pathlib import Path

import numpy as np

from ..jsonsafe import json_safe
from ..plant.quadrotor import PHI, PSI, SPECIFIC_FORCE, STATE_COLUMNS, THETA, X, Y, Z
from ..plant.registry import DEFAULT_PLANT
from ..control.observer import DHAT_NAMES  # a disturbance observer's estimates, logged as signals


class Status(str, Enum):
    """How a run ended. Every run ends with one of these; none ends with an exception."""

    COMPLETED = "completed"
    DIVERGED = "diverged"  # a state went non-finite or out of the [limits] box
    CONTROL_NON_FINITE = "control-non-finite"  # the controller returned NaN or inf
    OUTPUT_NON_FINITE = "output-non-finite"  # the plant's eq. 7 output is undefined (e.g. pitch = 90 deg)
    CONTROLLER_ERROR = "controller-error"  # a controller written in Python raised, or returned a wrong shape


#: Time-series columns, in order: name -> (source array, column index). SI units, rad.
def _columns():
    cols = [("t", "t", None)]
    cols += [(name, "states", idx) for name, idx in STATE_COLUMNS]
    cols += [("x_ref", "references", 0), ("y_ref", "references", 1), ("z_ref", "references", 2),
             ("psi_ref", "references", 15), ("phi_ref", "desired_attitude", 0),
             ("theta_ref", "desired_attitude", 1),
             ("dx_ref", "references", 3), ("dy_ref", "references", 4), ("dz_ref", "references", 5)]
    cols += [(f"u{i + 1}", "inputs", i) for i in range(4)]
    cols += [(f"f{i + 1}", "motor_forces", i) for i in range(4)]
    cols += [(f"f{i + 1}_cmd", "motor_commands", i) for i in range(4)]
    cols += [(n, "wind", i) for i, n in enumerate(("wind_x", "wind_y", "wind_z"))]
    cols += [(n, "external_force", i) for i, n in enumerate(("fd_x", "fd_y", "fd_z"))]
    cols += [(n, "external_torque", i) for i, n in enumerate(("td_x", "td_y", "td_z"))]
    cols += [(f"{name}_meas", "measured_states", idx) for name, idx in STATE_COLUMNS]
    return cols


TIMESERIES_COLUMNS = _columns()
#: The specific force a controller read (the plant's measurement, then the sensor's), logged as signals.
_SPECIFIC_FORCE_SIGNALS = SPECIFIC_FORCE + tuple(f"{n}_meas" for n in SPECIFIC_FORCE)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Everything one run produced. Metrics and plots only read it.

    Attributes
    ----------
    t : (N,) ndarray
        Logged times [s].
    states : (N, 12) ndarray
        The eq. 7 state (the plant's output: ZYX Euler angles [rad] and their rates
        [rad/s], positions [m], velocities [m/s]), in eq. 7 order (see
        :mod:`fxtquad.plant.quadrotor`); for eq. 6 the plant state itself.
    references : (N, 18) ndarray
        Reference vector (layout in :mod:`fxtquad.reference.base`).
    inputs : (N, 4) ndarray
        Eq. 5 inputs applied over the step that starts at each t.
    motor_forces : (N, 4) ndarray
        F1..F4 [N] from inverting eq. 5.
    desired_attitude : (N, 2) ndarray
        Controller's desired roll and pitch [rad].
    controller_states : (N, n_c) ndarray
        Declared controller state.
    status : Status
    message : str
        Human-readable reason (for a divergence: time, state name and value).
    dt : float
        Integration step [s].
    controller : str
        Controller name.
    scenario : Scenario
        The resolved scenario (repeatable exactly).
    vehicle : Vehicle
        The plant's parameters.
    controller_state_names : tuple of str
        Names of the controller state entries.
    fail_time : float or None
        When a run that did not complete failed [s].
    signals : dict of str to (N,) ndarray
        Every other logged block signal by name (``f1_cmd``, ``wind_x``, ``fd_x``,
        ``x_meas``, ...); absent ones are what an ideal block gives (see the properties).
    plant : str
        ``[plant] model`` that flew (``"paper-eq6"`` or ``"rigid-body"``).
    plant_states : (N, n_x) ndarray or None
        The plant's own state (13 for the rigid body: position [m], velocity [m/s],
        unit quaternion qw, qx, qy, qz, body rates p, q, r [rad/s]); ``states`` for eq. 6.
    plant_state_names : tuple of str
        Names of the ``plant_states`` columns.
    plant_columns : tuple of (str, int)
        Time-series columns the plant adds (name, column of ``plant_states``).
    warnings : tuple of str
        One line per event the flight was too short to see (a fault starting after the end:
        :func:`fxtquad.scenario.late.late_events`); written to ``metrics.json``.
    """

    t: np.ndarray
    states: np.ndarray
    references: np.ndarray
    inputs: np.ndarray
    motor_forces: np.ndarray
    desired_attitude: np.ndarray
    controller_states: np.ndarray
    status: Status
    message: str
    dt: float
    controller: str
    scenario: object
    vehicle: object
    controller_state_names: tuple = field(default=())
    fail_time: float | None = None
    signals: dict = field(default_factory=dict)
    plant: str = DEFAULT_PLANT
    plant_states: np.ndarray | None = None
    plant_state_names: tuple = field(default=())
    plant_columns: tuple = field(default=())
    warnings: tuple = field(default=())

    def __post_init__(self):
        # a disturbance observer's estimates are declared controller state: logged like any
        # other signal, next to the true fd_*/td_* (the frozen dataclass keeps its dict object)
        for name in DHAT_NAMES:
            if name in self.controller_state_names and name not in self.signals:
                self.signals[name] = self.controller_states[:, self.controller_state_names.index(name)]

    # -- convenient views ----------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        """(N, 3) positions x, y, z [m]."""
        return self.states[:, [X, Y, Z]]

    @property
    def attitude(self) -> np.ndarray:
        """(N, 3) roll, pitch, yaw [rad]."""
        return self.states[:, [PHI, THETA, PSI]]

    def _signals(self, names, default):
        if all(n in self.signals for n in names):
            return np.column_stack([self.signals[n] for n in names])
        return default()

    @property
    def motor_commands(self) -> np.ndarray:
        """(N, 4) motor-force commands before limits and lag [N] (= ``motor_forces`` for ideal motors)."""
        return self._signals(("f1_cmd", "f2_cmd", "f3_cmd", "f4_cmd"), lambda: self.motor_forces)

    @property
    def wind(self) -> np.ndarray:
        """(N, 3) wind velocity at the vehicle, world frame [m/s] (zeros without wind)."""
        return self._signals(("wind_x", "wind_y", "wind_z"), lambda: np.zeros((len(self.t), 3)))

    @property
    def external_force(self) -> np.ndarray:
        """(N, 3) external disturbance force, world frame [N] (zeros without one)."""
        return self._signals(("fd_x", "fd_y", "fd_z"), lambda: np.zeros((len(self.t), 3)))

    @property
    def external_torque(self) -> np.ndarray:
        """(N, 3) external disturbance torque, body frame [N m] (zeros without one)."""
        return self._signals(("td_x", "td_y", "td_z"), lambda: np.zeros((len(self.t), 3)))

    @property
    def disturbance_estimate(self) -> np.ndarray | None:
        """(N, 6) a disturbance observer's estimates ``dhat_x, dhat_y, dhat_z`` [N] (world frame,
        compare with ``external_force``) and ``dhat_phi, dhat_theta, dhat_psi`` [N m]; None without one."""
        if not all(n in self.signals for n in DHAT_NAMES):
            return None
        return np.column_stack([self.signals[n] for n in DHAT_NAMES])

    @property
    def measured_states(self) -> np.ndarray:
        """(N, 12) the eq. 7 state the controller saw (the true state without sensors)."""
        from ..plant.quadrotor import STATE_NAMES

        return self._signals(tuple(f"{n}_meas" for n in STATE_NAMES), lambda: self.states)

    @cached_property
    def metrics(self) -> dict:
        """Default metrics (see :func:`fxtquad.metrics.compute_metrics`)."""
        from ..metrics import compute_metrics

        return compute_metrics(self)

    @property
    def columns(self) -> list:
        """Time-series columns of this run: :data:`TIMESERIES_COLUMNS`, then the plant's own
        (``qw, qx, qy, qz, p, q, r`` for the rigid body), then a disturbance observer's
        ``dhat_*`` [N, N m], then the specific force ``ax, ay, az`` and its measurement
        ``ax_meas, ay_meas, az_meas`` [m/s^2] when the controller read it, as ``(name, source, index)``."""
        cols = TIMESERIES_COLUMNS + [(name, "plant_states", idx) for name, idx in self.plant_columns]
        cols = cols + [(name, "controller_states", self.controller_state_names.index(name)) for name in DHAT_NAMES
                       if name in self.controller_state_names]
        return cols + [(name, "signals", name) for name in _SPECIFIC_FORCE_SIGNALS if name in self.signals]

    def column(self, name: str) -> np.ndarray:
        """One time-series column by name (see :attr:`columns`)."""
        for col, src, idx in self.columns:
            if col == name:
                arr = getattr(self, src)
                if isinstance(idx, str):  # a logged signal, by name
                    return arr[idx]
                return arr if idx is None else arr[:, idx]
        raise KeyError(name)

    # -- writing -------------------------------------------------------------
    def save(self, out_dir: str | Path, *, force: bool = False, command: str = "fxtquad.SimulationResult.save") -> Path:
        """Write ``timeseries.csv``, ``metrics.json``, ``scenario.toml`` and ``manifest.json``.

        The directory is written whole or not at all (:func:`fxtquad.outputs.staged_output`):
        an existing complete fxtquad output there is replaced whole; any other non-empty
        directory is refused unless ``force``.

        Raises
        ------
        InputError
            ``out_dir`` is unusable, or holds other files and ``force`` is false.
        OSError
            Writing failed (e.g. a full disk); ``out_dir`` is then as it was.
        """
        from ..outputs import sha256_text, staged_output

        names = [c[0] for c in self.columns]
        data = np.column_stack([self.column(n) for n in names])
        payload = {"status": self.status.value, "message": self.message, "warnings": list(self.warnings),
                   "controller": self.controller, "scenario": self.scenario.scenario.name, "dt": self.dt,
                   "metrics": self.metrics}
        toml = self.scenario.to_toml()
        with staged_output(out_dir, command=command, scenario_sha256=sha256_text(toml), force=force) as tmp:
            np.savetxt(tmp / "timeseries.csv", data, delimiter=",", header=",".join(names), comments="",
                       fmt="%.10g")
            (tmp / "metrics.json").write_text(json.dumps(json_safe(payload), indent=2, allow_nan=False) + "\n")
            (tmp / "scenario.toml").write_text(toml, encoding="utf-8")
        return Path(out_dir)
