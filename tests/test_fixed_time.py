"""The fixed-time check can fail: it tells a bounded settling time from one that grows with the error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fxtquad.experiments.fixed_time import ATT_DT, ATT_E0, ATT_LIMITS, ATT_STEPS, LOOP_DT, Verdict, judge, \
    run_attitude_check
from fxtquad.experiments.progress import SilentProgress

E0 = np.logspace(0, 5, 11)


def test_an_exponential_law_grows_by_a_constant_per_decade():
    lam = 5.0  # 1/s: T = ln(e0 / e_ball) / lam, ln(10)/lam = 0.46 s per decade for ever
    ts = np.log(E0 / 0.1) / lam
    v = judge(E0, ts)
    assert v["verdict"] is Verdict.GROWS
    assert v["last_decade"] == pytest.approx(math.log(10) / lam, rel=1e-9)


def test_a_fixed_time_law_has_shrinking_increments():
    k2, ball = 3.0, 1.0  # dz/dt = -k2 z^(3/2): T = 2/(k2 sqrt(ball)) - 2/(k2 sqrt(e0)), bounded by 2/(k2 sqrt(ball))
    ts = 2.0 / (k2 * math.sqrt(ball)) - 2.0 / (k2 * np.sqrt(E0))
    assert judge(E0, ts, bound=2.0 / k2)["verdict"] is Verdict.FIXED_TIME
    # the same curve against a bound it exceeds: the claim fails
    assert judge(E0, ts, bound=0.5 / k2)["verdict"] is Verdict.EXCEEDS_BOUND


def test_a_finite_time_law_grows():
    ts = 2.0 * np.sqrt(E0)  # dz/dt = -sqrt(z): T = 2 sqrt(e0), finite-time but not fixed-time
    assert judge(E0, ts)["verdict"] is Verdict.GROWS


def test_a_flight_that_does_not_settle_fails():
    ts = np.full(E0.shape, 0.1)
    ts[-1] = math.inf
    assert judge(E0, ts)["verdict"] is Verdict.FAILS


def test_on_the_vehicle_fxt_ibs_is_fixed_time_and_pid_is_not():
    res = run_attitude_check(SilentProgress(), ["fxt-ibs", "pid", "se3"])
    v = res["verdicts"]
    assert res["dt"] == ATT_DT < LOOP_DT and v["fxt-ibs"]["verdict"] == Verdict.FIXED_TIME.value
    assert v["fxt-ibs"]["worst"] <= res["t_max"]["fxt-ibs"]
    # the exponential laws settle quickly too, but their time grows with every decade (so the check can fail)
    assert v["se3"]["verdict"] == Verdict.GROWS.value and v["se3"]["last_decade"] > 0.03
    assert v["pid"]["verdict"] == Verdict.GROWS.value  # the widened limit box lets it brake from 1e5 rad/s
    assert len(res["rows"]) == 3 * len(ATT_E0) and all(r["dt"] == ATT_DT for r in res["rows"])
    assert len(res["step_rows"]) == 3 * len(ATT_E0) * len(ATT_STEPS)
    # the verdict is the converged step's: its curve is the judged one, and the convergence is measured
    for n in ("fxt-ibs", "pid", "se3"):
        fine = [r["settling_time"] for r in res["rows"] if r["controller"] == n]
        coarse = [r["settling_time"] for r in res["step_rows"] if r["controller"] == n and r["dt"] == ATT_STEPS[-2]]
        assert judge(ATT_E0, fine, res["t_max"].get(n), step=ATT_DT)["verdict"].value == v[n]["verdict"]
        assert v[n]["convergence"]["max_change"] == max(abs(a - b) for a, b in zip(coarse, fine))
        assert v[n]["convergence"]["max_change"] < 0.15 * v[n]["worst"]  # 1e-5 -> 1e-6: 1 %, the benchmark
    # at 1 ms the fxt-ibs curve falls in its last decade (a step artefact); converged it does not
    loop = [r["settling_time"] for r in res["step_rows"] if r["controller"] == "fxt-ibs" and r["dt"] == LOOP_DT]
    assert loop[-1] < loop[-2] and v["fxt-ibs"]["last_decade"] > 0 and v["fxt-ibs"]["worst"] > max(loop)
    assert v["fxt-ibs"]["loop"]["settles_up_to"] == ATT_E0[-1]


def test_the_checks_limit_box_lets_only_the_law_end_a_flight():
    """From 1e5 rad/s pid's yaw angle passes 1e4 rad before it has braked: the default box called that a
    divergence; the check's box does not."""
    from fxtquad.scenario import load_scenario
    from fxtquad.simulation import simulate

    sc = load_scenario("hover").with_changes(scenario={"duration": 0.3},
                                             initial={"position": [0.0, 0.0, 0.0], "rates": [0.0, 0.0, 1e5]})
    boxed = simulate(sc, "pid")
    assert boxed.status.value == "diverged" and "psi went out of bounds" in boxed.message
    assert simulate(sc.with_changes(limits=ATT_LIMITS), "pid").status.value == "completed"
