"""``fxtquad new-controller NAME --out DIR``: a small installable package with a controller of one's own.

The package holds a compiled law written with :func:`fxtquad.control.kernel` (a PD position
loop with an integral of the height error, and a PD attitude loop: a starting point that
passes the contract), its gains model, the entry point that registers it under ``NAME``
(``[project.entry-points."fxtquad.controllers"]``) and a test that runs
``fxtquad check-controller NAME``. After ``pip install -e DIR`` the controller is known by
name to every fxtquad command, and ``pytest DIR`` passes as written.

The package builds with the setuptools that a new virtual environment of the oldest Python
fxtquad supports already has (Python 3.11's venv: pip 23.2, setuptools 65.5): it needs
setuptools 64 (``[project]`` metadata: 61; editable installs of a pyproject-only package: 64),
which :data:`SETUPTOOLS` says once; ``tests/test_hardening3.py`` builds it in a fresh venv with
only the wheels that venv bundles.

A name becomes a Python package, a module-level function and a class, so it must make valid
identifiers: lower-case words of letters and digits joined by ``-``, no Python keyword
(``class``, ``def``), no name the generated law imports (``kernel``, ``layout``, ...), and no
package that is importable already (``os``, ``numpy``, ``fxtquad``), which the new one would
shadow or be shadowed by.
"""

from __future__ import annotations

import keyword
import re
import sys
from string import Template

from ..errors import InputError

_NAME = re.compile(r"[a-z][a-z0-9]*(-[a-z0-9]+)*")
#: The build backend's requirement: what Python 3.11's venv bundles satisfies it (module docstring).
SETUPTOOLS = "setuptools>=64"

_PYPROJECT = Template('''\
[build-system]
requires = ["$setuptools"]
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


def _law_globals() -> frozenset:
    """The module-level names of the generated law.py (a package named like one would rebind it)."""
    import ast

    tree = ast.parse(_LAW.safe_substitute(pkg="_law_", gains="_Gains_", name="x"))
    names = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            names.update(a.asname or a.name for a in node.names)
        elif isinstance(node, (ast.Assign, ast.ClassDef, ast.FunctionDef)):
            names.update(t.id for t in getattr(node, "targets", ()) if isinstance(t, ast.Name))
            if hasattr(node, "name"):
                names.add(node.name)
    return frozenset(names - {"_law_", "_Gains_"})


def check_name(name) -> str:
    """Refuse a controller name the generated package could not be imported under (module docstring).

    Returns
    -------
    str
        The package name (``my-pd`` -> ``my_pd``).

    Raises
    ------
    InputError
        One line: not lower-case words joined by ``-``, a Python keyword, a name the law imports,
        a registered controller's name, or a package that is importable already.
    """
    import importlib.util

    if not isinstance(name, str) or not _NAME.fullmatch(name):
        raise InputError(f"new-controller: {name!r} is not a usable name (lower-case letters and digits, words "
                         "joined by '-', e.g. my-pd)")
    pkg = name.replace("-", "_")
    if keyword.iskeyword(pkg) or keyword.issoftkeyword(pkg):
        raise InputError(f"new-controller: {name!r} is a Python keyword, so the package {pkg!r} could not be "
                         "imported; choose another name (e.g. my-pd)")
    if pkg in _law_globals():
        raise InputError(f"new-controller: {name!r}: the package's law defines or imports a name {pkg!r}, which "
                         "the law's function would replace; choose another name")
    from .plugins import REGISTRY

    if name in REGISTRY:
        raise InputError(f"new-controller: {name!r} is taken by {REGISTRY.source(name)}")
    try:
        taken = pkg in sys.stdlib_module_names or pkg in sys.modules or importlib.util.find_spec(pkg) is not None
    except (ImportError, ValueError):
        taken = True
    if taken:
        raise InputError(f"new-controller: {name!r}: a module {pkg!r} is importable already (the standard library "
                         "or an installed package), which the new package would clash with; choose another name")
    return pkg


def package_files(name: str) -> dict:
    """The files of the package for controller ``name``: relative path -> text.

    Raises
    ------
    InputError
        ``name`` is refused by :func:`check_name`, or is taken by a registered controller.
    """
    from .. import __version__

    pkg = check_name(name)
    gains = "".join(w.capitalize() for w in name.split("-")) + "Gains"
    values = {"name": name, "pkg": pkg, "gains": gains, "version": __version__, "setuptools": SETUPTOOLS}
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


__all__ = ["SETUPTOOLS", "check_name", "package_files", "write_package"]
