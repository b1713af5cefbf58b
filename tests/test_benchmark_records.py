"""The benchmarks' records (docs/data/benchmarks.json) and the verdicts computed from them.

A docs table with a target is rendered from its record, and its verdict follows the judged number:
these tests move the number across the target and watch the verdict and the page move with it.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from types import SimpleNamespace

import pytest

from fxtquad.errors import InputError
from fxtquad.reporting import benchmarks as B
from fxtquad.reporting import claims as C
from fxtquad.reporting import readme

ROOT = Path(__file__).resolve().parents[1]


def _rec(value, sense="<=", target=120.0, projected=False, judge="wall [s]"):
    other = 1000.0  # the column not judged: far on the other side of every target
    values = [value, other] if judge == "wall [s]" else [other, value]
    return {"command": "python benchmarks/x.py", "date": "2026-12-25 12:00 UTC", "load": [1.0, 1.2], "cores": 2,
            "columns": ["wall [s]", "CPU [s]"],
            "rows": [{"what": "the run", "values": values, "judge": judge, "target": target,
                      "sense": sense, "unit": "s", "projected": projected},
                     {"what": "no target", "values": [1.0, 1.0]}]}


@pytest.mark.parametrize("judge", ["wall [s]", "CPU [s]"])
@pytest.mark.parametrize("value,sense,verdict", [
    (119.9, "<=", C.Verdict.HOLDS), (120.0, "<=", C.Verdict.HOLDS), (120.1, "<=", C.Verdict.DOES_NOT_HOLD),
    (120.1, ">=", C.Verdict.HOLDS), (120.0, ">=", C.Verdict.HOLDS), (119.9, ">=", C.Verdict.DOES_NOT_HOLD),
    (None, "<=", C.Verdict.NOT_MEASURED)])
def test_the_verdict_follows_the_judged_number_and_its_sense(value, sense, verdict, judge):
    claims = C.benchmark_claims("x", _rec(value, sense, judge=judge))
    assert len(claims) == 1  # the row without a target makes no claim
    c = claims[0]
    assert c.verdict is verdict and c.timed and not c.paper
    assert "python benchmarks/x.py" in c.reason and "1.0-1.2" in c.reason  # the command and the load said


def test_a_projected_number_says_so_and_the_table_shows_met_or_not_met():
    rec = _rec(50.0, projected=True)
    assert C.benchmark_claims("x", rec)[0].scope == "(projected)"
    text = readme.benchmark_block("x", {"x": rec})
    assert "| the run | 50 | 1000 | <= 120 s: **met** (projected) |" in text
    assert "| no target | 1 | 1 | \u2014 |" in text
    assert "`python benchmarks/x.py` on 2026-12-25 12:00 UTC (load average 1.00 before, 1.20 after, 2 cores)" in text
    rec["rows"][0]["values"][0] = 121.0
    assert "<= 120 s: **not met** (projected)" in readme.benchmark_block("x", {"x": rec})


def test_a_missing_record_is_said_not_invented():
    assert "no record 'gone'" in readme.benchmark_block("gone", {})


@pytest.mark.parametrize("edit,msg", [
    (lambda r: r.pop("command"), "no 'command'"),
    (lambda r: r["rows"][0]["values"].pop(), "1 values for 2 columns"),
    (lambda r: r["rows"][0].update(sense="<"), "'sense' must be one of"),
    (lambda r: r["rows"][0].update(judge="nope"), "'judge' must name one of the columns"),
    (lambda r: r.update(columns="wall"), "'columns' must be a list"),
    (lambda r: r.update(rows=None), "'rows' must be a list"),
    (lambda r: r.pop("date"), "no 'date'"),
    (lambda r: r.update(load="high"), "'load' must be a list"),
    (lambda r: r["rows"][0]["values"].__setitem__(0, float("nan")), "not a finite number or null"),
    (lambda r: r["rows"][0].update(target="fast"), "'target' must be a finite number"),
])
def test_a_malformed_record_is_refused_in_one_line(edit, msg):
    rec = _rec(1.0)
    edit(rec)
    with pytest.raises(InputError, match=msg) as e:
        B.check_record("x", rec)
    assert "\n" not in str(e.value)


def test_write_record_keeps_the_other_records_and_round_trips(tmp_path):
    p = tmp_path / "b.json"
    B.write_record(p, "a", command="c a", columns=["v"], rows=[{"what": "r", "values": [1.0]}], load=[0.5], cores=2,
                   date="d")
    B.write_record(p, "b", command="c b", columns=["v"], rows=[{"what": "r", "values": [2.0], "judge": "v",
                                                                  "target": 1.0, "sense": ">=", "unit": ""}])
    got = B.load_records(p)
    assert set(got) == {"a", "b"} and got["a"]["command"] == "c a" and got["a"]["load"] == [0.5]
    assert C.benchmark_claims("b", got["b"])[0].verdict is C.Verdict.HOLDS
    assert not list(tmp_path.glob("*.tmp"))
    rec = B.write_record(p, "c", command="c", columns=["v"], rows=[{"what": "r", "values": [float("nan")]}])
    assert rec["rows"][0]["values"] == [None]  # a NaN is "not measured", and the file stays plain JSON
    with pytest.raises(InputError, match="'sense' must be one of"):
        B.write_record(p, "d", command="c", columns=["v"], rows=[{"what": "r", "values": [1.0], "judge": "v",
                                                                   "target": 1.0, "sense": "<"}])
    assert set(B.load_records(p)) == {"a", "b", "c"} and not list(tmp_path.glob("*.tmp"))
    p.write_text("{not json")
    with pytest.raises(InputError, match="not a benchmark records file"):
        B.load_records(p)


def test_the_shipped_records_render_the_docs_tables_and_a_moved_number_makes_them_stale():
    records = B.load_records(ROOT / B.BENCHMARKS)
    assert records, "docs/data/benchmarks.json is shipped"
    h, lb, src = readme.sources_at(ROOT)
    page = (ROOT / "docs" / "performance.md").read_text()
    assert readme.stale_blocks(page, h, lb, src) == []
    moved = copy.deepcopy(src)
    row = next(r for r in moved["benchmarks"]["first-three-minutes"]["rows"] if r.get("target") is not None)
    row["values"][0] = 0.5 * row["target"]  # now well inside its target
    assert readme.stale_blocks(page, h, lb, moved) == ["bench-first-three-minutes"]
    assert "**met**" in readme.benchmark_block("first-three-minutes", moved["benchmarks"])
    json.dumps(records, allow_nan=False)  # plain JSON, no NaN


def _set(obj, veh, ctl, d, t, wall):
    return SimpleNamespace(objective=obj, vehicle=veh, controller=ctl,
                           provenance={"test_default": d, "test_tuned": t, "wall_time": wall, "budget": 100})


def test_the_tuning_targets_are_computed_from_the_sets_provenance():
    sets = [_set("o", "v1", "a", 2.0, 1.0, 200.0), _set("o", "v2", "a", 2.0, 1.5, 300.0),
            _set("o", "v1", "b", 1.0, 1.2, 100.0)]
    assert C.TUNING_WALL_TARGET == 600.0
    for t, g in zip(sets, (0.0, 0.01, 0.3)):
        t.provenance["last_third_gain"] = g
    wall, better, conv = C.tuning_claims(sets, converged_share=0.02)
    assert conv.verdict is C.Verdict.DOES_NOT_HOLD and conv.measured == "2 of 3 converged" and "`b@v1` 30 %" in conv.reason
    assert wall.verdict is C.Verdict.HOLDS and wall.numbers["slowest"] == "a" and wall.numbers["slowest_s"] == 500.0
    assert better.verdict is C.Verdict.DOES_NOT_HOLD and better.measured == "2 of 3 studies"
    assert better.numbers["not_better"] == ["b@v1"]
    sets[1].provenance["wall_time"] = 400.0  # a's two studies sum to exactly 10 min: still holds
    assert C.tuning_claims(sets)[0].verdict is C.Verdict.HOLDS
    sets[1].provenance["wall_time"] = 401.0  # now past it
    assert C.tuning_claims(sets)[0].verdict is C.Verdict.DOES_NOT_HOLD
    sets[0].provenance["last_third_gain"] = 0.02  # exactly the share: not converged
    assert "`a@v1` 2 %" in C.tuning_claims(sets, converged_share=0.02)[2].reason
    sets[2].provenance["test_tuned"] = 0.9
    sets[2].provenance["last_third_gain"] = 0.019
    sets[0].provenance["last_third_gain"] = 0.0
    assert [c.verdict for c in C.tuning_claims(sets, converged_share=0.02)[1:]] == [C.Verdict.HOLDS] * 2
    sets[2].provenance["test_tuned"] = 1.0  # equal to its default: not better
    assert C.tuning_claims(sets)[1].verdict is C.Verdict.DOES_NOT_HOLD


def test_a_set_without_a_number_is_not_measured_never_a_crash_or_a_verdict():
    sets = [_set("o", "v1", "a", 2.0, 1.0, 200.0), _set("o", "v1", "b", 1.0, 0.5, None)]
    sets[1].provenance.pop("test_tuned")
    sets[0].provenance["last_third_gain"], sets[1].provenance["last_third_gain"] = 0.0, None
    wall, better, conv = C.tuning_claims(sets, converged_share=0.02)
    assert [c.verdict for c in (wall, better, conv)] == [C.Verdict.NOT_MEASURED] * 3
    assert "`b`" in wall.reason and "`b@v1`" in better.reason and "`b@v1`" in conv.reason
    sets[0].provenance["test_tuned"] = 3.0  # a worse study decides, whatever is missing
    assert C.tuning_claims(sets)[1].verdict is C.Verdict.DOES_NOT_HOLD


def test_the_shipped_tuning_targets_block_recounts_the_shipped_sets():
    from fxtquad.control.tuned import tuned_sets

    sets = tuned_sets()
    worse = [t for t in sets if not t.provenance["test_tuned"] < t.provenance["test_default"]]
    text = readme.tuning_targets_block()
    for obj in {t.objective for t in sets}:
        n = sum(t.objective == obj for t in sets)
        k = sum(t.objective == obj for t in worse)
        assert f"{n - k} of {n} studies" in text
    for t in worse:
        assert f"`{t.controller}@{t.vehicle}`" in text


@pytest.mark.parametrize("load,said", [([], "load average not recorded"), ([2.5], "load average 2.50,"),
                                       ([1.0, 1.2], "load average 1.00 before, 1.20 after,"),
                                       ([1.0, 1.1, 1.2], "load average 1.00, 1.10, 1.20,")])
def test_the_table_says_the_load_as_recorded(load, said):
    rec = _rec(1.0) | {"load": load}
    assert said in readme.benchmark_block("x", {"x": rec})


def _script(name):
    import importlib.util
    import sys

    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return mod
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))


def test_bench_first_contact_records_its_two_tables_with_their_targets(tmp_path):
    mod = _script("bench_first_contact")
    rows = [("python -m venv + pip install .", 30.0, 31.0, ""), ("fxtquad reproduce (empty cache)", 100.0, 150.0, ""),
            ("**pip install . && fxtquad reproduce**", 130.0, 181.0, "120 s"), ("  section table2", 50.0, 45.0, ""),
            ("import fxtquad", 0.6, 0.7, "2 s"), ("fxtquad --help", 2.5, 0.8, "2 s"),
            ("first `fxtquad run` spiral fxt-ibs (empty cache)", 12.0, 17.0, "20 s"),
            ("the same again (cache filled)", 2.0, 2.0, "")]
    args = SimpleNamespace(record=str(tmp_path / "b.json"), repeat=5, reuse_env=False, skip_reproduce=False)
    mod.record(args, rows, 1.0)
    recs = B.load_records(tmp_path / "b.json")
    small = {c.claim.split(":")[0]: c.verdict for c in C.benchmark_claims("first-contact", recs["first-contact"])}
    assert small == {"import fxtquad": C.Verdict.HOLDS, "fxtquad --help": C.Verdict.DOES_NOT_HOLD,
                     "first `fxtquad run` spiral fxt-ibs (empty cache)": C.Verdict.HOLDS}
    (big,) = C.benchmark_claims("first-three-minutes", recs["first-three-minutes"])
    assert big.verdict is C.Verdict.DOES_NOT_HOLD and big.numbers["value"] == 130.0
    assert [r["what"] for r in recs["first-three-minutes"]["rows"]][-1] == "section table2"


def test_bench_suite_records_every_row_and_the_whole_leaderboard_projected(tmp_path):
    mod = _script("bench_suite")
    rows = [{"controller": "pid", "gains": "default", "sampled": 10, "cpu": 1.0, "row_flights": 5000,
             "row_cpu": 100.0, "row_wall_2": 50.0},
            {"controller": "mpc", "gains": "default", "sampled": 10, "cpu": 20.0, "row_flights": 5000,
             "row_cpu": 1100.0, "row_wall_2": 550.0}]
    args = SimpleNamespace(record=str(tmp_path / "b.json"), cpu_sample=50, leaderboard=True, controller="x",
                           gains=None, suite=None)
    mod.record_cpu(args, rows, 1.0)
    rec = B.load_records(tmp_path / "b.json")["suite-cost"]
    got = [(c.numbers["target"], c.numbers["value"], c.verdict, c.scope) for c in C.benchmark_claims("suite-cost", rec)]
    assert got == [(60.0, 50.0, C.Verdict.HOLDS, "(projected)"), (60.0, 550.0, C.Verdict.DOES_NOT_HOLD, "(projected)"),
                   (600.0, 550.0, C.Verdict.HOLDS, "(projected)"), (1200.0, 600.0, C.Verdict.HOLDS, "(projected)")]
    assert rec["command"] == "python benchmarks/bench_suite.py --cpu-sample 50 --leaderboard"
