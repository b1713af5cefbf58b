"""The benchmark: the suite as data, its splits and seeds, the stress search, the scorecard.

A small suite (one-second flights, two vehicles, a coarse stress test) stands in for
``fxtquad-1`` where flights are flown; the shipped suite itself is checked as data.
"""

from __future__ import annotations

import copy
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from fxtquad.bench import load_suite
from fxtquad.bench.run import read_scorecard, run_bench
from fxtquad.bench.score import SCHEMA, success
from fxtquad.bench.stress import Search
from fxtquad.bench.suite import suite_from_data
from fxtquad.cli import app
from fxtquad.errors import InputError
from fxtquad.plant.vehicle import get_vehicle

ROOT = Path(__file__).resolve().parents[1]
MINI = {
    "suite": {"name": "mini-1", "version": 1, "seed": 7},
    "set": {"scenario.dt": 0.002, "output.log_every": 5},
    "vehicles": {"hummingbird": {"vehicle.preset": "hummingbird", "aero.drag": [0.005, 0.005, 0.01]},
                 "crazyflie": {"vehicle.preset": "crazyflie", "aero.drag": [0.005, 0.005, 0.01]}},
    "tasks": {"hover": {"recovery": True, "set": {"scenario.duration": 1.0, "reference": {"kind": "hover"}},
                        "test": {"reference.position": [0.0, 0.0, 1.0]}, "train": {"reference.position": [1.0, 0.0, 0.0]}},
              "eight": {"set": {"scenario.duration": 1.0,
                                "reference": {"kind": "figure-eight", "radius": 0.5, "period": 4.0}},
                        "train": {"reference.period": 5.0}}},
    "conditions": {"nominal": {},
                   "wind": {"samples": 3, "quick_samples": 2,
                            "set": {"wind": {"mean": [1.0, 0.0, 0.0], "turbulence": "dryden", "intensity": "light"}}},
                   "push": {"event": True, "quick": False, "set": {
                       "disturbance.force": {"kind": "step", "start": 0.4, "value": {"times_weight": [0.1, 0.0, 0.0]}}}}},
    "stress": {"push": {"task": "hover", "quantity": "force step / weight", "unit": "1", "lo": 0.0, "hi": 4.0,
                        "resolution": 1.0, "quick_resolution": 2.0, "points": 3, "samples": 2, "event": False,
                        "set": {"disturbance.force": {"kind": "step", "start": 0.2,
                                                      "value": {"times_weight": ["@value", 0.0, 0.0]}}},
                        "random": {"initial.position": {"uniform": [[-0.05, -0.05, 0.95], [0.05, 0.05, 1.05]]}}}},
}


@pytest.fixture(scope="module")
def mini_file(tmp_path_factory):
    import tomli_w

    d = tmp_path_factory.mktemp("suite")
    p = d / "mini-1.toml"
    p.write_text(tomli_w.dumps(MINI))
    return p


@pytest.fixture(scope="module")
def mini_bench(mini_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "pid"
    res = run_bench("pid", out, suite=str(mini_file), workers=1)
    return out, res


@pytest.fixture(scope="module")
def smc_bench(mini_file, tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "smc"
    run_bench("smc", out, suite=str(mini_file), workers=1)
    return out


# --- the suite as data ------------------------------------------------------------------------------
def test_shipped_suite_covers_what_it_promises():
    su = load_suite("fxtquad-1")
    assert su.name == "fxtquad-1" and su.version == 1
    assert set(su.vehicles) == {"crazyflie", "paper-limited", "hummingbird"}
    kinds = {t: (su.tasks[t].settings.get("reference") or su.tasks[t].splits["test"]["reference"])["kind"]
             for t in su.tasks}
    assert sorted(kinds.values()) == sorted(["hover", "step-x", "spiral", "figure-eight", "figure-eight",
                                             "figure-eight", "waypoints"])
    assert {"nominal", "wind-light", "wind-moderate", "wind-severe", "gust", "sensors", "model-error", "force-step",
            "rotor-fault", "payload", "delay"} <= set(su.conditions)
    assert set(su.stress) == {"delay", "wind", "rotor-loss", "payload", "force-step"}
    speeds = [su.scenario(su.jobs("test", "pid", tasks=[t], vehicles=["crazyflie"])[0]).build_reference()
              for t in ("eight-slow", "eight-medium", "eight-fast")]
    peak = [float(np.linalg.norm(r.evaluate(0.0)[3:6])) for r in speeds]
    assert peak[0] < peak[1] < peak[2]  # three speeds


def test_fxtquad_1_is_the_same_suite_and_the_same_flights():
    """fxtquad-1 stays runnable and byte-identical: its hash, and its flights' draws and seeds as the
    code before the randomised fxtquad-2 drew them."""
    su = load_suite("fxtquad-1")
    assert su.hash == "e58b4f9baf6c1ddfb21a7ad0dd3906d18dedf56473a135c3c6bdb8bc34742d3b"
    j = su.job("test/hover/crazyflie/model-error/3", "pid")
    assert j.seed == 6284699383015330743
    assert j.draws == {"model.mass_scale": 1.071979191997625, "model.inertia_scale": 0.8445393877782021}
    j = su.job("test/stress/delay/hummingbird/0.05/2", "pid")
    assert j.seed == 3670243171925935308
    assert j.draws == {"initial.position": [-0.10914289961747486, -0.1449010301266221, -0.10352488636051657]}
    assert len(su.jobs("test", "pid")) == 2226


def test_fxtquad_2_is_the_default_and_every_cell_holds_20_distinct_flights():
    from fxtquad.bench import DEFAULT_SUITE

    assert DEFAULT_SUITE == "fxtquad-2"
    su = load_suite("fxtquad-2")
    cells: dict = {}
    for j in su.jobs("test", "pid"):
        cells.setdefault((j.task, j.vehicle, j.condition), []).append(json.dumps(j.draws, sort_keys=True))
    assert len(cells) == 7 * 3 * 11
    for key, draws in cells.items():
        assert len(draws) >= 20 and len(set(draws)) == len(draws), key  # every flight of a cell differs
    # what each condition draws reaches the flown scenario
    jobs = su.jobs("test", "pid", tasks=["hover"], vehicles=["crazyflie-nb"])
    by = {}
    for j in jobs:
        by.setdefault(j.condition, []).append(j.scenario)
    assert len({sc.faults.motors[0] for sc in by["rotor-fault"]}) == 4  # which motor fails
    assert len({sc.faults.start for sc in by["rotor-fault"]}) == 20 and all(2 <= sc.faults.start < 4
                                                                          for sc in by["rotor-fault"])
    assert len({tuple(sc.payload.offset) for sc in by["payload"]}) == 20  # where the payload sits
    assert len({sc.wind.gusts[0].start for sc in by["gust"]}) == 20  # the gust's timing
    assert len({sc.disturbance.force.value[0] for sc in by["force-step"]}) == 20  # the event's size
    assert len({tuple(sc.initial.velocity) for sc in by["nominal"]}) == 20  # the initial state
    assert len({sc.actuators.delay for sc in by["delay"]}) > 5


def test_fxtquad_2_flies_the_crazyflie_identified_from_real_flights():
    """The suite's Crazyflie is crazyflie-nb: its own 15 ms delay (the delay condition and stress
    add to it), its motors bounded at the preset's limit, and the identified drag."""
    from fxtquad.realdata.identify import load_identified

    su = load_suite("fxtquad-2")
    assert set(su.vehicles) == {"crazyflie-nb", "paper-limited", "hummingbird"}
    ident = load_identified()
    by = {}
    for j in su.jobs("test", "pid", tasks=["hover"]):
        by.setdefault((j.vehicle, j.condition), []).append(j)
    nominal = by[("crazyflie-nb", "nominal")][0]
    v = nominal.scenario.build_vehicle()
    own = get_vehicle("crazyflie-nb").actuators.delay
    assert v.actuators.delay == own > 0 and v.actuators.force_min == 0.0
    assert v.actuators.force_max == v.force_limit == get_vehicle("crazyflie-nb").force_limit
    assert list(nominal.scenario.aero.drag) == list(ident.drag_quadratic)
    for j in by[("crazyflie-nb", "delay")]:  # 15-25 ms added to the vehicle's own
        extra = j.scenario.build_vehicle().actuators.delay - own
        assert extra == pytest.approx(j.draws["@d"], abs=1e-12) and 0.015 - 1e-12 <= extra <= 0.025 + 1e-12
    for j in by[("paper-limited", "delay")]:  # a vehicle without its own delay gets the drawn one
        assert j.scenario.build_vehicle().actuators.delay == j.draws["@d"]
    for j in su.stress_jobs("delay", "crazyflie-nb", 0.05, "pid"):  # the margin is latency added
        assert j.scenario.build_vehicle().actuators.delay == pytest.approx(own + 0.05, abs=1e-12)


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["conditions"]["push"]["set"]["disturbance.force"].update(start="@t9"), "uses '@t9'"),
    (lambda d: d["conditions"]["wind"].update(random={"@value": {"uniform": [0, 1]}}), "stress test's number"),
])
def test_a_variable_no_random_table_draws_is_refused(edit, where):
    data = copy.deepcopy(MINI)
    edit(data)
    with pytest.raises(InputError, match=where) as err:
        suite_from_data(data)
    assert "\n" not in str(err.value)


def test_variables_put_draws_inside_lists_of_tables():
    data = copy.deepcopy(MINI)
    data["conditions"]["gust"] = {"samples": 2, "event": True, "random": {"@t0": {"uniform": [0.2, 0.6]}},
                                  "set": {"wind": {"gusts": [{"start": "@t0", "duration": 0.3,
                                                              "amplitude": [2.0, 0.0, 0.0]}]}}}
    su = suite_from_data(data)
    for j in su.jobs("test", "pid", tasks=["hover"], vehicles=["crazyflie"]):
        if j.condition == "gust":
            assert j.scenario.wind.gusts[0].start == j.draws["@t0"] and 0.2 <= j.draws["@t0"] < 0.6


def test_train_and_test_differ_in_seeds_and_task_parameters():
    su = load_suite("fxtquad-1")
    test, train = su.jobs("test", "pid"), su.jobs("train", "pid")
    assert len(test) == len(train)
    assert not {j.seed for j in test} & {j.seed for j in train}
    for t in su.tasks:
        a = su.jobs("test", "pid", tasks=[t], vehicles=["hummingbird"])[0].scenario
        b = su.jobs("train", "pid", tasks=[t], vehicles=["hummingbird"])[0].scenario
        assert a.reference != b.reference, t


def test_a_job_is_the_same_flight_whatever_selects_it():
    su = load_suite("fxtquad-1")
    full = {j.id: j for j in su.jobs("test", "fxt-ibs")}
    for j in su.jobs("test", "fxt-ibs", quick=True) + su.jobs("test", "fxt-ibs", vehicles=["crazyflie"], tasks=["step"]):
        assert j == full[j.id] and j.seed == full[j.id].seed and j.draws == full[j.id].draws
    j = su.jobs("test", "fxt-ibs")[123]
    again = su.job(j.id, "fxt-ibs")
    assert again == j and again.scenario == j.scenario  # an id rebuilds its flight
    # seeds follow the written spawn rule
    word = np.random.SeedSequence(su.seed, spawn_key=j.spawn_key + (1,)).generate_state(1, np.uint64)[0]
    assert j.seed == int(word >> np.uint64(1))


def test_relative_values_take_the_flown_vehicle(mini_file):
    su = load_suite(str(mini_file))
    for v in su.vehicles:
        sc = su.jobs("test", "pid", vehicles=[v], tasks=["hover"])[-1].scenario  # the push condition
        veh = sc.build_vehicle()
        assert sc.disturbance.force.value == [0.1 * veh.m * veh.g, 0.0, 0.0]
        st = su.stress_jobs("push", v, 2.5, "pid")[0].scenario
        assert st.disturbance.force.value == [2.5 * veh.m * veh.g, 0.0, 0.0]


def test_the_hash_covers_the_files_the_suite_names(tmp_path):
    data = copy.deepcopy(MINI)
    data["tasks"]["hover"]["test"] = {"reference": {"kind": "waypoints", "file": "wp.csv"}}
    (tmp_path / "wp.csv").write_text("t,x,y,z,yaw\n0,0,0,0,0\n1,1,0,0,0\n")
    h1 = suite_from_data(data, tmp_path).hash
    (tmp_path / "wp.csv").write_text("t,x,y,z,yaw\n0,0,0,0,0\n1,2,0,0,0\n")
    assert suite_from_data(data, tmp_path).hash != h1


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["suite"].pop("seed"), "suite.seed"),
    (lambda d: d["conditions"]["wind"].update(samples=0), "conditions.wind.samples"),
    (lambda d: d["conditions"]["wind"].update(color="red"), "conditions.wind.color"),
    (lambda d: d["tasks"]["hover"]["set"].update({"nonsense.key": 1}), "tasks.hover.set"),
    (lambda d: d["stress"]["push"].update(task="nope"), "stress.push.task"),
    (lambda d: d["stress"]["push"].update(set={"actuators.delay": 0.01}), "stress.push.set"),
    (lambda d: d["stress"]["push"].update(hi=-1.0), "stress.push.hi"),
    (lambda d: d["conditions"]["wind"].update(random={"vehicle.m": {"uniform": [2, 1]}}), "conditions.wind.random"),
    (lambda d: d["conditions"]["push"]["set"].update({"faults": {"motors": [9], "efficiency": 0.5}}), "faults"),
])
def test_a_bad_suite_is_a_one_line_error(edit, where):
    data = copy.deepcopy(MINI)
    edit(data)
    with pytest.raises(InputError) as err:
        suite_from_data(data)
    assert where in str(err.value) and "\n" not in str(err.value)


def test_unknown_split_vehicle_or_id_is_refused():
    su = load_suite("fxtquad-1")
    for call, what in ((lambda: su.jobs("validation", "pid"), "split"),
                       (lambda: su.jobs("test", "pid", vehicles=["x500"]), "vehicle"),
                       (lambda: su.job("test/hover/crazyflie/nominal", "pid"), "not a flight id"),
                       (lambda: su.job("test/hover/crazyflie/storm/0", "pid"), "condition")):
        with pytest.raises(InputError, match=what):
            call()


# --- the success rule and the stress search ------------------------------------------------------------
def test_success_rule():
    ok = {"failed": 0.0, "status": "completed", "recovery_time": 1.5}
    assert success(ok, True) and success(ok, False)
    assert not success(ok | {"recovery_time": math.inf}, True) and success(ok | {"recovery_time": math.inf}, False)
    assert not success(ok | {"failed": 1.0}, False)
    assert not success(ok | {"status": "diverged"}, False)


@pytest.mark.parametrize("points", [1, 3])
@pytest.mark.parametrize("threshold", [0, 1, 7, 37, 99, 100])
def test_stress_search_brackets_the_largest_passing_value(points, threshold):
    s = Search("x", "v", lo=0.5, resolution=0.25, n_max=100, points=points)
    flown = 0
    while True:
        nxt = s.next_points()
        if not nxt:
            break
        for n in nxt:
            s.results[n] = n <= threshold  # passes up to the threshold
            flown += 1
        s.rounds += 1
    if threshold == 100:
        assert s.status == "above range" and s.margin == 0.5 + 100 * 0.25
    else:
        assert s.status == "bracketed" and s.bracket == (threshold, threshold + 1)
        assert s.margin == 0.5 + threshold * 0.25
    bound = 2 + points * math.ceil(math.log(100) / math.log(points + 1))
    assert flown <= bound


def test_stress_search_below_range_and_non_monotone_results():
    s = Search("x", "v", 0.0, 1.0, 10, 1)
    s.results.update({0: False, 10: False})
    assert s.status == "fails at lo" and s.margin is None and s.next_points() == []
    s = Search("x", "v", 0.0, 1.0, 10, 1)
    s.results.update({0: True, 10: False, 5: False, 2: True, 3: False, 4: True})  # a pass above a failure
    assert s.bracket == (2, 3) and s.status == "bracketed" and s.margin == 2.0


# --- flying the suite ----------------------------------------------------------------------------------
def test_bench_writes_a_scorecard_of_the_documented_schema(mini_bench):
    out, res = mini_bench
    card = read_scorecard(out)
    assert card["schema"] == SCHEMA and card["suite"]["name"] == "mini-1" and card["controller"] == "pid"
    assert len(card["cells"]) == 2 * 2 * 3 and card["flights"] == sum(c["n"] for c in card["cells"]) + sum(
        len(m["flown"]) * m["samples"] for m in card["margins"])
    for c in card["cells"]:
        lo, hi = c["success_ci"]
        assert lo <= c["success_rate"] <= hi and c["n"] == (3 if c["condition"] == "wind" else 1)
        assert c["recovery_required"] == (c["task"] == "hover" and c["condition"] == "push")
    assert card["score"]["value"] == pytest.approx(100 * np.mean([c["success_rate"] for c in card["cells"]]))
    assert card["gains"]["source"] == "default" and card["gains"]["values"]["hummingbird"]  # pid's gains, all of them
    doc = (ROOT / "docs" / "benchmark.md").read_text()
    for key in _keys(card):
        assert f"`{key}`" in doc, key  # every key of the scorecard is documented
    for m in card["margins"]:
        assert m["status"] in ("bracketed", "above range", "fails at lo")
        if m["status"] == "bracketed":
            a, b = m["bracket"]
            assert b - a == pytest.approx(m["resolution"]) and m["margin"] == a
            assert m["passing"] and m["failing"]


_NAMES = {"hummingbird", "crazyflie", "hover", "eight", "nominal", "wind", "push", "completed", "diverged",
          "control-non-finite", "output-non-finite"}


def _keys(obj, out=None):
    """Every key of the scorecard but the suite's own names (vehicles, tasks, ...) and the gains'."""
    out = set() if out is None else out
    if isinstance(obj, dict):
        for k, v in obj.items():
            if k not in _NAMES and not k.isdigit():
                out.add(k)
            if k != "values":  # gain names belong to the controller
                _keys(v, out)
    elif isinstance(obj, list):
        for v in obj:
            _keys(v, out)
    return out


def test_scores_and_intervals_are_what_the_cells_say(mini_bench):
    from fxtquad.bench.score import RMS_SCALE, replicates

    card = mini_bench[1].scorecard
    track = []
    for c in card["cells"]:
        assert len(c["outcomes"]) == len(c["rms"]) == c["n"] and c["outcomes"].count("1") == c["successes"]
        good = [r for r, o in zip(c["rms"], c["outcomes"]) if o == "1"]
        assert all(r is not None for r in good) and all(r is None for r, o in zip(c["rms"], c["outcomes"]) if o == "0")
        m = float(np.median(good)) if good else math.nan
        assert (c["tracking"]["value"] == 0.0) if not good else c["tracking"]["value"] == pytest.approx(
            1.0 / (1.0 + m / RMS_SCALE))
        track.append(c["tracking"]["value"])
        for name in ("position_rms", "control_effort", "max_tilt"):
            st = c["metrics"][name]
            if st["n"] > 1:
                assert st["median_ci"][0] <= st["median"] <= st["median_ci"][1]
                assert st["p90_ci"][0] <= st["p90"] <= st["p90_ci"][1]
    assert card["tracking_score"]["value"] == pytest.approx(100.0 * np.mean(track))
    for key in ("score", "tracking_score"):
        lo, hi = card[key]["ci"]
        assert lo <= card[key]["value"] <= hi
    # resamples depend on the suite and the cells only: two scorecards of one suite are paired
    a = replicates(card["cells"], card["suite"]["hash"])
    b = replicates(card["cells"], card["suite"]["hash"])
    assert np.array_equal(a["score"], b["score"])


def test_margin_texts_say_where_a_margin_lies_outside_the_range():
    from fxtquad.bench.score import margin_text

    m = {"status": "fails at lo", "range": [0.05, 0.5], "unit": "s", "margin": None}
    assert margin_text(m) == "below the lowest level tried (0.05 s)"
    assert margin_text(m | {"status": "above range", "margin": 0.5}) == "above the highest level tried (0.5 s)"
    assert margin_text(m | {"status": "bracketed", "margin": 0.07, "unit": "1"}) == "0.07"


def test_a_gain_set_the_law_refuses_is_a_failed_cell_not_an_aborted_scorecard(mini_file, tmp_path):
    """thrust_share = 0.3 leaves a -sat law no upward acceleration on these vehicles: every flight is
    refused, and the bench still writes a scorecard whose cells fail with the law's reason."""
    from typer.testing import CliRunner

    g = tmp_path / "g.toml"
    g.write_text("thrust_share = 0.3\n")
    r = CliRunner().invoke(app, ["bench", "run", "-c", "fxt-ibs-sat", "--gains", str(g), "--suite", str(mini_file),
                                 "-j", "1", "-q", "--out", str(tmp_path / "b")])
    assert r.exit_code == 0, r.output
    card = read_scorecard(tmp_path / "b")
    assert card["refused"] == sum(c["n"] for c in card["cells"]) and card["score"]["value"] == 0.0
    for c in card["cells"]:
        assert c["statuses"] == {"refused": c["n"]} and c["success_rate"] == 0.0
        assert "thrust_share: leaves no upward acceleration" in c["refused"]["reason"]
    assert all(m["status"] == "fails at lo" and m["text"].startswith("below the lowest level tried")
               for m in card["margins"])
    assert "were refused by the law" in (tmp_path / "b" / "scorecard.md").read_text()


def test_rerun_and_two_workers_give_the_same_scorecard_bytes(mini_bench, mini_file, tmp_path):
    out, _ = mini_bench
    first = (out / "scorecard.json").read_bytes()
    again = run_bench("pid", out, suite=str(mini_file), workers=1)  # everything stored: nothing flies
    assert again.flown == 0 and (out / "scorecard.json").read_bytes() == first
    two = run_bench("pid", tmp_path / "two", suite=str(mini_file), workers=2)
    assert two.flown > 0 and (tmp_path / "two" / "scorecard.json").read_bytes() == first


def test_a_bench_resumes_where_it_stopped(mini_bench, mini_file, tmp_path):
    import shutil

    out, _ = mini_bench
    part = tmp_path / "part"
    shutil.copytree(out, part)
    stages = sorted((part / "flights").iterdir())
    shutil.rmtree(stages[-1])  # as if killed before the last round, and in the middle of the first
    import sqlite3

    con = sqlite3.connect(stages[0] / "campaign.sqlite")
    with con:
        con.execute("DELETE FROM flights WHERE sample % 3 = 0")
    con.close()
    (part / "scorecard.json").unlink()
    res = run_bench("pid", part, suite=str(mini_file), workers=1)
    assert 0 < res.flown and (part / "scorecard.json").read_bytes() == (out / "scorecard.json").read_bytes()


def test_a_directory_of_another_bench_is_refused(mini_bench, mini_file):
    out, _ = mini_bench
    with pytest.raises(InputError, match="another controller"):
        run_bench("smc", out, suite=str(mini_file), workers=1)
    with pytest.raises(InputError, match="another quick"):
        run_bench("pid", out, suite=str(mini_file), workers=1, quick=True)


def test_replay_of_a_bracketing_flight_is_bit_for_bit(mini_bench):
    from fxtquad.bench.tools import replay

    out, res = mini_bench
    m = next(m for m in res.scorecard["margins"] if m["failing"])
    rep = replay(out, m["failing"][0])
    assert rep.stored is not None and rep.differ == []
    assert not success(rep.stored, False)


def test_a_controller_by_reference_flies_the_same_flights(mini_bench, mini_file, tmp_path):
    """Controller names go through make_controller: a ``module:attr`` reference to PID is PID."""
    ref = run_bench("fxtquad.control.pid:PID", tmp_path / "ref", suite=str(mini_file), workers=1).scorecard
    card = mini_bench[1].scorecard
    assert ref["controller"] == "fxtquad.control.pid:PID"
    assert ref["cells"] == card["cells"] and ref["margins"] == card["margins"]


def test_gains_file_and_tuned(mini_file, tmp_path):
    from fxtquad.bench.run import resolve_gains

    su = load_suite(str(mini_file))
    g = tmp_path / "g.toml"
    g.write_text("kp_xy = 1.5\n")
    got = resolve_gains(su, "pid", g)
    assert got["source"] == "file" and got["given"]["crazyflie"] == {"kp_xy": 1.5}
    assert got["values"]["crazyflie"]["kp_xy"] == 1.5 and len(got["sha256"]) == 64
    with pytest.raises(InputError, match="no tuned gains of 'paper-literal'"):  # the paper's laws have none
        resolve_gains(su, "paper-literal", "tuned")
    g.write_text("nope = 1\n")
    with pytest.raises(InputError):
        resolve_gains(su, "pid", g)


def test_compare_puts_scorecards_side_by_side_and_refuses_other_suites(mini_bench, smc_bench, tmp_path):
    import shutil

    from typer.testing import CliRunner

    out, _ = mini_bench
    other = tmp_path / "smc"
    shutil.copytree(smc_bench, other)
    r = CliRunner().invoke(app, ["bench", "compare", str(out), str(other), "--out", str(tmp_path / "cmp")])
    assert r.exit_code == 0, r.output
    md = (tmp_path / "cmp" / "compare.md").read_text()
    assert "| success score |" in md and "| tracking score |" in md and "pid" in md and "smc" in md
    got = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    (pair,) = got["pairs"]
    assert pair["a"] == "pid" and pair["b"] == "smc" and pair["overall"]["score"]["words"] in md
    a, b = (json.loads((d / "scorecard.json").read_text()) for d in (out, other))
    assert pair["overall"]["score"]["difference"] == pytest.approx(b["score"]["value"] - a["score"]["value"])
    for c, ca, cb in zip(pair["cells"], a["cells"], b["cells"]):  # the counts of the sign test, recounted
        assert c["success"]["b_only"] == sum(
            x == "0" and y == "1" for x, y in zip(ca["outcomes"], cb["outcomes"]))
        assert c["success"]["a_only"] == sum(x == "1" and y == "0" for x, y in zip(ca["outcomes"], cb["outcomes"]))
    card = json.loads((other / "scorecard.json").read_text())
    card["suite"]["hash"] = "0" * 64
    from fxtquad.bench import score as S

    for key, want in zip(("score", "tracking_score"), S.scores(card["cells"], card["suite"]["hash"])):
        card[key]["ci"] = want["ci"]  # a consistent card of another suite: its intervals are that suite's bootstrap
    (other / "scorecard.json").write_text(json.dumps(card))
    r = CliRunner().invoke(app, ["bench", "compare", str(out), str(other), "--out", str(tmp_path / "cmp2")])
    assert r.exit_code == 2 and "only scorecards of one suite compare" in r.output
    assert len(r.output.strip().splitlines()) == 1 and not (tmp_path / "cmp2").exists()


def test_cli_bad_input_is_one_line_exit_2(tmp_path):
    from typer.testing import CliRunner

    for args, what in ((["--controller", "nope"], "nope"), (["--controller", "paper-literal", "--gains", "tuned"], "tuned"),
                       (["--controller", "pid", "--suite", "nope-9"], "suite")):
        r = CliRunner().invoke(app, ["bench", "run", *args, "--out", str(tmp_path / "b")])
        assert r.exit_code == 2 and what in r.output and len(r.output.strip().splitlines()) == 1, r.output
        assert not (tmp_path / "b").exists()


def test_tuned_gains_are_each_vehicles_shipped_track_real_set(mini_file):
    """--gains tuned flies, per vehicle, the shipped set tuned on the suite's train split, and the
    scorecard says where it comes from; the leaderboard adds a tuned row where every vehicle has one."""
    from fxtquad.bench.run import TUNED_OBJECTIVE, has_tuned, resolve_gains
    from fxtquad.bench.tools import leaderboard_entries
    from fxtquad.tuning.shipped import tuned_set

    su = load_suite(str(mini_file))
    assert TUNED_OBJECTIVE == "track-real"
    if not has_tuned("pid", su.vehicles):
        pytest.skip("no shipped track-real sets in this tree (benchmarks/regenerate_tuned.py)")
    got = resolve_gains(su, "pid", "tuned")
    assert got["source"] == "tuned" and got["objective"] == "track-real"
    for v in su.vehicles:
        t = tuned_set("pid", v, "track-real")
        assert got["given"][v] == t.gains and got["provenance"][v]["budget"] == t.provenance["budget"]
        assert all(got["values"][v][k] == x for k, x in t.gains.items())
    rows = leaderboard_entries(["pid", "paper-literal"], "both", su.vehicles)
    assert rows == [("pid", None, "pid"), ("pid", "tuned", "pid@tuned"), ("paper-literal", None, "paper-literal")]
    assert leaderboard_entries(["pid"], "default", su.vehicles) == [("pid", None, "pid")]
    with pytest.raises(InputError, match="--gains"):
        leaderboard_entries(["pid"], "best", su.vehicles)


def test_leaderboard_ranks_by_score(mini_bench, smc_bench, mini_file, tmp_path):
    import shutil

    from fxtquad.bench.tools import leaderboard

    for d in (mini_bench[0], smc_bench):
        shutil.copytree(d, tmp_path / "lb" / d.name)  # benched already: the leaderboard resumes them
    md, times = leaderboard(["pid", "smc"], tmp_path / "lb", tmp_path / "leaderboard.md", suite=str(mini_file),
                            workers=1, gains="default", command="fxtquad bench leaderboard --suite mini")
    text = md.read_text()
    cards = [read_scorecard(tmp_path / "lb" / c) for c in ("pid", "smc")]
    first = max(cards, key=lambda c: (c["score"]["value"], c["tracking_score"]["value"]))["controller"]
    data = json.loads((tmp_path / "leaderboard.json").read_text())
    assert [r["controller"] for r in data["rows"]][0] == first and data["suite"]["name"] == "mini-1"
    for r in data["rows"]:
        assert set(r) >= {"controller", "gains", "score", "score_ci", "rank_interval"}
        lo, hi = r["score_ci"]
        assert lo <= r["score"] <= hi and 1 <= r["rank_interval"][0] <= r["rank"] <= r["rank_interval"][1] <= 2
    row1 = next(line for line in text.splitlines() if line.startswith(f"| {data['rows'][0]['shown']} |"))
    assert f"`{first}`" in row1 and "fxtquad bench leaderboard --suite mini" in text
    # the command, quiet (no progress bars to draw): the same ranking from the resumed benches
    from typer.testing import CliRunner

    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "-c", "smc", "--suite", str(mini_file),
                                 "--gains", "default", "-q", "-j", "1", "--root", str(tmp_path / "lb"),
                                 "--out", str(tmp_path / "again.md")])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "again.md").read_text().split("Regenerate with")[0] == text.split("Regenerate with")[0]

    # stability: the same rows under a second seed root, into ROOT/seed-S, compared by Kendall's tau
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "-c", "smc", "--suite", str(mini_file),
                                 "--gains", "default", "-q", "-j", "1", "--root", str(tmp_path / "lb"),
                                 "--out", str(tmp_path / "stab.md"), "--stability-seed", "8"])
    assert r.exit_code == 0, r.output
    st = json.loads((tmp_path / "stab.json").read_text())["stability"]
    other = json.loads((tmp_path / "lb" / "seed-8" / "leaderboard.json").read_text())
    assert other["suite"]["hash"] != data["suite"]["hash"] and st["seed_roots"] == [7, 8] and st["rows"] == 2
    ra = {r["controller"]: r["rank"] for r in data["rows"]}
    rb = {r["controller"]: r["rank"] for r in other["rows"]}
    assert st["kendall_tau"] == (1.0 if ra == rb else -1.0)  # two rows: the same order or the other
    for c in ("pid", "smc"):  # a row moved iff its rank left the other root's interval
        lo, hi = next(r["rank_interval"] for r in data["rows"] if r["controller"] == c)
        lo2, hi2 = next(r["rank_interval"] for r in other["rows"] if r["controller"] == c)
        out_of = not (lo <= rb[c] <= hi) or not (lo2 <= ra[c] <= hi2)
        assert out_of == any(m["controller"] == c for m in st["moved"])
    assert "Kendall's tau" in (tmp_path / "stab.md").read_text() and "Kendall's tau" in r.output
    # only some controllers' rows under the second root: the stability says which, on that subset alone
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "-c", "smc", "--suite", str(mini_file),
                                 "--gains", "default", "-q", "-j", "1", "--root", str(tmp_path / "lb"),
                                 "--out", str(tmp_path / "sub.md"), "--stability-seed", "8",
                                 "--stability-controller", "smc"])
    assert r.exit_code == 0, r.output
    sub = json.loads((tmp_path / "sub.json").read_text())
    assert sub["stability"]["controllers"] == ["smc"] and sub["stability"]["rows"] == 1 and len(sub["rows"]) == 2
    assert "of `smc` (the others flown under one root only" in (tmp_path / "sub.md").read_text()
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "--suite", str(mini_file), "--gains",
                                 "default", "-q", "-j", "1", "--root", str(tmp_path / "lb2"), "--out",
                                 str(tmp_path / "s.md"), "--stability-seed", "8", "--stability-controller", "smc"])
    assert r.exit_code == 2 and "--stability-controller: no row in this leaderboard for smc" in r.output
    assert not (tmp_path / "lb2").exists()
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "--suite", str(mini_file), "--gains",
                                 "default", "-q", "-j", "1", "--root", str(tmp_path / "lb2"), "--out",
                                 str(tmp_path / "s.md"), "--stability-controller", "pid"])
    assert r.exit_code == 2 and "needs --stability-seed" in r.output and not (tmp_path / "lb2").exists()
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "--suite", str(mini_file), "--gains",
                                 "default", "-q", "-j", "1", "--root", str(tmp_path / "lb"), "--out",
                                 str(tmp_path / "s.md"), "--stability-seed", "7"])
    assert r.exit_code == 2 and "--stability-seed" in r.output and "Traceback" not in r.output
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "--suite", str(mini_file), "--gains",
                                 "default", "-q", "-j", "1", "--root", str(tmp_path / "lb2"), "--out",
                                 str(tmp_path / "s.md"), "--stability-seed", "-3"])
    assert r.exit_code == 2 and "0..2^63-1" in r.output and not (tmp_path / "lb2").exists()  # before any flight
    r = CliRunner().invoke(app, ["bench", "leaderboard", "-c", "pid", "--suite", str(mini_file), "--gains",
                                 "default", "-q", "-j", "1", "--root", str(tmp_path / "lb2"), "--out",
                                 str(tmp_path / "s.md"), "--stability-seed", "8", "--stability-gains", "tuned"])
    assert r.exit_code == 2 and "--stability-gains: tuned selects none" in r.output and not (tmp_path / "lb2").exists()


def test_order_stability_counts_rows_that_leave_their_interval():
    from fxtquad.bench.ranking import order_stability

    def board(ranks, width=0):
        return {"rows": [{"controller": c, "gains": "default", "rank": k, "rank_interval": [k - width, k + width]}
                         for c, k in ranks.items()]}

    a = board({"a": 1, "b": 2, "c": 3, "d": 4})
    same = order_stability(a, board({"a": 1, "b": 2, "c": 3, "d": 4}))
    assert same["kendall_tau"] == 1.0 and same["moved"] == [] and same["met"] == {"kendall_tau": True, "moved": True}
    swap = order_stability(a, board({"a": 2, "b": 1, "c": 3, "d": 4}))
    assert swap["kendall_tau"] == pytest.approx(4 / 6)  # 5 concordant pairs, 1 discordant
    assert {m["controller"] for m in swap["moved"]} == {"a", "b"} and not swap["met"]["kendall_tau"]
    wide = order_stability(board({"a": 1, "b": 2, "c": 3, "d": 4}, width=1), board({"a": 2, "b": 1, "c": 3, "d": 4}, 1))
    assert wide["moved"] == []  # inside the intervals: not moved


CHROMIUM = Path("/usr/bin/chromium")


@pytest.mark.skipif(not CHROMIUM.exists() and not os.environ.get("FXTQUAD_REQUIRE_BROWSER"),
                    reason="needs /usr/bin/chromium (CI installs it and sets FXTQUAD_REQUIRE_BROWSER)")
def test_scorecard_html_renders_offline_in_headless_chromium(mini_bench, tmp_path):
    out, _ = mini_bench
    html = (out / "scorecard.html").read_text()
    for asset in ('src="http', "src='http", 'href="http', "<link", "<script", "@import"):
        assert asset not in html  # offline: nothing to fetch
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
           "--disable-background-networking", f"--user-data-dir={tmp_path / 'profile'}", "--dump-dom",
           "--virtual-time-budget=5000", (out / "scorecard.html").resolve().as_uri()]
    dom = subprocess.run(cmd, capture_output=True, text=True, timeout=120).stdout
    for fig in ("heat-map", "margins", "rms"):
        start = dom.index(f'<figure id="fig-{fig}"')  # the shared shell's figure anchors
        assert "<svg" in dom[start:dom.index("</figure>", start)]
    assert "<table>" in dom and "Success score" in dom


# --- process lifetime ---------------------------------------------------------------------------------
def _children(pid: int) -> set:
    out = set()
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                fields = (p / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:  # its parent
                out.add(int(p.name))
    return out


def _descendants(pid: int) -> set:
    seen, todo = set(), [pid]
    while todo:
        kids = _children(todo.pop())
        todo += list(kids - seen)
        seen |= kids
    return seen


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _lifeline() -> bool:
    try:
        import fxtquad.lifeline  # noqa: F401  (the campaign runner's parent-death rules)
    except ImportError:
        return False
    return True


@pytest.mark.skipif(sys.platform != "linux", reason="parent-death signal: Linux")
@pytest.mark.xfail(not _lifeline(), reason="the campaign runner's workers outlive their parent until "
                   "fxtquad.lifeline is in", strict=True)
def test_sigkill_of_bench_run_leaves_no_process_and_the_bench_resumes(mini_bench, mini_file, tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen([sys.executable, "-m", "fxtquad.cli", "bench", "run", "-c", "pid", "--suite",
                             str(mini_file), "--out", str(tmp_path / "b"), "-j", "2", "-q"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    kids: set = set()
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(kids) < 3 and proc.poll() is None:
        kids |= _descendants(proc.pid)
        time.sleep(0.05)
    assert proc.poll() is None and kids, "the bench ended before its workers started"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.1)
    left = [k for k in kids if _alive(k)]
    for k in left:  # leave nothing behind whatever the verdict
        os.kill(k, signal.SIGKILL)
    assert not left, f"{len(left)} of {len(kids)} child processes outlived a SIGKILL of `fxtquad bench run`"
    run_bench("pid", tmp_path / "b", suite=str(mini_file), workers=1)  # the same command again resumes it
    assert (tmp_path / "b" / "scorecard.json").read_bytes() == (mini_bench[0] / "scorecard.json").read_bytes()


from test_campaign import dask_cluster  # noqa: E402,F401  (the campaign tests' real Dask cluster)


@pytest.mark.slow
def test_dask_gives_the_same_scorecard_bytes(mini_bench, mini_file, dask_cluster, tmp_path):
    """The bench on a real Dask cluster (a scheduler and two workers on 127.0.0.1)."""
    res = run_bench("pid", tmp_path / "dask", suite=str(mini_file), dask=dask_cluster)
    assert res.flown > 0
    assert (tmp_path / "dask" / "scorecard.json").read_bytes() == (mini_bench[0] / "scorecard.json").read_bytes()


#: The digests of the presets each shipped suite flies (Suite.vehicles_digest). A preset edited in the
#: package flies other vehicles under the same suite hash: give the suite a new version instead.
VEHICLES_DIGESTS = {"fxtquad-1": "fc3b0b39a283779e195071d2b8823a9bc75525cbc0d294eb967654c79ea27615",
                    "fxtquad-2": "b8e9a47f17dcfa89178cf88e0293fa21aea5ebe8e8eee2408dadca26eb3d5dfa"}


@pytest.mark.parametrize("name", sorted(VEHICLES_DIGESTS))
def test_a_shipped_suite_flies_the_vehicles_it_was_versioned_with(name):
    from fxtquad.scenario.suite import load_suite

    assert load_suite(name).vehicles_digest == VEHICLES_DIGESTS[name], (
        f"a preset {name} flies changed: the suite's scorecards would rank other vehicles under one hash; "
        "give the suite a new version (a new file and name)")


def test_the_vehicles_digest_moves_with_a_preset_number(monkeypatch):
    import dataclasses

    from fxtquad.plant import vehicle
    from fxtquad.scenario.suite import load_suite

    fresh = lambda: dataclasses.replace(load_suite("fxtquad-2")).vehicles_digest  # noqa: E731 (a new object: no cached digest)
    before = fresh()
    p = vehicle.PRESETS["hummingbird"]
    monkeypatch.setitem(vehicle.PRESETS, "hummingbird", p.model_copy(update={"m": p.m * (1 + 1e-12)}))
    assert fresh() != before
