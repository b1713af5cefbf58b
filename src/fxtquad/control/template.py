"""``fxtquad new-controller NAME --out DIR``: a small installable package with a controller of one's own.

The package holds a compiled law written with :func:`fxtquad.control.kernel` (a PD position
loop with an integral of the height error, and a PD attitude loop: a starting point that
passes the contract), its gains model, the entry point that registers it under ``NAME``
(``[project.entry-points."fxtquad.controllers"]``) and a test that runs
``fxtquad check-controller NAME``. After ``pip install -e DIR`` the controller is known by
name to every fxtquad command, and ``pytest DIR`` passes as written.
"""

from __future__ import annotations

import re
from string import Template

from ..errors import InputError

_NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")

_PYPROJECT = Template('''\
[build-system]
requires = ["setuptools>=77"]
build-backend = "setuptools.build_meta"

[project]
name = "$name"
version = "0.1.0"
description = "The $name controller for fxtquad"
requires-python = ">=3.11"
dependencies = ["fxtquad>=$version", "pydantic>=2.6"]

[project.optional-dependencies]
test = ["pytest>=8"]

# what makes `$name` a controller name for every fxtquad command
[project.entry-points."fxtquad.controllers"]
$name = "$pkg.law:$pkg"

[tool.setuptools.packages.find]
where = ["src"]

[tool.pytest.ini_options]
testpaths = ["tests"]
''')

_INIT = Template('''\
"""The $name controller for fxtquad (registered by this package's entry point)."""

from .law import $gains, $pkg

__all__ = ["$gains", "$pkg"]
''')

_LAW = Template('''\
"""The $name controller: a compiled law of one's own for fxtquad.

Position (per axis, e = r - x): a = a_ref + kp e + kd (v_ref - v), plus ki times the
integral of the height error (the declared state ``int_ez``, advanced by the simulator);
thrust and desired attitude from ``thrust_and_attitude``; attitude: PD on the angle errors.
Edit the law and the gains, then run ``fxtquad check-controller $name``.
"""

from pydantic import BaseModel, ConfigDict, Field

from fxtquad.control import REF, kernel, layout, thrust_and_attitude, wrap
from fxtquad.plant import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z


class $gains(BaseModel):
    """Gains of $name (the only definition of their defaults). Units: 1/s^2, 1/s, 1/s^3, rad, m/s^2."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    kp: float = Field(2.0, ge=0, allow_inf_nan=False)  # 1/s^2
    kd: float = Field(2.5, ge=0, allow_inf_nan=False)  # 1/s
    ki_z: float = Field(0.5, ge=0, allow_inf_nan=False)  # 1/s^3
    kp_att: float = Field(64.0, ge=0, allow_inf_nan=False)  # 1/s^2
    kd_att: float = Field(16.0, ge=0, allow_inf_nan=False)  # 1/s
    kp_yaw: float = Field(16.0, ge=0, allow_inf_nan=False)
    kd_yaw: float = Field(8.0, ge=0, allow_inf_nan=False)
    tilt_max: float = Field(0.6, gt=0, lt=1.5, allow_inf_nan=False)  # rad
    fz_min: float = Field(1.0, ge=0, allow_inf_nan=False)  # m/s^2


#: Where each parameter sits in g: the vehicle's m, g, Jx, Jy, Jz, moment_gain, then the gains.
P = layout($gains)


@kernel(layout=P, state_names=("int_ez",), name="$name")
def $pkg(t, x, xc, r, g, u, dxc, aux):
    """$name: PD + height integral, then PD attitude (module docstring)."""
    ez = r[REF.z] - x[Z]
    ax = r[REF.ax] + g[P.kp] * (r[REF.x] - x[X]) + g[P.kd] * (r[REF.vx] - x[DX])
    ay = r[REF.ay] + g[P.kp] * (r[REF.y] - x[Y]) + g[P.kd] * (r[REF.vy] - x[DY])
    az = r[REF.az] + g[P.kp] * ez + g[P.kd] * (r[REF.vz] - x[DZ]) + g[P.ki_z] * xc[0]
    u1, phi_d, theta_d = thrust_and_attitude(ax, ay, az, r[REF.yaw], x[PHI], x[THETA], g[P.m], g[P.g],
                                             g[P.tilt_max], g[P.fz_min])
    k = g[P.moment_gain]
    u[0] = u1
    u[1] = g[P.Jx] * (g[P.kp_att] * (phi_d - x[PHI]) - g[P.kd_att] * x[DPHI]) / k
    u[2] = g[P.Jy] * (g[P.kp_att] * (theta_d - x[THETA]) - g[P.kd_att] * x[DTHETA]) / k
    u[3] = g[P.Jz] * (g[P.kp_yaw] * wrap(r[REF.yaw] - x[PSI]) + g[P.kd_yaw] * (r[REF.yaw_rate] - x[DPSI])) / k
    dxc[0] = ez
    aux[0] = phi_d
    aux[1] = theta_d
''')

_TEST = Template('''\
"""$name passes the contract every fxtquad controller passes (run after `pip install -e .`)."""

from typer.testing import CliRunner

from fxtquad.cli import app
from fxtquad.control import REGISTRY


def test_${pkg}_is_registered_by_its_entry_point():
    assert "$name" in REGISTRY, "install the package first: pip install -e ."
    assert "$name" in REGISTRY.source("$name")


def test_${pkg}_passes_check_controller():
    res = CliRunner().invoke(app, ["check-controller", "$name"])
    assert res.exit_code == 0, res.output
''')

_README = Template('''\
# $name

A controller for [fxtquad](https://pypi.org/project/fxtquad/), written with
`fxtquad.control.kernel`: the law is `src/$pkg/law.py`, its gains model `$gains`.

    pip install -e '.[test]'                  # registers `$name` (entry point fxtquad.controllers)
    pytest                                    # runs `fxtquad check-controller $name`
    fxtquad run -s spiral -c $name -o out/spiral
    fxtquad export-c -c $name -o out/c --check
''')


def package_files(name: str) -> dict:
    """The files of the package for controller ``name``: relative path -> text.

    Raises
    ------
    InputError
        ``name`` is not lower-case letters and digits in ``-``-separated words, or is taken.
    """
    from .. import __version__
    from .plugins import REGISTRY

    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(f"new-controller: {name!r} is not a usable name (lower-case letters and digits, words "
                         "joined by '-', e.g. my-pd)")
    if name in REGISTRY:
        raise InputError(f"new-controller: {name!r} is taken by {REGISTRY.source(name)}")
    pkg = name.replace("-", "_")
    gains = "".join(w.capitalize() for w in name.split("-")) + "Gains"
    values = {"name": name, "pkg": pkg, "gains": gains, "version": __version__}
    return {
        "pyproject.toml": _PYPROJECT.substitute(values),
        "README.md": _README.substitute(values),
        f"src/{pkg}/__init__.py": _INIT.substitute(values),
        f"src/{pkg}/law.py": _LAW.substitute(values),
        f"tests/test_{pkg}.py": _TEST.substitute(values),
    }


def write_package(name: str, out, *, force: bool = False) -> list[str]:
    """Write the package of :func:`package_files` into ``out`` (whole or not at all; :mod:`fxtquad.outputs`).

    Returns
    -------
    list of str
        The files written, relative to ``out``.
    """
    from ..outputs import staged_output

    files = package_files(name)
    with staged_output(out, command=f"fxtquad new-controller {name}", force=force) as tmp:
        for rel, text in files.items():
            path = tmp / rel
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text, encoding="utf-8")
    return list(files)


__all__ = ["package_files", "write_package"]
