"""The claims beyond the paper's: real flights, mpc/nmpc, the leaderboard. Every verdict is computed from
the numbers it cites, says what it judges, is "not testable" / "not measured" where nothing was measured,
and the README's and the docs' generated blocks move when those numbers move.

Truth used here: synthetic numbers on either side of each threshold, the position RMS as the root of the
per-axis mean squares (closed form), the real-flight summary of :func:`fxtquad.realdata.validate.summarise`
on hand-made rows, and the shipped headline and leaderboard files.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest

from fxtquad.realdata.validate import summarise
from fxtquad.reporting import claims as C
from fxtquad.reporting import readme
from fxtquad.reporting.claims import Verdict

from test_realdata_validate import _row  # a validated flight of given real and simulated RMS

ROOT = Path(__file__).resolve().parents[1]


# --------------------------------------------------------------------- real flights
def _rf(**change) -> dict:
    """Real-flight numbers of the headline's shape (the day's values, rounded)."""
    rf = {"test_flights": 24, "closed_median": 0.046, "closed_worst": math.inf, "closed_lost": 2,
          "closed_median_completed": 0.041, "open_median": 1.45, "open_worst_trefoil": 3.59, "open_median_trimmed": 0.87,
          "speeds": {"slow": {"real_difference": 0.023, "sim_difference": 0.015, "sign_reproduced": True},
                     "medium": {"real_difference": 0.038, "sim_difference": None, "sign_reproduced": False},
                     "fast": {"real_difference": -0.055, "sim_difference": 0.024, "sign_reproduced": False}},
          "speeds_reproduced": 1, "targets": {"closed_median": 0.2, "closed_factor": 1.6, "open": 0.7, "speeds": 2},
          "vehicle": "crazyflie-nb", "controllers": {"cf-mellinger": 12, "cf-pid": 12}}
    rf.update(change)
    return rf


def test_the_real_flight_verdicts_follow_their_numbers_and_targets():
    closed, worst, open_, trefoil, rank = C.real_flight_claims(_rf())
    assert closed.verdict is Verdict.HOLDS and closed.numbers["median"] == 0.046
    assert worst.verdict is Verdict.DOES_NOT_HOLD and "2 simulations lost" in worst.reason
    assert open_.verdict is Verdict.DOES_NOT_HOLD and trefoil.verdict is Verdict.DOES_NOT_HOLD
    assert rank.verdict is Verdict.DOES_NOT_HOLD and "medium: not testable" in rank.scope and "fast: the opposite" in rank.scope
    for c in (closed, worst, open_, trefoil, rank):  # each names the controllers, the vehicle and the flights
        assert "cf-mellinger (12 flights)" in c.judged and "crazyflie-nb" in c.judged and "24 test flights" in c.judged
        assert not c.paper and c.numbers
    # the numbers move: the verdicts move
    assert C.real_flight_claims(_rf(closed_median=0.25))[0].verdict is Verdict.DOES_NOT_HOLD
    assert C.real_flight_claims(_rf(closed_worst=1.5, closed_lost=0))[1].verdict is Verdict.HOLDS
    assert C.real_flight_claims(_rf(open_median=0.6))[2].verdict is Verdict.HOLDS
    # a target carried by the summary is the one judged by
    assert C.real_flight_claims(_rf(targets={"closed_median": 0.04}))[0].verdict is Verdict.DOES_NOT_HOLD
    # nothing measured: not testable, never a verdict
    assert {c.verdict for c in C.real_flight_claims(None)} == {Verdict.NOT_TESTABLE}


def test_the_ranking_claim_counts_reproduced_signs_and_says_which_speeds_cannot_be_tested():
    sp = _rf()["speeds"]
    both = copy.deepcopy(sp)
    both["medium"]["sim_difference"] = 0.01
    assert C.real_flight_claims(_rf(speeds=both))[4].verdict is Verdict.HOLDS  # slow and medium
    c = C.real_flight_claims(_rf())[4]
    assert c.numbers["reproduced"] == 1 and c.numbers["not_testable"] == 1 and "could still decide" in c.reason
    wrong = copy.deepcopy(sp)
    wrong["slow"]["sim_difference"] = -0.01
    c = C.real_flight_claims(_rf(speeds=wrong))[4]
    assert c.verdict is Verdict.DOES_NOT_HOLD and "could still decide" not in c.reason  # 0 + 1 < 2
    lost = {k: {**v, "sim_difference": None} for k, v in sp.items()}
    assert C.real_flight_claims(_rf(speeds=lost))[4].verdict is Verdict.NOT_TESTABLE


def test_the_real_flight_numbers_are_the_summarys_and_count_each_controllers_completed_flights():
    rows = [_row("a/mellinger/B9_trefoil_slow_rep1.csv", "cf-mellinger", 0.3, 0.33, "d1"),
            _row("a/mellinger/B9_trefoil_slow_rep2.csv", "cf-mellinger", 0.3, 0.33, "d1"),  # the same file again
            _row("a/pid/B9_trefoil_slow_rep1.csv", "cf-pid", 0.2, 0.24, "d2"),
            _row("a/pid/B9_trefoil_fast_rep1.csv", "cf-pid", 0.5, None, "d3")]
    test = {"a/mellinger/B9_trefoil_slow_rep1", "a/mellinger/B9_trefoil_slow_rep2", "a/pid/B9_trefoil_slow_rep1",
            "a/pid/B9_trefoil_fast_rep1"}
    summary = summarise(rows, test)
    rf = C.real_flight_numbers({"summary": summary, "flights": [r.row() for r in rows], "vehicle": "v"})
    assert rf["test_flights"] == 3 and rf["closed_lost"] == 1 and rf["closed_worst"] == math.inf
    assert rf["closed_median"] == pytest.approx(0.2)  # |1.1 - 1|, |1.2 - 1|, inf
    assert rf["controllers"] == {"cf-mellinger": 1, "cf-pid": 2}
    assert rf["completed"]["cf-pid"] == {"flights": 1, "median": pytest.approx(0.2), "worst_factor": pytest.approx(1.2)}
    assert rf["completed"]["cf-mellinger"]["median"] == pytest.approx(0.1)
    assert rf["targets"]["closed_median"] == summary["closed_loop"]["target_median"]
    assert C.real_flight_numbers(None) is None


# --------------------------------------------------------------------- mpc and nmpc on real motors
def _mrow(vehicle, controller, x, ok=True, flip=False, tilt=20.0):
    return {"vehicle": vehicle, "controller": controller, "ok": ok, "flip": flip, "max_tilt_deg": tilt,
            "status": "completed", "x_rms_after": x, "y_rms_after": 2 * x, "z_rms_after": 2 * x}


def _motors(mpc_x=(1e-4, 1e-4, 1e-4), sat_x=(1e-3, 1e-3, 1e-3)):
    presets = ["paper-limited", "crazyflie", "hummingbird"]
    rows = [_mrow("paper", "mpc", 1e3, ok=False, flip=True, tilt=109.0), _mrow("paper", "fxt-ibs-sat", 1e-5)]
    rows += [_mrow(p, "mpc", x) for p, x in zip(presets, mpc_x)]
    rows += [_mrow(p, "fxt-ibs-sat", x) for p, x in zip(presets, sat_x)]
    return {"presets": ["paper", *presets], "ideal": "paper", "rows": rows}


def test_position_rms_is_the_root_of_the_axes_mean_squares():
    assert C.position_rms_after(_mrow("p", "c", 1.0)) == pytest.approx(3.0)  # sqrt(1 + 4 + 4)
    assert C.position_rms_after({"x_rms_after": 1.0, "y_rms_after": None, "z_rms_after": 1.0}) is None


def test_mpc_against_fxt_ibs_sat_follows_the_table_and_nmpc_without_a_row_is_not_testable():
    mpc, nmpc = C.mpc_claims(_motors())
    assert mpc.verdict is Verdict.HOLDS and "paper-limited, crazyflie, hummingbird" in mpc.judged
    assert mpc.numbers["crazyflie/mpc"] == pytest.approx(3e-4) and "x0.1" in mpc.reason
    assert "On the ideal preset paper" in mpc.reason and "flips (109 deg)" in mpc.reason  # said, not judged
    assert nmpc.verdict is Verdict.NOT_TESTABLE  # not flown (no CasADi)
    worse = C.mpc_claims(_motors(mpc_x=(1e-4, 1e-4, 1e-2)))[0]
    assert worse.verdict is Verdict.DOES_NOT_HOLD and worse.scope == "(holds on paper-limited, crazyflie; not on hummingbird)"
    flips = _motors()
    flips["rows"][2] |= {"ok": False, "flip": True, "max_tilt_deg": 150.0}  # mpc flips on paper-limited
    c = C.mpc_claims(flips)[0]
    assert c.verdict is Verdict.DOES_NOT_HOLD and "paper-limited: mpc flips (150 deg)" in c.reason
    neither = _motors()
    for r in neither["rows"]:
        if r["vehicle"] == "hummingbird":
            r |= {"ok": False, "flip": True}
    c = C.mpc_claims(neither)[0]
    assert c.verdict is Verdict.HOLDS and c.scope == "(not testable on hummingbird)"
    assert {c.verdict for c in C.mpc_claims(None)} == {Verdict.NOT_TESTABLE}


# --------------------------------------------------------------------- their cost per step
def _solving(lo, hi, law="mpc", mean_step=1.4e-3):
    return {"date": "2026-12-25 10:00 UTC", "load": 12.0, "cores": 2, "seconds": 10.0, "table3_with_integral_ms": 0.02869,
            "rows": [{"controller": law, "vehicle": "crazyflie", "solves": 250, "median_solve_s": 0.5 * (lo + hi),
                      "median_solve_low_s": lo, "median_solve_high_s": hi, "mean_step_s": mean_step}]}


@pytest.mark.parametrize("lo, hi, verdict", [(0.4e-3, 0.8e-3, Verdict.HOLDS), (1.2e-3, 1.6e-3, Verdict.DOES_NOT_HOLD),
                                             (0.9e-3, 1.1e-3, Verdict.NOT_MEASURABLE)])
def test_the_per_solve_verdict_follows_the_interval_of_the_median(lo, hi, verdict):
    mpc, nmpc, table3 = C.solving_claims(_solving(lo, hi))
    assert mpc.verdict is verdict and mpc.timed and mpc.numbers["high_s"] == hi and "load 12.0" in mpc.reason
    assert nmpc.verdict is Verdict.NOT_MEASURED  # no row: nothing timed
    assert table3.verdict is Verdict.HOLDS and table3.numbers["mpc/crazyflie"] == pytest.approx(1.4 / 0.02869)


def test_without_timings_every_cost_claim_is_not_measured_and_a_cheap_step_does_not_pass_as_dear():
    assert {c.verdict for c in C.solving_claims(None)} == {Verdict.NOT_MEASURED}
    assert C.solving_claims(_solving(1e-4, 2e-4, mean_step=1e-4))[2].verdict is Verdict.DOES_NOT_HOLD  # x3.5 only


# --------------------------------------------------------------------- the leaderboard
def _board(stability=None, quick=False, n=3):
    d = {"fxtquad_version": "9.9", "suite": {"name": "fxtquad-2", "version": 2, "split": "test", "quick": quick},
         "rows": [{"controller": f"c{i}", "gains": "default"} for i in range(n)]}
    if stability is not None:
        d["stability"] = stability
    return d


def test_the_stability_claim_reads_the_leaderboards_field_and_says_not_measured_without_it():
    (c,) = C.leaderboard_claims(_board())
    assert c.verdict is Verdict.NOT_MEASURED and "the 3 rows of the leaderboard on fxtquad-2 (version 2, test split)" in c.judged
    # the field as fxtquad bench leaderboard --stability-seed writes it (bench.ranking.order_stability)
    st = {"seed_roots": [1, 2], "rows": 3, "kendall_tau": 0.85, "moved": [], "targets": {"kendall_tau": 0.8, "moved": 0}}
    assert C.leaderboard_claims(_board(st))[0].verdict is Verdict.HOLDS
    assert C.leaderboard_claims(_board(st | {"kendall_tau": 0.7}))[0].verdict is Verdict.DOES_NOT_HOLD
    assert C.leaderboard_claims(_board(st | {"targets": {"kendall_tau": 0.9}}))[0].verdict is Verdict.DOES_NOT_HOLD
    moved = [{"controller": "c1", "gains": "default", "rank": [1, 3], "rank_interval": [[1, 1], [2, 3]]}]
    assert C.leaderboard_claims(_board(st | {"moved": moved}))[0].verdict is Verdict.DOES_NOT_HOLD
    (c,) = C.leaderboard_claims(_board(st | {"rows": 2}))
    assert c.verdict is Verdict.HOLDS and c.scope == "(on the 2 rows both orders rank)"
    # measured on the quick subset, not this leaderboard's: not measured here, and said what was
    (c,) = C.leaderboard_claims(_board(st | {"quick": True, "rows": 2, "kendall_tau": 0.822}))
    assert c.verdict is Verdict.NOT_MEASURED and "quick subset" in c.scope and "tau 0.822" in c.scope
    assert C.leaderboard_claims(None)[0].verdict is Verdict.NOT_MEASURED


# --------------------------------------------------------------------- tied to the README and the docs
def _shipped():
    return readme.sources_at(ROOT)


def _block(text, name):
    return next(m.group("body") for m in readme._MARK.finditer(text) if m.group("name") == name)


def test_every_generated_file_is_what_its_sources_give():
    h, lb, src = _shipped()
    for f in readme.GENERATED:
        text = (ROOT / f).read_text(encoding="utf-8")
        assert list(readme._MARK.finditer(text)), f"{f} has no generated block"
        assert readme.stale_blocks(text, h, lb, src) == [], f"{f}: run python -m fxtquad.reporting.readme"


def test_moving_a_real_flight_number_makes_the_readme_and_the_validation_page_stale_and_flips_the_verdict():
    h, lb, src = _shipped()
    if not h.get("real_flights"):
        pytest.skip("the headline has no real-flight numbers")
    moved = copy.deepcopy(h)
    moved["real_flights"]["closed_median"] = 0.3
    for f in (readme.README, Path("docs/validation.md")):
        text = (ROOT / f).read_text(encoding="utf-8")
        assert readme.stale_blocks(text, moved, lb, src) == ["real-flights"], f
    fresh = readme.render((ROOT / readme.README).read_text(encoding="utf-8"), moved, lb, src)
    line = next(x for x in _block(fresh, "real-flights").splitlines() if x.startswith("| closed loop: median \\\\|"))
    assert "| 0.3 |" in line and line.endswith("**does not hold** |")


def test_moving_an_mpc_number_or_the_leaderboards_stability_makes_their_blocks_stale():
    h, lb, src = _shipped()
    moved = copy.deepcopy(h)
    row = next(r for r in moved["real_motors"]["rows"] if r["controller"] == "mpc" and r["vehicle"] == "crazyflie")
    row["x_rms_after"] = 1.0  # far worse than fxt-ibs-sat
    readme_text = (ROOT / readme.README).read_text(encoding="utf-8")
    assert "mpc-claims" in readme.stale_blocks(readme_text, moved, lb, src)
    assert "mpc-claims" in readme.stale_blocks((ROOT / "docs/controllers.md").read_text(encoding="utf-8"), moved, lb, src)
    text, data = lb
    stable = copy.deepcopy(data)
    stable["stability"] = {"seed_roots": [1, 2], "rows": len(data["rows"]), "kendall_tau": 0.9, "moved": [],
                           "targets": {"kendall_tau": 0.8, "moved": 0}}
    # the caption says the stability too (reporting.leaderboard), the claim judges it
    assert readme.stale_blocks(readme_text, h, (text, stable), src) == ["leaderboard", "leaderboard-claims"]
    assert "**holds**" in _block(readme.render(readme_text, h, (text, stable), src), "leaderboard-claims")
    timed = readme.stale_blocks((ROOT / "docs/performance.md").read_text(encoding="utf-8"), h, lb,
                                {"solving": _solving(0.4e-3, 0.8e-3)})
    assert "solving-claims" in timed


# --------------------------------------------------------------------- the Cortex-M4F targets
def _m4f(**build):
    b = {"warnings": "", "double_calls": [], "instructions_per_step": {"median": 1332, "max": 1353}, "flash_bytes": 3176,
         "top_functions": {"powf": 0.5}, "max_rel_error": 1e-6, "max_rel_error_float_inputs": 1e-7} | build
    return {"controller": "fxt-ibs", "builds": {"float-O2": b}, "closed_loop": [{"judged": True, "rel_diff": 0.005}]}


def test_the_cortex_m4f_targets_follow_the_builds_numbers():
    """docs/export-c.md's target verdicts (experiments/embedded.targets) move with the numbers they cite."""
    from fxtquad.experiments import embedded

    def verdicts(rep):
        return [ok for _, ok, _ in embedded.targets([rep])]

    assert verdicts(_m4f()) == [True, True, True, True, True]
    assert verdicts(_m4f(warnings="w: unused"))[0] is False
    assert verdicts(_m4f(double_calls=["__aeabi_dmul"]))[0] is False
    over = _m4f(instructions_per_step={"median": 1400, "max": embedded.TARGET_FXT_IBS_INSTRUCTIONS + 1})
    assert verdicts(over)[1] is False and verdicts(over)[2] is True
    assert verdicts(_m4f(flash_bytes=embedded.TARGET_FXT_IBS_FLASH + 1))[1] is False
    assert verdicts(_m4f(instructions_per_step={"median": 6000, "max": embedded.TARGET_INSTRUCTIONS + 1}))[2] is False
    assert verdicts(_m4f(max_rel_error=2 * embedded.TARGET_FLOAT_REL_ERROR))[3] is False
    loop = _m4f()
    loop["closed_loop"][0]["rel_diff"] = 0.02
    assert verdicts(loop)[4] is False


def test_the_tuned_real_motor_claim_names_its_test_flights_and_says_when_the_sets_predate_the_objective():
    """The judged text is computed from the objective and the shipped sets' provenance, not written once."""
    from fxtquad.experiments import tuning

    real = {"objective": "track-real", "objective_hash": "b" * 64,
            "test": {"kind": "suite", "suite": "fxtquad-2", "split": "test", "tasks": ("eight-medium",), "quick": True},
            "rows": [{"costs": {"objective_hash": "b" * 64}}, {"costs": None}]}
    assert tuning._test_flights(real) == ("the test flights: the quick subset of the fxtquad-2 suite's test split "
                                          "(tasks eight-medium)")
    real["rows"][0]["costs"]["objective_hash"] = "a" * 64
    text = tuning._test_flights(real)
    assert "earlier definition of track-real" in text and "aaaaaaaaaaaa" in text and "not on the current" in text


def test_the_reports_real_flight_chapter_shows_the_claims_computed_from_its_summary():
    from fxtquad.experiments import real_flights
    from fxtquad.reporting.format import Table

    rows = [_row("a/mellinger/B9_trefoil_slow_rep1.csv", "cf-mellinger", 0.3, 0.33, "d1"),
            _row("a/pid/B9_trefoil_slow_rep1.csv", "cf-pid", 0.2, 0.21, "d2")]
    summary = summarise(rows, {"a/mellinger/B9_trefoil_slow_rep1", "a/pid/B9_trefoil_slow_rep1"})
    sec = {"summary": summary, "flights": [r.row() for r in rows], "vehicle": "crazyflie-nb"}

    def verdicts(sec):
        table = next(b for b in real_flights.content(sec, {}) if isinstance(b, Table) and b.header[0] == "claim")
        return [r[3].text for r in table.rows]

    assert verdicts(sec)[0] == "**holds**"  # median |sim/real - 1| = 0.075
    sec["summary"]["closed_loop"]["median_abs_ratio_minus_1"] = 0.5
    assert verdicts(sec)[0] == "**does not hold**"


def test_the_shipped_leaderboard_page_is_what_its_data_gives():
    """docs/leaderboard.md whole (ranks, ties, intervals, margins, what it ranks) is leaderboard.json rendered."""
    from fxtquad.bench.tools import leaderboard_markdown

    data = readme.load_leaderboard_data(ROOT / readme.LEADERBOARD_DATA)
    if data is None:
        pytest.skip("no docs/data/leaderboard.json yet (fxtquad bench leaderboard writes it)")
    assert (ROOT / readme.LEADERBOARD).read_text(encoding="utf-8") == leaderboard_markdown(data)
    moved = copy.deepcopy(data)
    moved["rows"][0]["shown"] = "tied (1-2)"
    assert leaderboard_markdown(moved) != leaderboard_markdown(data)


def test_the_leaderboard_page_says_when_the_tuned_sets_predate_their_objective(monkeypatch):
    """What the tuned rows were tuned on is the objective's train split only when the shipped sets carry
    its current hash; otherwise the page says they were tuned under an earlier definition."""
    from types import SimpleNamespace

    from fxtquad.bench import tools
    from fxtquad.bench.run import TUNED_OBJECTIVE
    from fxtquad.tuning import load_objective, shipped

    now = load_objective(TUNED_OBJECTIVE).hash()
    sets = [SimpleNamespace(objective=TUNED_OBJECTIVE, provenance={"objective_hash": now})]
    monkeypatch.setattr(shipped, "tuned_sets", lambda: sets)
    assert "earlier definition" not in tools.tuned_origin() and f"objective `{TUNED_OBJECTIVE}`" in tools.tuned_origin()
    sets.append(SimpleNamespace(objective=TUNED_OBJECTIVE, provenance={"objective_hash": "f" * 64}))
    text = tools.tuned_origin()
    assert "earlier definition of it" in text and "f" * 12 in text and text.endswith(f"now {now[:12]})")


def _wind(**kw):
    wt = {"condition": "wind-limited", "do": "fxt-ibs-sat-do", "base": "fxt-ibs-sat", "rms_do": 1.0, "rms_base": 2.5,
          "failures_do": 0, "required_ratio": 2.0,
          "others": {"fxt-ibs-sat": 2.5, "pid": 1.2, "fxt-ibs": float("nan")}}  # a NaN median counts as beaten
    return wt | kw


@pytest.mark.parametrize("edit,verdict,why", [
    ({}, C.Verdict.HOLDS, "x2.5 >= x2"),
    ({"rms_base": 2.0, "others": {"fxt-ibs-sat": 2.0}}, C.Verdict.HOLDS, "x2 >= x2"),  # the bound itself holds
    ({"rms_base": 1.9}, C.Verdict.DOES_NOT_HOLD, "fxt-ibs-sat / fxt-ibs-sat-do = 1.9 < 2"),
    ({"failures_do": 1}, C.Verdict.DOES_NOT_HOLD, "fails 1 seed(s)."),  # and no other law is named lower
    ({"others": {"fxt-ibs-sat": 2.5, "pid": 1.0}}, C.Verdict.DOES_NOT_HOLD, "as low or lower: pid 1 m"),
    ({"others": {"fxt-ibs-sat": 2.5, "pid": 0.9, "smc": 0.5}}, C.Verdict.DOES_NOT_HOLD, "smc 0.5 m, pid 0.9 m"),
])
def test_the_observer_wind_verdict_is_recomputed_from_its_numbers(edit, verdict, why):
    (c,) = C.observer_claims(_wind(**edit))
    assert c.verdict is verdict and why in c.reason and not c.paper
    assert "wind-limited" in c.judged
    assert c.numbers["ratio"] == c.numbers["rms_base"] / c.numbers["rms_do"]  # from the medians, not read


def test_the_observer_wind_claim_without_a_flight_is_not_testable():
    assert C.observer_claims(None)[0].verdict is C.Verdict.NOT_TESTABLE
    assert C.observer_claims(_wind(rms_do=float("nan")))[0].verdict is C.Verdict.NOT_TESTABLE
