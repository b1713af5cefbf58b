"""`fxtquad export-c`: the exported C of every built-in controller against the simulator's kernel.

Truth is the numba kernel the simulator flies. The C is compiled with the system
compiler under ``-std=c99 -Wall -Wextra -Werror -pedantic`` and called through ctypes.
"""

from __future__ import annotations

import os
import re
import shutil

import numpy as np
import pytest

from fxtquad.outputs import verify_output
from typer.testing import CliRunner

from fxtquad.cli import app
from fxtquad.codegen import (DOUBLE_ATOL, DOUBLE_RTOL, FLOAT_RTOL, FLOAT_UNSUPPORTED, export_c, generate,
                             load_gains)
from fxtquad.codegen.native import (NativeController, compare_outputs, compile_shared, find_compiler,
                                    kernel_batch, random_cases)
from fxtquad.control import REGISTRY, make_controller
from fxtquad.plant.vehicle import PAPER
from fxtquad.scenario import load_scenario
from fxtquad.simulation import simulate

from test_cli import assert_input_error

HAVE_CC = any(shutil.which(c) for c in (os.environ.get("CC") or "cc", "gcc", "clang"))
pytestmark = pytest.mark.skipif(not HAVE_CC and not os.environ.get("FXTQUAD_REQUIRE_CC"),
                                reason="no C compiler (CI sets FXTQUAD_REQUIRE_CC and installs gcc)")
NAMES = [n for n in REGISTRY if REGISTRY[n].compiled]  # mpc, nmpc solve online: export-c refuses them
runner = CliRunner()


@pytest.fixture(scope="module")
def builds():
    """name -> (controller, export, double build, float build), compiled once per module."""
    out = {}
    for name in NAMES:
        ctrl = make_controller(name)
        exp = generate(ctrl, PAPER)
        out[name] = (ctrl, exp, compile_shared(exp), compile_shared(exp, single=True))
    return out


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize("opt", ["-O0", "-O2", "-Os"])
def test_source_compiles_strictly_in_both_precisions(name, opt, tmp_path, builds):
    import subprocess

    exp = builds[name][1]
    (tmp_path / f"{exp.name}.h").write_text(exp.header)
    (tmp_path / f"{exp.name}.c").write_text(exp.source)
    for extra in ([], [f"-D{exp.name.upper()}_FLOAT", "-Wdouble-promotion"]):  # float: no stray doubles
        cmd = [find_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", opt, *extra,
               "-c", str(tmp_path / f"{exp.name}.c"), "-o", str(tmp_path / "out.o")]
        res = subprocess.run(cmd, capture_output=True, text=True)
        assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("name", NAMES)
def test_source_is_self_contained(name, builds):
    """No heap, no I/O, no mutable file-scope state; only <math.h> and its own header."""
    exp = builds[name][1]
    includes = re.findall(r"#include\s+(\S+)", exp.source + exp.header)
    assert includes == [f'"{exp.name}.h"', "<math.h>"]
    code = re.sub(r"/\*.*?\*/", "", exp.source, flags=re.S)
    for word in ("malloc", "free(", "printf", "stdio", "stdlib"):
        assert word not in code
    # file-scope variables start at column 0 with a type and no parenthesis: only constants allowed
    decls = re.findall(r"^(?:static\s+)?(?:const\s+)?(?:FQ_REAL|int|double|float|\w+_real)\s+\w+\s*[\[=;]",
                       code, flags=re.M)
    assert decls and all(d.startswith("static const ") for d in decls), decls
    assert f"#define {exp.name.upper()}_NC {exp.nc}" in exp.header
    assert f"void {exp.name}_step(" in exp.header and f"void {exp.name}_initial_state(" in exp.header


@pytest.mark.parametrize("name", NAMES)
def test_double_build_matches_the_kernel_on_100000_states(name, builds):
    ctrl, exp, f64, _ = builds[name]
    t, x, xc, r = random_cases(np.random.default_rng(2026), 100_000, ctrl.state_size, ctrl.input_size)
    scales = np.abs(x[:, 8] - r[:, 0])  # x error
    for s in (0.0, 1e-300, 1e-12, 100.0):  # errors of 0, 1e-300, 1e-12 and 100 m included
        assert np.any(np.abs(scales - s) <= 1e-9 * s), s
    assert np.max(np.abs(r[:, 15] - x[:, 4])) == pytest.approx(1.5)  # and 1.5 rad yaw errors
    cmp = compare_outputs(f64.batch(t, x, xc, r), kernel_batch(ctrl, PAPER, t, x, xc, r), DOUBLE_RTOL, DOUBLE_ATOL)
    assert cmp.within(DOUBLE_RTOL, DOUBLE_ATOL), cmp
    # in practice the translation is exact: same operations, same order, same libm
    assert cmp.max_rel == 0.0 and cmp.max_abs_small == 0.0, cmp


@pytest.mark.parametrize("name", [n for n in NAMES if n not in FLOAT_UNSUPPORTED])
def test_float_build_within_the_documented_tolerance(name, builds):
    ctrl, exp, _, f32 = builds[name]
    t, x, xc, r = random_cases(np.random.default_rng(7), 100_000, ctrl.state_size, ctrl.input_size)
    cmp = compare_outputs(f32.batch(t, x, xc, r), kernel_batch(ctrl, PAPER, t, x, xc, r))
    assert cmp.nonfinite_mismatch == 0 and cmp.worst_scaled <= FLOAT_RTOL, cmp
    assert cmp.worst_scaled > 1e-8  # it really is single precision


@pytest.mark.parametrize("name", NAMES)
def test_initial_state_matches_the_controller(name, builds):
    ctrl, exp, f64, _ = builds[name]
    t, x, xc, r = random_cases(np.random.default_rng(5), 300, ctrl.state_size, ctrl.input_size)
    for i in range(len(t)):
        np.testing.assert_array_equal(f64.initial_state(x[i], r[i]), ctrl.initial_state(x[i], r[i], PAPER))


@pytest.mark.parametrize("name", ["fxt-ibs", "pid", "se3"])
def test_update_is_step_then_forward_euler(name, builds, tmp_path):
    """<name>_init + <name>_update over 200 periods equal the simulator's xc += dt * dxc."""
    import ctypes
    import subprocess

    ctrl, exp, _, _ = builds[name]
    for fname, text in exp.files.items():
        (tmp_path / fname).write_text(text)
    nca = max(exp.nc, 1)
    (tmp_path / "run.c").write_text(f"""
#include "{exp.name}.h"
void run(int n, double dt, const double *x, const double *r, double *xc_out, double *u_out) {{
    {exp.name}_state s; double aux[2]; int k, i;
    {exp.name}_init(&s, x, r);
    for (k = 0; k < n; ++k) {exp.name}_update(&s, k * dt, x, r, dt, u_out + 4 * k, aux);
    for (i = 0; i < {nca}; ++i) xc_out[i] = s.xc[i];
}}
""")
    lib = tmp_path / "librun.so"
    subprocess.run([find_compiler(), "-std=c99", "-Wall", "-Werror", "-O2", "-ffp-contract=off", "-fPIC", "-shared",
                    str(tmp_path / f"{exp.name}.c"), str(tmp_path / "run.c"), "-o", str(lib), "-lm"], check=True)
    so = ctypes.CDLL(str(lib))
    p = ctypes.POINTER(ctypes.c_double)
    t, x, xc, r = random_cases(np.random.default_rng(9), 1, ctrl.state_size, ctrl.input_size)
    x, r = np.ascontiguousarray(x[0]), np.ascontiguousarray(r[0])
    n, dt = 200, 1e-3
    xc_c, u_c = np.zeros(nca), np.zeros((n, 4))
    so.run(n, ctypes.c_double(dt), x.ctypes.data_as(p), r.ctypes.data_as(p), xc_c.ctypes.data_as(p),
           u_c.ctypes.data_as(p))
    xc_k = ctrl.initial_state(x, r, PAPER)
    for k in range(n):
        u, dxc, _ = ctrl.compute(k * dt, x, xc_k, r, PAPER)
        np.testing.assert_array_equal(u_c[k], u)
        xc_k = xc_k + dt * dxc
    np.testing.assert_array_equal(xc_c[:exp.nc], xc_k)


def test_gains_file_and_vehicle_are_baked_in(tmp_path):
    gains = tmp_path / "g.toml"
    gains.write_text("k1_xy = 3.25\nfilter_wn = 45\n")
    done = export_c("fxt-ibs", tmp_path / "out", gains=gains, vehicle="paper-physical")
    ctrl, veh, exp = done["controller"], done["vehicle"], done["export"]
    assert ctrl.gains.k1_xy == 3.25 and ctrl.gains.filter_wn == 45.0
    src = (tmp_path / "out" / "fxt_ibs.c").read_text()
    assert "FQ_LIT(3.25);  /* gains.k1_xy */" in src
    # paper-physical: the moment gain is 1 (the constant's name follows the kernel's index name)
    assert re.search(r"static const FQ_REAL FXT_IBS_\w+ = FQ_LIT\(1\.0\);  /\* vehicle\.moment_gain \(eq\. 6\) \*/",
                     src)
    f64 = compile_shared(exp)
    t, x, xc, r = random_cases(np.random.default_rng(1), 20_000, ctrl.state_size, ctrl.input_size)
    cmp = compare_outputs(f64.batch(t, x, xc, r), kernel_batch(ctrl, veh, t, x, xc, r))
    assert cmp.max_rel == 0.0 and cmp.max_abs_small == 0.0, cmp
    default = compare_outputs(f64.batch(t, x, xc, r), kernel_batch(make_controller("fxt-ibs"), PAPER, t, x, xc, r))
    assert default.max_rel > 1e-3  # the gains really changed the law


def _spiral(duration):
    return load_scenario("spiral").with_changes(scenario={"duration": duration})


def _fly_both(name, duration, builds):
    ctrl, exp, f64, _ = builds[name]
    sc = _spiral(duration)
    ref = simulate(sc, ctrl)  # compiled kernel, compiled loop
    flown = simulate(sc, NativeController(f64))  # the C, through ctypes, on the Python path
    return ref, flown


@pytest.mark.parametrize("name", ["fxt-ibs", "se3"])
def test_closed_loop_spiral_with_the_c_controller_matches_the_kernel_flight(name, builds):
    ref, flown = _fly_both(name, 5.0, builds)
    assert flown.status == ref.status and flown.status.value == "completed"
    np.testing.assert_allclose(flown.states, ref.states, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(flown.inputs, ref.inputs, rtol=1e-9, atol=1e-12)
    for key in ("x_rms", "y_rms", "z_rms"):
        assert flown.metrics[key] == pytest.approx(ref.metrics[key], rel=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["fxt-ibs", "fxt-bs", "pid", "smc", "se3"])
def test_closed_loop_table2_spiral_100s_reproduced_by_the_c_controller(name, builds):
    """Table 2 (100-s spiral): the C controller's x/y/z RMS equal the kernel flight's to 1e-9."""
    ref, flown = _fly_both(name, 100.0, builds)
    assert flown.status == ref.status
    for key in ("x_rms", "y_rms", "z_rms"):
        assert flown.metrics[key] == pytest.approx(ref.metrics[key], rel=1e-9)


def test_float_build_flies_the_spiral_close_to_the_kernel(builds):
    ctrl, exp, _, f32 = builds["fxt-ibs"]
    sc = _spiral(5.0)
    ref = simulate(sc, ctrl)
    flown = simulate(sc, NativeController(f32))
    assert flown.status.value == "completed"
    # positions stay within a millimetre of the double-precision flight over 5 s
    assert np.max(np.abs(flown.states[:, [6, 8, 10]] - ref.states[:, [6, 8, 10]])) < 1e-3


# --- CLI ------------------------------------------------------------------------------------
def test_cli_writes_the_files_and_checks(tmp_path):
    out = tmp_path / "c"
    res = runner.invoke(app, ["export-c", "--controller", "pid", "--out", str(out), "--check"])
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "manifest.json", "pid.c", "pid.h"]
    assert verify_output(out)["command"].startswith("fxtquad export-c --controller=pid")
    assert "double build: max relative error 0 (tolerance 1e-12)" in res.stdout and "on 100000 states: ok" in res.stdout
    assert "float build" in res.stdout and "ok" in res.stdout.splitlines()[-1]


def test_cli_name_option(tmp_path):
    res = runner.invoke(app, ["export-c", "-c", "fxt-ibs", "--name", "att_ctl", "--out", str(tmp_path)])
    assert res.exit_code == 0, res.output
    h = (tmp_path / "att_ctl.h").read_text()
    assert "void att_ctl_step(att_ctl_real t, const att_ctl_real x[12]" in h and "#define ATT_CTL_NC 10" in h


@pytest.mark.parametrize("text, field, words", [
    ("k1_xy = -1.0\n", "controller 'fxt-ibs': gains.k1_xy", ("greater than 0",)),
    ("k1_xyz = 1.0\n", "controller 'fxt-ibs': gains.k1_xyz", ("Extra",)),
    ("k1_xy = \"fast\"\n", "controller 'fxt-ibs': gains.k1_xy", ()),
    ("integral = false\n", "controller 'fxt-ibs': gains.integral", ("fixed", "'fxt-bs'")),
    ("k1_xy = \n", "--gains", ("TOML",)),
    ("[xy]\nk1 = 1.0\n", "controller 'fxt-ibs': gains.xy", ()),
])
def test_cli_bad_gains_file_is_one_line_exit_2(text, field, words, tmp_path):
    gains = tmp_path / "g.toml"
    gains.write_text(text)
    out = tmp_path / "never"
    res = runner.invoke(app, ["export-c", "-c", "fxt-ibs", "--gains", str(gains), "--out", str(out)])
    assert_input_error(res, field, out, words)


@pytest.mark.parametrize("args, field", [
    (["-c", "nope"], "controller"),
    (["-c", "pid", "--vehicle", "no-such-vehicle"], "vehicle.preset"),
    (["-c", "pid", "--name", "3d"], "--name"),
    (["-c", "pid", "--name", "while"], "--name"),
    (["-c", "pid", "--gains", "/nonexistent/g.toml"], "--gains"),
])
def test_cli_bad_arguments_are_one_line_exit_2(args, field, tmp_path):
    out = tmp_path / "never"
    res = runner.invoke(app, ["export-c", *args, "--out", str(out)])
    assert_input_error(res, field, out)


def test_load_gains_defaults_equal_the_registry():
    for name in NAMES:
        assert load_gains(name).params(PAPER).tolist() == make_controller(name).params(PAPER).tolist()


def test_docs_c_example_compiles_runs_and_hovers(tmp_path):
    """The host program in docs/export-c.md: at the set-point the thrust is the weight, no moments."""
    import subprocess
    from pathlib import Path

    doc = (Path(__file__).resolve().parents[1] / "docs" / "export-c.md").read_text()
    program = next(b for b in re.findall(r"```c\n(.*?)```", doc, re.S) if "int main" in b)
    export_c("fxt-ibs", tmp_path)
    (tmp_path / "main.c").write_text(program)
    exe = tmp_path / "hover"
    subprocess.run([find_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2",
                    str(tmp_path / "main.c"), str(tmp_path / "fxt_ibs.c"), "-o", str(exe), "-lm"], check=True)
    u = [float(v) for v in subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split()]
    assert u == [PAPER.m * PAPER.g, 0.0, 0.0, 0.0]


def test_gains_beyond_single_precision_compile_and_are_flagged(tmp_path):
    """A gain float cannot hold still compiles strictly; the header says what the float build gets."""
    import subprocess

    gains = tmp_path / "g.toml"
    gains.write_text("k2_xy = 1e-50\nk1_z = 1e40\n")
    exp = export_c("fxt-ibs", tmp_path / "c", gains=gains)["export"]
    assert "gains.k2_xy  [NOT representable in the float build: 0.0]" in exp.header
    assert "gains.k1_z  [NOT representable in the float build: inf]" in exp.header
    for extra in ([], ["-DFXT_IBS_FLOAT"]):
        subprocess.run([find_compiler(), "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", *extra, "-c",
                        str(tmp_path / "c" / "fxt_ibs.c"), "-o", str(tmp_path / "o.o")], check=True)


@pytest.mark.parametrize("name", NAMES)
def test_object_has_no_data_or_bss(name, builds, tmp_path):
    """Nothing writable at file scope: the object's .data and .bss are empty (`size`)."""
    import subprocess

    if not shutil.which("size"):
        assert not os.environ.get("FXTQUAD_REQUIRE_CC"), "CI requires the C toolchain, binutils' size included"
        pytest.skip("binutils' size not installed")
    exp = builds[name][1]
    for fname, text in exp.files.items():
        (tmp_path / fname).write_text(text)
    for extra in ([], [f"-D{exp.name.upper()}_FLOAT"]):
        obj = tmp_path / "o.o"
        subprocess.run([find_compiler(), "-std=c99", "-O2", *extra, "-c", str(tmp_path / f"{exp.name}.c"),
                        "-o", str(obj)], check=True)
        text, data, bss = subprocess.run(["size", str(obj)], capture_output=True, text=True,
                                         check=True).stdout.splitlines()[1].split()[:3]
        assert int(text) > 0 and int(data) == 0 and int(bss) == 0
