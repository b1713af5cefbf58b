"""The batch engine and the online metrics hold to their contract.

* ``fly_batch`` returns what ``simulate()`` returns: the same status and message, the
  metrics of ``compute_metrics`` to 1e-12 relative, and bit for bit those of
  ``simulate(..., online_metrics=True)`` (what a campaign stores and replays);
* a flight's numbers do not depend on the flights batched with it;
* where the accumulator cannot be exact, the flight is flown by ``simulate()``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fxtquad.control import PythonController
from fxtquad.metrics import compute_metrics
from fxtquad.metrics.online import (_COS_MARGIN, _cos_min, _wrapped, accumulate, finish, metric_params, needs_exact,
                                    new_accumulator)
from fxtquad.plant.vehicle import get_vehicle
from fxtquad.scenario.config import load_scenario, parse_scenario
from fxtquad.simulation import simulate
from fxtquad.simulation.batch import fly_batch

RTOL = 1e-12


def _scenario(base, **tables):
    data = load_scenario(base).model_dump()
    for table, vals in tables.items():
        if isinstance(vals, dict) and isinstance(data.get(table), dict):
            data[table] = {**data[table], **vals}
        else:
            data[table] = vals
    return parse_scenario(data)


def _cases():
    gusty = _scenario("windy-spiral", scenario={"duration": 45.0})  # its gust at 40 s: a recovery window
    step = _scenario("hover", scenario={"duration": 12.0},
                     disturbance={"force": {"kind": "step", "start": 5.0, "value": [1.0, 0.0, 0.0]}})
    return [
        ("spiral", "fxt-ibs"), ("spiral", "pid"), ("spiral", "se3"), ("spiral", "smc"),
        ("spiral", "paper-literal"),  # diverges
        ("step-x", "fxt-bs"), ("hover", "paper-intended"),
        (_scenario("spiral", scenario={"duration": 15.0}, vehicle={"preset": "paper-limited"}), "fxt-ibs-sat"),
        (_scenario("spiral", scenario={"duration": 15.0}, vehicle={"preset": "paper-limited"}), "fxt-ibs"),
        (gusty, "fxt-ibs-sat"), (step, "fxt-ibs"), (step, "pid"),
        (_scenario("spiral", scenario={"duration": 12.0}, output={"log_every": 7}), "fxt-ibs"),
        (_scenario("spiral", scenario={"duration": 12.0}, controller={"rate": 250.0}), "pid"),
        (_scenario("spiral", scenario={"duration": 12.0}, plant={"model": "rigid-body"}), "se3"),
        (step, "fxt-ibs-do"),  # the disturbance-observer laws (issue 13): 22 more controller states
        (_scenario("spiral", scenario={"duration": 15.0}, vehicle={"preset": "paper-limited"}), "fxt-ibs-sat-do"),
        (_scenario("spiral", scenario={"duration": 8.0}, vehicle={"preset": "hummingbird"}, **EVENTS), "fxt-ibs-sat"),
    ]


#: A delay line (the actuator's discrete state) and scheduled changes between step times (a fault, a payload).
EVENTS = {"actuators": {"delay": 0.006}, "faults": {"motors": [2], "efficiency": 0.7, "start": 3.0004},
          "payload": {"mass": 0.05, "offset": [0.0, 0.02, 0.0], "start": 5.0002}}


CASES = _cases()


def _close(a, b) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b or abs(a - b) <= RTOL * abs(b)


def _bits(a, b) -> bool:
    a, b = float(a), float(b)
    return (math.isnan(a) and math.isnan(b)) or a == b


@pytest.fixture(scope="module")
def batched():
    return fly_batch(CASES)


@pytest.mark.parametrize("i", range(len(CASES)))
def test_batch_equals_simulate(batched, i):
    scenario, controller = CASES[i]
    got = batched[i]
    ref = simulate(scenario, controller)
    assert got.status == ref.status and got.message == ref.message
    m = compute_metrics(ref)
    assert list(got.metrics) == list(m)  # the same keys, in the same order
    bad = {k: (got.metrics[k], m[k]) for k in m if not _close(got.metrics[k], m[k])}
    assert not bad
    online = simulate(scenario, controller, online_metrics=True).metrics
    assert all(_bits(got.metrics[k], online[k]) for k in m)


def test_the_cases_cover_what_they_claim(batched):
    by = [r.metrics for r in batched]
    assert batched[4].status.value == "diverged"
    assert any(m["saturation_share"] > 0 for m in by)
    assert any(math.isfinite(m["recovery_time"]) and m["recovery_time"] > 0 for m in by)
    assert any(m["recovery_time"] == math.inf for m in by) and any(m["recovery_time"] == 0.0 for m in by)
    assert any(0 < m["infeasible_command_share"] < 1 for m in by)
    assert any(0 < m["survival_time"] < m["duration"] for m in by)  # a flight that left the 2 m band
    assert all(r.path == "batch" for r in batched)


def test_a_flight_does_not_depend_on_its_batch():
    alone = fly_batch([CASES[0]])[0].metrics
    mates = fly_batch([CASES[1], CASES[0], CASES[0], ("spiral", "fxt-ibs")])
    for r in mates[1:]:
        assert all(_bits(r.metrics[k], alone[k]) for k in alone)


def test_python_controllers_are_flown_by_simulate():
    class Hold(PythonController):
        name = "hold"

        def law(self, t, x, xc, r, vehicle):
            return np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0]), np.zeros(0)

    sc = _scenario("hover", scenario={"duration": 1.0})
    got = fly_batch([(sc, Hold())])[0]
    assert got.path == "simulate"
    ref = simulate(sc, Hold()).metrics
    assert all(_close(got.metrics[k], ref[k]) for k in ref)


def _rows(acc, mp, ev, n, e=0.01, u=(2.6, 0.0, 0.0, 0.0), f=0.65):
    y = np.zeros(12)
    r = np.zeros(18)
    sig = np.full(4, f)
    for k in range(n):
        y[6] = e  # x position: the error is -e
        accumulate(k * 1e-3, y, r, np.array(u), np.zeros(2), sig, mp, ev, acc)


def test_values_beyond_the_unscaled_range_ask_for_the_series():
    mp, ev = metric_params(get_vehicle("paper"), ("f1", "f2", "f3", "f4"), [])
    for kw, expect in (({}, False), ({"e": 1e150}, True), ({"e": 1e-150}, True), ({"u": (1e141, 0, 0, 0)}, True),
                       ({"f": 1e-145}, True), ({"e": math.nan}, True), ({"e": 0.0}, False)):
        acc = new_accumulator(1)[0]
        _rows(acc, mp, ev, 5, **kw)
        assert needs_exact(acc) is expect, kw


def test_finish_of_an_empty_accumulator_is_nan_not_an_error():
    mp, _ = metric_params(get_vehicle("paper"), ("f1", "f2", "f3", "f4"), [])
    m = finish(new_accumulator(1)[0], False, mp)
    assert math.isnan(m["x_rms"]) and m["failed"] is True and m["control_effort"] == 0.0


@pytest.mark.parametrize("d", [0.0, -math.pi, math.pi, 3 * math.pi, -3 * math.pi, 1e-300, -1e-300, 7.5, -7.5, 1e6,
                               math.nan, math.inf])
def test_wrapped_yaw_error_is_compute_metrics_formula(d):
    with np.errstate(invalid="ignore"):
        want = float(((np.array([d]) + np.pi) % (2 * np.pi) - np.pi)[0])
    got = _wrapped(d)
    assert (math.isnan(want) and math.isnan(got)) or got == want


@settings(max_examples=300, deadline=None)
@given(st.floats(-1.4, 1.4), st.floats(-1.4, 1.4))
def test_the_tilt_skip_bound_is_a_lower_bound(a, b):
    # a row is skipped only when its bound is not below the minimum; the bound must not exceed the product
    c = min(max(math.cos(a) * math.cos(b), -1.0), 1.0)
    assert (1.0 - 0.5 * a * a) * (1.0 - 0.5 * b * b) - _COS_MARGIN <= c
    assert _cos_min(math.inf, a, b) == c
    assert _cos_min(c, a, b) == c


def test_batches_larger_than_the_slice_keep_order_and_numbers(monkeypatch):
    import fxtquad.simulation.batch as batch

    jobs = [(_scenario("hover", scenario={"duration": 0.5}), c) for c in ("pid", "se3", "smc", "fxt-ibs", "pid")]
    whole = fly_batch(jobs)
    monkeypatch.setattr(batch, "MAX_BATCH", 2)
    sliced = fly_batch(jobs)
    for a, b in zip(whole, sliced):
        assert a.status == b.status and all(_bits(a.metrics[k], b.metrics[k]) for k in a.metrics)
    assert [r.metrics["u1_rms"] for r in sliced] == [r.metrics["u1_rms"] for r in whole]
