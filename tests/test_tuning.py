"""``fxtquad tune`` and its parts hold to their contract.

* search spaces: every gains class's declared ranges follow the rules (the default inside,
  both ends valid gains values), the paper's laws have none, and a bad declaration is caught;
* costs: a flight's cost and a trial's aggregate equal their definitions (docs/tuning.md);
* objectives: bad files, unknown indicators, overlapping splits, empty spaces and a budget of 0
  are one-line errors (exit 2 on the CLI);
* studies: trial 0 flies the defaults; the same seed gives the same trials bit for bit (one
  worker or two); a run stopped and run again, or killed with SIGKILL and run again, ends with
  exactly the trials of an unbroken run (none twice, none lost); no process outlives a killed
  ``fxtquad tune``;
* outputs: gains.toml loads with ``fxtquad run --gains`` and is the best trial's set;
  ``gains = "tuned"`` takes the shipped set for the flight's vehicle.
"""

from __future__ import annotations

import json
import math
import os
import re
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pydantic import BaseModel, ConfigDict, Field

from fxtquad.control import REGISTRY, make_controller
from fxtquad.errors import InputError
from fxtquad.tuning import controller_space, load_objective, objective_from_data, select_controllers, tune
from fxtquad.tuning.objective import aggregate
from fxtquad.tuning.space import check_declarations, declared, default_point
from test_campaign import dask_cluster  # noqa: F401  (the campaign tests' real scheduler and workers)

SRC = Path(__file__).resolve().parents[1] / "src"

# a tiny objective: hover with an initial offset and a short step, flights of 0.4-0.6 s
TINY = {
    "objective": {"name": "tiny", "controllers": ["pid", "se3"], "cost": "position_rms", "aggregate": "mean",
                  "failure_cost": 10.0, "constraints": {"saturation_share": 0.5}},
    "train": {"seed": 3, "flights": [
        {"base": "hover", "samples": 2, "set": {"scenario.duration": 0.4},
         "random": {"initial.position": {"uniform": [[-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]]}}},
        {"base": "step-x", "set": {"scenario.duration": 0.6}}]},
    "test": {"seed": 4, "flights": [
        {"base": "hover", "samples": 2, "set": {"scenario.duration": 0.4},
         "random": {"initial.position": {"uniform": [[-0.1, -0.1, -0.1], [0.1, 0.1, 0.1]]}}}]},
}


def _tiny(**changes):
    data = json.loads(json.dumps(TINY))
    for key, val in changes.items():
        data["objective"][key] = val
    return data


def _write_objective(tmp_path, data=None) -> Path:
    import tomli_w

    p = tmp_path / "tiny.toml"
    p.write_text(tomli_w.dumps(data or TINY))
    return p


def _trials(out_dir, study="pid"):
    """(number, params JSON, value) of every trial of a study, read straight from the SQLite store."""
    con = sqlite3.connect(Path(out_dir) / "study.sqlite")
    try:
        rows = con.execute(
            "SELECT t.number, t.trial_id, v.value FROM trials t JOIN studies s ON s.study_id = t.study_id "
            "LEFT JOIN trial_values v ON v.trial_id = t.trial_id WHERE s.study_name = ? ORDER BY t.number",
            (study,)).fetchall()
        out = []
        for number, tid, value in rows:
            params = con.execute("SELECT param_name, param_value FROM trial_params WHERE trial_id = ? "
                                 "ORDER BY param_name", (tid,)).fetchall()
            out.append((number, tuple(params), value))
        return out
    finally:
        con.close()


# --------------------------------------------------------------------- search spaces
@pytest.mark.parametrize("name", list(REGISTRY))
def test_every_declared_range_follows_the_rules(name):
    assert check_declarations(REGISTRY.get(name).gains_class) == []


def test_every_numeric_gain_of_a_tuned_law_has_a_range_or_is_a_flag():
    """Nothing tunable is left out silently: each float/int field either has a range or is one the
    paper's laws keep; flags (bool) never have one."""
    for name, cls in REGISTRY.items():
        if name.startswith("paper-"):
            assert declared(cls.gains_class) == {}
            with pytest.raises(InputError, match="empty search space"):
                controller_space(name)
            continue
        params = declared(cls.gains_class)
        for field, info in cls.gains_class.model_fields.items():
            if info.annotation is bool:
                assert field not in params
            elif (info.json_schema_extra or {}).get("tune") is False:  # declared: a period, not a knob
                assert field not in params and field.endswith("period"), (name, field)
            else:
                assert field in params, (name, field)


def test_controller_space_leaves_out_limits_and_unused_gains():
    ibs, bs = controller_space("fxt-ibs"), controller_space("fxt-bs")
    assert "tilt_max" not in ibs and "fz_min" not in ibs and "integral" not in ibs
    assert "ki1_xy" in ibs and "band_pos" in ibs
    assert not any(n.startswith(("ki1_", "ki2_", "band_")) for n in bs)
    assert set(bs) < set(ibs)
    assert "tilt_max" in controller_space("pid", tune_limits=("tilt_max",))
    # defaults are a point of every space (trial 0)
    for name in ("pid", "fxt-ibs-sat-do", "se3"):
        space = controller_space(name)
        pt = default_point(space)
        assert all(space[n].contains(v) for n, v in pt.items())
        assert make_controller(name, pt).gains == make_controller(name).gains


class _Bad(BaseModel):
    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)
    a: float = Field(5.0, gt=0, json_schema_extra={"tune": {"low": 0.1, "high": 1.0}})  # default outside
    b: float = Field(1.0, ge=0, json_schema_extra={"tune": {"low": 0.0, "high": 2.0, "log": True}})  # log of 0
    c: float = Field(0.5, gt=0, le=1, json_schema_extra={"tune": {"low": 0.1, "high": 3.0}})  # 3 is not valid
    d: str = Field("x", json_schema_extra={"tune": {"choices": ["x", "y"]}})


def test_check_declarations_catches_bad_ranges():
    problems = check_declarations(_Bad)
    assert any("_Bad.a" in p and "outside" in p for p in problems)
    assert any("_Bad.b" in p and "log range" in p for p in problems)
    assert any("_Bad.c" in p and "3.0" in p for p in problems)
    assert not any("_Bad.d" in p for p in problems)
    assert declared(_Bad)["d"].kind == "categorical"
    assert check_declarations(type("M", (BaseModel,), {"__annotations__": {"x": float},
                                                       "x": Field(1.0, json_schema_extra={"tune": {"low": 1}})})) \
        == ["M.x: range metadata is {'low': L, 'high': H, 'log': bool}"]


def test_distributions_follow_the_declarations():
    from optuna.distributions import FloatDistribution

    from fxtquad.tuning.space import distributions

    space = controller_space("pid")
    d = distributions(space)
    assert list(d) == list(space)
    assert d["kp_att"] == FloatDistribution(1.0, 3000.0, log=True)


# --------------------------------------------------------------------- costs
def test_flight_cost_follows_its_definition():
    obj = objective_from_data(_tiny(constraints={"saturation_share": 0.2, "infeasible_command_share": 0.0},
                                    constraint_cost=4.0))
    ok = {"position_rms": 0.3, "failed": False, "saturation_share": 0.1, "infeasible_command_share": 0.0}
    assert obj.flight_cost("completed", ok).cost == 0.3
    c = obj.flight_cost("completed", {**ok, "saturation_share": 0.3, "infeasible_command_share": 0.05})
    assert c.violated == ("saturation_share", "infeasible_command_share") and not c.failed
    x = 0.5 + 0.05
    assert c.cost == pytest.approx(4.0 + 6.0 * x / (1 + x))
    big = obj.flight_cost("completed", {**ok, "saturation_share": 1.0})  # x = 4: still below a failure
    assert big.cost == pytest.approx(4.0 + 6.0 * 0.8) and big.cost < 10.0 and big.cost > c.cost
    assert obj.flight_cost("completed", {**ok, "failed": True}).cost == 10.0  # completed, > 2 m off
    assert obj.flight_cost("diverged", {**ok, "failed": True}, flown=0.25).cost == pytest.approx(17.5)
    from fxtquad.tuning.evaluate import FlightOutcome
    from fxtquad.tuning.runner import survived
    from fxtquad.scenario import load_scenario

    sc = load_scenario("hover").with_changes(scenario={"duration": 4.0})
    assert survived(FlightOutcome("completed", 4000, {"survival_time": 1.0}, 0.0), sc) == 0.25  # left 2 m at 1 s
    assert survived(FlightOutcome("refused", 0, {"survival_time": math.nan}, 0.0), sc) == 0.0
    assert obj.flight_cost("completed", {**ok, "position_rms": math.nan}).failed


def test_convergence_measures_follow_their_definitions():
    from fxtquad.tuning.report import convergence

    c = convergence([5.0, 4.0, 3.0, 3.0, 2.9, 2.9])
    assert c["best_so_far"] == [5.0, 4.0, 3.0, 3.0, 2.9, 2.9]
    assert c["last_improvement"] == 4 and c["flattened_at"] == 4
    assert c["last_third_gain"] == pytest.approx(1 - 2.9 / 3.0) and not c["converged"]  # best(2/3) = trial 3
    flat = convergence([3.0, 1.0, 1.0, 1.0, 0.995, 0.995])
    assert flat["flattened_at"] == 1 and flat["converged"]


def test_aggregates_follow_their_definitions():
    c = [1.0, 5.0, 2.0, 9.0, 3.0]
    assert aggregate(c, "mean") == 4.0
    assert aggregate(c, "median") == 3.0
    assert aggregate(c, "cvar90") == 9.0  # mean of the worst ceil(0.5) = 1
    assert aggregate(list(range(20)), "cvar90") == 18.5  # the worst 2 of 20


# --------------------------------------------------------------------- objectives
@pytest.mark.parametrize("change, message", [
    ({"cost": "position_rmss"}, "objective.cost: unknown indicator 'position_rmss'"),
    ({"aggregate": "max"}, "objective.aggregate: expected one of mean, median, cvar90"),
    ({"constraints": {"nope": 1.0}}, "objective.constraints.nope: unknown indicator"),
    ({"controllers": ["pid", "nope"]}, "objective.controllers: unknown controller 'nope'"),
    ({"vehicles": ["paper", "moon"]}, "objective.vehicles: unknown preset 'moon'"),
    ({"tune_limits": ["kp_xy"]}, "objective.tune_limits: 'kp_xy' is not a limit"),
    ({"failure_cost": 0}, "objective.failure_cost: expected a positive finite number"),
    ({"colour": "red"}, "objective.colour: unknown key"),
])
def test_bad_objectives_are_one_line_errors(change, message):
    with pytest.raises(InputError) as err:
        objective_from_data(_tiny(**change))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_bad_splits_are_one_line_errors():
    data = _tiny()
    del data["test"]
    with pytest.raises(InputError, match="test: missing"):
        objective_from_data(data)
    data = _tiny()
    data["train"]["flights"][0]["colour"] = 1
    with pytest.raises(InputError, match=r"train.flights\[0\].colour: unknown key"):
        objective_from_data(data)
    data = _tiny()
    data["train"]["flights"][1]["set"] = {"scenario.duratio": 1.0}
    with pytest.raises(InputError, match=r"train.flights\[1\]"):
        objective_from_data(data)
    data = _tiny(vehicles=["paper"])
    data["train"]["flights"][1]["set"]["vehicle.preset"] = "crazyflie"
    with pytest.raises(InputError, match="which \\[objective\\] vehicles decides"):
        objective_from_data(data)


def test_the_tuning_objective_reads_suites_from_below_not_from_the_bench():
    """Layers point down: the suite split takes the suites from fxtquad.scenario.suite, never fxtquad.bench."""
    import ast

    src = Path(__file__).resolve().parents[1] / "src" / "fxtquad" / "tuning"
    for path in src.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                assert not (node.module or "").startswith(("bench", "fxtquad.bench")), path


class _FakeSuite:
    """What a benchmark suite promises (``fxtquad.scenario.suite``): ``jobs(split, controller, ...)`` and ``hash``."""

    def __init__(self, name):
        self.name, self.hash, self.calls = name, f"hash-of-{name}", []

    def jobs(self, split="train", controller=None, gains=None, quick=False, vehicles=None, tasks=None):
        from fxtquad.scenario import load_scenario

        self.calls.append((split, vehicles, tasks, quick))
        dur = 0.3 if split == "train" else 0.5
        return [(load_scenario("hover").with_changes(scenario={"duration": dur, "seed": i},
                                                     vehicle={"preset": v}), controller)
                for v in (vehicles or ["paper"]) for i in range(2)]


def test_the_suite_form_flies_the_suites_split(monkeypatch, tmp_path):
    import fxtquad.scenario.suite

    suites = {}
    monkeypatch.setattr(fxtquad.scenario.suite, "load_suite", lambda name: suites.setdefault(name, _FakeSuite(name)))
    data = _tiny(vehicles=["paper", "crazyflie"], controllers=["pid"])
    data["train"] = {"suite": "fxtquad-1", "split": "train", "tasks": ["hover"]}
    data["test"] = {"suite": "fxtquad-1"}
    obj = objective_from_data(data)
    assert [sc.scenario.duration for sc in obj.train.flights("crazyflie")] == [0.3, 0.3]
    assert {sc.vehicle.preset for sc in obj.test.flights("crazyflie")} == {"crazyflie"}
    assert ("train", ["crazyflie"], ["hover"], False) in suites["fxtquad-1"].calls
    h = obj.hash()
    suites["fxtquad-1"].hash = "another version"
    assert objective_from_data(data).hash() != h  # the suite's hash is part of the objective's
    res = tune(obj, ["pid"], tmp_path, budget=2, seed=0, workers=1, vehicles=["crazyflie"])
    assert res.complete and res.studies[0].test_default.flights == 2
    assert (tmp_path / "pid" / "crazyflie" / "gains.toml").is_file()


def test_test_flights_must_differ_from_training_flights():
    data = _tiny()
    data["test"] = {"seed": 99, "flights": [{"base": "step-x", "set": {"scenario.duration": 0.6}}]}
    with pytest.raises(InputError, match="test: flight 0 .* is also a training flight"):
        objective_from_data(data)  # no randomness: another seed is the same flight
    data["test"]["flights"][0]["set"]["reference.step"] = 0.5
    objective_from_data(data)


def test_shipped_objectives_load_with_disjoint_splits():
    for name in ("track-ideal", "track-real"):
        obj = load_objective(name)
        assert obj.constraints and obj.vehicles != (None,)
        for v in obj.vehicles:
            assert {f.vehicle.preset for f in obj.train.flights(v) + obj.test.flights(v)} == {v}
    ideal = load_objective("track-ideal")
    assert [f.reference.kind for f in ideal.train.flights("paper")] == ["spiral", "step-x"]
    assert ideal.train.flights("paper")[0].scenario.duration == 100.0  # the paper's spiral
    assert set(load_objective("track-real").vehicles) == {"paper-limited", "crazyflie-nb", "hummingbird"}


# --------------------------------------------------------------------- the CLI's errors
def _cli(*args, timeout=240):
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    return subprocess.run([sys.executable, "-m", "fxtquad.cli", *args], capture_output=True, text=True, env=env,
                          timeout=timeout)


def test_cli_bad_input_is_one_line_and_exit_2(tmp_path):
    from typer.testing import CliRunner

    from fxtquad.cli import app

    bad = tmp_path / "bad.toml"
    bad.write_text("[objective\nname = 1")
    unknown = _write_objective(tmp_path, _tiny(cost="nope"))
    (tmp_path / "g").mkdir()
    good = _write_objective(tmp_path / "g")
    cases = [
        ({"--objective": bad}, "--objective:", "is not valid TOML"),
        ({"--objective": unknown}, "objective.cost:", "unknown indicator 'nope'"),
        ({"--objective": "no-such-objective"}, "--objective:", "neither a shipped objective"),
        ({"--controller": "paper-literal"}, "controller 'paper-literal':", "empty search space"),
        ({"--budget": "0"}, "--budget:", "expected a number of trials"),
        ({"--controller": "nope"}, "--controller:", "unknown controller 'nope'"),
    ]
    for change, field, message in cases:
        opts = {"--controller": "pid", "--objective": good, "--budget": "3", "--out": tmp_path / "o", **change}
        res = CliRunner().invoke(app, ["tune"] + [str(x) for kv in opts.items() for x in kv])
        assert res.exit_code == 2, (change, res.output)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"error: {field}") and message in lines[0], res.stderr
        assert "Traceback" not in res.output
    assert not (tmp_path / "o").exists()


# --------------------------------------------------------------------- studies
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """An unbroken one-worker run of the tiny objective: pid and se3, budget 6, seed 5."""
    out = tmp_path_factory.mktemp("ref")
    obj = objective_from_data(TINY)
    res = tune(obj, ["pid", "se3"], out, budget=6, seed=5, workers=1, command="test")
    return out, res


def test_trial_0_flies_the_defaults_and_every_study_gets_the_same_flights(reference):
    out, res = reference
    assert res.complete and [s.controller for s in res.studies] == ["pid", "se3"]
    data = json.loads((out / "tuning.json").read_text())
    for s, entry in zip(res.studies, data["studies"]):
        assert s.trials[0].params == default_point(controller_space(s.controller))
        assert len(s.trials) == entry["trials"] == 6
        assert entry["flights_per_trial"] == 3 and entry["flights"] == 18
        assert entry["n_params"] == len(controller_space(s.controller))
        assert entry["default"]["train"] == s.trials[0].value
        assert entry["tuned"]["train"] == min(t.value for t in s.trials) <= entry["default"]["train"]
        # drone-steps: 2 x 0.4 s + 0.6 s at dt = 1 ms per trial, less what failed early
        assert 0 < entry["drone_steps"] <= 6 * 1400
    assert data["studies"][0]["n_params"] != data["studies"][1]["n_params"]  # differs, and is said


def test_same_seed_same_trials_bit_for_bit_with_one_or_two_workers(reference, tmp_path):
    out, _ = reference
    obj = objective_from_data(TINY)
    tune(obj, ["pid"], tmp_path / "a", budget=6, seed=5, workers=2)
    assert _trials(tmp_path / "a") == _trials(out)
    tune(obj, ["pid"], tmp_path / "b", budget=6, seed=6, workers=1)
    assert _trials(tmp_path / "b")[0] == _trials(out)[0]  # trial 0: the defaults, whatever the seed
    assert _trials(tmp_path / "b")[1:] != _trials(out)[1:]


@pytest.mark.slow
def test_dask_gives_the_same_trials(reference, dask_cluster, tmp_path):
    out, _ = reference
    tune(objective_from_data(TINY), ["pid"], tmp_path, budget=6, seed=5, dask=dask_cluster)
    assert _trials(tmp_path) == _trials(out)


def test_a_run_continued_equals_an_unbroken_run(reference, tmp_path):
    out, _ = reference
    obj = objective_from_data(TINY)
    first = tune(obj, ["pid"], tmp_path, budget=3, seed=5, workers=1)
    assert first.trials_run == 3
    again = tune(obj, ["pid"], tmp_path, budget=6, seed=5, workers=1)
    assert again.trials_run == 3
    assert _trials(tmp_path) == _trials(out)
    assert tune(obj, ["pid"], tmp_path, budget=6, seed=5, workers=1).trials_run == 0
    with pytest.raises(InputError, match="another seed"):
        tune(obj, ["pid"], tmp_path, budget=6, seed=7, workers=1)


def test_gains_toml_is_the_best_trial_and_loads_with_run_gains(reference):
    from fxtquad.scenario import load_scenario, with_gains_file

    out, res = reference
    pid = res.studies[0]
    sc = with_gains_file(load_scenario("hover"), out / "pid" / "gains.toml", "pid")
    assert sc.controller.gains == make_controller("pid", pid.best.params).gains.model_dump()
    html = (out / "report.html").read_text()
    assert "optimisation history" in html and "plotly" in html
    assert not re.search(r"""<(script|img|link|iframe)[^>]+(src|href)=["']?(https?:)?//""", html, re.I)  # offline


def _wait_for_trials(out, study, n, proc, timeout=240):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if proc.poll() is not None:
            raise AssertionError(f"tune ended before it was killed: {proc.stderr.read()}")
        try:
            if len(_trials(out, study)) >= n:
                return
        except sqlite3.Error:
            pass
        time.sleep(0.05)
    raise AssertionError("no trials stored in time")


def _children(tag):
    """Every live process started with ``FXTQUAD_TEST_TAG=tag`` in its environment (a command and
    everything it started: children inherit the environment)."""
    out = set()
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text().rsplit(")", 1)[1].split()
            env = (d / "environ").read_bytes()
        except OSError:
            continue
        if stat[0] != "Z" and f"FXTQUAD_TEST_TAG={tag}".encode() in env:
            out.add(int(d.name))
    return out


def test_sigkill_and_rerun_gives_the_budget_with_no_trial_twice(reference, tmp_path):
    """A real SIGKILL in the middle of a study; the same command again finishes it, and its trials
    are the unbroken run's."""
    out, _ = reference
    path = _write_objective(tmp_path)
    args = [sys.executable, "-m", "fxtquad.cli", "tune", "--controller", "pid", "--objective", str(path),
            "--budget", "30", "--seed", "5", "--workers", "1", "--out", str(tmp_path / "k"), "-q"]
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    proc = subprocess.Popen(args, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_trials(tmp_path / "k", "pid", 2, proc)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    done = len(_trials(tmp_path / "k"))
    assert 2 <= done < 30
    res = subprocess.run(args, env=env, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stderr
    got = _trials(tmp_path / "k")
    assert [t[0] for t in got] == list(range(30))  # the budget, each number once
    assert got[:6] == _trials(out)  # trial n does not depend on the budget: the unbroken run's


def _lifeline():
    import importlib.util

    return importlib.util.find_spec("fxtquad.lifeline") is not None


@pytest.mark.xfail(not _lifeline(), reason="the campaign runner's pool outlives its parent until fxtquad.lifeline "
                                         "(parent-death handling) is in this tree", strict=False)
def test_no_process_outlives_a_killed_tune(tmp_path):
    path = _write_objective(tmp_path)
    tag = f"{os.getpid()}-{time.time_ns()}"
    env = {**os.environ, "PYTHONPATH": str(SRC), "FXTQUAD_TEST_TAG": tag}
    args = [sys.executable, "-m", "fxtquad.cli", "tune", "--controller", "pid", "--objective", str(path),
            "--budget", "400", "--workers", "2", "--out", str(tmp_path / "k"), "-q"]
    proc = subprocess.Popen(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        _wait_for_trials(tmp_path / "k", "pid", 3, proc)
        assert len(_children(tag)) >= 3  # the command, its forkserver and workers
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        t0 = time.time()
        while _children(tag) and time.time() - t0 < 10:
            time.sleep(0.1)
        left = _children(tag)
    finally:
        for p in _children(tag):
            try:
                os.kill(p, signal.SIGKILL)
            except OSError:
                pass
    assert not left, f"processes alive 10 s after SIGKILL: {sorted(left)}"


# --------------------------------------------------------------------- tuned gain sets
def test_install_writes_sets_with_provenance(reference, tmp_path):
    import tomllib

    from fxtquad.tuning.shipped import install

    out, res = reference
    files = install(out, tmp_path)
    assert sorted(p.relative_to(tmp_path).as_posix() for p in files) == ["tiny/any/pid.toml", "tiny/any/se3.toml"]
    data = tomllib.loads(files[0].read_text())
    prov = data["provenance"]
    assert prov["seed"] == 5 and prov["budget"] == 6 and prov["command"] == "test" and prov["objective"] == "tiny"
    assert data["gains"] == make_controller("pid", res.studies[0].best.params).gains.model_dump()


def test_gains_tuned_takes_the_set_for_the_vehicle():
    from fxtquad.simulation import simulate
    from fxtquad.scenario import load_scenario
    from fxtquad.tuning.shipped import tuned_set, tuned_sets

    sets = tuned_sets()
    if not sets:
        pytest.skip("no tuned gain sets shipped in this tree")
    s = next(t for t in sets if t.controller == "pid")
    assert make_controller("pid", "tuned", vehicle=s.vehicle).gains.model_dump() == s.gains
    assert make_controller("pid", f"tuned:{s.objective}", vehicle=s.vehicle).gains.model_dump() == s.gains
    sc = load_scenario("hover").with_changes(scenario={"duration": 0.01}, vehicle={"preset": s.vehicle},
                                             controller={"gains": "tuned"})
    r = simulate(sc, "pid")
    assert r.scenario.controller.gains == s.gains  # the written scenario holds the numbers
    assert tuned_set("pid", s.vehicle).provenance["budget"] >= 1
    with pytest.raises(InputError, match="no tuned gains of 'pid' for vehicle 'paper-physical'"):
        make_controller("pid", "tuned", vehicle="paper-physical")
    with pytest.raises(InputError, match="no tuned gains of 'paper-literal'"):
        make_controller("paper-literal", "tuned")


@pytest.mark.parametrize("study", [("track-real", "hummingbird", "pid"), ("track-ideal", "paper", "l1-se3"),
                                   ("track-real", "crazyflie-nb", "indi")])  # a delayed vehicle, a law that reads the IMU
def test_a_shipped_sets_recorded_costs_are_what_this_code_computes(study):
    """The provenance's default and tuned test costs, flown again now, bit for bit: a change that
    moves a flight's numbers makes the shipped sets stale, and this fails
    (python benchmarks/regenerate_tuned.py regenerates them)."""
    from fxtquad.tuning.evaluate import Evaluator
    from fxtquad.tuning.runner import evaluate
    from fxtquad.tuning.shipped import tuned_set, tuned_sets

    objective, vehicle, name = study
    if not any(t.objective == objective and t.vehicle == vehicle and t.controller == name for t in tuned_sets()):
        pytest.skip("no such tuned gain set shipped in this tree")
    t = tuned_set(name, vehicle, objective)
    obj = load_objective(objective)
    assert t.provenance["objective_hash"] == obj.hash()
    flights = obj.test.flights(vehicle)
    with Evaluator(workers=1) as ev:
        assert evaluate(obj, ev, name, t.gains, flights).cost == t.provenance["test_tuned"]
        assert evaluate(obj, ev, name, {}, flights).cost == t.provenance["test_default"]


def test_run_gains_tuned_and_list(tmp_path):
    from fxtquad.tuning.shipped import tuned_sets

    if not tuned_sets():
        pytest.skip("no tuned gain sets shipped in this tree")
    s = next(t for t in tuned_sets() if t.controller == "pid")
    sc = tmp_path / "s.toml"
    sc.write_text(f'[scenario]\nduration = 0.01\n[vehicle]\npreset = "{s.vehicle}"\n[reference]\nkind = "hover"\n')
    res = _cli("run", "--scenario", str(sc), "--controller", "pid", "--gains", "tuned", "--out", str(tmp_path / "r"))
    assert res.returncode == 0, res.stderr
    import tomllib

    written = tomllib.loads((tmp_path / "r" / "scenario.toml").read_text())
    assert written["controller"]["gains"] == s.gains
    listing = _cli("list").stdout
    assert f"{s.objective} / {s.vehicle}:" in listing and "objectives:" in listing


def test_a_campaign_can_fly_every_controller_with_its_tuned_set():
    from fxtquad.campaign import campaign_from_data
    from fxtquad.campaign.runner import fly_chunk
    from fxtquad.tuning.shipped import tuned_set, tuned_sets

    names = sorted({t.controller for t in tuned_sets() if t.vehicle == "crazyflie-nb"})[:2]
    assert names, "the package ships tuned sets for crazyflie-nb"
    camp = campaign_from_data({"campaign": {"name": "t", "base": "hover", "controllers": names, "samples": 1},
                               "set": {"scenario.duration": 0.05, "vehicle.preset": "crazyflie-nb",
                                       "initial.position": [0.1, 0.0, 0.0], "controller.gains": "tuned"}})
    rows = fly_chunk(camp, range(camp.size))
    for n, row in zip(names, rows):
        ref = simulate_with(n, tuned_set(n, "crazyflie-nb").gains)
        assert row["position_rms"] == ref.metrics["position_rms"] > 0


def simulate_with(name, gains):
    from fxtquad.scenario import load_scenario
    from fxtquad.simulation import simulate

    sc = load_scenario("hover").with_changes(scenario={"duration": 0.05}, vehicle={"preset": "crazyflie-nb"},
                                             initial={"position": [0.1, 0.0, 0.0]})
    return simulate(sc, make_controller(name, gains), online_metrics=True)


def test_infeasible_command_share_counts_commands_after_the_grace_second():
    from fxtquad.metrics import compute_metrics
    from fxtquad.metrics.core import COMMAND_GRACE
    from fxtquad.plant.vehicle import PAPER
    from fxtquad.simulation.result import SimulationResult, Status

    t = np.linspace(0.0, 3.0, 301)  # rows at 0, 0.01, ... 3 s; t >= 1 s: 201 rows
    f = np.full((301, 4), 0.5)
    f[t < COMMAND_GRACE, 0] = 100.0  # infeasible only in the first second: not counted
    f[250:260, 2] = -0.1  # 10 rows below zero
    f[270, 1] = np.nan  # one non-finite row
    res = SimulationResult(t=t, states=np.zeros((301, 12)), references=np.zeros((301, 18)), inputs=np.zeros((301, 4)),
                           motor_forces=f, desired_attitude=np.zeros((301, 2)), controller_states=np.zeros((301, 0)),
                           status=Status.COMPLETED, message="", dt=0.01, controller="fake", scenario=None,
                           vehicle=PAPER)
    assert compute_metrics(res)["infeasible_command_share"] == 11 / 201


def test_the_audit_judges_default_and_tuned_gains_by_the_numbers():
    from fxtquad.experiments.tuning import audit

    def row(name, x, y, ok=True, status="completed"):
        return {"controller": name, "status": status, "x_rms": x, "y_rms": y, "meets_constraint": ok}

    def entry(name, d, t, test_t):
        return {"controller": name, "default": d, "tuned": t,
                "costs": {"test_default": 1.0, "test_tuned": test_t, "train_default": 1.0, "train_tuned": test_t}}

    ideal = {"objective": "track-ideal", "constraint": ["infeasible_command_share", 0.01], "rows": [
        entry("fxt-ibs", row("fxt-ibs", 0.01, 0.001), row("fxt-ibs", 0.05, 0.05), 0.3),
        entry("pid", row("pid", 0.1, 0.01), row("pid", 0.04, 0.04), 0.2),
        entry("smc", row("smc", 0.011, 0.004), row("smc", 0.2, 0.2, ok=False), 0.9)]}
    real = {"objective": "track-real", "presets": ["crazyflie"], "rows": [
        {"vehicle": "crazyflie", "controller": n, "costs": {"test_default": d, "test_tuned": t}}
        for n, d, t in (("fxt-ibs", 9.0, 0.5), ("fxt-ibs-sat", 2.0, 0.4), ("pid", 3.0, 0.8), ("smc", 9.0, 0.3))]}
    claims = {(c["claim"].split(" ")[0], c["claim"].split(" lower than ")[1].split(" ")[0]): c
              for c in audit(ideal, real)[:4]}
    x_pid = claims[("x-error", "PID")]
    assert x_pid["reduction_default"] == pytest.approx(0.9) and x_pid["verdict_default"] == "holds"
    assert x_pid["reduction_tuned"] == pytest.approx(1 - 0.05 / 0.04) and x_pid["verdict_tuned"] == "does not hold"
    x_smc = claims[("x-error", "SMC")]  # 2 % claimed: 1 - 0.01/0.011 = 9 % with defaults
    assert x_smc["verdict_default"] == "holds"
    assert x_smc["verdict_tuned"] == "does not hold"  # smc's tuned spiral breaks the force bound
    assert x_smc["test_reduction_tuned"] == pytest.approx(1 - 0.3 / 0.9)
    rm = audit(ideal, real)[-1]
    assert rm["per_vehicle"]["crazyflie"]["best_law"] == "fxt-ibs-sat"
    assert rm["per_vehicle"]["crazyflie"]["margin_tuned"]["pid"] == pytest.approx(0.5)
    assert rm["verdict_tuned"] == "does not hold"  # smc's 0.3 beats 0.4
    assert rm["verdict_default"] == "holds"  # 2.0 beats 3.0 and 9.0


def test_gains_a_law_refuses_for_a_vehicle_cost_a_failed_flight():
    """fxt-ibs-sat derives its gains from the vehicle; a thrust share that leaves a Crazyflie no
    upward acceleration is refused for it (and flies on ideal motors): the refused flight costs
    twice the failure cost, the other its indicator."""
    from fxtquad.scenario import load_scenario
    from fxtquad.tuning.evaluate import REFUSED, fly_flights

    short = {"duration": 0.05}
    a = load_scenario("hover").with_changes(scenario=short, vehicle={"preset": "crazyflie"})
    b = load_scenario("hover").with_changes(scenario=short, vehicle={"preset": "paper"})
    out = fly_flights("fxt-ibs-sat", {"thrust_share": 0.3}, [a, b])
    assert out[0].status == REFUSED and out[0].steps == 0
    assert out[1].status == "completed" and out[1].steps == 50
    obj = objective_from_data(TINY)
    assert obj.flight_cost(out[0].status, out[0].metrics, 0.0).cost == 20.0
    assert obj.flight_cost(out[1].status, out[1].metrics).cost == out[1].metrics["position_rms"]


def test_a_module_attr_controller_is_tuned_like_a_registered_one(reference, tmp_path, monkeypatch):
    # a controller the registry does not know, named as module:attr, as `fxtquad run` takes it
    (tmp_path / "mylaws.py").write_text("from fxtquad.control.pid import PID\n\n\nclass MyPID(PID):\n"
                                        "    \"\"\"The built-in PID under another name.\"\"\"\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    obj = objective_from_data(TINY)
    assert select_controllers(obj, "mylaws:MyPID") == ("mylaws:MyPID",)
    assert controller_space("mylaws:MyPID") == controller_space("pid")
    res = tune(obj, ["mylaws:MyPID"], tmp_path / "out", budget=6, seed=5, workers=1, command="test")
    (mine,), ref = res.studies, reference[1].studies[0]
    assert res.complete and len(mine.trials) == 6
    assert mine.trials[0].value == ref.trials[0].value  # the same defaults on the same flights, bit for bit
    assert (tmp_path / "out" / "mylaws:MyPID" / "gains.toml").is_file()
    with pytest.raises(InputError, match="empty search space"):
        select_controllers(obj, "fxtquad.control.paper:PaperLiteral")


# --------------------------------------------------------------------- a tuned set outside its objective
def test_each_shipped_set_keeps_the_conditions_of_its_objectives_training_flights():
    """The provenance's conditions are what the objective's training flights have, recomputed here."""
    from fxtquad.tuning.shipped import flight_conditions, tuned_sets

    sets = tuned_sets()
    if not sets:
        pytest.skip("no tuned gain sets shipped in this tree")
    want = {}
    for t in sets:
        key = (t.objective, t.vehicle)
        if key not in want:
            flights = load_objective(t.objective).train.flights(t.vehicle)
            want[key] = sorted({c for sc in flights for c in flight_conditions(sc)})
        assert t.provenance["conditions"] == want[key], key
    assert want[("track-ideal", "paper")] == []  # the paper's spiral and step: ideal flights
    assert {"wind", "rotor faults", "input delay"} <= set(want[("track-real", "crazyflie-nb")])


def test_flight_conditions_name_what_a_flight_adds_to_the_ideal_case():
    from fxtquad.scenario import load_scenario
    from fxtquad.tuning.shipped import flight_conditions

    assert flight_conditions(load_scenario("spiral")) == ()
    assert flight_conditions(load_scenario("windy-spiral")) == ("drag", "sensor model", "wind")
    sc = load_scenario("hover").with_changes(controller={"rate": 250.0}, actuators={"delay": 0.02})
    assert flight_conditions(sc) == ("controller rate below 1/dt", "input delay")


def test_gains_tuned_outside_its_objective_is_refused_in_one_line_and_flies_when_named(tmp_path):
    """The ideal-vehicle set diverged in 52 ms on the windy spiral, silently; now the flight is refused,
    naming the objective, unless the caller names the set."""
    from fxtquad.tuning.shipped import tuned_sets

    if not any(t.objective == "track-ideal" and t.controller == "fxt-ibs" for t in tuned_sets()):
        pytest.skip("no tuned gain sets shipped in this tree")
    run = [str(Path(sys.executable).parent / "fxtquad"), "run", "--scenario", "windy-spiral", "--controller", "fxt-ibs"]
    res = subprocess.run(run + ["--gains", "tuned", "--out", str(tmp_path / "w")], capture_output=True, text=True)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert "objective 'track-ideal'" in res.stderr and "drag, sensor model, wind" in res.stderr
    assert 'gains = "tuned:track-ideal"' in res.stderr and not (tmp_path / "w").exists()
    named = subprocess.run(run + ["--gains", "tuned:track-ideal", "--out", str(tmp_path / "n")], capture_output=True,
                           text=True)
    assert named.returncode == 0 and "diverged" in named.stdout  # flown as asked: it does not leave its objective well


def test_a_tuned_set_flies_the_conditions_it_was_tuned_under_and_refuses_others():
    from fxtquad.scenario import load_scenario
    from fxtquad.simulation import simulate
    from fxtquad.tuning.shipped import tuned_sets

    assert any(t.objective == "track-real" and t.vehicle == "crazyflie-nb" and t.controller == "pid"
               for t in tuned_sets())
    windy = load_scenario("hover").with_changes(
        scenario={"duration": 0.05}, vehicle={"preset": "crazyflie-nb"}, controller={"gains": "tuned"},
        wind={"mean": [2.0, 0.0, 0.0]}, aero={"drag": [0.01, 0.01, 0.02]})
    assert simulate(windy, "pid").status.value == "completed"  # wind and drag: track-real's training flights have both
    noisy = windy.with_changes(sensors={"position_noise": 0.001})
    with pytest.raises(InputError, match="objective 'track-real', whose training flights have no sensor model"):
        simulate(noisy, "pid")
    named = noisy.with_changes(controller={"gains": "tuned:track-real"})
    assert simulate(named, "pid").status.value == "completed"
