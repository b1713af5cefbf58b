"""The README: its two set-up commands, and result tables that cannot drift from a reproduction.

The tables between ``<!-- generated:NAME -->`` markers are written by
:mod:`fxtquad.reporting.readme` from ``docs/data/headline.json`` and ``docs/leaderboard.md``;
``tests/test_reproduce.py`` holds headline.json to what a fresh reproduction computes.
"""

from __future__ import annotations

import copy
import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fxtquad.reporting import readme

ROOT = Path(__file__).resolve().parents[1]


def _readme() -> str:
    return (ROOT / "README.md").read_text(encoding="utf-8")


def test_readme_starts_with_exactly_two_set_up_commands_and_ci_runs_the_second():
    text = _readme()
    m = re.match(r"# fxtquad\n\n```bash\n(?P<body>.*?)\n```\n", text, re.S)
    assert m, "README.md must open with its title and one bash block"
    lines = m.group("body").splitlines()
    assert len(lines) == 2
    assert lines[0].startswith("pip install . && fxtquad reproduce ")
    assert lines[1].startswith("pip install '.[test") and "python -m pytest" in lines[1]
    ci = (ROOT / ".ci" / "run").read_text()
    ran = [line.replace("pip install -q ", "pip install ") for line in ci.splitlines()]
    assert lines[1] in ran, ".ci/run must run the README's test command as written (pip's -q aside)"


def test_every_generated_block_is_what_headline_json_and_the_leaderboard_give():
    h = readme.load_headline(ROOT / readme.HEADLINE)
    lb = ((ROOT / readme.LEADERBOARD).read_text(encoding="utf-8"), readme.load_leaderboard_data(ROOT / readme.LEADERBOARD_DATA))
    text = _readme()
    names = [m.group("name") for m in readme._MARK.finditer(text)]
    assert len(names) == len(set(names)), "a block appears at most once in the README"
    everywhere = {m.group("name") for f in readme.GENERATED for m in readme._MARK.finditer((ROOT / f).read_text())}
    bench = {n for n in everywhere if n.startswith(readme.BENCH_PREFIX)}
    assert everywhere - bench == set(readme.BLOCKS), "every block the module makes appears in a generated file"
    _, _, src = readme.sources_at(ROOT)
    assert {n[len(readme.BENCH_PREFIX):] for n in bench} == set(src["benchmarks"]), \
        "every benchmark record has its table, and every table its record"
    for f in readme.GENERATED:
        assert readme.stale_blocks((ROOT / f).read_text(), h, lb, src) == [], f"{f}: run python -m fxtquad.reporting.readme"


def test_the_check_command_fails_on_a_stale_readme(tmp_path):
    for rel in (readme.HEADLINE, readme.LEADERBOARD, readme.README, readme.LEADERBOARD_DATA):
        if not (ROOT / rel).exists():
            continue
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")
    assert readme.main(["--root", str(tmp_path), "--check"]) == 0
    text = (tmp_path / "README.md").read_text()
    # one changed digit in the first table makes it stale
    m = re.search(r"(<!-- generated:table2 -->\n.*?)(\d)(\.\d+)", text, re.S)
    broken = text[:m.start(2)] + str((int(m.group(2)) + 1) % 10) + text[m.end(2):]
    (tmp_path / "README.md").write_text(broken)
    assert readme.stale_blocks(broken, readme.load_headline(tmp_path / readme.HEADLINE),
                               ((tmp_path / readme.LEADERBOARD).read_text(),
                                readme.load_leaderboard_data(tmp_path / readme.LEADERBOARD_DATA))) == ["table2"]
    assert readme.main(["--root", str(tmp_path), "--check"]) == 1
    # and the refresh writes it back
    assert readme.main(["--root", str(tmp_path)]) == 0
    assert (tmp_path / "README.md").read_text() == text


def test_the_command_line_reports_a_stale_readme_in_one_line(tmp_path):
    for rel in (readme.HEADLINE, readme.LEADERBOARD):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text((ROOT / rel).read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / "README.md").write_text("# x\n<!-- generated:fig13 -->\nold\n<!-- /generated:fig13 -->\n")
    res = subprocess.run([sys.executable, "-m", "fxtquad.reporting.readme", "--root", str(tmp_path), "--check"],
                         capture_output=True, text=True)
    assert res.returncode == 1 and res.stderr.count("\n") == 1 and "fig13" in res.stderr


def _results():
    """A small results.json of the shape reproduce writes (two controllers)."""
    row = lambda name, status, x, fail=None: {  # noqa: E731
        "controller": name, "status": status, "fail_time": fail,
        "metrics": {"x_rms": x, "y_rms": x * 0.1, "z_rms": x * 0.01, "yaw_rms": 1e-3}}
    return {
        "fxtquad_version": "9.9",
        "table2": {"rows": [row("fxt-ibs", "completed", 0.0198), row("paper-literal", "diverged", math.nan, 0.003)],
                   "paper": {"fxt-ibs": {"x": 0.032, "y": 0.035, "z": 0.002, "yaw": 1e-4}},
                   "paper_row_for": {"fxt-ibs": "fxt-ibs"}},
        "fig13": {"rows": [{"controller": "fxt-ibs", "status": "completed", "settling_time": 2.6,
                            "paper_settling_time": 7.4}]},
        "claims": [{"claim": "beats PID", "verdict": "holds", "scope": "(spiral)"}],
        "fixed_time_attitude": {"verdicts": {"fxt-ibs": {"verdict": "fixed-time", "worst": 0.5, "last_decade": 0.01,
                                                         "settles_up_to": 1e5}}},
        "beyond_the_paper_motors": {"motor_table": {"presets": ["paper-limited"], "rows": [
            {"vehicle": "paper-limited", "controller": "fxt-ibs", "ok": False, "flip": True, "max_tilt_deg": 156.0,
             "status": "diverged", "x_rms_after": math.nan}]}},
    }


def test_headline_takes_the_readmes_numbers_and_nothing_else():
    h = readme.headline(_results())
    assert h["fxtquad_version"] == "9.9"
    assert h["table2"][0] == {"controller": "fxt-ibs", "status": "completed", "fail_time": None, "x_rms": 0.0198,
                              "y_rms": 0.0198 * 0.1, "z_rms": 0.0198 * 0.01, "yaw_rms": 1e-3}
    assert h["fig13"][0]["settling_time"] == 2.6 and h["claims"][0]["verdict"] == "holds"
    assert h["fixed_time"]["fxt-ibs"]["settles_up_to"] == 1e5
    assert h["real_motors"]["rows"][0]["flip"] is True
    # a timing anywhere in the results does not reach the headline (it must not differ between machines)
    r = _results()
    r["table3"] = {"rows": [{"controller": "fxt-ibs", "step_us": 0.21}]}
    r["figure_seconds"] = 12.0
    assert readme.headline_differences(readme.headline(r), h) == []


def test_the_blocks_show_statuses_paper_rows_and_flips():
    h = readme.headline(_results())
    t2 = readme.table2_block(h)
    assert "| paper: Proposed method | Table 2 as printed | 0.032 |" in t2
    assert "| `paper-literal` | diverged at 3 ms |" in t2
    assert "| `fxt-ibs` | completed | 0.0198 | 0.00198 | 0.000198 | 0.057 |" in t2  # 1e-3 rad in degrees
    assert "flips (156°)" in readme.real_motors_block(h)
    assert "**holds** (spiral)" in readme.claims_block(h)


def test_a_block_the_module_does_not_make_is_an_error():
    with pytest.raises(KeyError):
        readme.render("<!-- generated:nope -->\n<!-- /generated:nope -->", readme.headline(_results()))


def test_headlines_agree_within_rounding_only_when_their_numbers_do():
    h = readme.headline(_results())
    assert readme.headline_differences(h, copy.deepcopy(h)) == []
    other = copy.deepcopy(h)
    other["table2"][0]["x_rms"] *= 1 + 1e-6
    assert readme.headline_differences(h, other) == ["table2[0].x_rms"]
    other = copy.deepcopy(h)
    other["claims"][0]["verdict"] = "does not hold"
    assert readme.headline_differences(h, other) == ["claims[0].verdict"]


def test_a_claim_says_what_it_judges_and_only_a_timed_verdict_may_differ_between_machines():
    r = _results()
    r["claims"] = [{"claim": "beats PID", "verdict": "holds", "scope": "", "judged": "fxt-ibs vs pid, default gains",
                    "numbers": {"reduction": 0.8}},
                   {"claim": "faster per step", "verdict": "not measurable", "scope": "", "judged": "fxt-ibs vs fxt-bs",
                    "numbers": {"ratio": 1.01}, "timed": True},
                   {"claim": "beats INDI", "verdict": "holds", "scope": "", "judged": "the fxt family", "paper": False,
                    "numbers": {"won": 8}}]
    h = readme.headline(r)
    block = readme.claims_block(h)
    assert "| beats PID | fxt-ibs vs pid, default gains | **holds** |" in block
    assert "beats INDI (ours: not the paper's claim)" in block and "timed on the machine" in block
    other = copy.deepcopy(h)
    other["claims"][1] |= {"verdict": "does not hold", "numbers": {"ratio": 1.2}}  # another machine's timing
    assert readme.headline_differences(h, other) == []
    other["claims"][0]["numbers"]["reduction"] = 0.81  # a flown number moved
    other["claims"][1]["judged"] = "pid vs smc"
    assert readme.headline_differences(h, other) == ["claims[0].numbers.reduction", "claims[1].judged"]


def test_the_tuning_blocks_show_both_gain_sets_and_say_where_a_tuned_verdict_holds():
    r = _results()
    d = {"status": "completed", "x_rms": 0.1, "meets_constraint": True}
    t = {"status": "completed", "x_rms": 0.02, "meets_constraint": False, "ok": True, "flip": False}
    costs = {"train_default": 8.0, "train_tuned": 0.1, "test_default": 9.0, "test_tuned": 2.0, "n_params": 12,
             "budget": 300}
    r["equal_budget_tuning"] = {
        "ideal": {"objective": "track-ideal", "constraint": ["infeasible_command_share", 0.01],
                  "rows": [{"controller": "pid", "default": d, "tuned": t, "costs": costs},
                           {"controller": "paper-literal", "default": {"status": "diverged"}, "tuned": None,
                            "costs": None}]},
        "real": {"objective": "track-real", "presets": ["crazyflie"],
                 "rows": [{"vehicle": "crazyflie", "controller": "pid", "default": {}, "tuned": t, "costs": costs}]},
        "claims": [{"claim": "beats PID", "verdict": "holds", "verdict_default": "does not hold",
                    "verdict_tuned": "holds", "scope": "with tuned gains on the spiral only; default gains: does not hold"}],
    }
    h = readme.headline(r)
    ideal = readme.tuning_block(h)
    assert "paper-literal" not in ideal  # no tuned set: not a row
    assert "| `pid` | 12 | 0.1 | 0.02 | **no** | 8 → 0.1 | 9 → 2 |" in ideal
    assert "| `pid` | 9 → 2 |" in readme.tuning_real_block(h)
    assert "| beats PID | — | **does not hold** | **holds** (on the spiral only) |" in readme.claims_tuned_block(h)
    # before any set is shipped, the blocks say so instead of printing empty tables
    assert readme.tuning_block(readme.headline(_results())) == "(no tuned gain sets yet)"


def test_the_python_quick_start_runs_and_prints_what_its_comment_says(capsys):
    block = re.search(r"## Quick start\n.*?```python\n(?P<code>.*?)```", _readme(), re.S).group("code")
    exec(compile(block, "README.md", "exec"), {})
    first = capsys.readouterr().out.splitlines()[0].split()
    assert first[0] == "completed" and f"{float(first[1]):.3g}" == "0.0198"


def _leaderboard_data(version="9.9", flights=5460):
    row = lambda c, g, s, r, shown: {  # noqa: E731
        "controller": c, "gains": g, "score": s, "score_ci": [s - 2, s + 2], "tracking_score": 50.0,
        "tracking_ci": [48.0, 52.0], "rank": r, "rank_interval": [r, r + 1], "shown": shown, "flights": flights,
        "success_by_condition": {"nominal": 1.0}, "margins": {"delay": {"margin": 0.05, "text": "0.05 s"}}}
    return {"schema": "fxtquad-leaderboard/1", "fxtquad_version": version,
            "suite": {"name": "fxtquad-2", "version": 2, "hash": "ab" * 32, "split": "test", "quick": False},
            "flights_per_row": flights, "cell_flights": 4620, "cells": 231, "conditions": ["nominal"],
            "stresses": ["delay"], "resamples": 1000, "score_definition": "...", "tracking_definition": "...",
            "command": "fxtquad bench leaderboard", "rows": [row("indi", "tuned", 90.0, 1, "tied (1-2)"),
                                                             row("pid", "default", 89.0, 2, "tied (1-2)")]}


def test_the_leaderboard_block_is_rendered_from_its_data_with_a_caption_that_says_what_it_ranks():
    data = _leaderboard_data()
    block = readme.leaderboard_block("", data)
    caption = block.splitlines()[0]
    for part in ("fxtquad-2", "version 2", "test split", "fxtquad 9.9", "2 rows", "5460 flights per row",
                 "4620 in 231 cells"):
        assert part in caption, part
    assert "| tied (1-2) | `indi` | tuned | 90 [88, 92] |" in block
    # a row more, another flight count or another suite version: another caption, a stale README
    text = "<!-- generated:leaderboard -->\n" + block + "\n<!-- /generated:leaderboard -->\n"
    for edit in (lambda d: d["suite"].update(version=3), lambda d: d.update(flights_per_row=5000),
                 lambda d: d["rows"].pop()):
        other = copy.deepcopy(data)
        edit(other)
        assert readme.stale_blocks(text, {}, ("", other)) == ["leaderboard"]


def test_the_shipped_leaderboard_page_readme_and_data_agree():
    """docs/leaderboard.md, the README's copy and docs/data/leaderboard.json say the same suite,
    version, split, rows and flights (the page's caption is the README's), and the page names the
    fxtquad that flew it."""
    data = readme.load_leaderboard_data(ROOT / readme.LEADERBOARD_DATA)
    if data is None:
        pytest.skip("no docs/data/leaderboard.json yet (fxtquad bench leaderboard writes it)")
    from fxtquad.reporting.leaderboard import leaderboard_caption

    caption = leaderboard_caption(data)
    page = (ROOT / readme.LEADERBOARD).read_text(encoding="utf-8")
    assert caption in page.splitlines()[:4], "docs/leaderboard.md is not the page of docs/data/leaderboard.json"
    assert f"fxtquad {data['fxtquad_version']}" in page.split("|", 1)[0]
    block = next(m.group("body") for m in readme._MARK.finditer(_readme()) if m.group("name") == "leaderboard")
    assert block.splitlines()[0] == caption
    assert len([line for line in block.splitlines() if line.startswith("| ") and "`" in line]) == len(data["rows"])
