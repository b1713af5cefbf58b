"""The "strongest baselines" experiment: its conditions, margins and verdicts, on made-up rows."""

from __future__ import annotations

import pytest

from fxtquad.experiments import baselines as B
from fxtquad.plant import PRESETS


def test_rotor_fault_is_the_missing_force_of_rotor_1_through_eq5():
    v = PRESETS["crazyflie"]
    ch = B.condition_changes("crazyflie", "rotor-fault", 0.25)
    df = 0.25 * v.m * v.g / 4
    assert ch["disturbance"]["force"]["value"] == pytest.approx([0.0, 0.0, -df])
    # eq. 5: u3 = (F3 - F1) l and u4 = (F4 + F2 - F1 - F3) l both grow by dF l; eq. 6 multiplies by k
    arm = v.moment_gain * v.l * df
    assert ch["disturbance"]["torque"]["value"] == pytest.approx([0.0, arm, arm])
    assert ch["disturbance"]["force"]["start"] == B.STEP_TIME
    step = B.condition_changes("hummingbird", "force-step", 0.1)["disturbance"]["force"]["value"]
    assert step == pytest.approx([0.1 * PRESETS["hummingbird"].m * 9.81, 0.0, 0.0])


def _rows(name, cond, oks, rms=0.1, veh="crazyflie"):
    values = B.CONDITIONS[cond][1]
    return [{"vehicle": veh, "condition": cond, "value": v, "controller": name, "ok": ok,
             "position_rms_after": rms} for v, ok in zip(values, oks)]


def test_margin_is_the_last_rung_before_the_first_failure():
    s = B.summarize(_rows("a", "force-step", [True, True, False, True]))
    assert s[0]["successes"] == 3 and s[0]["margin"] == B.FORCE_STEPS[1]
    s = B.summarize(_rows("a", "rotor-fault", [False, True, True, True]))
    assert s[0]["margin"] == 0.0
    assert B.summarize(_rows("a", "wind", [True, False, True]))[0]["margin"] is None


def test_indi_target_needs_pids_successes_and_margin_on_every_ladder():
    rows = (_rows("indi", "force-step", [True, True, True, False]) + _rows("pid", "force-step", [True, True, False, False])
            + _rows("indi", "rotor-fault", [True, False, True, True]) + _rows("pid", "rotor-fault", [True, True, False, False]))
    t = B.targets(B.summarize(rows), ["crazyflie"])
    assert [r["met"] for r in t["rows"]] == [True, False] and not t["met"]  # 3 >= 2 successes, but margin 0.1 < 0.2


def test_the_claim_needs_one_fixed_time_law_to_beat_both_rivals_in_every_case():
    rows = []
    for cond in ("wind", "rotor-fault", "model-error"):
        n = len(B.CONDITIONS[cond][1])
        rows += _rows("fxt-ibs-sat-do", cond, [True] * n, rms=0.01) + _rows("indi", cond, [True] * n, rms=0.02)
        rows += _rows("l1-se3", cond, [False] * n)
    assert B.audit(B.summarize(rows), ["crazyflie"])["verdict"] == "holds"
    rows = [dict(r, position_rms_after=0.03) if r["controller"] == "fxt-ibs-sat-do" and r["condition"] == "wind" else r
            for r in rows]
    c = B.audit(B.summarize(rows), ["crazyflie"])
    assert (c["verdict"], c["scope"]) == ("holds", "in 2 of 3 cases only") and c["per_case"]["crazyflie/wind"] == []
