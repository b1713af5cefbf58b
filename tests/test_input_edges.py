"""Edge cases found in review: each must end as a clear InputError (exit 2) or a sane metric."""

from __future__ import annotations

import numpy as np
import pytest
from typer.testing import CliRunner

import fxtquad
from fxtquad.cli import app
from fxtquad.control import PythonController
from fxtquad.errors import InputError

runner = CliRunner()


def _waypoint_scenario(tmp_path, rows):
    (tmp_path / "w.csv").write_text("t,x,y,z,yaw\n" + "\n".join(rows) + "\n")
    sc = tmp_path / "s.toml"
    sc.write_text('[scenario]\nduration = 2.0\n[reference]\nkind = "waypoints"\nfile = "w.csv"\n')
    return sc


@pytest.mark.parametrize("rows", [["0,0,0,0,0", "1e-300,1,0,0,0"], ["0,0,0,0,0", "1e308,1,0,0,0"],
                                  ["0,0,0,0,0", "1,1e308,0,0,0"], ["0,0,0,0,0", "1,1_0,0,0,0"],
                                  ["0,0,0,0,0", "1e-10,1,0,0,0", "2,3,0,0,0"]])
def test_degenerate_waypoints_are_input_errors(tmp_path, rows):
    sc = _waypoint_scenario(tmp_path, rows)
    res = runner.invoke(app, ["run", "-s", str(sc), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2 and "reference.file" in res.stderr and "Traceback" not in res.output
    assert not (tmp_path / "out").exists()


def test_a_run_that_would_not_fit_in_memory_is_refused(tmp_path):
    sc = tmp_path / "big.toml"
    sc.write_text('[scenario]\nduration = 50000.0\n[reference]\nkind = "hover"\n')
    with pytest.raises(InputError, match="log_every"):
        fxtquad.load_scenario(sc)


@pytest.mark.parametrize("cmd", [["plot", "{run}"], ["compare", "{run}", "{run}"]])
def test_plot_and_compare_out_below_a_file_is_exit_2(tmp_path, cmd):
    run = tmp_path / "run"
    short = tmp_path / "h.toml"
    short.write_text('[scenario]\nduration = 1.0\n[reference]\nkind = "hover"\n')
    assert runner.invoke(app, ["run", "-s", str(short), "-o", str(run)]).exit_code == 0
    blocker = tmp_path / "file"
    blocker.write_text("")
    args = [a.format(run=run) for a in cmd] + ["--out", str(blocker / "sub")]
    res = runner.invoke(app, args)
    assert res.exit_code == 2 and res.stderr.startswith("error: --out") and "Traceback" not in res.output


def test_a_path_too_long_for_the_file_system_is_an_input_error(tmp_path):
    res = runner.invoke(app, ["run", "-s", "x" * 5000, "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and res.stderr.startswith("error: scenario")


@pytest.mark.parametrize("model", ["paper", 3])
def test_simulate_rejects_a_model_that_is_not_a_vehicle(model):
    with pytest.raises(InputError, match="model"):
        fxtquad.simulate("hover", "pid", model=model)


class _WrongShape(PythonController):
    name = "wrong-shape"

    def law(self, t, x, xc, r, vehicle):
        return np.zeros(3), np.zeros(0)


class _ReturnsNone(PythonController):
    name = "returns-none"

    def law(self, t, x, xc, r, vehicle):
        return None


@pytest.mark.parametrize("ctrl", [_WrongShape(), _ReturnsNone()], ids=lambda c: c.name)
def test_a_python_law_with_wrong_outputs_is_an_input_error(ctrl):
    with pytest.raises(InputError, match=ctrl.name):
        fxtquad.simulate("hover", ctrl)


def test_a_diverged_run_never_counts_as_settled():
    r = fxtquad.simulate("spiral", "paper-intended")
    assert r.status.value == "diverged"
    assert r.metrics["settling_time_position"] == float("inf")
    assert r.metrics["settling_time_x"] == float("inf")
