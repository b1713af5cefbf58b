"""The third hardening pass: user laws that fail, outputs into the cwd, tampered scorecards, gym
actions, early Ctrl-C, plugin imports that exit, worker caps, events after the end.

Each class of defect has a test of the class (property-based where the input space allows) and
the hostile cases that found it are kept in tests/data/hardening3_cases.toml, run one by one
below (``test_hostile_cli_case``, ``test_hostile_gym_case``). The contract for every case: exit
0 with a status (and a ``warning:`` line for what the user should know), or exit 2 with exactly
one line on stderr naming the field, no traceback and nothing written.
"""

from __future__ import annotations

import ast
import copy
import json
import keyword
import math
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import fxtquad
from fxtquad.cli import app
from fxtquad.errors import InputError

from test_campaign_hardening import refused  # the one-line refusal, as every hardening test checks it

ROOT = Path(__file__).resolve().parents[1]
CASES = tomllib.loads((ROOT / "tests" / "data" / "hardening3_cases.toml").read_text())
FXTQUAD = Path(sys.executable).with_name("fxtquad")
runner = CliRunner()
FAST = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def _lay_files(where: Path) -> None:
    for name, text in CASES["files"].items():
        (where / name).write_text(text)


def _listing(where: Path) -> set:
    return {str(p.relative_to(where)) for p in where.rglob("*") if "__pycache__" not in p.parts}


# a small suite for the bench cases (one vehicle, two tasks, a one-sample condition, one stress test)
MINI = {
    "suite": {"name": "mini-h3", "version": 1, "seed": 11},
    "set": {"scenario.dt": 0.002, "output.log_every": 5},
    "vehicles": {"crazyflie": {"vehicle.preset": "crazyflie"}},
    "tasks": {"hover": {"recovery": True, "set": {"scenario.duration": 0.6, "reference": {"kind": "hover"}},
                        "test": {"reference.position": [0.0, 0.0, 1.0]}},
              "step": {"set": {"scenario.duration": 0.6, "reference": {"kind": "hover"}},
                       "test": {"reference.position": [0.2, 0.0, 1.0]}}},
    "conditions": {"nominal": {},
                   "push": {"event": True, "samples": 2, "set": {
                       "disturbance.force": {"kind": "step", "start": 0.2, "value": {"times_weight": [0.1, 0.0, 0.0]}}}}},
    "stress": {"push": {"task": "hover", "quantity": "force step / weight", "unit": "1", "lo": 0.0, "hi": 4.0,
                        "resolution": 1.0, "quick_resolution": 2.0, "points": 1, "samples": 2, "event": False,
                        "set": {"disturbance.force": {"kind": "step", "start": 0.2,
                                                      "value": {"times_weight": ["@value", 0.0, 0.0]}}}}},
}


@pytest.fixture(scope="module")
def mini_suite(tmp_path_factory):
    import tomli_w

    p = tmp_path_factory.mktemp("suite") / "mini-h3.toml"
    p.write_text(tomli_w.dumps(MINI))
    return p


@pytest.fixture(scope="module")
def bench_dir(mini_suite, tmp_path_factory):
    """A bench directory that has flown nothing yet: its bench.json only (what replay reads first)."""
    from fxtquad.bench.run import BENCH_FILE, plan_bench

    d = tmp_path_factory.mktemp("bench") / "pid"
    plan = plan_bench("pid", d, suite=str(mini_suite))
    d.mkdir()
    (d / BENCH_FILE).write_text(json.dumps(plan.spec, indent=1, sort_keys=True) + "\n")
    return d


# ================================================================== the regression file
@pytest.mark.parametrize("case", CASES["cli"], ids=[c["name"] for c in CASES["cli"]])
def test_hostile_cli_case(case, tmp_path, monkeypatch, request):
    work = tmp_path / "cwd"
    work.mkdir()
    _lay_files(work)
    monkeypatch.chdir(work)
    monkeypatch.syspath_prepend(str(work))
    before = _listing(work)
    fill = {"home": str(Path.home())}
    if any("{bench}" in a for a in case["args"]):
        fill["bench"] = str(request.getfixturevalue("bench_dir"))
    args = [a.format(**fill) for a in case["args"]]
    res = invoke(*args)
    if case["exit"] == 2:
        refused(res, case.get("field"), case.get("words", ()))
        assert _listing(work) == before, "a refused command wrote into the current directory"
        return
    assert res.exit_code == 0, (res.exit_code, res.output, res.exception)
    assert "Traceback" not in res.output
    lines = res.stderr.splitlines()
    assert all(line.startswith("warning: ") and line.isprintable() for line in lines), res.stderr
    for want in case.get("stderr_has", ()):
        assert sum(want in line for line in lines) == 1, (want, res.stderr)
    if "status" in case:
        meta = json.loads((work / "out" / "metrics.json").read_text())
        assert meta["status"] == case["status"]
        assert res.stdout.startswith(f"{case['status']}: ")
        for want in case.get("stderr_has", ()):  # every warning is in metrics.json too
            assert any(want in m for m in [meta["message"], *meta["warnings"]]), (want, meta)


def _gym_env(kind):
    import gymnasium as gym

    import fxtquad.envs  # noqa: F401 - registers the ids
    from fxtquad.envs.env import QuadVectorEnv

    if kind == "single":
        env = gym.make("fxtquad/Hover-v0").unwrapped
        env.reset(seed=0)
        return env
    env = QuadVectorEnv(2)
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("case", CASES["gym"], ids=[f"{c['env']}-{c['call']}-{c['value']}" for c in CASES["gym"]])
def test_hostile_gym_case(case):
    env = _gym_env(case["env"])
    value = eval(case["value"], {"np": np})  # noqa: S307 - the test's own data file
    call = {"step": lambda: env.step(value),
            "reset_seed": lambda: env.reset(seed=value),
            "reset_mask": lambda: env.reset(options={"reset_mask": value})}[case["call"]]
    if case.get("ok"):
        call()
        return
    with pytest.raises(InputError) as err:
        call()
    assert "\n" not in str(err.value) and str(err.value).split(":")[0] in ("action", "actions", "seed",
                                                                          "options.reset_mask")


def test_the_regression_file_covers_every_class():
    classes = {c["class"] for c in CASES["cli"]} | ({8} if CASES["gym"] else set())
    assert classes >= {1, 2, 5, 6, 7, 8, 10}  # 3, 4 and 9 need a process or a bench: their own tests below


# ================================================================== 1. a user's law that fails
LAWS = {"raise": "raise RuntimeError('law failed')", "none": "return None", "short": "return u[:2], dxc, aux",
        "long": "return np.append(u, 1.0), dxc, aux", "nan-list": "return [1.0, 2.0], dxc, aux",
        "zero-div": "return 1 / 0", "key": "return {}['k']", "tuple1": "return (u,)"}


@FAST
@given(kind=st.sampled_from(sorted(LAWS)), at=st.integers(1, 40), python=st.booleans())
def test_a_law_that_fails_at_any_step_ends_the_flight_with_controller_error(kind, at, python):
    """Whatever a Python law does wrong after its first call, the flight ends at that step with
    status controller-error and the exception's type in its one-line message."""
    from fxtquad.control import PythonController

    src = ("def law(self, t, x, xc, r, vehicle):\n"
           "    u, dxc, aux = np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)\n"
           f"    if t >= {at} * 0.01 - 1e-9:\n        {LAWS[kind]}\n    return u, dxc, aux\n")
    ns = {"np": np}
    exec(src, ns)  # noqa: S102 - a law made up by the test
    Law = type("Failing", (PythonController,), {"name": "failing", "law": ns["law"]})
    sc = fxtquad.load_scenario("hover").with_changes(scenario={"duration": 0.5})
    res = fxtquad.simulate(sc, Law(), python=python)
    assert res.status == fxtquad.Status.CONTROLLER_ERROR, res.message
    assert res.fail_time == pytest.approx(at * 0.01)
    assert res.message.startswith(f"controller failed at t = {res.fail_time:.6g} s: ") and res.message.isprintable()
    assert res.t[-1] <= res.fail_time + 1e-12  # the series stops there


def test_a_ctrl_c_inside_a_python_law_is_still_a_ctrl_c():
    from fxtquad.control import PythonController

    class Interrupted(PythonController):
        name = "interrupted"

        def law(self, t, x, xc, r, vehicle):
            if t >= 0.1:
                raise KeyboardInterrupt
            return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)

    sc = fxtquad.load_scenario("hover").with_changes(scenario={"duration": 0.3})
    for python in (False, True):
        with pytest.raises(KeyboardInterrupt):
            fxtquad.simulate(sc, Interrupted(), python=python)


def test_campaign_tune_and_bench_record_a_failing_law_as_a_failed_flight(tmp_path, monkeypatch, mini_suite):
    _lay_files(tmp_path)
    monkeypatch.chdir(tmp_path)
    monkeypatch.syspath_prepend(str(tmp_path))
    # a campaign
    (tmp_path / "c.toml").write_text('[campaign]\nname = "h3"\nbase = "hover"\ncontrollers = ["h3laws:RaisesMid"]\n'
                                     'samples = 2\n[set]\n"scenario.duration" = 0.8\n')
    res = invoke("campaign", "run", "c.toml", "--out", "camp", "-j", "1", "-q", "--no-report")
    assert res.exit_code == 0, res.output
    import sqlite3

    con = sqlite3.connect(tmp_path / "camp" / "campaign.sqlite")
    assert [r[0] for r in con.execute("SELECT status FROM flights")] == ["controller-error"] * 2
    con.close()
    # a bench: every cell's flights failed, the score is 0
    from fxtquad.bench.run import run_bench

    card = run_bench("h3laws:RaisesMid", tmp_path / "bench", suite=str(mini_suite), workers=1).scorecard
    assert card["score"]["value"] == 0.0
    assert all(set(c["statuses"]) == {"controller-error"} for c in card["cells"])
    # a tune: every flight of every trial failed, charged at least the objective's failure cost
    import tomli_w

    (tmp_path / "h3tune.py").write_text(
        "import numpy as np\nfrom fxtquad.control import PythonController\nfrom fxtquad.control.pid import PIDGains\n\n\n"
        "class RaisesMidTunable(PythonController):\n    name = 'raises-mid-tunable'\n    gains_class = PIDGains\n\n"
        "    def __init__(self, gains=None):\n        self.gains = self.make_gains(gains)\n\n"
        "    def law(self, t, x, xc, r, vehicle):\n        if t >= 0.3:\n"
        "            raise RuntimeError('the tuned law gave up')\n"
        "        return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0), np.zeros(2)\n")
    hover = {"base": "hover", "set": {"scenario.duration": 0.5}}
    (tmp_path / "obj.toml").write_text(tomli_w.dumps({
        "objective": {"name": "h3", "controllers": ["pid"], "cost": "position_rms", "aggregate": "mean",
                      "failure_cost": 10.0},
        "train": {"seed": 1, "flights": [hover]},
        "test": {"seed": 2, "flights": [{"base": "hover", "set": {"scenario.duration": 0.6}}]}}))
    res = invoke("tune", "-c", "h3tune:RaisesMidTunable", "--objective", "obj.toml", "--budget", "2", "--out", "tune",
                 "-j", "1", "-q")
    assert res.exit_code == 0 and "Traceback" not in res.output, res.output
    import re

    costs = [float(c) for c in re.findall(r"(?:train|test) ([0-9.e+]+) -> ([0-9.e+]+)", res.stdout)[0] +
             re.findall(r"test ([0-9.e+]+) -> ([0-9.e+]+)", res.stdout)[0]]
    assert len(costs) == 4 and min(costs) >= 10.0, res.stdout  # failed flights: at least the failure cost


# ================================================================== 2. outputs into the cwd
WRITERS = [
    ["run", "-s", "short.toml", "--out"],
    ["tune", "-c", "pid", "--objective", "track-ideal", "--budget", "2", "--out"],
    ["bench", "run", "-c", "pid", "--quick", "--out"],
    ["bench", "leaderboard", "-c", "pid", "--quick", "-o", "lb.md", "--root"],
    ["campaign", "run", "robustness", "-q", "--out"],
    ["new-controller", "my-pd", "--out"],
    ["export-c", "-c", "pid", "--out"],
    ["reproduce", "--out"],
    ["compare", "a", "b", "--out"],
    ["bench", "compare", "a", "b", "--out"],
]


@settings(max_examples=30, deadline=None)
@given(cmd=st.sampled_from(WRITERS), out=st.sampled_from(["", " ", ".", "./", "..", "./.", "{cwd}", "{home}", "{root}"]))
def test_every_command_that_writes_a_directory_refuses_the_cwd_before_any_work(cmd, out, tmp_path_factory):
    work = tmp_path_factory.mktemp("cwd")
    _lay_files(work)
    old = os.getcwd()
    os.chdir(work)
    try:
        before = _listing(work)
        t0 = time.perf_counter()
        res = invoke(*cmd, out.format(cwd=work, home=Path.home(), root="/"))
        # (compare's run directories do not exist here: its refusal may name them instead)
        refused(res, None if "compare" in cmd else "--root" if cmd[-1] == "--root" else "--out")
        assert time.perf_counter() - t0 < 10.0  # before any work (a leaderboard took 16 s to refuse)
        assert _listing(work) == before
    finally:
        os.chdir(old)


# ================================================================== 3. Ctrl-C early in bench run
def _interrupt_at(args, delay, cwd):
    env = {k: v for k, v in os.environ.items() if k != "COLUMNS"}
    p = subprocess.Popen([str(FXTQUAD), *args], cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, start_new_session=True)
    time.sleep(delay)
    try:
        os.killpg(p.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    except ProcessLookupError:
        pass
    out, err = p.communicate(timeout=180)
    return p.returncode, out, err


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="process groups as on Linux")
@pytest.mark.parametrize("delay", [0.4, 1.3, *(pytest.param(d, marks=pytest.mark.slow) for d in (0.15, 0.8, 2.5))])
def test_ctrl_c_in_the_first_seconds_of_bench_run_is_quiet(tmp_path, mini_suite, delay):
    code, out, err = _interrupt_at(["bench", "run", "-c", "pid", "--suite", str(mini_suite), "-o", "b", "-j", "2",
                                    "-q"], delay, tmp_path)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert len(err.splitlines()) <= 1, err
    if code != 0:  # interrupted (a finished bench exits 0)
        assert code == 130, (code, err)
        assert not (tmp_path / "b" / "scorecard.json").exists()  # nothing half-written


def test_workers_forked_while_ctrl_c_arrives_do_not_print_tracebacks(tmp_path):
    """fork_map forks its pool with Ctrl-C deferred: a worker cannot die of it before its initializer."""
    script = tmp_path / "fm.py"
    script.write_text(
        "import signal, sys, time\nfrom fxtquad import lifeline\nfrom fxtquad._parallel import fork_map\n"
        # a shell starts a command with Ctrl-C's default; an xdist worker may start it with SIGINT ignored
        # (inherited across exec, seen in a clean-clone CI run), which would make this script deaf to it
        "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
        "def f(i):\n    time.sleep(2.0)\n    return i\n"  # long enough that a loaded machine's pgrep finds a worker in time
        "try:\n    fork_map(f, range(6), workers=3)\nexcept KeyboardInterrupt:\n    sys.exit(130)\n")
    for delay in (0.0, 0.001, 0.003, 0.01):
        p = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
        t0 = time.time()
        while time.time() - t0 < 60 and not subprocess.run(["pgrep", "-P", str(p.pid)], capture_output=True).stdout:
            time.sleep(0.0005)
        time.sleep(delay)
        os.killpg(p.pid, signal.SIGINT)
        _, err = p.communicate(timeout=60)
        assert p.returncode == 130 and "Traceback" not in err, (delay, err)


# ================================================================== 4. scorecards as given
def _synthetic_card(suite, seed: int):
    """A scorecard made by the bench's own function from made-up rows (no flight): what
    ``bench run`` writes for rows like these."""
    from fxtquad.bench import score as S
    from fxtquad.bench.run import SPLIT, scorecard
    from fxtquad.bench.stress import searches
    from fxtquad.jsonsafe import json_safe

    rng = np.random.default_rng(seed)
    vehicles = list(suite.vehicles)
    cells = suite.jobs(SPLIT, "pid")

    def row():
        ok = rng.random() < 0.6
        r = {"status": "completed" if ok or rng.random() < 0.5 else rng.choice(["diverged", "controller-error"]),
             "failed": 0.0 if ok else float(rng.random() < 0.5)}
        for m in S.METRICS:
            r[m] = float(rng.exponential()) if rng.random() < 0.9 else math.nan
        return r

    rows = {j.id: row() for j in cells}
    found = searches(suite, vehicles, False)
    for s in found:
        limit = int(rng.integers(-1, s.n_max + 2))  # passes up to this grid index
        while s.next_points():
            for n in s.next_points():
                s.results[n] = n <= limit
                for j in suite.stress_jobs(s.stress, s.vehicle, s.value(n), "pid"):
                    rows[j.id] = {**row(), "status": "completed", "failed": 0.0 if n <= limit else 1.0,
                                  "recovery_time": 0.1}
            s.rounds += 1
    gains = {"source": "default", "given": {v: None for v in vehicles}}
    card = scorecard(suite, "pid", gains, False, vehicles, cells, found, rows)
    return json.loads(json.dumps(json_safe(card), allow_nan=False))


def _leaves(obj, path=()):
    """Every numeric leaf of the card outside what is copied from the suite (its derived numbers)."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            if path == () and k in ("suite", "gains", "fxtquad_version", "schema"):
                continue
            yield from _leaves(v, path + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _leaves(v, path + (i,))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        # not the suite's facts a margin repeats (its grid, samples), the search's record itself, or
        # the metric statistics of rows the card does not hold: those cannot be recomputed from it
        if not {"flown", "samples", "rounds", "range", "resolution", "metrics"} & set(path):
            yield path


def _set(card, path, value):
    for p in path[:-1]:
        card = card[p]
    card[path[-1]] = value


def test_a_scorecard_the_bench_writes_is_consistent(mini_suite):
    from fxtquad.bench.consistency import check_scorecard
    from fxtquad.bench.suite import load_suite

    su = load_suite(str(mini_suite))
    for seed in range(20):
        check_scorecard(_synthetic_card(su, seed))


@FAST
@given(seed=st.integers(0, 50), pick=st.integers(0, 10_000), how=st.sampled_from(["+1", "x1.5", "99.9", "7.0", "-1"]))
def test_a_scorecard_with_any_derived_number_edited_is_refused(mini_suite, seed, pick, how):
    """Whatever derived number of a scorecard is edited (the score, a rate, a count, an interval,
    a pooled rate, a margin), the check refuses it in one line."""
    from fxtquad.bench.consistency import check_scorecard
    from fxtquad.bench.suite import load_suite

    card = _synthetic_card(load_suite(str(mini_suite)), seed)
    paths = [p for p in _leaves(card) if p[0] not in ("flights",)]  # flights is a lower bound
    path = paths[pick % len(paths)]
    obj = card
    for p in path:
        obj = obj[p]
    new = {"+1": obj + 1, "x1.5": obj * 1.5 if obj else 0.5, "99.9": 99.9, "7.0": 7.0, "-1": -1}[how]
    if new == obj:
        return
    bad = copy.deepcopy(card)
    _set(bad, path, new)
    with pytest.raises(InputError) as err:
        check_scorecard(bad, "scorecard.json")
    assert "\n" not in str(err.value) and str(err.value).startswith("bench: scorecard.json is not")


def test_bench_compare_refuses_an_edited_scorecard_in_one_line(mini_suite, tmp_path):
    from fxtquad.bench.run import BENCH_FILE, SCORECARD
    from fxtquad.bench.suite import load_suite

    su = load_suite(str(mini_suite))
    for name, seed in (("a", 1), ("b", 2)):
        (tmp_path / name).mkdir()
        (tmp_path / name / SCORECARD).write_text(json.dumps(_synthetic_card(su, seed)))
        (tmp_path / name / BENCH_FILE).write_text("{}")
    card = json.loads((tmp_path / "b" / SCORECARD).read_text())
    card["score"]["value"] = 99.9  # the red team's edit
    (tmp_path / "b" / SCORECARD).write_text(json.dumps(card))
    refused(invoke("bench", "compare", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "cmp"), "bench",
            ("score.value = 99.9",))
    c = card["cells"][0]
    card["score"]["value"] = _synthetic_card(su, 2)["score"]["value"]
    c["successes"], c["success_rate"] = c["n"] + 3, 7.0  # successes > n, a rate of 7
    (tmp_path / "b" / SCORECARD).write_text(json.dumps(card))
    refused(invoke("bench", "compare", tmp_path / "a", tmp_path / "b", "--out", tmp_path / "cmp"), "bench",
            ("successes",))
    assert not (tmp_path / "cmp").exists()


# ================================================================== 5. replay ids
@FAST
@given(data=st.data())
def test_only_flights_of_the_suite_are_ids(mini_suite, data):
    """Every id the suite writes is accepted; an id changed in its sample, value or spelling is
    accepted only when the suite writes that id too."""
    from fxtquad.bench.ids import suite_job
    from fxtquad.bench.suite import load_suite

    su = load_suite(str(mini_suite))
    valid = {j.id for split in ("test", "train") for j in su.jobs(split, "pid")}
    for s in su.stress.values():
        for res in (s.resolution, s.quick_resolution):
            n_max = int(math.floor((s.hi - s.lo) / res + 1e-9))
            for n in range(n_max + 1):
                for split in ("test", "train"):
                    valid |= {j.id for j in su.stress_jobs(s.name, "crazyflie", s.lo + n * res, "pid", split=split)}
    base = data.draw(st.sampled_from(sorted(valid)))
    assert suite_job(su, base, "pid").id == base
    parts = base.split("/")
    i = data.draw(st.integers(0, len(parts) - 1))
    parts[i] = data.draw(st.one_of(st.integers(-3, 12).map(str), st.sampled_from(["00", "01", "1.0", "2.5", "1e0",
                                                                                   "nan", "inf", "-0", "x"]),
                                   st.floats(-1, 9, allow_nan=False).map(repr)))
    cand = "/".join(parts)
    if cand in valid:
        assert suite_job(su, cand, "pid").id == cand
    else:
        with pytest.raises(InputError) as err:
            suite_job(su, cand, "pid")
        assert str(err.value).startswith("sample: ") and "\n" not in str(err.value)


def test_a_valid_id_the_bench_did_not_fly_says_so(bench_dir, tmp_path):
    res = invoke("bench", "replay", bench_dir, "--sample", "train/hover/crazyflie/nominal/0", "-o", tmp_path / "r")
    assert res.exit_code == 0, res.output
    assert "is a flight of the suite that this bench did not fly (it is a train-split flight" in res.stdout
    res = invoke("bench", "replay", bench_dir, "--sample", "test/stress/push/crazyflie/3.0/1", "-o", tmp_path / "s")
    assert res.exit_code == 0 and "did not fly (" in res.stdout, res.output


# ================================================================== 6. new-controller names
NAME_CHARS = st.text(alphabet="abcdefghijklmnopqrstuvwxyz0123456789-_A .", min_size=0, max_size=14)


@FAST
@given(name=st.one_of(NAME_CHARS, st.sampled_from(sorted(keyword.kwlist + keyword.softkwlist)),
                      st.sampled_from(["os", "sys", "json", "numpy", "fxtquad", "kernel", "layout", "wrap", "pid",
                                       "my-pd", "a-1", "class-law", "def1"])))
def test_every_accepted_name_makes_a_package_that_parses_and_imports_its_own_names(name):
    from fxtquad.control.template import package_files

    try:
        files = package_files(name)
    except InputError as err:
        assert "\n" not in str(err) and str(err).startswith("new-controller: ")
        return
    pkg = name.replace("-", "_")
    assert pkg.isidentifier() and not keyword.iskeyword(pkg) and not keyword.issoftkeyword(pkg)
    assert pkg not in sys.stdlib_module_names
    for rel, text in files.items():
        if rel.endswith(".py"):
            tree = ast.parse(text, rel)  # `def class(...)` would not parse
            if rel == f"src/{pkg}/law.py":
                top = [n for n in tree.body if isinstance(n, ast.FunctionDef)]
                assert [f.name for f in top] == [pkg]


@pytest.mark.slow  # a venv and a build from the registry: ~30-100 s
def test_the_generated_package_installs_with_a_new_venvs_own_pip_and_setuptools(tmp_path):
    """Python 3.11's venv bundles pip 23.2 and setuptools 65.5: a user's `pip install` of the package
    (build isolation, pip not upgraded) builds it with that very setuptools (pinned to the bundled
    wheel; only `wheel`, which setuptools 65 asks for, comes from the registry). With the old
    requirement (setuptools >= 77) this resolution is impossible."""
    import ensurepip

    bundled = Path(ensurepip.__file__).parent / "_bundled"
    wheels = sorted(bundled.glob("setuptools-*.whl"))
    if not wheels:
        pytest.skip("this Python bundles no setuptools wheel")
    from fxtquad.control.template import SETUPTOOLS, write_package

    version = wheels[-1].name.split("-")[1]
    write_package("h3-pd", tmp_path / "pkg")
    assert f'requires = ["{SETUPTOOLS}"]' in (tmp_path / "pkg" / "pyproject.toml").read_text()
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, capture_output=True)
    py = venv / "bin" / "python"
    (tmp_path / "pin.txt").write_text(f"setuptools=={version}\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PIP_")}
    env.update(PIP_CONFIG_FILE=os.devnull, PIP_CONSTRAINT=str(tmp_path / "pin.txt"), PIP_FIND_LINKS=str(bundled),
               PIP_DISABLE_PIP_VERSION_CHECK="1")
    done = subprocess.run([str(py), "-m", "pip", "install", "--no-deps", str(tmp_path / "pkg")], capture_output=True,
                          text=True, env=env, timeout=600)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    eps = subprocess.run([str(py), "-c", "from importlib.metadata import entry_points; "
                          "print([e.value for e in entry_points(group='fxtquad.controllers')])"],
                         capture_output=True, text=True, check=True).stdout
    assert "h3_pd.law:h3_pd" in eps


# ================================================================== 7. imports that end the process
@pytest.mark.parametrize("body, words", [("import os\nos._exit(0)\n", "exit status 0"),
                                         ("import os\nos._exit(3)\n", "exit status 3"),
                                         ("import os\nos.abort()\n", "signal 6")])
def test_probe_import_reports_a_module_that_ends_its_process(tmp_path, monkeypatch, body, words):
    from fxtquad.control.plugins import probe_import

    (tmp_path / "ender.py").write_text(body)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(InputError, match=words):
        probe_import("ender:X")
    (tmp_path / "fine.py").write_text("X = 1\n")
    probe_import("fine:X")  # an import that returns passes
    (tmp_path / "raises.py").write_text("raise ImportError('nope')\n")
    probe_import("raises:X")  # left to the real import, which names the exception


def test_os_exit_in_another_thread_during_an_import_still_exits(tmp_path):
    """The import guard refuses os._exit only for the importing thread (a worker's watchdog exits)."""
    from fxtquad.control.plugins import user_import
    from fxtquad.lifeline import ExitRefused

    (tmp_path / "h3_threads.py").write_text(
        "import os, threading\nseen = []\n"
        "t = threading.Thread(target=lambda: seen.append(os._exit is not None))\nt.start(); t.join()\n"
        "os._exit(5)\n")
    sys.path.insert(0, str(tmp_path))
    try:
        with pytest.raises(ExitRefused, match=r"os._exit\(5\)"):
            user_import("h3_threads")
    finally:
        sys.path.remove(str(tmp_path))
    assert os._exit.__name__ == "_exit"  # the guard is gone after the import


# ================================================================== 8. gym actions
@settings(max_examples=80, deadline=None)
@given(shape=st.lists(st.integers(0, 5), min_size=0, max_size=3).map(tuple),
       dtype=st.sampled_from(["float64", "float32", "float16", "int64", "int8", "uint8", "bool", "complex128",
                              "object", "U3"]))
def test_an_action_is_accepted_only_with_the_spaces_shape_and_a_real_dtype(shape, dtype):
    from fxtquad.envs.env import check_action

    a = np.zeros(shape, dtype=dtype)
    ok = shape == (4,) and np.dtype(dtype).kind in "fiu"
    if ok:
        assert np.array_equal(check_action(a, (4,)), a)
    else:
        with pytest.raises(InputError, match=r"^action: "):
            check_action(a, (4,))


def test_an_accepted_action_flies_as_the_same_float64_action():
    env_a, env_b = _gym_env("single"), _gym_env("single")
    for i in range(5):
        act = np.array([0.1, -0.2, 0.3, 0.05 * i])
        oa = env_a.step(act.astype(np.float32))
        ob = env_b.step(act.astype(np.float32).astype(np.float64).tolist())  # a list: the same numbers
        np.testing.assert_array_equal(oa[0], ob[0])


def test_numpy_integer_seeds_give_the_int_seeds_episode():
    env = _gym_env("single")
    a = env.reset(seed=np.int64(7))[0]
    b = env.reset(seed=7)[0]
    np.testing.assert_array_equal(a, b)
    vec = _gym_env("vector")
    np.testing.assert_array_equal(vec.reset(seed=np.uint16(7))[0], vec.reset(seed=[7, 8])[0])


# ================================================================== 9. worker caps
@settings(max_examples=200, deadline=None)
@given(requested=st.one_of(st.none(), st.integers(1, 10**6)), jobs=st.one_of(st.none(), st.integers(0, 10**4)))
def test_local_workers_never_exceed_the_cores_or_the_jobs(requested, jobs):
    from fxtquad._parallel import capped_note, cores, local_workers

    n = local_workers(requested, jobs)
    assert 1 <= n <= cores()
    if requested:
        assert n <= requested
    if jobs:
        assert n <= jobs
    if requested and requested > cores():
        assert f"-j {requested}: {cores()} worker processes" in capped_note(requested)
    else:
        assert capped_note(requested) is None


def test_bench_run_j_1000_starts_no_more_workers_than_cores_and_says_so(tmp_path, mini_suite, monkeypatch):
    from fxtquad import lifeline
    from fxtquad._parallel import cores

    sizes = []
    real = lifeline.process_pool

    def spy(workers, preload=()):
        sizes.append(workers)
        return real(workers, preload)

    monkeypatch.setattr("fxtquad.campaign.runner.process_pool", spy)
    res = invoke("bench", "run", "-c", "pid", "--suite", mini_suite, "-o", tmp_path / "b", "-j", "1000", "-q")
    assert res.exit_code == 0, res.output
    assert res.stderr.splitlines() == [f"note: -j 1000: {cores()} worker processes (the cores this process may "
                                       "run on; more would only share them)"]
    assert sizes and max(sizes) <= cores()


# ================================================================== 10. events after the end
@FAST
@given(duration=st.sampled_from([0.5, 1.0, 2.0]), fault=st.floats(0.0, 3.0), payload=st.floats(0.0, 3.0),
       delay=st.sampled_from([0.0, 0.01, 0.5, 1.0, 2.0, 4.0]))
def test_an_event_is_warned_exactly_when_the_flight_ends_before_it(duration, fault, payload, delay):
    from fxtquad.scenario.late import late_events

    sc = fxtquad.load_scenario("hover").with_changes(
        scenario={"duration": duration}, faults={"motors": [2], "efficiency": 0.7, "start": fault},
        payload={"mass": 0.05, "start": payload}, actuators={"delay": delay})
    got = late_events(sc)
    end = sc.n_steps * sc.scenario.dt
    assert any(w.startswith("faults.start") for w in got) == (fault >= end)
    assert any(w.startswith("payload.start") for w in got) == (payload >= end)
    assert any(w.startswith("actuators.delay") for w in got) == (delay > 0 and delay >= end)
    assert all(w.isprintable() for w in got)
