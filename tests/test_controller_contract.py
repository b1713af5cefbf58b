"""Every registered controller through the contract of fxtquad/control/base.py.

The checks are :func:`fxtquad.contract.check_controller`'s, the function behind
``fxtquad check-controller`` (what a user runs on a controller of their own): declared state,
finite outputs on 10,000 random states (exact zero error included), no hidden memory, the
set-point, compiled kernel against its Python source, the hover flown with zero error and
the spiral flown to completion (``paper-literal`` and ``paper-intended`` may diverge: to a
status). The second half shows that the checker finds what it claims to find.
"""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

from fxtquad.cli import app
from fxtquad.control import REGISTRY, KernelController, PythonController, builtin_names
from fxtquad.contract import CASES, check_controller
from fxtquad.plant import X

NAMES = list(REGISTRY)
#: The optimisation-based laws: 10,000 QP solves and a 100-s spiral take ~30 s of CPU each (slow).
SOLVING = ("mpc", "nmpc")
CHECKS = ["state", "finite", "memory", "set-point", "twin", "hover", "spiral"]


@pytest.mark.parametrize("name", [pytest.param(n, marks=pytest.mark.slow) if n in SOLVING else n for n in NAMES])
def test_every_registered_controller_passes_check_controller(name):
    res = CliRunner().invoke(app, ["check-controller", name])
    assert res.exit_code == 0, res.output
    lines = res.stdout.splitlines()
    assert lines[0].startswith(f"controller {name} (")
    assert [ln.split()[0] for ln in lines[1:-1]] == ["pass"] * len(CHECKS)
    assert [ln.split()[1].rstrip(":") for ln in lines[1:-1]] == CHECKS
    assert f"on {CASES} random states" in lines[2]
    assert lines[-1] == f"{len(CHECKS)} of {len(CHECKS)} checks passed"


def test_the_built_ins_are_the_registry_without_plugins():
    assert builtin_names() == [n for n in NAMES if REGISTRY.source(n) == "fxtquad"]


# --- the checker finds counter-examples ------------------------------------------------------
class _DividesByTheError(PythonController):
    """u = 1/e: infinite at exactly zero error (what rule 3 forbids)."""

    name = "divides"

    def law(self, t, x, xc, r, vehicle):
        e = r[0] - x[X]
        with np.errstate(divide="ignore"):
            inv = 1.0 / e
        return np.array([vehicle.m * vehicle.g + inv, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)


class _HiddenMemory(PythonController):
    """Counts its calls in an attribute (what rule 2 forbids)."""

    name = "hidden"

    def __init__(self):
        self.calls = 0

    def law(self, t, x, xc, r, vehicle):
        self.calls += 1
        return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 1e-9 * self.calls * r[0]]), np.zeros(0), np.zeros(2)


class _Drifts(PythonController):
    """Thrust 1 % above hover at zero error: leaves the set-point (rule 4)."""

    name = "drifts"

    def law(self, t, x, xc, r, vehicle):
        return np.array([1.01 * vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)


def _first_failure(report):
    return {c.name: c for c in report.checks if not c.passed}


def test_division_by_the_error_fails_finite_with_case_0_as_counter_example():
    rep = check_controller(_DividesByTheError(), cases=200, flights=False)
    bad = _first_failure(rep)
    assert not rep.ok and "finite" in bad
    assert bad["finite"].detail.startswith("case 0: t = 0, x = [0, 0,") and "u = [inf," in bad["finite"].detail


def test_hidden_memory_fails_memory():
    rep = check_controller(_HiddenMemory(), cases=100, flights=False)
    bad = _first_failure(rep)
    assert set(bad) == {"memory"}, rep.text()
    assert "after 50 other calls" in bad["memory"].detail


def test_a_law_off_the_set_point_fails_set_point_and_hover_and_the_cli_exits_1(monkeypatch):
    rep = check_controller(_Drifts(), cases=50)
    bad = _first_failure(rep)
    assert set(bad) == {"set-point", "hover"}, rep.text()
    assert "largest errors: z" in bad["hover"].detail
    assert "m g = 2.5996" in bad["set-point"].detail
    import fxtquad.control.plugins as plugins

    monkeypatch.setattr(plugins, "_import_reference", lambda spec: _Drifts)
    res = CliRunner().invoke(app, ["check-controller", "somewhere:Drifts", "--cases", "50"])
    assert res.exit_code == 1
    assert res.stdout.splitlines()[-1] == "5 of 7 checks passed; failed: set-point, hover"
    assert all(len(ln) < 1200 for ln in res.stdout.splitlines())


def test_a_kernel_whose_python_source_disagrees_fails_twin():
    from fxtquad._jit import jit_controller

    def law(t, x, xc, r, g, u, dxc, aux):
        u[0] = g[0] * g[1]
        u[1] = 0.0
        u[2] = 0.0
        u[3] = 0.0

    k = jit_controller(law)

    class Twisted(KernelController):
        name = "twisted"
        kernel = staticmethod(k)

        def params(self, vehicle):
            return np.array([vehicle.m, vehicle.g])

    ctrl = Twisted()
    k.dispatcher  # noqa: B018 - compiled from the law before its Python source is twisted
    k.py_func = lambda t, x, xc, r, g, u, dxc, aux: law(t, x, xc, r, g * 1.001, u, dxc, aux)
    bad = _first_failure(check_controller(ctrl, cases=20, flights=False))
    assert set(bad) == {"twin"} and "compiled u = [2.5996" in bad["twin"].detail


def test_unknown_name_is_input_error_exit_2():
    res = CliRunner().invoke(app, ["check-controller", "lqr"])
    assert res.exit_code == 2
    assert res.stderr.startswith("error: controller: unknown controller 'lqr'; choose one of fxt-ibs")
