"""A controller of one's own, first class: registration, plugins, references, the compiled path for
Python laws, C export, the package template.

Plugins are "installed" the way pip leaves them: a ``NAME.dist-info`` directory with
``METADATA`` and ``entry_points.txt`` on ``sys.path`` (importlib.metadata finds it there).
The laws live in ``tests/userlaws.py``, importable as ``userlaws:<name>`` by these tests and by
the campaign's worker processes.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import pickle
import sys
import tomllib
import warnings

import numpy as np
import pytest
from typer.testing import CliRunner

import fxtquad
import userlaws
from fxtquad.cli import app
from fxtquad.control import REGISTRY, PluginWarning, builtin_names, layout, make_controller, names_where, register, resolve
from fxtquad.errors import InputError
from fxtquad.plant import PAPER

runner = CliRunner()
SHORT = fxtquad.load_scenario("spiral").with_changes(scenario={"duration": 1.0})


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(autouse=True)
def _clean_registry():
    """Every test starts and ends with the built-ins only (and plugins found afresh)."""
    REGISTRY.reset_plugins()
    yield
    REGISTRY.reset_plugins()


@pytest.fixture
def install(install_dist):
    """``install(dist, {name: "module:attr"}, modules={file: text})``: a distribution with controller entry points."""
    return lambda dist, entries, modules=None: install_dist(dist, {"fxtquad.controllers": entries}, modules)


# --- registration ------------------------------------------------------------------------------
def test_register_makes_a_name_for_simulate_the_cli_and_scenario_files(tmp_path):
    assert register("user-pd", userlaws.PythonPD) is userlaws.PythonPD
    assert "user-pd" in REGISTRY and REGISTRY.source("user-pd") == "userlaws:PythonPD"
    a = fxtquad.simulate(SHORT, "user-pd")
    b = fxtquad.simulate(SHORT, userlaws.PythonPD())
    np.testing.assert_array_equal(a.states, b.states)
    res = invoke("list")
    lines = dict(line.split(":", 1) for line in res.stdout.splitlines())
    assert [s.strip() for s in lines["controllers"].split(",")] == builtin_names() + ["user-pd"]
    assert lines["plugins"].strip() == "user-pd from userlaws:PythonPD"
    # [controller] name and gains in a scenario file
    sc = tmp_path / "s.toml"
    sc.write_text(SHORT.with_changes(controller={"name": "user-pd", "gains": {"kp": 3.0}}).to_toml())
    res = invoke("run", "-s", sc, "-o", tmp_path / "out")
    assert res.exit_code == 0, res.output
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    ref = fxtquad.simulate(SHORT, userlaws.PythonPD(userlaws.PDGains(kp=3.0)))
    assert m["metrics"]["x_rms"] == pytest.approx(ref.metrics["x_rms"], rel=1e-12)


def test_a_taken_name_is_refused_in_one_line_naming_both_sources():
    with pytest.raises(InputError) as err:
        register("pid", userlaws.PythonPD)
    assert str(err.value) == "controller: 'pid' from userlaws:PythonPD collides with 'pid' from fxtquad"
    register("user-pd", userlaws.PythonPD)
    register("user-pd", userlaws.PythonPD)  # the same factory again: nothing to refuse
    with pytest.raises(InputError, match="'user-pd' from userlaws:pd_kernel collides with 'user-pd' from "
                                         "userlaws:PythonPD"):
        register("user-pd", userlaws.pd_kernel)
    with pytest.raises(InputError, match="may not contain ':'"):
        register("a:b", userlaws.PythonPD)
    with pytest.raises(InputError, match="is the class PDGains, not a fxtquad.control.Controller subclass"):
        register("gains", userlaws.PDGains)


# --- plugins through entry points -----------------------------------------------------------------
def test_an_entry_point_plugin_is_listed_with_its_source_and_flies_by_name(install, tmp_path):
    install("user-laws", {"ep-pd": "userlaws:pd_kernel", "ep-python-pd": "userlaws:PythonPD"})
    res = invoke("list")
    assert res.exit_code == 0 and res.stderr == ""
    lines = dict(line.split(":", 1) for line in res.stdout.splitlines())
    assert [s.strip() for s in lines["controllers"].split(",")] == builtin_names() + ["ep-pd", "ep-python-pd"]
    assert lines["plugins"].strip() == ("ep-pd from user-laws 0.1.0 (entry point userlaws:pd_kernel); "
                                        "ep-python-pd from user-laws 0.1.0 (entry point userlaws:PythonPD)")
    # fxtquad run, by name; the written scenario names it so and flies again
    out = tmp_path / "run"
    res = invoke("run", "-s", "hover", "-c", "ep-pd", "-o", out)
    assert res.exit_code == 0, res.output
    written = tomllib.loads((out / "scenario.toml").read_text())
    assert written["controller"]["name"] == "ep-pd"
    # a campaign naming both plugins beside a built-in
    camp = tmp_path / "c.toml"
    camp.write_text('[campaign]\nname = "p"\nbase = "spiral"\ncontrollers = ["ep-pd", "ep-python-pd", "pid"]\n'
                    'samples = 1\n[set]\n"scenario.duration" = 0.3\n')
    res = invoke("campaign", "run", camp, "--out", tmp_path / "camp", "--workers", "1", "--quiet", "--no-report")
    assert res.exit_code == 0, res.output
    from fxtquad.campaign.store import Store

    st = Store.open(tmp_path / "camp")
    try:
        rows = {r["controller"]: r for r in st.rows()}
    finally:
        st.close()
    assert set(rows) == {"ep-pd", "ep-python-pd", "pid"}
    assert rows["ep-pd"]["x_rms"] == rows["ep-python-pd"]["x_rms"]  # the same law, compiled and in Python
    # export-c and check-controller by the plugin's name
    res = invoke("export-c", "-c", "ep-pd", "-o", tmp_path / "c")
    assert res.exit_code == 0, res.output
    assert "user-kernel-pd" in (tmp_path / "c" / "user_kernel_pd.h").read_text()
    res = invoke("check-controller", "ep-pd", "--no-flights", "--cases", "500")
    assert res.exit_code == 0, res.output


def test_a_plugin_that_fails_to_load_is_one_line_and_the_rest_work(install, tmp_path):
    install("user-laws", {"broken": "no_such_module_xyz:Law", "not-a-law": "userlaws:PDGains",
                          "pid": "userlaws:PythonPD", "ep-pd": "userlaws:pd_kernel"})
    src = "user-laws 0.1.0 (entry point {})"
    with pytest.warns(PluginWarning) as caught:
        names = list(REGISTRY)
    assert names == builtin_names() + ["ep-pd"]
    assert [str(w.message) for w in caught] == [
        f"controller plugin 'broken' from {src.format('no_such_module_xyz:Law')} skipped: ModuleNotFoundError: "
        "No module named 'no_such_module_xyz'",
        f"controller plugin 'not-a-law' from {src.format('userlaws:PDGains')} skipped: userlaws:PDGains is the "
        "class PDGains, not a fxtquad.control.Controller subclass",
        f"controller: 'pid' from {src.format('userlaws:PythonPD')} collides with 'pid' from fxtquad; skipped",
    ]
    assert REGISTRY.get("pid") is fxtquad.control.PID
    res = invoke("list")
    assert res.exit_code == 0
    assert res.stderr.splitlines() == [f"warning: {w.message}" for w in caught]
    assert res.stdout.splitlines()[0].endswith(f", {builtin_names()[-1]}, ep-pd")
    # the rest fly; the broken one is the one-line error it was
    assert invoke("run", "-s", "hover", "-c", "ep-pd", "-o", tmp_path / "ok").exit_code == 0
    res = invoke("run", "-s", "hover", "-c", "broken", "-o", tmp_path / "no")
    assert res.exit_code == 2 and res.stderr.splitlines() == [f"error: {caught[0].message}"]
    assert not (tmp_path / "no").exists()


# --- module:attr references ---------------------------------------------------------------------
def test_a_module_attr_reference_flies_and_its_written_scenario_flies_again(tmp_path):
    out = tmp_path / "a"
    res = invoke("run", "-s", "hover", "-c", "userlaws:PythonPD", "-o", out)
    assert res.exit_code == 0, res.output
    written = tomllib.loads((out / "scenario.toml").read_text())
    assert written["controller"]["name"] == "userlaws:PythonPD"
    res = invoke("run", "-s", out / "scenario.toml", "-o", tmp_path / "b")
    assert res.exit_code == 0, res.output
    assert (out / "timeseries.csv").read_text() == (tmp_path / "b" / "timeseries.csv").read_text()
    # a factory function, and a file path
    ctrl = make_controller("userlaws:make_stiff_pd")
    assert ctrl.gains.kp == 3.0 and ctrl.spec == "userlaws:make_stiff_pd"
    law = tmp_path / "pkgdir" / "my_file_law.py"
    law.parent.mkdir()
    law.write_text("from userlaws import PythonPD as Law\n")
    assert type(make_controller(f"{law}:Law")) is userlaws.PythonPD


@pytest.mark.parametrize("spec, message", [
    ("nosuchmod_xyz:Law", "controller: 'nosuchmod_xyz:Law': cannot import 'nosuchmod_xyz': ModuleNotFoundError: "
                          "No module named 'nosuchmod_xyz'"),
    ("userlaws:Nope", "controller: 'userlaws:Nope': 'userlaws' has no attribute 'Nope'"),
    ("userlaws:PDGains", "userlaws:PDGains is the class PDGains, not a fxtquad.control.Controller subclass"),
    ("userlaws:np", "userlaws:np is a module, not a controller class or factory"),
    ("userlaws:", "controller: 'userlaws:': a reference is 'module:attr'"),
    ("missing/file.py:Law", "controller: 'missing/file.py:Law': no such file 'missing/file.py'"),
])
def test_a_bad_reference_is_one_line_exit_2(spec, message, tmp_path):
    with pytest.raises(InputError) as err:
        make_controller(spec)
    assert str(err.value).startswith(message)
    res = invoke("run", "-s", "hover", "-c", spec, "-o", tmp_path / "o")
    assert res.exit_code == 2 and len(res.stderr.splitlines()) == 1 and not (tmp_path / "o").exists()


def test_a_reference_named_like_a_built_in_is_refused(tmp_path, monkeypatch):
    (tmp_path / "fake_pid.py").write_text("import userlaws\n\nclass PID(userlaws.PythonPD):\n    name = 'pid'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(InputError) as err:
        make_controller("fake_pid:PID")
    assert str(err.value) == "controller: 'pid' from fake_pid:PID collides with 'pid' from fxtquad"


# --- Python laws in the compiled loop -----------------------------------------------------------
def test_a_python_law_in_the_compiled_loop_flies_the_uncompiled_flight_bit_for_bit():
    # every block on: wind (mean, gust; no Dryden: its Python twin reads past its noise at the last step), drag,
    # a delayed noisy sensor at 200 Hz, lagged limited motors, the controller at 500 Hz
    sc = fxtquad.load_scenario("windy-spiral").with_changes(
        scenario={"duration": 1.0}, vehicle={"preset": "paper-limited"}, controller={"rate": 500.0},
        wind={"turbulence": "none", "gusts": [{"start": 0.2, "duration": 0.5, "amplitude": [2.0, 0.0, 0.0]}]})
    a = fxtquad.simulate(sc, userlaws.PythonPD())
    b = fxtquad.simulate(sc, userlaws.PythonPD(), python=True)
    assert a.status == b.status == fxtquad.Status.COMPLETED
    for what in ("states", "inputs", "controller_states", "desired_attitude", "motor_forces"):
        np.testing.assert_array_equal(getattr(a, what), getattr(b, what), err_msg=what)
    # and the same law as a kernel: the same arithmetic in the same order
    c = fxtquad.simulate(sc, userlaws.pd_kernel())
    np.testing.assert_array_equal(a.states, c.states)


def test_a_python_law_that_raises_stops_the_flight_with_status_controller_error():
    sc = fxtquad.load_scenario("hover").with_changes(scenario={"duration": 1.0})
    for python in (False, True):  # called back from the compiled loop, and the uncompiled engine
        res = fxtquad.simulate(sc, userlaws.RaisesLater(), python=python)
        assert res.status == fxtquad.Status.CONTROLLER_ERROR
        assert res.message.endswith("ZeroDivisionError: the user's law divided by zero"), res.message
    from fxtquad.simulation.batch import fly_batch

    (b,) = fly_batch([(sc, userlaws.RaisesLater())])
    assert b.status == fxtquad.Status.CONTROLLER_ERROR and b.message == res.message
    assert fxtquad.simulate(sc, userlaws.PythonPD()).status == fxtquad.Status.COMPLETED


def test_user_controllers_pickle_and_fly_the_same():
    for ctrl in (userlaws.PythonPD(userlaws.PDGains(kp=2.5)), userlaws.pd_kernel(userlaws.PDGains(kp=2.5)),
                 make_controller("userlaws:pd_kernel")):
        back = pickle.loads(pickle.dumps(ctrl))
        assert type(back) is type(ctrl) and back.gains == ctrl.gains and back.spec == ctrl.spec
        np.testing.assert_array_equal(fxtquad.simulate(SHORT, back).states, fxtquad.simulate(SHORT, ctrl).states)
    assert pickle.loads(pickle.dumps(userlaws.pd_kernel.kernel)) is userlaws.pd_kernel.kernel


def test_campaigns_fly_python_controllers_and_run_time_names_on_worker_processes(tmp_path):
    from fxtquad.campaign import load_campaign
    from fxtquad.campaign.runner import run_campaign
    from fxtquad.campaign.store import Store

    register("rt-stiff-pd", userlaws.make_stiff_pd)  # known to this process only: sent to the workers
    path = tmp_path / "c.toml"
    path.write_text('[campaign]\nname = "py"\nbase = "spiral"\n'
                    'controllers = ["userlaws:PythonPD", "rt-stiff-pd", "userlaws:pd_kernel"]\nsamples = 2\n'
                    '[set]\n"scenario.duration" = 0.3\n[random]\n"vehicle.m" = { uniform = [0.24, 0.29] }\n')
    camp = load_campaign(path)
    assert camp.plugins == (("rt-stiff-pd", userlaws.make_stiff_pd),)
    rows = {}
    for workers in (1, 2):
        run_campaign(camp, tmp_path / f"w{workers}", workers=workers, chunk=1)
        st = Store.open(tmp_path / f"w{workers}")
        try:
            rows[workers] = [{k: v for k, v in r.items() if k != "wall_time"} for r in st.rows()]
        finally:
            st.close()
    assert len(rows[1]) == 6 and rows[1] == rows[2]
    s = camp.sample(2)  # rt-stiff-pd, sample 0
    ref = fxtquad.simulate(s.scenario, "rt-stiff-pd", online_metrics=True)
    assert rows[1][2]["x_rms"] == ref.metrics["x_rms"]
    assert rows[1][0]["x_rms"] == rows[1][4]["x_rms"]  # PythonPD and pd_kernel: the same law


def test_a_run_time_controller_that_cannot_reach_the_workers_is_one_line(tmp_path):
    from fxtquad.campaign import load_campaign
    from fxtquad.campaign.runner import run_campaign

    register("local-pd", lambda gains=None: userlaws.PythonPD(gains), source="a lambda")
    path = tmp_path / "c.toml"
    path.write_text('[campaign]\nname = "l"\nbase = "hover"\ncontrollers = ["local-pd"]\nsamples = 1\n'
                    '[set]\n"scenario.duration" = 0.1\n')
    camp = load_campaign(path)
    with pytest.raises(InputError, match=r"^controller 'local-pd' \(a lambda\): cannot be sent to worker processes "
                                         r"\((Pickling|Attribute)Error: .*\); define its factory at the top level"):
        run_campaign(camp, tmp_path / "o", workers=2)
    assert not (tmp_path / "o").exists()
    assert run_campaign(camp, tmp_path / "one", workers=1).complete  # in this process it flies


def test_campaign_controllers_all_is_every_registered_controller_recorded_as_a_list():
    from fxtquad.campaign import campaign_from_data

    data = {"campaign": {"name": "a", "base": "hover", "controllers": "all", "samples": 1}}
    before = campaign_from_data(data)
    assert list(before.controllers) == builtin_names()
    register("user-pd", userlaws.PythonPD)
    after = campaign_from_data(data)
    assert list(after.controllers) == builtin_names() + ["user-pd"]
    assert after.data["campaign"]["controllers"] == list(after.controllers) and after.hash != before.hash


# --- the compiled path --------------------------------------------------------------------------
def test_the_kernel_decorator_packs_the_vehicle_and_the_gains_by_name():
    ctrl = userlaws.pd_kernel(userlaws.PDGains(kp=3.0))
    P = userlaws.P
    g = ctrl.params(PAPER)
    assert len(g) == len(P) == 6 + 9
    assert (g[P.m], g[P.g], g[P.Jx], g[P.moment_gain]) == (PAPER.m, PAPER.g, PAPER.Jx, PAPER.moment_gain)
    assert (g[P.kp], g[P.kd], g[P.fz_min]) == (3.0, 2.5, 1.0)
    assert ctrl.name == "user-kernel-pd" and ctrl.state_names == ("int_ex", "int_ey", "int_ez") and ctrl.compiled
    assert userlaws.pd_kernel.kernel.py_func.__name__ == "pd_kernel"
    assert userlaws.pd_kernel.gains_class is userlaws.PDGains
    # other vehicle quantities by name
    L = layout(userlaws.PDGains, vehicle=("m", "l", "force_limit"))
    assert (L.m, L.l, L.force_limit, L.kp) == (0, 1, 2, 3)


def test_the_kernel_decorator_refuses_what_it_cannot_pack():
    from pydantic import BaseModel

    from fxtquad.control import kernel

    class Clash(BaseModel):
        m: float = 1.0

    with pytest.raises(InputError, match="gains field 'm' has the name of a vehicle quantity"):
        layout(Clash)
    with pytest.raises(InputError, match="'nope' is not a fxtquad.plant.Vehicle field or property"):
        layout(None, vehicle=("m", "nope"))
    with pytest.raises(TypeError, match=r"must take \(t, x, xc, r, g, u, dxc, aux\)"):
        kernel(lambda t, x: None)
    with pytest.raises(TypeError, match="layout= or gains="):
        kernel(layout=userlaws.P, gains=Clash)(userlaws.pd_kernel.kernel.py_func)


def test_export_c_of_a_user_kernel_and_a_one_line_refusal_naming_the_line(tmp_path, monkeypatch):
    import shutil

    args = ["export-c", "-c", "userlaws:pd_kernel", "-o", tmp_path / "c"] + (["--check"] if shutil.which("cc") else [])
    res = invoke(*args)
    assert res.exit_code == 0, res.output
    header = (tmp_path / "c" / "user_kernel_pd.h").read_text()
    assert "gains.kp" in header and "USER_KERNEL_PD_NC 3" in header
    if "--check" in args:
        assert "double build: max relative error 0 " in res.stdout
    (tmp_path / "bad_law.py").write_text("from fxtquad.control import kernel\n\n\n@kernel\n"
                                         "def bad(t, x, xc, r, g, u, dxc, aux):\n    vals = [1.0, 2.0]\n"
                                         "    u[0] = vals[0]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    res = invoke("export-c", "-c", "bad_law:bad", "-o", tmp_path / "bad")
    assert res.exit_code == 2 and not (tmp_path / "bad").exists()
    assert res.stderr.splitlines() == [f"error: --controller: 'bad_law:bad' cannot be translated: "
                                       f"{tmp_path / 'bad_law.py'}:6 (bad): unsupported expression List"]
    res = invoke("export-c", "-c", "userlaws:PythonPD", "-o", tmp_path / "py")
    assert res.exit_code == 2 and "is not a compiled controller" in res.stderr


# --- the package template -----------------------------------------------------------------------
def test_new_controller_writes_a_package_that_passes_its_own_test_as_written(tmp_path, monkeypatch):
    pkg = tmp_path / "my-law"
    for name in [m for m in sys.modules if m == "my_law" or m.startswith("my_law.")]:
        monkeypatch.delitem(sys.modules, name)  # the docs test's my_law.py, imported first, is not a clash
    res = invoke("new-controller", "my-law", "--out", pkg)
    assert res.exit_code == 0, res.output
    meta = tomllib.loads((pkg / "pyproject.toml").read_text())
    entries = meta["project"]["entry-points"]["fxtquad.controllers"]
    assert entries == {"my-law": "my_law.law:my_law"}
    # "pip install -e": its source on the path, its entry points from its own pyproject.toml
    info = tmp_path / "site" / "my_law-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {meta['project']['name']}\n"
                                   f"Version: {meta['project']['version']}\n")
    (info / "entry_points.txt").write_text("[fxtquad.controllers]\n" + "".join(f"{k} = {v}\n"
                                                                                for k, v in entries.items()))
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.syspath_prepend(str(pkg / "src"))
    for name in [m for m in sys.modules if m == "my_law" or m.startswith("my_law.")]:
        monkeypatch.delitem(sys.modules, name)  # the docs test's my_law.py may have been imported first
    importlib.invalidate_caches()
    REGISTRY.reset_plugins()
    spec = importlib.util.spec_from_file_location("generated_test", pkg / "tests" / "test_my_law.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    tests = [v for k, v in vars(mod).items() if k.startswith("test_")]
    assert len(tests) == 2
    for t in tests:
        t()
    assert REGISTRY.source("my-law") == "my-law 0.1.0 (entry point my_law.law:my_law)"
    # the tutorial's next steps, by the plugin's name
    res = invoke("export-c", "-c", "my-law", "-o", tmp_path / "c")
    assert res.exit_code == 0, res.output
    assert "MY_LAW_NC 1" in (tmp_path / "c" / "my_law.h").read_text()
    for name in [m for m in sys.modules if m == "my_law" or m.startswith("my_law.")]:
        monkeypatch.delitem(sys.modules, name)


@pytest.mark.parametrize("name, message", [("pid", "'pid' is taken by fxtquad"),
                                           ("My PD", "'My PD' is not a usable name")])
def test_new_controller_refuses_a_taken_or_unusable_name(name, message, tmp_path):
    res = invoke("new-controller", name, "--out", tmp_path / "p")
    assert res.exit_code == 2 and res.stderr.splitlines() == [f"error: new-controller: {message}" + (
        "" if "taken" in message else " (lower-case letters and digits, words joined by '-', e.g. my-pd)")]
    assert not (tmp_path / "p").exists()


# --- the package's own lists read from the registry and the classes ------------------------------
def test_the_experiments_selections_and_the_c_recipes_come_from_the_classes():
    from fxtquad.codegen.recipes import RECIPES, InitRecipe, c_init_recipe, init_recipe
    from fxtquad.experiments.paper import CONTROLLERS, FIXED_TIME_CONTROLLERS
    from fxtquad.experiments.saturation import SAT_CONTROLLERS

    register("user-pd", userlaws.PythonPD)  # a plugin is not the paper's
    # Table 2's list is the built-ins but the laws that solve online (names_where reads the class flag)
    assert CONTROLLERS == ("fxt-ibs", "fxt-bs", "fxt-ibs-sat", "fxt-bs-sat", "fxt-ibs-do",
                           "fxt-ibs-sat-do", "fxt-ibs-fxo", "fxt-ibs-sat-fxo",
                           "paper-literal", "paper-intended", "smc", "se3", "pid", "indi", "l1-se3",
                           "cf-pid", "cf-mellinger")
    assert tuple(builtin_names()) == CONTROLLERS + tuple(names_where("solves_online"))
    assert FIXED_TIME_CONTROLLERS == ("fxt-ibs", "fxt-bs", "smc", "se3", "pid", "indi", "l1-se3")
    assert SAT_CONTROLLERS == ("fxt-ibs-sat", "fxt-bs-sat")
    assert init_recipe(make_controller("pid")) == InitRecipe()
    assert init_recipe(userlaws.pd_kernel()) == InitRecipe()
    assert init_recipe(make_controller("fxt-bs-sat")) == InitRecipe(passes=1, from_aux=((0, 0), (2, 1)))

    class NoRecipe(userlaws.PythonPD):
        def initial_state(self, x0, r0, vehicle):
            return np.ones(1)

    from fxtquad.codegen.translate import UnsupportedError

    with pytest.raises(UnsupportedError, match="register one for .*NoRecipe with fxtquad.codegen.recipes"):
        init_recipe(NoRecipe())
    # the contract knows nothing of C: a recipe is registered where the exporter keeps them
    assert not hasattr(fxtquad.control.Controller, "c_init_recipe")
    c_init_recipe(NoRecipe)(lambda ctrl: InitRecipe(passes=1, from_aux=((0, 0),)))
    try:
        assert init_recipe(NoRecipe()) == InitRecipe(passes=1, from_aux=((0, 0),))
    finally:
        RECIPES.pop(NoRecipe)


def test_resolve_is_the_one_lookup_and_warnings_stay_quiet_without_plugins():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve("pid") is fxtquad.control.PID
        assert resolve("userlaws:pd_kernel") is userlaws.pd_kernel
    assert fxtquad.make_controller is make_controller and fxtquad.control.make_controller is make_controller
