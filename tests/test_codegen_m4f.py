"""`fxtquad export-c --target cortex-m4f`: the exported law built for a Cortex-M4F, run under QEMU, counted.

Truth: instruction counts against a routine whose count is known in closed form, and the two
counting modes against each other; the emulated outputs against the simulator's compiled
kernel and against the same C's float build on the host; sizes and calls from the binutils.
Tests that need ``arm-none-eabi-gcc``, newlib and ``qemu-system-arm`` skip without them
(CI installs them and sets FXTQUAD_REQUIRE_ARM, so that there they fail instead).
"""

from __future__ import annotations

import json
import os

import numpy as np
import pytest
from typer.testing import CliRunner

from fxtquad.cli import app
from fxtquad.codegen import cortex_m4 as m4
from fxtquad.codegen.emit import CExport
from fxtquad.control import REGISTRY, make_controller
from fxtquad.control.base import KernelController
from fxtquad.experiments import embedded
from fxtquad.outputs import verify_output

from test_cli import assert_input_error

runner = CliRunner()
MISSING = m4.missing_tools()
needs_arm = pytest.mark.skipif(MISSING is not None and not os.environ.get("FXTQUAD_REQUIRE_ARM"),
                               reason=f"{MISSING} (CI sets FXTQUAD_REQUIRE_ARM and installs them)")


# --- without the tools ------------------------------------------------------------------------
@pytest.mark.parametrize("name, double", [
    ("__aeabi_dmul", True), ("__aeabi_f2d", True), ("__aeabi_i2d", True), ("__aeabi_ul2d", True),
    ("__muldf3", True), ("__extendsfdf2", True), ("__truncdfsf2", True), ("__floatsidf", True),
    ("sin", True), ("atan2", True), ("__ieee754_sqrt", True), ("__kernel_rem_pio2", True), ("floor", True),
    ("sinf", False), ("atan2f", False), ("__ieee754_sqrtf", False), ("__kernel_sinf", False), ("floorf", False),
    ("__aeabi_fmul", False), ("__aeabi_f2iz", False), ("memset", False), ("fxt_ibs_step", False),
    ("fxt_ibs_sincos", False), ("__errno", False)])
def test_double_routines_are_recognised_by_name(name, double):
    assert m4.is_double_routine(name) is double


def test_exportable_controllers_are_read_from_the_registry():
    names = m4.exportable_controllers()
    assert names == [n for n in REGISTRY if isinstance(make_controller(n), KernelController)]
    assert "fxt-ibs" in names and len(names) >= 15


def test_missing_tools_is_one_line_and_nothing_written(tmp_path, monkeypatch):
    monkeypatch.setattr(m4.shutil, "which", lambda exe: None)
    out = tmp_path / "c"
    res = runner.invoke(app, ["export-c", "-c", "pid", "--target", "cortex-m4f", "--out", str(out)])
    assert_input_error(res, "--target cortex-m4f", out, words=("arm-none-eabi-gcc", "qemu-system-arm",
                                                              "apt-get install"))


def test_unknown_target_is_refused(tmp_path):
    out = tmp_path / "c"
    res = runner.invoke(app, ["export-c", "-c", "pid", "--target", "avr", "--out", str(out)])
    assert_input_error(res, "--target", out, words=("'avr'", "cortex-m4f"))


def test_section_skips_with_the_reason_without_tools(monkeypatch):
    monkeypatch.setattr(m4.shutil, "which", lambda exe: None)
    out = embedded.section_run(None)
    assert out.result["skipped"].startswith("arm-none-eabi-gcc")
    text = embedded.content(out.result, {})[0].text
    assert text.startswith("Skipped: arm-none-eabi-gcc") and "--target cortex-m4f" in text


def test_errors_floor_zero_crossings_by_the_output_rms():
    host = np.array([[10.0, 1e-9], [2.0, 1.0], [-3.0, -1.0]])
    target = host + np.array([[1e-5, 1e-9], [0.0, 0.0], [0.0, np.nan]])
    e = m4.errors(target, host)
    assert e[0, 0] == pytest.approx(1e-6)  # |host| above the RMS: relative
    rms = np.sqrt(np.mean(host[:, 1] ** 2))
    assert e[0, 1] == pytest.approx(1e-9 / rms)  # a value near zero: against the output's RMS
    assert e[2, 1] == np.inf and e[1].tolist() == [0.0, 0.0]


# --- with the tools ---------------------------------------------------------------------------
SPIN_H = """#ifndef SPIN_H
#define SPIN_H
typedef float spin_real;
void spin_step(spin_real t, const spin_real x[12], const spin_real xc[1], const spin_real r[18],
               spin_real u[4], spin_real dxc[1], spin_real aux[2]);
#endif
"""
#: A "law" of known length: n = (int)x[0], then a two-instruction loop n times: 2 n + 4 instructions.
SPIN_C = r"""#include "spin.h"
typedef int spin_translation_unit_is_not_empty;
__asm__(".syntax unified\n.thumb\n.section .text.spin_step,\"ax\",%progbits\n.global spin_step\n"
        ".type spin_step, %function\n.thumb_func\nspin_step:\n"
        "vldr s1, [r0]\nvcvt.s32.f32 s1, s1\nvmov r12, s1\n"
        "1: subs r12, r12, #1\nbne 1b\nbx lr\n.size spin_step, .-spin_step\n");
"""


def _spin_recording(n_iter):
    n = len(n_iter)
    x = np.zeros((n, 12))
    x[:, 0] = n_iter
    return m4.Recording("spin", np.zeros(n), x, np.zeros((n, 1)), np.zeros((n, 18)), np.zeros((n, 6)))


@needs_arm
@pytest.mark.parametrize("mode", m4.MODES)
def test_counts_equal_a_closed_form(tmp_path, mode):
    exp = CExport("spin", 0, SPIN_H, SPIN_C, "", "spin", ())
    iters = [1, 2, 3, 10, 100, 1000, 7]
    rec = _spin_recording(iters)
    img = m4.build(exp, rec, "float-O2", tmp_path)
    run = m4.run_image(img, exp, len(iters), mode=mode)
    assert run.instructions.tolist() == [2 * k + 4 for k in iters]
    assert run.div_sqrt.tolist() == [0] * len(iters)
    assert run.by_function == {"spin_step": sum(2 * k + 4 for k in iters)}


@pytest.fixture(scope="module")
def fxt_ibs(tmp_path_factory):
    """fxt-ibs measured: 60 recorded steps of its spiral, float -O2 and double -O2 (every DOUBLE_EVERY-th step)."""
    if MISSING is not None and not os.environ.get("FXTQUAD_REQUIRE_ARM"):
        pytest.skip(MISSING)
    ctrl = make_controller("fxt-ibs")
    work = tmp_path_factory.mktemp("m4f")
    flight = m4.flight_for(ctrl)
    rep = m4.report(ctrl, steps=60, labels=("float-O2", "double-O2"), loop=False, work=work, flight=flight)
    return ctrl, flight, rep, work


@needs_arm
def test_fxt_ibs_float_build_meets_its_targets(fxt_ibs):
    b = fxt_ibs[2]["builds"]["float-O2"]
    assert b["warnings"] == "" and b["double_calls"] == []
    ips = b["instructions_per_step"]
    assert 1000 <= ips["median"] <= ips["max"] <= embedded.TARGET_FXT_IBS_INSTRUCTIONS
    assert 0 < b["flash_bytes"] <= embedded.TARGET_FXT_IBS_FLASH
    assert b["ram_bytes"] == b["state_bytes"] == 4 * 10  # no static data: the caller's state only
    # what the law calls: single-precision routines only (memset zeroes local arrays)
    assert set(b["library_calls"]) <= {"atan2f", "cosf", "sinf", "sqrtf", "floorf", "memset"}
    # every VDIV/VSQRT is counted at 14 cycles in the (lower-bound) estimate
    c = b["cycles_estimate_per_step"]
    assert c["max"] >= ips["max"] + 13 * b["div_sqrt_per_step"]["median"] - 1


@needs_arm
def test_float_error_is_the_inputs_rounding_not_the_target(fxt_ibs):
    b = fxt_ibs[2]["builds"]["float-O2"]
    # the emulated float build computes what the same C computes on the host, to its last bits
    assert b["max_rel_error_host_float"] <= 1e-6
    # against the double law fed the same float-rounded inputs the float arithmetic costs far less
    # than rounding the inputs does (|e|^a terms amplify a 1e-7 change of a small error); its worst
    # is where two large terms cancel (the filter's second derivative)
    assert b["max_rel_error_float_inputs"] < b["max_rel_error"] / 10
    assert b["rel_error"]["u0 thrust"] <= 1e-4 and b["max_rel_error_float_inputs"] <= 1e-2


@needs_arm
def test_double_build_computes_the_kernel(fxt_ibs):
    b = fxt_ibs[2]["builds"]["double-O2"]
    assert b["max_rel_error"] <= 1e-10  # newlib's atan2/sqrt against the host's: last bits only
    assert b["steps"] == len(range(0, 60, m4.DOUBLE_EVERY))
    # soft-float double on an fpv4-sp FPU: the routines are there, and found
    assert {"__aeabi_dmul", "__aeabi_ddiv", "__aeabi_dadd"} <= set(b["double_calls"])
    assert b["instructions_per_step"]["median"] > 10 * fxt_ibs[2]["builds"]["float-O2"]["instructions_per_step"][
        "median"]


@needs_arm
def test_both_counting_modes_agree_on_the_law(fxt_ibs):
    ctrl, flight, rep, work = fxt_ibs
    from fxtquad.codegen import generate

    exp = generate(ctrl, flight[2])
    rec = m4.record(ctrl, flight[0], flight[2], 20)
    img = m4.build(exp, rec, "float-O2", work / "modes")
    a, b = (m4.run_image(img, exp, 20, mode=mode) for mode in m4.MODES)
    assert a.instructions.tolist() == b.instructions.tolist() and a.by_function == b.by_function
    assert np.array_equal(a.outputs, b.outputs)
    # the stack is painted and read back: something below the bound of the law's frames plus libm's
    assert 0 < a.stack_bytes <= 4096


@needs_arm
@pytest.mark.slow
def test_cli_writes_embedded_json_with_every_build(tmp_path):
    out = tmp_path / "m4f"
    res = runner.invoke(app, ["export-c", "-c", "pid", "--target", "cortex-m4f", "--out", str(out)])
    assert res.exit_code == 0, res.output
    assert verify_output(out)["command"].startswith("fxtquad export-c --controller=pid")
    rep = json.loads((out / "embedded.json").read_text())
    assert list(rep["builds"]) == list(m4.BUILDS)
    for label, b in rep["builds"].items():
        for key in ("instructions_per_step", "flash_bytes", "ram_bytes", "stack_bytes", "double_calls",
                    "max_rel_error"):
            assert key in b, (label, key)
        assert set(b["instructions_per_step"]) >= {"median", "max"}
        assert (b["double_calls"] == []) == label.startswith("float")
        assert (out / "cortex-m4f" / label / "image.elf").exists()
    assert "float-O2:" in res.stdout and "instructions/step" in res.stdout
    loops = rep["closed_loop"]
    assert loops[0]["flight"].startswith("spiral 100 s") and len(loops) == 1 + 3 * len(m4.LOOP_CONDITIONS)
    for row in loops:
        assert row["status_float"] == row["status_double"] == "completed"
        assert row["ok"], row


@needs_arm
def test_section_content_and_targets_from_a_real_result(fxt_ibs):
    from fxtquad.jsonsafe import json_safe
    from fxtquad.reporting.format import Table

    rep = json_safe(fxt_ibs[2])
    blocks = embedded.content(rep, {})
    tables = [b for b in blocks if isinstance(b, Table)]
    assert len(tables) == 2
    row = tables[0].rows[0]
    ips = rep["builds"]["float-O2"]["instructions_per_step"]
    assert row[0] == "`fxt-ibs`" and f"{ips['median']:.0f} ({ips['max']})" == row[1].text
    verdicts = {t: ok for t, ok, _ in embedded.targets([rep])}
    assert verdicts["every law builds with no warning and no double call in the float image"] is True
    assert verdicts["fxt-ibs float -O2 <= 1500 instructions/step and <= 4096 B flash"] is True
    assert "instructions" in blocks[0].text and "estimate" in blocks[0].text


@needs_arm
@pytest.mark.slow
def test_the_spiral_flown_through_the_emulator_in_lock_step(tmp_path):
    emu = m4.lockstep_spiral(make_controller("fxt-ibs"), work=tmp_path)
    assert emu["status"] == "completed"
    # the emulated float law flies what the same C flies on the host, and within 1e-6 of the double law
    assert emu["position_rms_emulated"] == pytest.approx(emu["position_rms_host_float"], rel=1e-6)
    assert emu["position_rms_emulated"] == pytest.approx(emu["position_rms_double"], rel=1e-6)
    assert emu["max_state_diff"] < 1e-3
