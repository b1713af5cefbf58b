"""The claims audit: every verdict is computed from the numbers it cites, names what it judges, and
moves when those numbers move (tests/test_reproduce.py holds the stored numbers to a reproduction).

Truth used here: the paper's Table 2 and Table 3 recomputed by hand; synthetic results whose numbers
sit on either side of each claim's threshold; the laws' own kernels near zero error.
"""

from __future__ import annotations

import copy
import math

import pytest

from fxtquad.experiments import paper
from fxtquad.experiments.base import Claim, Verdict
from fxtquad.experiments.fixed_time import Verdict as FT

RAD = math.pi / 180.0


def _t2row(name, status="completed", x=0.02, y=1e-4, yaw_deg=0.0, fail=None):
    return {"controller": name, "status": status, "fail_time": fail, "message": "",
            "metrics": {"x_rms": x, "y_rms": y, "z_rms": 1e-3, "yaw_rms": yaw_deg * RAD}}


def results():
    """A small results dict of the shape the reproduction gives the audit (the day's numbers, rounded)."""
    t2 = {"rows": [_t2row("fxt-ibs", x=0.0198, y=4.42e-5), _t2row("fxt-bs", x=0.0232, y=5.2e-5),
                   _t2row("paper-literal", "diverged", math.nan, math.nan, fail=0.003),
                   _t2row("paper-intended", "diverged", math.nan, math.nan, fail=0.004),
                   _t2row("smc", x=0.0458, y=2e-4), _t2row("pid", x=0.101, y=0.0106)]}
    f13 = {"tolerance": 0.02, "rows": [
        {"controller": "fxt-ibs", "status": "completed", "settling_time": 2.59, "paper_settling_time": 7.4},
        {"controller": "fxt-bs", "status": "completed", "settling_time": 1.24, "paper_settling_time": 3.4},
        {"controller": "paper-intended", "status": "diverged", "settling_time": math.inf, "paper_settling_time": 7.4},
        {"controller": "paper-literal", "status": "completed", "settling_time": math.inf,
         "paper_settling_time": 7.4}]}
    t3 = {"pairs": {"fxt-ibs/fxt-bs": {"ratio": 1.01, "low": 0.97, "high": 1.06, "rounds": 21, "with": "fxt-ibs",
                                       "without": "fxt-bs"}}, "load": 9.0, "ratio_with_without": 1.01}
    ft = {"t_max": {"fxt-ibs": 10.0}, "rows": [
        {"controller": "fxt-ibs", "direction": "x", "e0": e, "settling_time": 1.0 + e / 10, "status": "completed"}
        for e in (0.1, 1.0, 10.0, 100.0)]}
    e0 = [1e2, 1e3, 1e4, 1e5]
    att = {"e0": e0, "dt": 1e-5, "rows": [
        {"controller": n, "e0": e, "settling_time": math.inf, "status": "diverged"} for n in paper.PAPER_LAWS for e in e0],
        "verdicts": {"fxt-ibs": {"verdict": FT.FIXED_TIME.value, "last_decade": 0.004},
                     "smc": {"verdict": FT.GROWS.value, "last_decade": 0.19},
                     **{n: {"verdict": FT.FAILS.value, "last_decade": None} for n in paper.PAPER_LAWS}}}
    probe = {"paper-literal": {"u": [1e3, 1e6, 1e8], "u_zero_finite": True, "growth": 1e3, "jump": 0.0},
             "paper-intended": {"u": [2.0, 2.0, 1.1], "u_zero_finite": True, "growth": 1.0, "jump": 1.0},
             "fxt-ibs": {"u": [92.0, 18.0, 3.5], "u_zero_finite": True, "growth": 0.2, "jump": 1e-9}}
    return {"table2": t2, "fig13": f13, "table3": t3, "fixed_time": ft, "fixed_time_attitude": att,
            "smoothness": probe}


def _claim(claims, start, judged_start=None) -> Claim:
    found = [c for c in claims if c.claim.startswith(start) and (judged_start is None or c.judged.startswith(judged_start))]
    assert len(found) == 1, (start, [c.claim for c in claims])
    return found[0]


def test_the_papers_percentages_against_its_own_tables():
    """1 - proposed/baseline from Table 2 as printed (0.032/0.30, 0.035/0.31, 0.032/0.067, 0.035/0.082),
    and Table 3's 1 - 0.02869/0.05933."""
    claims = {c.claim: c for c in paper.paper_table_claims()}
    want = {"x-error 50% lower than PID": (0.8933, Verdict.HOLDS), "y-error 80% lower than PID": (0.8871, Verdict.HOLDS),
            "x-error 2% lower than SMC": (0.5224, Verdict.HOLDS),
            "y-error 60% lower than SMC": (0.5732, Verdict.DOES_NOT_HOLD)}
    for start, (implied, verdict) in want.items():
        c = next(c for t, c in claims.items() if t.startswith(start))
        assert c.numbers["table2_implied"] == pytest.approx(implied, abs=1e-4) and c.verdict is verdict
        assert "text and table disagree" in c.scope and c.judged.startswith("the paper's own Table 2")
    step = next(c for t, c in claims.items() if t.startswith("integral terms"))
    assert step.numbers["table3_implied"] == pytest.approx(0.5164, abs=1e-4) and step.verdict is Verdict.HOLDS


def test_every_claim_names_what_it_judges_and_the_numbers_of_its_verdict():
    claims = paper.audit_claims(results())
    assert all(c.judged and c.numbers for c in claims), [c.claim for c in claims if not (c.judged and c.numbers)]
    back = [Claim.from_dict(c.as_dict()) for c in claims]
    assert back == claims  # results.json keeps all of it


def test_the_reductions_on_a_law_that_cannot_fly_are_not_testable_and_follow_its_numbers_once_it_flies():
    res = results()
    c = _claim(paper.audit_claims(res), "x-error 50%", "paper-literal")
    assert c.verdict is Verdict.NOT_TESTABLE and "cannot fly" in c.reason
    for n in paper.PAPER_LAWS:  # the paper's law flies: its reduction against pid decides
        res["table2"]["rows"][[r["controller"] for r in res["table2"]["rows"]].index(n)] = _t2row(n, x=0.04)
    c = _claim(paper.audit_claims(res), "x-error 50%", "paper-literal")
    assert c.verdict is Verdict.HOLDS and c.numbers["reduction_paper-literal"] == pytest.approx(1 - 0.04 / 0.101)
    res["table2"]["rows"][2]["metrics"]["x_rms"] = 0.09  # 11 % lower only
    assert _claim(paper.audit_claims(res), "x-error 50%", "paper-literal").verdict is Verdict.DOES_NOT_HOLD


def test_the_yaw_verdict_follows_the_yaw_errors():
    res = results()
    assert _claim(paper.audit_claims(res), "yaw error").verdict is Verdict.HOLDS_TRIVIALLY  # pid and smc: 0 too
    res["table2"]["rows"][5]["metrics"]["yaw_rms"] = 0.1 * RAD  # pid's yaw moves
    res["table2"]["rows"][4]["metrics"]["yaw_rms"] = 0.1 * RAD
    assert _claim(paper.audit_claims(res), "yaw error").verdict is Verdict.HOLDS
    res["table2"]["rows"][0]["metrics"]["yaw_rms"] = 0.01 * RAD  # above what Table 2 prints as 0
    assert _claim(paper.audit_claims(res), "yaw error").verdict is Verdict.DOES_NOT_HOLD


@pytest.mark.parametrize("low, high, verdict", [(0.97, 1.06, Verdict.NOT_MEASURABLE), (1.1, 1.3, Verdict.DOES_NOT_HOLD),
                                                (0.40, 0.50, Verdict.HOLDS), (0.60, 0.80, Verdict.DOES_NOT_HOLD),
                                                (math.nan, math.nan, Verdict.NOT_MEASURABLE)])
def test_the_step_time_verdict_follows_the_interval(low, high, verdict):
    res = results()
    res["table3"]["pairs"]["fxt-ibs/fxt-bs"] |= {"low": low, "high": high}
    c = _claim(paper.audit_claims(res), "integral terms", "fxt-ibs")
    assert c.verdict is verdict and c.timed and c.numbers["low"] is low


def test_fig13_is_not_testable_while_the_papers_law_cannot_settle_and_compares_the_times_once_it_does():
    res = results()
    assert _claim(paper.audit_claims(res), "Fig. 13").verdict is Verdict.NOT_TESTABLE
    for r in res["fig13"]["rows"][2:]:
        r |= {"status": "completed", "settling_time": r["paper_settling_time"] * 1.05}
    assert _claim(paper.audit_claims(res), "Fig. 13").verdict is Verdict.HOLDS
    res["fig13"]["rows"][2]["settling_time"] = 20.0
    assert _claim(paper.audit_claims(res), "Fig. 13").verdict is Verdict.DOES_NOT_HOLD


def test_the_fixed_time_claim_on_a_law_that_diverges_is_not_testable_and_says_which_laws_are_fixed_time():
    res = results()
    c = _claim(paper.audit_claims(res), "convergence within")
    assert c.verdict is Verdict.NOT_TESTABLE and "fxt-ibs" in c.scope and c.numbers["dt"] == 1e-5
    flew = copy.deepcopy(res)
    for r in flew["fixed_time_attitude"]["rows"]:
        r["status"] = "completed"  # it flies but does not settle: the claim fails
    assert _claim(paper.audit_claims(flew), "convergence within").verdict is Verdict.DOES_NOT_HOLD
    flew["fixed_time_attitude"]["verdicts"]["paper-intended"]["verdict"] = FT.FIXED_TIME.value
    assert _claim(paper.audit_claims(flew), "convergence within").verdict is Verdict.HOLDS


def test_the_smoothness_verdict_follows_the_probe():
    res = results()
    c = _claim(paper.audit_claims(res), "the control law is smooth")
    assert c.verdict is Verdict.DOES_NOT_HOLD and "fxt-ibs" in c.scope
    assert "unbounded" in c.reason and "discontinuous" in c.reason
    res["smoothness"]["paper-literal"] |= {"growth": 0.5}
    res["smoothness"]["paper-intended"] |= {"jump": 1e-9}
    assert _claim(paper.audit_claims(res), "the control law is smooth").verdict is Verdict.HOLDS


def test_the_probe_measures_the_laws_kernels_near_zero_error():
    """The printed law's command grows as 1/e toward zero (x1000 a decade here), the intended reading jumps
    across zero (its sgn), fxt-ibs does neither."""
    probe = paper.smoothness_probe(("paper-literal", "paper-intended", "fxt-ibs"))
    lit, intended, ours = probe["paper-literal"], probe["paper-intended"], probe["fxt-ibs"]
    assert lit["growth"] > 100 and lit["u"][2] > 1e6
    assert intended["jump"] > 0.1 and intended["growth"] < paper.PROBE_GROWTH
    assert ours["growth"] < 1 and ours["jump"] < 1e-6 and ours["u_zero_finite"]
    assert paper._smooth(ours)[0] and not paper._smooth(lit)[0] and not paper._smooth(intended)[0]
