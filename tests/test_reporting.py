"""Reporting: run directories read back, every figure, the HTML report, ``plot``/``compare``.

Runs are short real simulations (10 s spiral, 8 s step) relabelled as different
controllers; ``results`` is a realistic fake of what ``fxtquad reproduce`` writes.
Figures are checked for what they draw (axes, lines, units, degrees, the data itself),
not only that they were produced.
"""

from __future__ import annotations

import os

import dataclasses
import math
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread
from typer.testing import CliRunner

import fxtquad
from fxtquad.cli import app
from fxtquad.errors import InputError
from fxtquad.outputs import verify_output, write_manifest
from fxtquad.reporting import figures as F
from fxtquad.experiments.registry import SECTIONS
from fxtquad.experiments.report import per_controller_stems
from fxtquad.experiments.reproduce import Reproduction, document, draw_figures, write_reports
from fxtquad.reporting import RunData, compare_runs, load_run, load_runs, plotly_spiral_3d
from fxtquad.reporting.document import Document, Markdown, render_html, slug
from fxtquad.reporting.rundir import REQUIRED_COLUMNS

CTRLS = ("fxt-ibs", "pid", "smc")
CHROMIUM = Path("/usr/bin/chromium")
runner = CliRunner()


# --- fixtures ------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def base_spiral():
    sc = fxtquad.load_scenario("spiral").with_changes(scenario={"duration": 10.0})
    return fxtquad.simulate(sc, "pid")


@pytest.fixture(scope="module")
def spiral_runs(base_spiral):
    """Three spiral runs labelled as three controllers (slightly different paths)."""
    return [dataclasses.replace(base_spiral, controller=c, states=base_spiral.states * (1.0 + 0.003 * i))
            for i, c in enumerate(CTRLS)]


@pytest.fixture(scope="module")
def step_runs():
    sc = fxtquad.load_scenario("step-x").with_changes(scenario={"duration": 8.0})
    base = fxtquad.simulate(sc, "pid")
    return [dataclasses.replace(base, controller="fxt-ibs"),
            dataclasses.replace(base, controller="fxt-ibs-noint", states=base.states * 1.04)]


def fake_results(spiral_runs):
    ft_rows = [{"controller": c, "direction": d, "e0": e0,
                "settling_time": 3.0 + k * math.log10(e0) + (0.5 if d == "z" else 0.0), "status": "completed"}
               for c, k in (("fxt-ibs", 0.2), ("smc", 1.0)) for d in ("x", "z") for e0 in (0.1, 1.0, 10.0)]
    ft_rows.append({"controller": "smc", "direction": "x", "e0": 100.0, "settling_time": float("inf"),
                    "status": "diverged"})
    return {
        "fxtquad_version": fxtquad.__version__, "generated": "2025-01-01T00:00:00+00:00",
        "controllers": list(CTRLS),
        "table2": {
            "scenario": "spiral",
            "paper": {"pid": {"x": 0.30, "y": 0.31, "z": 0.005, "yaw": 0.35},
                      "smc": {"x": 0.067, "y": 0.082, "z": 0.051, "yaw": 0.11},
                      "fxt-ibs": {"x": 0.032, "y": 0.035, "z": 0.002, "yaw": 0.0}},
            "paper_row_for": {"pid": "pid", "smc": "smc", "fxt-ibs": "fxt-ibs"},
            "rows": [{"controller": r.controller, "status": r.status.value, "message": r.message,
                      "fail_time": r.fail_time, "metrics": r.metrics} for r in spiral_runs],
            "interpretation": "The **PID** baseline lags.\n\n- first `point`\n- second *point*\n\nEnd <b>x</b>.",
        },
        "fig13": {"tolerance": 0.02, "rows": [
            {"controller": "fxt-ibs", "status": "completed", "message": "", "settling_time": 3.1,
             "paper_settling_time": 3.4, "overshoot": 0.1},
            {"controller": "fxt-ibs-noint", "status": "completed", "message": "", "settling_time": 6.9,
             "paper_settling_time": 7.4, "overshoot": 0.0},
            {"controller": "pid", "status": "diverged", "message": "diverged at t = 1 s", "settling_time": float("inf"),
             "paper_settling_time": None, "overshoot": float("nan")}]},
        "table3": {"paper": {"with_integral_ms": 0.02869, "without_integral_ms": 0.05933},
                   "rows": [{"controller": c, "compiled_us": 0.4 + i, "python_us": 35.0 + 9 * i}
                            for i, c in enumerate(CTRLS)],
                   "call_overhead_us": 0.07, "ratio_with_without": 0.93, "ratio_with_without_paper_law": 1.1},
        "fixed_time": {"tolerance": 0.02, "duration": 60.0, "t_max": {"fxt-ibs": 4.0, "smc": 6.5}, "rows": ft_rows,
                       "directions": {"x": [1.0, 0.0, 0.0], "z": [0.0, 0.0, 1.0]}},
        "claims": [
            {"claim": "x error halved vs PID", "measured": "61 %", "verdict": "holds", "reason": "RMS, 100 s"},
            {"claim": "integral term halves step time", "measured": "0.93", "verdict": "does not hold",
             "scope": "for compiled kernels", "reason": "compiled kernels"}],
    }


@pytest.fixture(scope="module")
def results(spiral_runs):
    return fake_results(spiral_runs)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, base_spiral):
    return base_spiral.save(tmp_path_factory.mktemp("runs") / "pid")


REPORTED = CTRLS[:2]  # controllers with figures in the report (all three are in its tables)


@pytest.fixture(scope="module")
def report(tmp_path_factory, results, spiral_runs, step_runs):
    """The reproduction's reports (report.md, report.html, figures/) written from the fake results."""
    out = tmp_path_factory.mktemp("report")
    runs = [r for r in spiral_runs if r.controller in REPORTED]
    rep = Reproduction(dict(results), {"table2": runs, "fig13": step_runs})
    written, figs = write_reports(rep, out)
    return out, figs, written["html"]


def png_ok(fig, tmp_path, stem="f"):
    """Save the figure; the PNG must exist, be sizeable and not blank. Returns the PNG path."""
    png = F.save(fig, tmp_path, stem)
    assert png.stat().st_size > 5000 and (tmp_path / f"{stem}.svg").stat().st_size > 5000
    img = imread(png)
    assert img.shape[0] > 200 and img.shape[1] > 200
    assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 50
    return png


def legend_texts(ax):
    leg = ax.get_legend()
    return [t.get_text() for t in leg.get_texts()] if leg else []


# --- run directories -------------------------------------------------------------------------
def test_load_run_round_trips_the_result(run_dir, base_spiral):
    run = load_run(run_dir)
    assert run.controller == "pid" and run.label == "pid" and run.status == "completed"
    assert run.message == base_spiral.message and run.scenario == "spiral" and run.dt == base_spiral.dt
    assert run.metrics["x_rms"] == pytest.approx(base_spiral.metrics["x_rms"], rel=1e-12)
    assert run.scenario_config["reference"]["kind"] == "spiral"
    for name, _, _ in fxtquad.simulation.result.TIMESERIES_COLUMNS:
        np.testing.assert_allclose(run.column(name), base_spiral.column(name), rtol=1e-9, atol=1e-12)
    with pytest.raises(KeyError):
        run.column("nope")


def test_load_runs_makes_repeated_labels_unique(run_dir, tmp_path):
    other = tmp_path / "second"
    shutil.copytree(run_dir, other)
    labels = [r.label for r in load_runs([run_dir, other])]
    assert labels == [f"pid ({Path(run_dir).name})", "pid (second)"]


def _break(run_dir, tmp_path, file, text, manifest=True):
    """A copy of a run directory with one file replaced (or removed); with ``manifest`` the
    manifest is rewritten to match, as a hostile user could, so the checks behind it are reached."""
    bad = tmp_path / "bad"
    shutil.copytree(run_dir, bad)
    if text is None:
        (bad / file).unlink()
    else:
        (bad / file).write_text(text)
    if manifest:
        write_manifest(bad, command="tests: hand-broken run directory", sync=False)
    return bad


_HEADER = "t,x,y,z,phi,theta,psi,x_ref,y_ref,z_ref,psi_ref,phi_ref,theta_ref,f1,f2,f3,f4"
BAD_RUNS = {
    "missing-csv": ("timeseries.csv", None, "missing timeseries.csv"),
    "missing-json": ("metrics.json", None, "missing metrics.json"),
    "missing-toml": ("scenario.toml", None, "missing scenario.toml"),
    "csv-missing-columns": ("timeseries.csv", "t,x,y\n0,1,2\n", "missing column(s) z, phi"),
    "csv-non-numeric": ("timeseries.csv", _HEADER + "\n" + ",".join(["0"] * 17) + "\n" + "0.1,oops" + ",0" * 15 + "\n",
                        "malformed time series"),
    "csv-ragged": ("timeseries.csv", _HEADER + "\n" + ",".join(["0"] * 17) + "\n0.1,0\n", "malformed time series"),
    "csv-no-rows": ("timeseries.csv", _HEADER + "\n", "no data rows"),
    "csv-time-not-increasing": ("timeseries.csv", _HEADER + "\n" + "\n".join([",".join(["0"] * 17)] * 2) + "\n",
                                "increasing"),
    "csv-empty": ("timeseries.csv", "", "missing column(s)"),
    "json-malformed": ("metrics.json", '{"status": "completed", ', "malformed JSON"),
    "json-not-object": ("metrics.json", "[1, 2]", "expected a JSON object"),
    "json-no-metrics": ("metrics.json", '{"status": "completed", "controller": "pid"}', "'metrics'"),
    "toml-malformed": ("scenario.toml", "[scenario\nname =", "malformed TOML"),
}


@pytest.mark.parametrize("case", list(BAD_RUNS))
def test_load_run_rejects_malformed_directories(case, run_dir, tmp_path):
    file, text, words = BAD_RUNS[case]
    bad = _break(run_dir, tmp_path, file, text)
    with pytest.raises(InputError) as info:
        load_run(bad)
    msg = str(info.value)
    assert "\n" not in msg and words in msg, msg
    assert file in msg or "missing" in msg


def test_load_run_rejects_missing_directory_and_file_path(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_run(tmp_path / "nope")
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="not a directory"):
        load_run(tmp_path / "f")


# --- thinning ------------------------------------------------------------------------------------
def test_envelope_keeps_extremes_and_bounds_the_count():
    rng = np.random.default_rng(0)
    y = rng.normal(size=100_003)
    y[12_345], y[77_777] = 50.0, -40.0
    idx = F.envelope_index(y, 5000)
    assert len(idx) <= 5000 and np.all(np.diff(idx) > 0)
    assert {0, len(y) - 1, 12_345, 77_777} <= set(idx.tolist())
    assert len(F.envelope_index(y[:100], 5000)) == 100
    s = F.stride_index(100_001, 2000)
    assert len(s) <= 2000 and s[0] == 0 and s[-1] == 100_000


def _synthetic_run(n=100_001, label="long"):
    t = np.linspace(0.0, 100.0, n)
    cols = {name: np.zeros(n) for name in REQUIRED_COLUMNS}
    cols.update(t=t, x=np.sin(t), x_ref=np.sin(t) + 0.01, psi=np.full(n, 0.1), f1=np.full(n, 0.6))
    cols["f2"][50_000] = np.nan  # a gap must not break thinning
    return RunData(path=Path("."), label=label, controller=label, status="completed", message="",
                   scenario="spiral", dt=1e-3, metrics={"motor_force_limit": 1.3, "infeasible_share": 0.0},
                   scenario_config={}, columns=cols)


def test_long_runs_are_thinned_for_drawing():
    run = _synthetic_run()
    for fig in (F.fig_spiral_errors(run), F.fig_spiral_tracking(run), F.fig_motor_forces(run),
                F.fig_errors_all([run])):
        for ax in fig.axes:
            for line in ax.get_lines():
                assert len(line.get_xdata()) <= F.MAX_POINTS
    fig = F.fig_spiral_3d(run)
    assert all(len(ln.get_xdata()) <= F.MAX_3D_POINTS for ln in fig.axes[0].get_lines())


# --- figures -------------------------------------------------------------------------------------------
def test_fig_spiral_3d(spiral_runs, tmp_path):
    run = spiral_runs[1]
    fig = F.fig_spiral_3d(run)
    png_ok(fig, tmp_path)
    (ax,) = fig.axes
    assert ax.name == "3d"
    lines = F.data_lines(ax)
    assert [ln.get_label() for ln in lines] == ["reference", "flown (pid)"]
    xs, ys, zs = lines[1].get_data_3d()
    np.testing.assert_allclose(zs, run.column("z")[F.stride_index(len(run.t))])
    assert (ax.get_xlabel(), ax.get_ylabel(), ax.get_zlabel()) == ("x [m]", "y [m]", "z [m]")


def test_fig_spiral_errors_in_metres_and_degrees(spiral_runs, tmp_path):
    run = spiral_runs[2]
    fig = F.fig_spiral_errors(run)
    png_ok(fig, tmp_path)
    assert len(fig.axes) == 4
    assert [ax.get_ylabel() for ax in fig.axes] == ["e_x [m]", "e_y [m]", "e_z [m]", "e_yaw [deg]"]
    assert all(len(F.data_lines(ax)) == 1 for ax in fig.axes)
    assert fig.axes[-1].get_xlabel() == "time [s]" and "smc" in legend_texts(fig.axes[0])
    ex = F.data_lines(fig.axes[0])[0].get_ydata()
    truth = run.references[:, 0] - run.states[:, 8]  # x_ref - x, state index X = 8
    np.testing.assert_allclose(ex, truth[F.envelope_index(truth)])


def test_fig_spiral_tracking_six_panels_with_references(spiral_runs, tmp_path):
    run = spiral_runs[0]
    fig = F.fig_spiral_tracking(run)
    png_ok(fig, tmp_path)
    assert len(fig.axes) == 6
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["x [m]", "roll [deg]", "y [m]", "pitch [deg]", "z [m]", "yaw [deg]"]
    assert all(len(F.data_lines(ax)) == 2 for ax in fig.axes)
    assert legend_texts(fig.axes[0]) == ["reference", "fxt-ibs"]
    # the pitch panel is in degrees: compare with the result's theta and desired pitch
    ref, flown = F.data_lines(fig.axes[3])
    theta = run.column("theta")
    np.testing.assert_allclose(flown.get_ydata(), np.degrees(theta[F.envelope_index(np.degrees(theta))]))
    assert np.max(np.abs(ref.get_ydata())) == pytest.approx(np.degrees(np.max(np.abs(run.column("theta_ref")))))


def test_fig_motor_forces_band_and_lines(spiral_runs, tmp_path):
    run = spiral_runs[1]
    fig = F.fig_motor_forces(run)
    png_ok(fig, tmp_path)
    (ax,) = fig.axes
    assert [ln.get_label() for ln in F.data_lines(ax)] == ["F1", "F2", "F3", "F4"]
    band = [p for p in ax.patches if p.get_label().startswith("feasible")]
    assert len(band) == 1
    y0, height = band[0].get_y(), band[0].get_height()  # axhspan: a Rectangle, y in data units
    assert y0 == 0.0 and y0 + height == pytest.approx(run.vehicle.force_limit)
    assert ax.get_xlabel() == "time [s]" and "[N]" in ax.get_ylabel()


def test_fig_step_x_overlay(step_runs, tmp_path):
    fig = F.fig_step_x(step_runs, tolerance=0.02)
    png_ok(fig, tmp_path)
    (ax,) = fig.axes
    lines = F.data_lines(ax)
    assert len(lines) == 3 and lines[0].get_label() == "reference"
    assert lines[0].get_ydata()[-1] == pytest.approx(1.0)
    texts = legend_texts(ax)
    assert any(t.startswith("fxt-ibs-noint") for t in texts) and any(t.startswith("fxt-ibs") for t in texts)
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("time [s]", "x [m]")


def test_fig_errors_all_overlays_every_controller(spiral_runs, tmp_path):
    fig = F.fig_errors_all(spiral_runs)
    png_ok(fig, tmp_path)
    assert len(fig.axes) == 5
    assert all(len(F.data_lines(ax)) == len(CTRLS) for ax in fig.axes)
    assert fig.axes[0].get_yscale() == "log" and fig.axes[0].get_ylabel() == "|e_xyz| [m]"
    assert fig.axes[4].get_ylabel() == "e_yaw [deg]"
    assert legend_texts(fig.axes[0]) == list(CTRLS)
    colors = {ln.get_color() for ln in F.data_lines(fig.axes[0])}
    assert len(colors) == len(CTRLS)


def test_a_diverged_run_does_not_flatten_the_overlays(spiral_runs, step_runs):
    good = spiral_runs[0]
    n = 2000  # diverged early, and far away
    wild = dataclasses.replace(good, controller="paper-literal", status=fxtquad.Status.DIVERGED,
                               t=good.t[:n], states=good.states[:n] * 1e4, references=good.references[:n],
                               desired_attitude=good.desired_attitude[:n], motor_forces=good.motor_forces[:n])
    fig = F.fig_errors_all([good, wild])
    ex_good = good.column("x_ref") - good.column("x")
    lo, hi = fig.axes[1].get_ylim()
    assert lo >= ex_good.min() - 0.2 * np.ptp(ex_good) and hi <= ex_good.max() + 0.2 * np.ptp(ex_good)
    assert "paper-literal [diverged]" in legend_texts(fig.axes[0])
    fig3 = F.fig_paths_3d([good, wild])
    assert fig3.axes[0].get_xlim()[1] < 10.0  # the reference box, not 1e4 m
    assert "leave the view" in fig3.axes[0].get_title()
    view = plotly_spiral_3d([good, wild], include_plotlyjs=False)
    assert '"aspectmode":"manual"' in view and "leave the view" in view
    assert '"aspectmode":"data"' in plotly_spiral_3d([good], include_plotlyjs=False)
    assert F.focus_limits([np.array([0.0, 1.0])], [np.array([0.0, 2.0])]) is None
    assert F.focus_limits([np.array([0.0, 1.0])], [np.array([0.0, 100.0])]) == pytest.approx((-0.08, 1.08))


def test_fig_paths_3d(spiral_runs, tmp_path):
    fig = F.fig_paths_3d(spiral_runs)
    png_ok(fig, tmp_path)
    assert len(F.data_lines(fig.axes[0])) == 1 + len(CTRLS)


def test_fig_fixed_time_settling(results, tmp_path):
    ft = results["fixed_time"]
    fig = F.fig_fixed_time_settling(ft["rows"], ft["t_max"])
    png_ok(fig, tmp_path)
    (ax,) = fig.axes
    assert ax.get_xscale() == "log" and ax.get_ylabel() == "settling time [s]" and "[m]" in ax.get_xlabel()
    lines = F.data_lines(ax)
    worst = {ln.get_label(): ln for ln in lines if not ln.get_label().startswith("T_max")}
    bounds = [ln for ln in lines if ln.get_label().startswith("T_max")]
    assert sorted(worst) == ["fxt-ibs (worst direction)", "smc (worst direction)"] and len(bounds) == 2
    assert sorted(b.get_ydata()[0] for b in bounds) == [4.0, 6.5]
    # the line is the worst direction (z, +0.5 s) at each e0; the unsettled e0 = 100 m is a cross instead
    smc = worst["smc (worst direction)"]
    np.testing.assert_allclose(smc.get_xdata(), [0.1, 1.0, 10.0])
    np.testing.assert_allclose(smc.get_ydata(), [3.0 - 1.0 + 0.5, 3.5, 4.5])
    assert "did not settle" in legend_texts(ax)


def test_fig_compute_time(results, tmp_path):
    t3 = results["table3"]
    rows = t3["rows"] + [{"controller": "se3", "compiled_us": 2.0, "python_us": None}]
    fig = F.fig_compute_time(rows, paper=t3["paper"])
    png_ok(fig, tmp_path)
    (ax,) = fig.axes
    assert ax.get_yscale() == "log" and "[us]" in ax.get_ylabel()
    assert len(ax.patches) == 2 * len(rows) - 1  # the missing python value is left out
    assert [t.get_text() for t in ax.get_xticklabels()] == [r["controller"] for r in rows]
    assert sorted(ln.get_ydata()[0] for ln in F.data_lines(ax)) == pytest.approx([28.69, 59.33])


def test_figures_accept_run_data_like_results(run_dir, tmp_path):
    run = load_run(run_dir)
    for fig in (F.fig_spiral_3d(run), F.fig_spiral_errors(run), F.fig_spiral_tracking(run),
                F.fig_motor_forces(run)):
        assert fig.axes and all(F.data_lines(ax) for ax in fig.axes)


# --- report --------------------------------------------------------------------------------------------
def test_write_figures_draws_every_stem(report):
    out, figs, _ = report
    expected = ["view-3d", "errors_all"] + [s for c in REPORTED for s in per_controller_stems(c).values()]
    expected += ["step_x_integral", "compute_time", "fixed_time_settling"]
    assert list(figs) == expected  # each section's figures, in the order of the sections
    assert per_controller_stems("fxt-ibs")["3d"] == "spiral_3d_fxt-ibs"
    assert figs["view-3d"].png is None and 'id="spiral-3d"' in figs["view-3d"].html  # interactive: HTML only
    for stem, f in figs.items():
        if stem != "view-3d":
            assert f.png == out / "figures" / f"{stem}.png" and f.png.stat().st_size > 5000
            assert f.png.with_suffix(".svg").stat().st_size > 5000 and f.caption


def test_report_links_every_figure_and_has_every_table(report, results):
    out, figs, path = report
    assert path == out / "report.html"
    text = path.read_text(encoding="utf-8")
    for stem in figs:
        anchor = f"fig-{slug(stem)}"
        assert f'id="{anchor}"' in text and f'href="#{anchor}"' in text, stem
    assert len(re.findall(r'<figure id="fig-[^"]+"><img alt="[^"]*" src="data:image/png;base64,', text)) == len(figs) - 1
    for sid in ("claims", "table2", "fig13", "table3", "fixed-time"):
        assert f'<section id="{sid}">' in text and f'href="#{sid}"' in text
    assert text.count("<table") == 7  # table 2 (2), fig 13, table 3, fixed time (2), claims
    for c in CTRLS:
        assert f"<td>{c}</td>" in text
    assert "<td>0.005</td>" in text and "<td>0.082</td>" in text  # paper Table 2 values
    x_rms = results["table2"]["rows"][0]["metrics"]["x_rms"]
    assert f"<td>{x_rms:.4g}</td>" in text
    assert "<td>3.4</td>" in text and "<td>fxt-ibs-noint</td>" in text  # Fig. 13
    assert "28.69 us" in text and "0.93" in text  # Table 3
    assert "integral term halves step time" in text  # claims, coloured by their verdict
    assert '<td class="bad"><strong>does not hold for compiled kernels</strong></td>' in text
    assert '<td class="ok"><strong>holds</strong></td>' in text
    assert "<strong>PID</strong>" in text and "&lt;b&gt;x&lt;/b&gt;" in text  # interpretation, escaped
    assert "\u221e" in text and ">inf<" not in text  # one sign for a run that never settles


def test_report_md_and_html_show_the_same_tables(report):
    """One renderer: every table of report.md is in report.html, cell for cell, in the same order."""
    out, _, path = report
    md = (out / "report.md").read_text(encoding="utf-8")
    html = path.read_text(encoding="utf-8")
    md_tables = re.findall(r"(?m)^\| (.*) \|\n\|[-:|]+\|$", md)  # header rows
    html_tables = re.findall(r"<table[^>]*><thead><tr>(.*?)</tr>", html)
    assert len(md_tables) == len(html_tables) == 7
    for head_md, head_html in zip(md_tables, html_tables):
        assert [h.strip() for h in head_md.split(" | ")] == re.findall(r"<th>(.*?)</th>", head_html)
    md_rows = len(re.findall(r"(?m)^\| .* \|$", md)) - len(md_tables)
    assert md_rows == html.count("<tr>") - len(html_tables)
    for stem in ("errors_all", "step_x_integral", "compute_time", "fixed_time_settling"):
        assert f"[{stem}](figures/{stem}.png)" in md  # the figures, linked in their chapters


def test_report_is_self_contained(report):
    text = report[2].read_text(encoding="utf-8")
    assert not re.search(r"""<(script|img|link|iframe)[^>]+(src|href)=["']?(https?:)?//""", text, re.I)
    assert "<link" not in text
    assert text.count('id="spiral-3d"') == 1
    assert text.count("window.PlotlyConfig") == 1  # plotly.js inlined exactly once
    assert len(re.findall(r"<script[^>]*\bsrc=", text)) == 0


def test_report_without_sections_skips_with_notes(tmp_path):
    (paths, figs) = write_reports(Reproduction({}), tmp_path)
    text = paths["html"].read_text(encoding="utf-8")
    assert text.count("section skipped") == len(SECTIONS) == paths["markdown"].read_text().count("section skipped")
    assert "plotly" not in text.lower() and figs == {}
    only_t3 = {"table3": {"rows": [{"controller": "pid", "compiled_us": 1.0, "python_us": 20.0}]}}
    figs, stems = draw_figures(Reproduction(only_t3), tmp_path / "t3")
    assert list(figs) == ["compute_time"] and stems == {"table3": ["compute_time"]}


def test_markdown_blocks_render_through_markdown_it_and_escape_html():
    doc = Document("T", [Markdown("# Title\n\nSome **bold** and `x<1`.\n\n1. one\n2. two\n\n<script>alert(1)</script>")],
                   [])
    html = render_html(doc)
    assert "<h1>Title</h1>" in html and "<strong>bold</strong>" in html and "<code>x&lt;1</code>" in html
    assert "<ol>\n<li>one</li>\n<li>two</li>\n</ol>" in html and "<script>" not in html


# --- CLI -----------------------------------------------------------------------------------------------
def invoke(*args):
    return runner.invoke(app, [str(a) for a in args])


def assert_exit_2(res, words, out=None):
    assert res.exit_code == 2, (res.exit_code, res.output, res.exception)
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0], res.stderr
    assert res.stdout == "" and "Traceback" not in res.output
    if out is not None:
        assert not out.exists()


def test_cli_plot_writes_standard_figures(run_dir, tmp_path):
    rd = tmp_path / "r"
    shutil.copytree(run_dir, rd)
    res = invoke("plot", rd)  # default output: RUN_DIR/figures
    assert res.exit_code == 0, res.output
    out = rd / "figures"
    stems = ["spiral_3d_pid", "spiral_errors_pid", "spiral_tracking_pid", "motor_forces_pid"]
    for s in stems:
        assert (out / f"{s}.png").stat().st_size > 5000 and (out / f"{s}.svg").is_file()
    assert all(s in res.stdout for s in stems)
    assert sorted(p.name for p in rd.iterdir()) == ["figures", "manifest.json", "metrics.json", "scenario.toml",
                                                    "timeseries.csv"]
    assert sorted(f["path"] for f in verify_output(out)["files"]) == sorted(f"{s}.{e}" for s in stems
                                                                          for e in ("png", "svg"))
    verify_output(rd)  # the run directory is still complete: figures/ is an output of its own


def test_cli_plot_draws_the_observers_estimate_from_a_run_directory(tmp_path):
    sc = fxtquad.load_scenario("windy-spiral").with_changes(scenario={"duration": 3.0})
    res = fxtquad.simulate(sc, "fxt-ibs-do")
    rd = tmp_path / "do"
    res.save(rd)
    out = invoke("plot", rd, "--out", tmp_path / "figs")
    assert out.exit_code == 0, out.output
    png = tmp_path / "figs" / "estimate_fxt-ibs-do.png"
    assert png.stat().st_size > 5000 and png.with_suffix(".svg").is_file()
    # the truth read back from the run directory is the one computed from the result in memory
    # (to the precision timeseries.csv keeps)
    np.testing.assert_allclose(F.applied_force(load_run(rd)), F.applied_force(res), rtol=1e-6, atol=1e-9)
    assert np.max(np.abs(F.applied_force(res))) > 0.01  # the windy spiral's drag is there
    assert not F.has_estimate(load_run(run_dir_of(tmp_path)))


def run_dir_of(tmp_path):  # a run without an observer
    rd = tmp_path / "pid"
    fxtquad.simulate(fxtquad.load_scenario("hover").with_changes(scenario={"duration": 0.5}), "pid").save(rd)
    return rd


def test_cli_compare_overlays_runs(run_dir, tmp_path, base_spiral):
    other = tmp_path / "smc-run"
    dataclasses.replace(base_spiral, controller="smc", states=base_spiral.states * 1.01).save(other)
    out = tmp_path / "cmp"
    res = invoke("compare", run_dir, other, "--out", out)
    assert res.exit_code == 0, res.output
    md = (out / "compare.md").read_text()
    assert "| pid |" in md and "| smc |" in md and "x RMS [m]" in md and "yaw RMS [deg]" in md
    assert f"{base_spiral.metrics['x_rms']:.4g}" in md
    for s in ("errors_all", "paths_3d"):
        assert (out / f"{s}.png").stat().st_size > 5000 and (out / f"{s}.svg").is_file()
    assert "x RMS [m]" in res.stdout and "smc" in res.stdout  # the rich table, units kept
    with pytest.raises(InputError, match="at least two"):
        compare_runs([run_dir], tmp_path / "cmp2")


def test_cli_plot_and_compare_reject_bad_run_dirs(run_dir, tmp_path):
    out = tmp_path / "never"
    assert_exit_2(invoke("plot", tmp_path / "missing", "--out", out), "does not exist", out)
    bad = _break(run_dir, tmp_path, "metrics.json", "{not json")
    assert_exit_2(invoke("plot", bad, "--out", out), "malformed JSON", out)
    assert_exit_2(invoke("compare", run_dir, bad, "--out", out), "malformed JSON", out)
    assert_exit_2(invoke("compare", run_dir, "--out", out), "at least two", out)
    (tmp_path / "afile").write_text("x")
    assert_exit_2(invoke("plot", run_dir, "--out", tmp_path / "afile"), "not a directory")


# --- the report in a real browser --------------------------------------------------------------------------
def _chromium(tmp_path, *args):
    profile = tmp_path / f"profile-{len(list(tmp_path.iterdir()))}"
    cmd = [str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
           "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
           "--disable-sync", f"--user-data-dir={profile}", *args]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(not CHROMIUM.exists() and not os.environ.get("FXTQUAD_REQUIRE_BROWSER"),
                    reason="needs /usr/bin/chromium (CI installs it and sets FXTQUAD_REQUIRE_BROWSER)")
def test_report_renders_in_headless_chromium(report, tmp_path):
    path = report[2]
    url = path.resolve().as_uri()
    dom = _chromium(tmp_path, "--dump-dom", "--virtual-time-budget=10000", url).stdout
    start = dom.index('<div id="spiral-3d"')
    div = dom[start:dom.index("<script", start)]
    assert "js-plotly-plot" in div and "<canvas" in div and "gl-container" in div, div[:500]
    assert "WebGL is not supported" not in div
    for c in REPORTED:
        assert f">{c}</text>" in div  # the legend names every controller
    shot = tmp_path / "shot.png"
    _chromium(tmp_path, f"--screenshot={shot}", "--window-size=1200,900", "--virtual-time-budget=10000", url)
    img = imread(shot)
    assert img.shape[:2] == (900, 1200)
    assert len(np.unique(img.reshape(-1, img.shape[-1]), axis=0)) > 500
    # the 3D view sits in the main column (x > 250 px) below the header: not a flat background there
    assert np.std(img[150:850, 300:1150, :3]) > 0.02


def test_rigid_body_section_shows_every_row_and_verdict(tmp_path):
    """The rigid-body chapter: one table row per verdict, controller and fixed-time law."""
    from fxtquad.experiments.rigid_body import RESULTS_KEY, TITLE, content, tables
    from fxtquad.reporting.document import Chapter

    sec = {"plant": "rigid-body", "seconds": 1.0,
           "table2": {"rows": [{"controller": "pid", "status": "completed", "message": "completed", "fail_time": None,
                                "metrics": {"x_rms": 0.2, "y_rms": 0.1, "z_rms": 0.01, "yaw_rms": 1e-4, "max_tilt": 0.2},
                                "eq6": {"status": "completed", "fail_time": None, "x_rms": 0.1, "y_rms": 0.1,
                                        "z_rms": 0.01, "yaw_rms": 0.0, "max_tilt": 0.2},
                                "completes_both": True, "same_ending": True,
                                "rms_ratio": {"x": 2.0, "y": 1.0, "z": 1.0, "yaw": None}}]},
           "fixed_time": {"tolerance": 0.05, "duration": 60, "t_max": {}, "rows": [], "summary": [
               {"controller": "pid", "t_max": None, "runs": 42, "worst_eq6": 3.0, "worst_rigid": float("inf"),
                "completed_eq6": 42, "completed_rigid": 40, "within_t_max_eq6": None, "within_t_max_rigid": None,
                "max_tilt_deg_rigid": 30.0}]},
           "verdicts": [{"finding": "a", "eq6": "x", "rigid_body": "y", "transfers": False},
                        {"finding": "b", "eq6": "x", "rigid_body": "x", "transfers": True}]}
    t2, ft, vd = tables(sec)
    assert t2.rows[0][3] == "0.1 / 0.2" and t2.rows[0][7] == "2.000, 1.000"
    assert ft.rows[0][3] == "\u221e" and ft.rows[0][4] == "42 / 40 of 42" and ft.rows[0][5] == "\u2014 / \u2014"
    (paths, _) = write_reports(Reproduction({RESULTS_KEY: sec}), tmp_path, figures=False)
    assert f"## {TITLE}" in paths["markdown"].read_text() and "### Which verdicts transfer (1 of 2)" in \
        paths["markdown"].read_text()
    body = render_html(Document("T", [], [Chapter("rigid-body", TITLE, content(sec, {RESULTS_KEY: sec}))]))
    assert f'<section id="rigid-body"><h2>{TITLE}</h2>' in body and "Which verdicts transfer (1 of 2)" in body
    assert body.count("<tr>") == 1 + 2 + 1 + 1 + 1 + 1  # headers and rows of the three tables
    assert '<td class="bad">no</td>' in body and '<td class="ok">yes</td>' in body


def _fail_to_draw(run):
    raise InputError("this figure cannot be drawn")


def test_figures_drawn_in_parallel_are_the_files_drawn_in_order(tmp_path):
    run = fxtquad.simulate("hover", "pid")
    jobs = [("forces", F.fig_motor_forces, (run,)), ("errors", F.fig_spiral_errors, (run,)),
            ("tracking", F.fig_spiral_tracking, (run,))]
    serial = F.save_all(jobs, tmp_path / "a", workers=1)
    parallel = F.save_all(jobs, tmp_path / "b", workers=2)
    assert list(serial) == list(parallel) == ["forces", "errors", "tracking"]
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert len(names) == 6 and names == sorted(p.name for p in (tmp_path / "b").iterdir())
    for name in names:  # PNG and SVG byte for byte (no date, no random ids in the SVG)
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes(), name
    with pytest.raises(InputError, match="cannot be drawn"):  # a worker's error reaches the caller
        F.save_all(jobs[:1] + [("bad", _fail_to_draw, (run,))], tmp_path / "c", workers=2)
