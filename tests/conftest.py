"""Shared test helpers: fixed-input controllers, an independent eq. 6, scenario builders.

Everything here is independent of the code under test where that matters: ``eq6_rhs``
is written from the paper's eq. 6 (with erratum E1, the y-equation sign, corrected) in
plain NumPy, so comparing the compiled plant or the engine against it is a check of
truth, not of the code against itself.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from fxtquad._jit import CONTROLLER_SIG
from fxtquad.control import KernelController, PythonController
from fxtquad.scenario import parse_scenario

def pytest_configure(config):
    """With ``-n N`` workers: compile every kernel once, on every core, before the workers start.

    Kernels compile on first use; without this each xdist worker would compile the same
    kernels again. The workers then load them from numba's disk cache. A single-process
    run compiles only what its tests use.
    """
    if hasattr(config, "workerinput") or not getattr(config.option, "numprocesses", None):
        return
    from fxtquad._jit import warm

    t0 = time.perf_counter()
    n = warm()
    if n:
        print(f"fxtquad: compiled {n} kernels in {time.perf_counter() - t0:.0f} s", file=sys.stderr)


# eq. 7 state order
PHI, DPHI, THETA, DTHETA, PSI, DPSI, Z, DZ, X, DX, Y, DY = range(12)


# --- controllers with a prescribed input ----------------------------------------------
class ConstantInput(PythonController):
    """Plain-Python controller returning a fixed ``u`` (shape (4,)) and no state."""

    name = "constant"

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def law(self, t, x, xc, r, vehicle):
        return self.u.copy(), np.zeros(0), np.zeros(2)


class FunctionInput(PythonController):
    """Plain-Python controller ``u = fn(t, x)``; optional declared state with ``dxc = dfn(t, xc)``."""

    name = "function"

    def __init__(self, fn, state_names=(), dfn=None):
        self.fn = fn
        self.state_names = tuple(state_names)
        self.dfn = dfn

    def law(self, t, x, xc, r, vehicle):
        dxc = self.dfn(t, xc) if self.dfn is not None else np.zeros(self.state_size)
        return np.asarray(self.fn(t, x), float), np.asarray(dxc, float), np.zeros(2)


@njit(CONTROLLER_SIG, error_model="numpy")
def _constant_kernel(t, x, xc, r, g, u, dxc, aux):
    for i in range(4):
        u[i] = g[i]
    aux[0] = 0.0
    aux[1] = 0.0


class ConstantKernel(KernelController):
    """Compiled controller returning a fixed ``u``: runs in the compiled engine loop."""

    name = "constant-kernel"
    kernel = staticmethod(_constant_kernel)

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def params(self, vehicle):
        return self.u.copy()


# --- independent eq. 6 -----------------------------------------------------------------
def eq6_rhs(s, u, vehicle):
    """Eq. 6 with erratum E1 corrected, written independently of the package. Shape (12,)."""
    phi, dphi, th, dth, psi, dpsi = s[PHI], s[DPHI], s[THETA], s[DTHETA], s[PSI], s[DPSI]
    m, g = vehicle.m, vehicle.g
    jx, jy, jz = vehicle.Jx, vehicle.Jy, vehicle.Jz
    k = vehicle.l if vehicle.moment_model == "paper-eq6" else 1.0
    out = np.zeros(12)
    out[PHI], out[THETA], out[PSI] = dphi, dth, dpsi
    out[X], out[Y], out[Z] = s[DX], s[DY], s[DZ]
    out[DX] = (np.cos(phi) * np.sin(th) * np.cos(psi) + np.sin(phi) * np.sin(psi)) * u[0] / m
    out[DY] = (np.cos(phi) * np.sin(th) * np.sin(psi) - np.sin(phi) * np.cos(psi)) * u[0] / m
    out[DZ] = np.cos(phi) * np.cos(th) * u[0] / m - g
    out[DPHI] = (k * u[1] + dth * dpsi * (jy - jz)) / jx
    out[DTHETA] = (k * u[2] + dphi * dpsi * (jz - jx)) / jy
    out[DPSI] = (k * u[3] + dphi * dth * (jx - jy)) / jz
    return out


# --- scenarios -------------------------------------------------------------------------
def make_scenario(duration=1.0, dt=1e-3, preset="paper", reference=None, initial=None, limits=None,
                  log_every=1, base_dir="."):
    """A validated scenario built in code (hover at the origin unless told otherwise)."""
    data = {"scenario": {"name": "test", "duration": duration, "dt": dt},
            "vehicle": {"preset": preset},
            "reference": reference or {"kind": "hover", "position": [0.0, 0.0, 0.0]},
            "output": {"log_every": log_every}}
    if initial:
        data["initial"] = initial
    if limits:
        data["limits"] = limits
    return parse_scenario(data, base_dir=base_dir)


SHORT_HOVER_TOML = """\
[scenario]
name = "short-hover"
duration = 2
dt = 0.001

[vehicle]
preset = "paper"

[reference]
kind = "hover"
position = [0.0, 0.0, 1.0]

[initial]
position = [0.3, -0.2, 0.8]
"""


@pytest.fixture
def install_dist(tmp_path, monkeypatch):
    """``install_dist(dist, {group: {name: "module:attr"}}, modules={file: text})``: a distribution
    "installed" the way pip leaves one, a ``NAME.dist-info`` directory with ``METADATA`` and
    ``entry_points.txt`` on ``sys.path`` beside its modules (importlib.metadata finds it there).

    Every registry with an entry-point group (:meth:`fxtquad.blocks.Registry.with_groups`: controllers,
    plants, actuators, environments, turbulence, sensors, references) forgets its plugins before and
    after, so they are found afresh; returns the site directory.
    """
    import importlib

    from fxtquad.blocks import Registry

    def reset():
        for reg in Registry.with_groups():
            reg.reset_plugins()

    def make(dist: str, groups: dict, modules: dict | None = None) -> Path:
        site = tmp_path / f"site-{dist}"
        info = site / f"{dist.replace('-', '_')}-0.1.0.dist-info"
        info.mkdir(parents=True)
        (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1.0\n")
        (info / "entry_points.txt").write_text("".join(
            f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()) for g, entries in groups.items()))
        for rel, text in (modules or {}).items():
            (site / rel).parent.mkdir(parents=True, exist_ok=True)
            (site / rel).write_text(text)
        monkeypatch.syspath_prepend(str(site))
        importlib.invalidate_caches()
        reset()
        return site

    yield make
    reset()


@pytest.fixture
def short_toml(tmp_path) -> Path:
    """A 2 s scenario file that starts off the set-point (so the run is not trivial)."""
    p = tmp_path / "short.toml"
    p.write_text(SHORT_HOVER_TOML)
    return p


# --- bad scenario files: (TOML text, the field the one-line message must start with) -------
_OK = '[scenario]\nduration = 2\ndt = 0.001\n[reference]\nkind = "hover"\n'
BAD_SCENARIOS = {
    # unknown keys, one per table, and an unknown table
    "unknown-key-scenario": ('[scenario]\nduration = 2\nfoo = 1\n[reference]\nkind = "hover"\n', "scenario.foo"),
    "unknown-key-vehicle": (_OK + "[vehicle]\nmass = 1.0\n", "vehicle.mass"),
    "unknown-key-reference": ('[reference]\nkind = "spiral"\nradious = 1.0\n', "reference.radious"),
    "unknown-key-initial": (_OK + "[initial]\npos = [0.0, 0.0, 0.0]\n", "initial.pos"),
    "unknown-key-output": (_OK + "[output]\nevery = 2\n", "output.every"),
    "unknown-key-limits": (_OK + "[limits]\ntilt = 1.0\n", "limits.tilt"),
    "unknown-table": (_OK + "[weather]\nwind = 1.0\n", "weather"),
    # types, lengths, non-finite numbers
    "dt-string": ('[scenario]\ndt = "0.001"\n[reference]\nkind = "hover"\n', "scenario.dt"),
    "duration-bool": ('[scenario]\nduration = true\n[reference]\nkind = "hover"\n', "scenario.duration"),
    "name-int": ('[scenario]\nname = 5\n[reference]\nkind = "hover"\n', "scenario.name"),
    "position-length-2": (_OK + "[initial]\nposition = [1.0, 2.0]\n", "initial.position"),
    "velocity-length-4": (_OK + "[initial]\nvelocity = [0, 0, 0, 0]\n", "initial.velocity"),
    "hover-position-length-2": ('[reference]\nkind = "hover"\nposition = [1.0, 2.0]\n', "reference.position"),
    "dt-nan": ('[scenario]\ndt = nan\n[reference]\nkind = "hover"\n', "scenario.dt"),
    "duration-inf": ('[scenario]\nduration = inf\n[reference]\nkind = "hover"\n', "scenario.duration"),
    "duration-overflow": ('[scenario]\nduration = 1e400\n[reference]\nkind = "hover"\n', "scenario.duration"),
    "position-nan": (_OK + "[initial]\nposition = [nan, 0.0, 0.0]\n", "initial.position.0"),
    "radius-inf": ('[reference]\nkind = "spiral"\nradius = -inf\n', "reference.radius"),
    # step and duration
    "dt-zero": ('[scenario]\ndt = 0\n[reference]\nkind = "hover"\n', "scenario.dt"),
    "dt-negative": ('[scenario]\ndt = -0.001\n[reference]\nkind = "hover"\n', "scenario.dt"),
    "duration-zero": ('[scenario]\nduration = 0.0\n[reference]\nkind = "hover"\n', "scenario.duration"),
    "duration-negative": ('[scenario]\nduration = -1\n[reference]\nkind = "hover"\n', "scenario.duration"),
    "dt-exceeds-duration": ('[scenario]\nduration = 0.5\ndt = 0.8\n[reference]\nkind = "hover"\n', "scenario"),
    "duration-not-whole-steps": ('[scenario]\nduration = 1.0\ndt = 0.3\n[reference]\nkind = "hover"\n',
                                 "scenario"),
    "too-many-steps": ('[scenario]\nduration = 1e6\ndt = 1e-5\n[reference]\nkind = "hover"\n', "scenario"),
    "log-every-zero": (_OK + "[output]\nlog_every = 0\n", "output.log_every"),
    "log-every-float": (_OK + "[output]\nlog_every = 1.5\n", "output.log_every"),
    "limit-negative": (_OK + "[limits]\nangle = -1.0\n", "limits.angle"),
    # reference
    "reference-missing": ("[scenario]\nduration = 2\n", "reference"),
    "reference-unknown-kind": ('[reference]\nkind = "circle"\n', "reference"),
    "waypoints-no-file": ('[reference]\nkind = "waypoints"\n', "reference.file"),
    "waypoints-missing-file": ('[reference]\nkind = "waypoints"\nfile = "nope.csv"\n', "reference.file"),
    # vehicle
    "vehicle-negative-mass": (_OK + "[vehicle]\nm = -1.0\n", "vehicle.m"),
    "vehicle-zero-arm": (_OK + "[vehicle]\nl = 0\n", "vehicle.l"),
    "vehicle-nan-inertia": (_OK + "[vehicle]\nJx = nan\n", "vehicle.Jx"),
    "vehicle-unknown-preset": (_OK + '[vehicle]\npreset = "blackbird"\n', "vehicle.preset"),
    "vehicle-unknown-moment-model": (_OK + '[vehicle]\nmoment_model = "magic"\n', "vehicle.moment_model"),
    # the robustness tables
    "unknown-key-wind": (_OK + "[wind]\nspeed = 3.0\n", "wind.speed"),
    "actuator-negative-lag": (_OK + "[actuators]\ntime_constant = -0.05\n", "actuators.time_constant"),
    "actuator-limits-crossed": (_OK + "[actuators]\nforce_min = 1.0\nforce_max = 0.5\n", "actuators"),
    "turbulence-unknown": (_OK + '[wind]\nturbulence = "kolmogorov"\n', "wind.turbulence"),
    "turbulence-negative-sigma": (_OK + '[wind]\nturbulence = "dryden"\nintensity = -0.5\n', "wind.intensity"),
    "gust-zero-duration": (_OK + "[wind]\ngusts = [{ start = 1.0, duration = 0.0, amplitude = [1.0, 0, 0] }]\n",
                           "wind.gusts.0.duration"),
    "drag-negative": (_OK + "[aero]\ndrag = [0.01, -0.01, 0.0]\n", "aero.drag.1"),
    "disturbance-unknown-kind": (_OK + '[disturbance]\nforce = { kind = "gale", value = [1.0, 0, 0] }\n',
                                 "disturbance.force"),
    "sensor-delay-not-whole": (_OK + "[sensors]\ndelay = 0.0015\n", "sensors.delay"),
    "sensor-rate-too-high": (_OK + "[sensors]\nrate = 5000.0\n", "sensors.rate"),
    "controller-rate-not-dividing": (_OK + "[controller]\nrate = 300.0\n", "controller.rate"),
    "model-zero-mass-scale": (_OK + "[model]\nmass_scale = 0.0\n", "model.mass_scale"),
    "seed-negative": ('[scenario]\nseed = -3\n[reference]\nkind = "hover"\n', "scenario.seed"),
    "vehicle-negative-torque-ratio": (_OK + "[vehicle]\ntorque_ratio = -1.0\n", "vehicle.torque_ratio"),
    "vehicle-gyro-without-thrust-coefficient": (_OK + "[vehicle]\nrotor_inertia = 1e-6\n",
                                                "vehicle.thrust_coefficient"),
    "vehicle-thrust-coefficient-string": (_OK + '[vehicle]\nthrust_coefficient = "a"\n', "vehicle.thrust_coefficient"),
    # plant
    "plant-unknown-model": (_OK + '[plant]\nmodel = "quaternion"\n', "plant.model"),
    "plant-model-int": (_OK + "[plant]\nmodel = 3\n", "plant.model"),
    "plant-unknown-key": (_OK + '[plant]\nkind = "rigid-body"\n', "plant.kind"),
    # files
    "empty": ("", "scenario"),
    "whitespace-only": ("  \n\n", "scenario"),
    "invalid-toml": ("[scenario\nduration =", "scenario"),
    "table-is-a-number": ('scenario = 5\n[reference]\nkind = "hover"\n', "scenario"),
}
#: the message must mention these words too (the table name alone is not specific enough)
BAD_SCENARIO_WORDS = {
    "dt-exceeds-duration": ("dt", "duration"), "duration-not-whole-steps": ("dt", "duration"),
    "too-many-steps": ("duration/dt",), "empty": ("empty",), "whitespace-only": ("empty",),
    "invalid-toml": ("TOML",), "reference-unknown-kind": ("circle",), "reference-missing": ("required",),
    "waypoints-missing-file": ("nope.csv",), "vehicle-unknown-preset": ("blackbird",),
    "plant-unknown-model": ("rigid-body", "quaternion"),
}

BAD_CSV_TEXT = "t,x,y,z,yaw\n0,0,0,0,0\n1,oops,0,0,0\n"
