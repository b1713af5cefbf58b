"""Hostile campaign files, damaged stores, gains files and export-c: one regression test per hole.

The contract, as for scenarios (tests/test_hardening.py): bad input is one line on stderr and
exit 2, no traceback, nothing written (no store, no directory); outputs are whole or absent;
an output never replaces an input. Signals are in tests/test_signals.py, the schema-generated
property in tests/test_campaign_property.py.
"""

from __future__ import annotations

import itertools
import os
import sqlite3
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fxtquad.campaign import campaign_from_data, load_campaign
from fxtquad.campaign import spec as campaign_spec
from fxtquad.campaign.spec import check_flights
from fxtquad.cli import app
from fxtquad.errors import InputError
from fxtquad.outputs import verify_output
from fxtquad.validation import MAX_CAMPAIGN_BYTES

runner = CliRunner()
HEAD = """\
[campaign]
name = "t"
base = "hover"
controllers = ["pid"]
samples = {samples}
[set]
"scenario.duration" = 0.2
"""


def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def refused(res, field=None, words=()):
    """Exit 2, exactly one printable line on stderr, nothing on stdout, no traceback."""
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    assert isinstance(res.exception, SystemExit), res.exception
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and lines[0].isprintable(), res.stderr
    if field is not None:
        assert lines[0].startswith(f"error: {field}"), lines[0]
    for w in words:
        assert w in lines[0], lines[0]
    assert res.stdout == "" and "Traceback" not in res.output
    return lines[0]


def campaign(tmp_path, extra="", samples=2, name="c.toml"):
    p = tmp_path / name
    p.write_text(HEAD.format(samples=samples) + extra)
    return p


def run(path, out, *more):
    return invoke("campaign", "run", path, "--out", out, "-j", "1", "-q", "--no-report", *more)


# --- 1. a uniform whose width overflows ----------------------------------------------------------------
def test_uniform_whose_width_overflows_is_one_line(tmp_path):
    p = campaign(tmp_path, '[random]\n"vehicle.m" = { uniform = [-1e308, 1e308] }\n')
    refused(run(p, tmp_path / "o"), "random.vehicle.m", ("finite",))
    assert not (tmp_path / "o").exists()


# --- 2. a grid too large to materialise --------------------------------------------------------------------
def test_a_grid_of_1e15_points_is_refused_before_anything_is_built(tmp_path):
    values = "[" + ", ".join(str(1.0 + i) for i in range(1000)) + "]"
    axes = "".join(f'"limits.{k}" = {values}\n' for k in ("position", "velocity", "angle", "rate", "controller_state"))
    p = campaign(tmp_path, "[grid]\n" + axes)
    line = refused(run(p, tmp_path / "o"), "grid", ("2e+15 flights", "1e+07 allowed"))
    assert "MemoryError" not in line and not (tmp_path / "o").exists()


def test_grid_points_are_decoded_row_major_as_itertools_product():
    data = {"campaign": {"name": "t", "base": "hover", "controllers": ["pid"], "samples": 1},
            "set": {"scenario.duration": 0.01},
            "grid": {"vehicle.m": [0.2, 0.25, 0.3], "limits.angle": [1.0, 2.0], "vehicle.Jx": [0.01, 0.02, 0.03, 0.04]}}
    camp = campaign_from_data(data, check=False)
    product = list(itertools.product(range(3), range(2), range(4)))
    assert camp.n_points == len(product) == 24
    assert [camp.point_index(p) for p in range(camp.n_points)] == product


# --- 3. large campaigns are checked by field ranges, with progress -------------------------------------------------
def _big_grid(bad=None):
    vals = [0.1 + i * 0.001 for i in range(215)]
    grid = {"vehicle.m": list(vals), "vehicle.Jx": list(vals), "vehicle.Jz": list(vals)}
    if bad is not None:
        grid["vehicle.Jz"][-1] = bad
    return {"campaign": {"name": "t", "base": "hover", "controllers": ["pid"], "samples": 1},
            "set": {"scenario.duration": 0.2}, "grid": grid}


def test_a_9_9_million_point_grid_is_checked_by_ranges_with_progress(monkeypatch):
    calls = []
    real = campaign_spec.Campaign.scenario

    def counting(self, *a, **kw):
        calls.append(1)
        return real(self, *a, **kw)

    monkeypatch.setattr(campaign_spec.Campaign, "scenario", counting)
    seen = []
    camp = campaign_from_data(_big_grid(), progress=lambda done, total: seen.append((done, total)))
    assert camp.size == 215 ** 3
    assert len(calls) == 3 * 215  # each value once: the three keys are checked on their own ranges
    assert seen[-1] == (645, 645) and len(seen) > 1 and all(a <= b for (a, _), (b, _) in zip(seen, seen[1:]))


def test_a_bad_value_in_a_large_grid_is_found_by_the_range_check():
    with pytest.raises(InputError, match=r"^campaign \(vehicle.m=0.1, vehicle.Jx=0.1, vehicle.Jz=-1.0\): vehicle.Jz"):
        campaign_from_data(_big_grid(bad=-1.0))


COUPLED = [  # (grid, random): cases only a combination of values refuses
    ({"scenario.duration": [0.2, 0.25], "scenario.dt": [0.001, 0.1]}, {}),  # 0.25 s is not whole steps of 0.1
    ({"actuators.force_min": [0.0, 0.5], "actuators.force_max": [0.6, 0.4]}, {}),
    ({"scenario.dt": [0.001, 0.003]}, {"controller.rate": {"choice": [1000.0, 500.0]}}),
    ({"vehicle.m": [0.2, 0.3]}, {"model.mass_scale": {"uniform": [0.5, 1.5]}}),
    ({}, {"vehicle.m": {"normal": {"mean": 0.26, "std": 0.3}}}),  # some of the 20 draws are negative
]


@pytest.mark.parametrize("grid, random", COUPLED)
def test_the_range_check_refuses_what_the_flight_by_flight_check_refuses(monkeypatch, grid, random):
    settings = {} if "scenario.duration" in grid else {"scenario.duration": 0.3}
    data = {"campaign": {"name": "t", "base": "hover", "controllers": ["pid", "fxt-ibs"], "samples": 10},
            "set": settings, "grid": grid, "random": random}
    exact = _verdict(data)
    monkeypatch.setattr(campaign_spec, "EXACT_FLIGHTS", 0)
    assert _verdict(data) == exact


def _verdict(data):
    try:
        campaign_from_data(data)
    except InputError as err:
        return str(err).split(": ", 1)[1].split(":")[0]  # the field
    return "ok"


def test_the_cli_shows_the_check_as_progress(tmp_path):
    p = campaign(tmp_path, '[grid]\n"vehicle.m" = [0.2, 0.3]\n')
    res = invoke("campaign", "run", p, "--out", tmp_path / "o", "-j", "1", "--no-report")
    assert res.exit_code == 0, res.output
    assert "checking flights" in res.stdout and "4/4" in res.stdout


# --- 4. deep nesting ----------------------------------------------------------------------------------------------------
def test_a_deeply_nested_choice_is_one_line(tmp_path):
    p = campaign(tmp_path, '[random]\n"vehicle.m" = { choice = [' + "[" * 500 + "1" + "]" * 500 + "] }\n")
    refused(run(p, tmp_path / "o"), "campaign", ("nested too deeply",))
    with pytest.raises(InputError, match="nested more than 32 levels"):
        nested = 1.0
        for _ in range(40):
            nested = [nested]
        campaign_from_data({"campaign": {"name": "t", "base": "hover", "controllers": ["pid"], "samples": 1},
                            "random": {"vehicle.m": {"choice": [nested]}}})


# --- 5. random draws are validated before anything is written -------------------------------------------------------------
@pytest.mark.parametrize("dist, field", [("{ uniform = [-1.0, 1.0] }", "vehicle.m: Input should be greater than 0"),
                                         ("{ choice = [0.25, nan] }", "vehicle.m: Input should be a finite number"),
                                         ("{ normal = { mean = 0.26, std = 0.2 } }", "vehicle.m: Input should be greater")])
@pytest.mark.parametrize("exact", [True, False])
def test_bad_draws_are_refused_before_the_store_exists(tmp_path, monkeypatch, dist, field, exact):
    if not exact:
        monkeypatch.setattr(campaign_spec, "EXACT_FLIGHTS", 0)
    p = campaign(tmp_path, f'[random]\n"vehicle.m" = {dist}\n', samples=20)
    line = refused(run(p, tmp_path / "o"))
    assert field in line and not (tmp_path / "o").exists()


def test_a_flight_refused_during_the_run_leaves_no_store(tmp_path, monkeypatch):
    """What the range check cannot see (a random duration that is not a whole number of steps)."""
    monkeypatch.setattr(campaign_spec, "EXACT_FLIGHTS", 0)
    p = tmp_path / "c.toml"
    p.write_text(HEAD.format(samples=20).split("[set]")[0] + '[random]\n"scenario.duration" = { uniform = [0.1, 0.2] }\n')
    line = refused(run(p, tmp_path / "deep" / "o"), "flight ", ("whole number of steps",))
    assert "scenario.duration=" in line
    assert not (tmp_path / "deep").exists()


# --- 6. --out . and --out '' --------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("out", [".", "", "  "])
def test_campaign_out_current_or_empty_is_refused(tmp_path, monkeypatch, out):
    p = campaign(tmp_path, "")
    monkeypatch.chdir(tmp_path)
    refused(run(p, out), "--out")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["c.toml"]


# --- 7. directories holding a user's files ------------------------------------------------------------------------------------
def test_campaign_run_refuses_a_directory_with_user_files_unless_force(tmp_path):
    p = campaign(tmp_path, "")
    d = tmp_path / "d"
    d.mkdir()
    (d / "README.md").write_text("mine")
    refused(run(p, d), "--out", ("README.md", "--force"))
    assert sorted(x.name for x in d.iterdir()) == ["README.md"]
    res = run(p, d, "--force")
    assert res.exit_code == 0, res.output
    assert (d / "README.md").read_text() == "mine" and (d / "campaign.sqlite").is_file()
    res = invoke("campaign", "run", p, "--out", d, "-j", "1", "-q", "--force")  # resumes, writes the report
    assert res.exit_code == 0 and "0 flights flown" in res.stdout, res.output
    assert verify_output(d / "figures")["complete"] and (d / "README.md").read_text() == "mine"


def test_export_c_refuses_a_directory_with_user_files_and_writes_a_manifest(tmp_path):
    d = tmp_path / "c"
    d.mkdir()
    (d / "README.md").write_text("mine")
    refused(invoke("export-c", "-c", "pid", "--out", d), "--out", ("--force",))
    assert (d / "README.md").read_text() == "mine" and sorted(x.name for x in d.iterdir()) == ["README.md"]
    res = invoke("export-c", "-c", "pid", "--out", d, "--force")
    assert res.exit_code == 0, res.output
    man = verify_output(d)
    assert sorted(f["path"] for f in man["files"]) == ["README.md", "pid.c", "pid.h"]
    assert "mine" not in (d / "README.md").read_text()
    res = invoke("export-c", "-c", "pid", "--out", d)  # a complete export is replaced whole
    assert res.exit_code == 0 and verify_output(d)["files"] == man["files"]


def test_export_c_is_whole_or_absent_and_never_replaces_its_gains_file(tmp_path, monkeypatch):
    from fxtquad.codegen import native

    def half(export, out_dir):
        (Path(out_dir) / "pid.h").write_text("half")
        raise OSError(28, "No space left on device", str(Path(out_dir) / "pid.c"))

    monkeypatch.setattr(native, "write_export", half)
    res = invoke("export-c", "-c", "pid", "--out", tmp_path / "c")
    refused(res, "--out", ("No space left on device",))
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    g = tmp_path / "g" / "gains.toml"
    g.parent.mkdir()
    g.write_text("kp_xy = 2.0\n")
    refused(invoke("export-c", "-c", "pid", "--gains", g, "--out", g.parent, "--force"), "--out", ("reads",))
    assert g.read_text() == "kp_xy = 2.0\n"


# --- 8. exports never overwrite their input, and are atomic -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def store_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("store")
    p = campaign(d, '[random]\n"vehicle.m" = { uniform = [0.24, 0.29] }\n', samples=4)
    res = run(p, d / "D")
    assert res.exit_code == 0, res.output
    return d / "D"


@pytest.mark.parametrize("name", ["campaign.sqlite", "campaign.sqlite-wal", "."])
def test_export_onto_the_store_is_refused(store_dir, name):
    before = (store_dir / "campaign.sqlite").read_bytes()
    refused(invoke("campaign", "export", store_dir, "--out", store_dir / name), "--out")
    assert (store_dir / "campaign.sqlite").read_bytes() == before


def test_export_to_a_device_is_refused_and_a_failed_write_keeps_the_old_file(store_dir, tmp_path, monkeypatch):
    refused(invoke("campaign", "export", store_dir, "--out", "/dev/full"), "--out", ("not a regular file",))
    target = tmp_path / "f.csv"
    assert invoke("campaign", "export", store_dir, "--out", target).exit_code == 0
    good = target.read_text()
    import csv

    class Full:
        def __init__(self, *a, **kw):
            pass

        def writeheader(self):
            raise OSError(28, "No space left on device", str(target))

    monkeypatch.setattr(csv, "DictWriter", Full)
    refused(invoke("campaign", "export", store_dir, "--out", target), "export", ("No space left",))
    assert target.read_text() == good and sorted(p.name for p in tmp_path.iterdir()) == ["f.csv"]


# --- 9. an edited or damaged store ----------------------------------------------------------------------------------------------
EDITS = [
    ("update campaign set value='not json' where key='base'", ("replay", "report")),
    ("update campaign set value='{bad' where key='campaign'", ("replay", "report")),
    ("update campaign set value='5' where key='campaign'", ("replay", "report")),
    ("delete from campaign where key='base_dir'", ("replay", "report")),
    ("update campaign set value='[1' where key='metrics'", ("replay", "report", "export")),
    ("update flights set grid='{bad'", ("replay", "report", "export")),
    ("update flights set params='[1]'", ("replay", "report", "export")),
    ("update flights set position_rms='abc'", ("replay", "report", "export")),
    ("update flights set point=99", ("replay", "report")),
    ("update flights set controller='nope'", ("replay", "report")),
]


@pytest.mark.parametrize("sql, commands", EDITS)
def test_an_edited_store_is_one_line_for_every_command(store_dir, tmp_path, sql, commands):
    import shutil

    d = tmp_path / "E"
    shutil.copytree(store_dir, d)
    con = sqlite3.connect(d / "campaign.sqlite")
    con.execute(sql)
    con.commit()
    con.close()
    args = {"replay": ["campaign", "replay", d, "--sample", "1", "--out", tmp_path / "r"],
            "report": ["campaign", "report", d], "export": ["campaign", "export", d, "--out", tmp_path / "e.csv"]}
    for cmd in commands:
        line = refused(invoke(*args[cmd]), "campaign: ")
        assert "edited or damaged" in line, line
    assert not (tmp_path / "r").exists() and not (tmp_path / "e.csv").exists()
    assert not (d / "report.html").exists()


# --- 10. integral = false: one rule for run --gains and export-c ---------------------------------------------------------------------
def test_integral_false_is_refused_by_both_commands_with_the_same_line(tmp_path):
    g = tmp_path / "g.toml"
    g.write_text("integral = false\n")
    a = refused(invoke("run", "-s", "hover", "-c", "fxt-ibs", "--gains", g, "--out", tmp_path / "r"))
    b = refused(invoke("export-c", "-c", "fxt-ibs", "--gains", g, "--out", tmp_path / "c"))
    assert a == b == ("error: controller 'fxt-ibs': gains.integral: fixed to True by this law (got False); "
                      "controller 'fxt-bs' is the law with integral = False")
    assert not (tmp_path / "r").exists() and not (tmp_path / "c").exists()
    res = invoke("run", "-s", "hover", "-c", "fxt-bs", "--gains", g, "--out", tmp_path / "r")
    assert res.exit_code == 0, res.output
    assert "integral = false" in (tmp_path / "r" / "scenario.toml").read_text()
    g.write_text("integral = true\n")  # what the law is anyway: accepted
    assert invoke("export-c", "-c", "fxt-ibs", "--gains", g, "--out", tmp_path / "c").exit_code == 0
    from fxtquad.control import make_controller

    with pytest.raises(InputError, match="gains.integral: fixed to False"):
        make_controller("fxt-bs-sat", {"integral": True})


# --- 11. export-c --check: the verdict follows from the printed numbers ----------------------------------------------------------------
def test_a_failed_check_prints_the_number_that_fails_and_says_why(tmp_path):
    from fxtquad.codegen.native import find_compiler

    try:
        find_compiler()
    except Exception:
        if os.environ.get("FXTQUAD_REQUIRE_CC"):  # CI requires it: a missing compiler fails, it does not skip
            raise
        pytest.skip("no C compiler")
    g = tmp_path / "g.toml"
    g.write_text("kp_xy = 1e308\n")
    res = invoke("export-c", "-c", "pid", "--gains", g, "--out", tmp_path / "c", "--check")
    assert res.exit_code == 1, res.output
    out = res.stdout.splitlines()
    float_line = next(line for line in out if line.startswith("float build"))
    n = int(float_line.split("), ")[1].split(" outputs finite")[0])
    assert n > 0 and float_line.endswith("FAILED")
    err = res.stderr.splitlines()
    assert len(err) == 1 and err[0].startswith("error: --check: the float build has ") and f"{n} outputs" in err[0]
    assert "double build" in out[-2] and out[-2].endswith(": ok")


# --- the campaign file's size cap --------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("what", ["big", "/dev/zero", "fifo"])
def test_campaign_files_are_capped_and_must_be_regular(tmp_path, what):
    if what == "big":
        p = tmp_path / "big.toml"
        with p.open("wb") as fh:
            fh.truncate(MAX_CAMPAIGN_BYTES + 1)
        words = (f"{MAX_CAMPAIGN_BYTES + 1} bytes, more than the {MAX_CAMPAIGN_BYTES} allowed",)
    elif what == "fifo":
        p = tmp_path / "pipe.toml"
        os.mkfifo(p)
        words = ("not a regular file",)
    else:
        p, words = what, ("not a regular file",)
    refused(run(p, tmp_path / "o"), "campaign", words)
    assert not (tmp_path / "o").exists()


def test_the_shipped_campaign_passes_the_range_check(monkeypatch):
    camp = load_campaign("robustness", check=False)  # its flight-by-flight check: tests/test_campaign.py
    monkeypatch.setattr(campaign_spec, "EXACT_FLIGHTS", 0)
    seen = []
    check_flights(camp, lambda done, total: seen.append((done, total)))
    assert seen[-1][0] == seen[-1][1] > camp.size  # every flight's normal draws, then the values
