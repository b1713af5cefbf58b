"""`fxtquad reproduce`: every experiment, every controller, the paper beside ours."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from fxtquad.cli import app
from fxtquad.control import REGISTRY
from fxtquad.experiments import paper_values as paper
from fxtquad.experiments.base import Claim, Verdict


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("repro")
    res = CliRunner().invoke(app, ["reproduce", "--out", str(out), "--quiet", "--no-figures"])
    assert res.exit_code == 0, res.output
    return out, json.loads((out / "results.json").read_text())


def test_results_json_is_strict_and_complete(reproduced):
    out, res = reproduced
    json.loads((out / "results.json").read_text(), parse_constant=lambda c: pytest.fail(f"non-strict {c}"))
    # every built-in but the laws that solve online (mpc, nmpc: the real-motor table flies them)
    assert set(res["controllers"]) == {n for n in REGISTRY if not REGISTRY[n].solves_online}
    for key in ("table2", "fig13", "table3", "fixed_time", "claims"):
        assert key in res
    from fxtquad.experiments.registry import SECTIONS

    # where the time went: every section's wall and CPU seconds (sections run side by side: each
    # wall within the whole; the CPU seconds of the sections within those of the whole)
    assert set(res["section_seconds"]) == {"compile", *(s.key for s in SECTIONS)}
    assert set(res["section_cpu_seconds"]) == {s.key for s in SECTIONS}
    assert max(res["section_seconds"].values()) <= res["simulation_seconds"]
    assert sum(res["section_cpu_seconds"].values()) <= res["simulation_cpu_seconds"] + 0.5


def test_table2_has_every_controller_and_the_papers_values(reproduced):
    out, res = reproduced
    rows = {r["controller"]: r for r in res["table2"]["rows"]}
    assert res["table2"]["paper"] == paper.TABLE2
    assert rows["fxt-ibs"]["status"] == "completed"
    assert rows["paper-literal"]["status"] in ("diverged", "control-non-finite")
    m = rows["fxt-ibs"]["metrics"]
    assert m["x_rms"] <= 0.032 and m["y_rms"] <= 0.035 and m["z_rms"] <= 0.002 and m["yaw_rms"] <= 1e-3
    md = (out / "report.md").read_text()
    for section in ("Table 2", "Fig. 13", "Table 3", "Fixed-time check", "Claims audit"):
        assert f"## {section}" in md
    assert "0.032" in md and "0.02869" not in md.split("## Table 3")[0]


def test_fig13_and_table3_carry_the_papers_numbers(reproduced):
    _, res = reproduced
    f13 = {r["controller"]: r for r in res["fig13"]["rows"]}
    assert f13["fxt-ibs"]["paper_settling_time"] == 7.4 and f13["fxt-bs"]["paper_settling_time"] == 3.4
    assert 0 < f13["fxt-ibs"]["settling_time"] < 20
    t3 = {r["controller"]: r for r in res["table3"]["rows"]}
    assert {n for n in REGISTRY if not REGISTRY[n].solves_online} <= set(t3)
    assert all(r["compiled_us"] > 0 and r["python_us"] > r["compiled_us"] for r in t3.values())
    assert all(r["compiled_us_low"] <= r["compiled_us"] <= r["compiled_us_high"] for r in t3.values())
    assert res["table3"]["paper"] == paper.TABLE3
    # the claim's verdict follows the interval of the interleaved ratio (tests/test_claims.py: every case)
    from fxtquad.experiments.paper import step_time_verdict

    pair = res["table3"]["pairs"]["fxt-ibs/fxt-bs"]
    assert pair["low"] <= pair["ratio"] <= pair["high"] and pair["rounds"] >= 15
    claim = next(c for c in res["claims"] if c["claim"].startswith("integral terms") and c["timed"])
    want, _ = step_time_verdict(pair["low"], pair["high"], paper.TABLE3["with_integral_ms"]
                                / paper.TABLE3["without_integral_ms"])
    assert claim["verdict"] == want.value


def test_fixed_time_laws_settle_under_their_bound(reproduced):
    _, res = reproduced
    ft = res["fixed_time"]
    assert sorted({r["e0"] for r in ft["rows"]}) == [0.1, 0.3, 1.0, 3.0, 10.0, 30.0, 100.0]
    assert len({r["direction"] for r in ft["rows"]}) >= 4
    for name in ("fxt-ibs", "fxt-bs"):
        worst = max(r["settling_time"] for r in ft["rows"] if r["controller"] == name)
        assert worst != "inf" and worst < ft["t_max"][name]


def test_claims_audit_covers_every_quantitative_claim(reproduced):
    _, res = reproduced
    claims = res["claims"]
    text = " ".join(c["claim"] for c in claims)
    for needle in ("50%", "80%", "2%", "60%", "yaw", "51.6%", "predefined", "smooth"):
        assert needle in text
    parsed = [Claim.from_dict(c) for c in claims]  # every verdict is a Verdict (ValueError otherwise)
    assert all(c.measured and c.reason for c in parsed)
    assert all(c.judged and c.numbers for c in parsed)  # each names what it judges and keeps its numbers
    smooth = next(c for c in parsed if "smooth" in c.claim)
    assert smooth.verdict is Verdict.DOES_NOT_HOLD and "fxt-ibs" in smooth.scope
    fixed = next(c for c in parsed if "predefined" in c.claim)  # a qualified verdict keeps its words in scope
    assert fixed.verdict is Verdict.NOT_TESTABLE and fixed.verdict_text.startswith("not testable")
    # the paper's law cannot fly the spiral: its reductions are not testable; its own Table 2 is judged beside them
    law = [c for c in parsed if c.claim.startswith("x-error 50%")]
    assert [c.verdict for c in law] == [Verdict.HOLDS, Verdict.NOT_TESTABLE]


def test_paper_law_is_flown_with_every_alpha_filter(reproduced):
    _, res = reproduced
    ps = res["paper_sensitivity"]
    assert len(ps["rows"]) == 4 * len(ps["taus"])
    assert {r["status"] for r in ps["rows"]} <= {"completed", "diverged", "control-non-finite"}
    assert all(r["fail_time"] is None or r["fail_time"] > 0 for r in ps["rows"])


def test_ideal_table2_is_bit_identical_to_the_reference(reproduced):
    # the reference was written by the engine before the robustness blocks existed
    ref = json.loads((Path(__file__).parent / "data" / "table2_reference.json").read_text())["rows"]
    _, res = reproduced
    rows = {r["controller"]: r for r in res["table2"]["rows"]}
    for name, want in ref.items():
        assert rows[name]["status"] == want["status"], name
        for key, val in want["metrics"].items():
            assert rows[name]["metrics"][key] == val, (name, key)


def test_beyond_the_paper_flies_every_condition(reproduced):
    out, res = reproduced
    bp = res["beyond_the_paper"]
    assert set(bp["conditions"]) == {"motors", "wind", "sensors", "model-error", "force-step", "wind-limited"}
    pairs = {(r["condition"], r["controller"]) for r in bp["rows"]}
    assert pairs == {(c, n) for c in bp["conditions"] for n in res["controllers"]}
    for r in bp["rows"]:
        assert 0 <= r["failures"] <= r["seeds"] == len(bp["conditions"][r["condition"]]["seeds"])
    surv = bp["survivors"]
    assert "fxt-ibs" in surv["sensors"] and "paper-literal" not in surv["wind"]
    md = (out / "report.md").read_text()
    assert "## Beyond the paper" in md and "### wind" in md and bp["summary"] in md


def test_beyond_the_paper_measures_the_observer_and_its_wind_target(reproduced):
    """The observer laws fly every condition; the wind target is measured and stated; the settling table."""
    out, res = reproduced
    ob = res["beyond_the_paper"]["observer"]
    wt = ob["wind_target"]
    assert wt["condition"] == "wind-limited" and isinstance(wt["met"], bool)
    assert wt["ratio"] == pytest.approx(wt["rms_base"] / wt["rms_do"])
    assert {(p["condition"], p["do"]) for p in ob["pairs"]} == {
        (c, d) for c in res["beyond_the_paper"]["conditions"]
        for d in ("fxt-ibs-do", "fxt-ibs-sat-do", "fxt-ibs-fxo", "fxt-ibs-sat-fxo")}
    for law in ("fxt-ibs-do", "fxt-ibs-fxo"):
        est = ob["estimates"][f"wind/{law}"]
        assert all(e < 0.2 * t for e, t in zip(est["error_rms"], est["truth_rms"]))  # the estimate follows the wind
    st = ob["settling"]
    assert all(r["fxo"] <= st["fxo_bound"] for r in st["rows"])  # fixed time, every decade
    eso = [r["eso"] for r in st["rows"] if r["kind"] == "disturbance"]
    assert eso == sorted(eso) or eso[-1] > 2 * eso[0]  # the smooth one grows with the error
    gw = ob["gust_windows"]
    assert len(gw["ratio"]) == len(gw["windows"]) and gw["kept"] == sorted(gw["kept"], reverse=True)
    md = (out / "report.md").read_text()
    assert "## Beyond the paper: with a disturbance observer" in md and ("**met**" in md or "**not met**" in md)
    assert "fixed-time observer" in md and "W [s]" in md


def test_rigid_body_section_flies_every_experiment_beside_eq6(reproduced):
    """Beyond the paper: Table 2 and the fixed-time check on the rigid body, next to eq. 6's numbers."""
    import math

    from fxtquad.experiments.paper import CONTROLLERS, FIXED_TIME_CONTROLLERS
    from fxtquad.experiments.rigid_body import RESULTS_KEY, TITLE
    from fxtquad.scenario import load_scenario
    from fxtquad.simulation import simulate

    out, res = reproduced
    sec = res[RESULTS_KEY]
    assert sec["plant"] == "rigid-body"
    rows = {r["controller"]: r for r in sec["table2"]["rows"]}
    assert list(rows) == [c for c in CONTROLLERS if c in REGISTRY]
    eq6 = {r["controller"]: r for r in res["table2"]["rows"]}
    for name, r in rows.items():
        assert r["eq6"]["status"] == eq6[name]["status"]
        assert r["completes_both"] == (r["status"] == eq6[name]["status"] == "completed")
        if r["completes_both"]:
            for ax in ("x", "y", "z"):
                assert r["eq6"][f"{ax}_rms"] == eq6[name]["metrics"][f"{ax}_rms"]
                assert r["rms_ratio"][ax] == r["metrics"][f"{ax}_rms"] / eq6[name]["metrics"][f"{ax}_rms"]
    # the rigid-body row is the rigid-body flight (flown again here, independently of the report)
    again = simulate(load_scenario("spiral").with_changes(plant={"model": "rigid-body"}), "pid")
    assert rows["pid"]["metrics"]["x_rms"] == again.metrics["x_rms"] != eq6["pid"]["metrics"]["x_rms"]
    ft = sec["fixed_time"]
    assert {s["controller"] for s in ft["summary"]} == {c for c in FIXED_TIME_CONTROLLERS if c in REGISTRY}
    assert len(ft["rows"]) == len(res["fixed_time"]["rows"])
    for s in ft["summary"]:
        worst = max(r["settling_time"] for r in ft["rows"] if r["controller"] == s["controller"])
        assert s["worst_rigid"] == worst
        if s["t_max"] is not None:
            assert s["within_t_max_rigid"] == (worst <= s["t_max"])
    for v in sec["verdicts"]:
        assert set(v) == {"finding", "eq6", "rigid_body", "transfers"} and isinstance(v["transfers"], bool)
    completes = next(v for v in sec["verdicts"] if v["finding"].startswith("which controllers complete"))
    assert completes["transfers"] == ([n for n, r in rows.items() if r["status"] == "completed"]
                                      == [n for n, r in rows.items() if r["eq6"]["status"] == "completed"])
    assert math.isfinite(sec["seconds"])
    md = (out / "report.md").read_text()
    assert f"## {TITLE}" in md and "| finding (on eq. 6) | eq. 6 | rigid body | transfers |" in md


def test_beyond_the_paper_on_real_motors(reproduced):
    """Issue 12 in the report: every controller on every limited-motor preset, the checks, the claim."""
    from fxtquad.experiments.saturation import REAL_PRESETS

    out, res = reproduced
    sec = res["beyond_the_paper_motors"]
    table = sec["motor_table"]
    assert set(table["presets"]) == {"paper", *REAL_PRESETS} and set(table["controllers"]) == set(REGISTRY)
    assert len(table["rows"]) == len(table["presets"]) * len(REGISTRY)
    for row in table["rows"]:
        if row["controller"] == "fxt-ibs-sat":
            assert row["ok"] and row["max_tilt_deg"] < 60.0, row
    assert sec["fixed_time"]["all_completed"] and sec["fixed_time"]["vehicle"] == "paper-limited"
    assert sec["wind"]["completed"]["fxt-ibs-sat"] == len(sec["wind"]["seeds"])
    assert sec["claim"] in res["claims"]
    assert "## Beyond the paper: real motors" in (out / "report.md").read_text()


def test_equal_budget_tuning_puts_default_and_tuned_gains_side_by_side(reproduced):
    """Table 2's default rows stay as they are; each shipped track-ideal set flies the same spiral
    beside them (the numbers of an independent simulate() call), and the audit judges both."""
    from fxtquad import simulate
    from fxtquad.tuning.shipped import tuned_sets

    out, res = reproduced
    sec = res["equal_budget_tuning"]
    t2 = {r["controller"]: r for r in res["table2"]["rows"]}
    assert [r["controller"] for r in sec["ideal"]["rows"]] == list(t2)
    for r in sec["ideal"]["rows"]:
        assert r["default"]["x_rms"] == t2[r["controller"]]["metrics"]["x_rms"]
    shipped = {t.controller: t for t in tuned_sets() if t.objective == "track-ideal" and t.vehicle == "paper"}
    assert {r["controller"] for r in sec["ideal"]["rows"] if r["tuned"]} == set(shipped) & set(t2)
    assert "paper-literal" not in shipped and "paper-intended" not in shipped
    if "pid" in shipped:
        row = next(r for r in sec["ideal"]["rows"] if r["controller"] == "pid")
        ref = simulate("spiral", "pid", online_metrics=True)  # default gains: the scenario names none
        tuned = simulate(load_scenario_with_gains("spiral", shipped["pid"].gains), "pid", online_metrics=True)
        assert row["tuned"]["x_rms"] == tuned.metrics["x_rms"] and row["tuned"]["x_rms"] != ref.metrics["x_rms"]
        assert row["costs"]["test_tuned"] == shipped["pid"].provenance["test_tuned"]
    md = (out / "report.md").read_text()
    assert "## Equal-budget tuning" in md
    judged = sec["claims"]  # the chapter's own audit, on both gain sets (the claims audit keeps the defaults')
    assert judged and not any("verdict_tuned" in c for c in res["claims"])
    assert all(c["verdict"] == c["verdict_tuned"] and "default gains: " + c["verdict_default"] in c["scope"]
               for c in judged)
    assert "### Claims audit, default and tuned gains" in md


def load_scenario_with_gains(name, gains):
    from fxtquad.scenario import load_scenario

    sc = load_scenario(name)
    return sc.with_changes(controller={**sc.controller.model_dump(), "gains": gains})


def test_report_md_is_rendered_again_from_results_json(reproduced):
    """The report is a function of results.json: rendering it again from the file gives the same report.md."""
    from fxtquad.experiments.reproduce import document, load_results
    from fxtquad.reporting.document import render_markdown

    out, _ = reproduced
    again = render_markdown(document(load_results(out / "results.json")), {}, out)
    assert again == (out / "report.md").read_text()


def test_the_fixed_time_check_can_fail_and_tells_the_laws_apart(reproduced):
    """Every controller is judged by the growth of its settling time per decade: the fixed-time laws are
    fixed-time on the attitude loop, the exponential ones grow, and the claim says which is which."""
    out, res = reproduced
    v = res["fixed_time_attitude"]["verdicts"]
    assert set(v) == set(res["controllers"])
    assert v["fxt-ibs"]["verdict"] == v["fxt-bs"]["verdict"] == "fixed-time in the tested range"
    assert v["se3"]["verdict"] == v["smc"]["verdict"] == "grows with the initial error"
    assert v["paper-literal"]["verdict"] == "does not settle"
    claim = next(c for c in res["claims"] if c["claim"].startswith("convergence within a predefined"))
    assert claim["verdict"] == "not testable as stated" and "fxt-ibs" in claim["scope"]
    assert "position loop" in claim["scope"] and claim["numbers"]["dt"] == res["fixed_time_attitude"]["dt"]
    md = (out / "report.md").read_text()
    assert "## Fixed-time check that can fail" in md and "last decade adds [s]" in md


def test_the_report_names_no_tracker_issue(reproduced):
    """Readers of report.md and report.html cannot see the tracker: no "issue 12" in either."""
    from fxtquad.experiments.reproduce import document, load_results
    from fxtquad.reporting.document import render_html

    from test_no_tracker_references import tracker_references

    out, _ = reproduced
    html = render_html(document(load_results(out / "results.json")))  # --no-figures writes no report.html
    assert not tracker_references((out / "report.md").read_text()), "report.md"
    assert not tracker_references(html), "report.html"


def test_the_readme_headline_is_what_this_reproduction_computes(reproduced):
    """README.md's result tables are rendered from docs/data/headline.json (tests/test_readme.py);
    this holds that file to a fresh reproduction, so the README cannot drift from the code."""
    from fxtquad.jsonsafe import revive
    from fxtquad.reporting import readme

    _, res = reproduced
    stored = readme.load_headline(Path(__file__).resolve().parents[1] / readme.HEADLINE)
    fresh = readme.headline(revive(res))
    assert readme.headline_differences(stored, fresh) == [], \
        "refresh with: fxtquad reproduce --out DIR && python -m fxtquad.reporting.readme --results DIR/results.json"
