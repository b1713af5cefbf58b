"""The report's house rules: one number format, one table builder, sections that say what they read.

Fast checks on small inputs (the real sections run in tests/test_reproduce.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fxtquad.experiments.base import Claim, FigureJob, Inputs, Outcome, Section, Verdict, run_order
from fxtquad.experiments.registry import SECTIONS
from fxtquad.experiments.reproduce import Reproduction, document, run_all, write_reports
from fxtquad.reporting.document import Chapter, Details, Document, Heading, Markdown, render_html, render_markdown
from fxtquad.reporting.format import INFINITY, MISSING, NOT_A_NUMBER, Cell, Table, interval, num


# --- numbers -----------------------------------------------------------------------------------
@pytest.mark.parametrize("value, spec, scale, shown", [
    (0.0123456, ".4g", 1.0, "0.01235"), (math.inf, ".2f", 1.0, INFINITY), (-math.inf, ".4g", 1.0, "-" + INFINITY),
    (math.nan, ".4g", 1.0, NOT_A_NUMBER), (None, ".2f", 1.0, NOT_A_NUMBER), (True, ".4g", 1.0, "yes"),
    (False, ".4g", 1.0, "no"), ("diverged", ".4g", 1.0, "diverged"), (np.float64(0.5), ".2f", 100.0, "50.00"),
    (np.int64(3), ".0f", 1.0, "3"), (0.25, ".0%", 1.0, "25%"),
    (math.pi / 2, ".1f", 180 / math.pi, "90.0"),
])
def test_num_has_one_rule_for_every_kind_of_value(value, spec, scale, shown):
    assert num(value, spec, scale) == shown


def test_interval_formats_the_value_and_its_bounds_alike():
    assert interval(0.5, 0.25, math.inf) == f"0.5 [0.25, {INFINITY}]"
    assert interval(0.123, 0.1, 0.2, ".2f", 100, "%") == "12.30 % [10.00, 20.00]"


# --- one table, three renderings ------------------------------------------------------------------
def test_a_table_renders_the_same_cells_to_markdown_html_and_a_console():
    t = Table(["name", "x [m]"], [["a|b", Cell("**1.5**", "ok")], ["<i>c</i>", "2"]], right=(1,))
    md = t.markdown().splitlines()
    assert md[0] == "| name | x [m] |" and md[1] == "|---|---:|"
    assert md[2] == "| a\\|b | **1.5** |" and md[3] == "| <i>c</i> | 2 |"  # GitHub escapes raw HTML itself
    html = t.html()
    assert "<th>x [m]</th>" in html and '<td class="ok"><strong>1.5</strong></td>' in html
    assert "<td>&lt;i&gt;c&lt;/i&gt;</td>" in html and "<td>a|b</td>" in html
    from rich.console import Console

    console = Console(width=80, record=True)
    console.print(t.rich("T"))
    text = console.export_text()
    assert "x [m]" in text and "**1.5**" in text  # brackets are text, not rich markup
    wide = t.rich("T", transpose=True)
    assert [c.header for c in wide.columns] == ["name", "a|b", "<i>c</i>"]


def test_a_table_refuses_a_row_of_the_wrong_length_and_a_tone_it_does_not_know():
    with pytest.raises(ValueError, match="row of 1 cells under a header of 2"):
        Table(["a", "b"], [["x"]])
    with pytest.raises(ValueError, match="tone"):
        Cell("x", "green")


def test_one_renderer_markdown_and_html_carry_the_same_blocks(tmp_path):
    doc = Document("Title", [Markdown("intro *text*")], [
        Chapter("one", "Chapter one", [Heading("Sub"), Table(["a"], [["1"]]), Markdown("a note", css="small"),
                                       Details("All runs", (Table(["b"], [["2"]]),))])])
    md = render_markdown(doc)
    assert md.startswith("# Title\n\nintro *text*\n\n## Chapter one\n\n### Sub\n\n| a |\n|---|\n| 1 |\n\na note")
    assert "<details><summary>All runs</summary>\n\n| b |\n|---|\n| 2 |\n\n</details>" in md
    html = render_html(doc)
    assert '<section id="one"><h2>Chapter one</h2><h3>Sub</h3><table>' in html
    assert '<div class="small"><p>a note</p>\n</div>' in html and "<details><summary>All runs</summary><table>" in html
    assert '<li><a href="#one">Chapter one</a></li>' in html and "<em>text</em>" in html


# --- verdicts ---------------------------------------------------------------------------------------
def test_a_claim_round_trips_through_results_json_with_its_verdict():
    c = Claim("c", "m", Verdict.HOLDS, "r", scope="only for fxt-ibs-sat", extra={"per_vehicle": {"a": 1}})
    d = c.as_dict()
    assert d["verdict"] == "holds" and d["scope"] == "only for fxt-ibs-sat" and d["per_vehicle"] == {"a": 1}
    assert Claim.from_dict(d) == c and c.verdict_text == "holds only for fxt-ibs-sat"
    assert {v.tone for v in Verdict} == {"ok", "bad", "warn"}
    with pytest.raises(ValueError):
        Claim.from_dict({**d, "verdict": "confirmed"})


# --- sections -----------------------------------------------------------------------------------------
def _section(key, needs=(), reads=(), flies=None):
    def run(inputs):
        return Outcome({"sum": sum(inputs.result(k)["sum"] for k in reads) + 1}, flies,
                       extra={f"{key}_extra": True})

    def content(res, results):
        return [Markdown(f"{key}: {res['sum']}")]

    def figures(inputs):
        return [FigureJob(f"fig_{key}", lambda: None, (), f"{key} figure", interactive=True)] if flies else []

    return Section(key, key.upper(), key, run=run, content=content, figures=figures, needs=needs)


def test_sections_run_after_what_they_need_and_may_read_nothing_else():
    a, b, c = _section("a", needs=("b",), reads=("b",)), _section("b"), _section("c", needs=("a", "b"), reads=("a",))
    assert [s.key for s in run_order([a, b, c])] == ["b", "a", "c"]
    with pytest.raises(ValueError, match="cycle"):
        run_order([_section("a", needs=("b",)), _section("b", needs=("a",))])
    with pytest.raises(ValueError, match="no section provides"):
        run_order([_section("a", needs=("z",))])
    sneaky = _section("d", reads=("b",))  # reads b without saying so
    with pytest.raises(KeyError, match="does not list it in its needs"):
        sneaky.run(Inputs(sneaky, {"b": {"sum": 1}}, {}))


def test_the_driver_runs_places_and_renders_any_list_of_sections(tmp_path, monkeypatch):
    import fxtquad._jit

    monkeypatch.setattr(fxtquad._jit, "warm_async", lambda **kw: None)  # no kernels in these sections
    nested = Section("inner", "INNER", "inner", run=lambda i: Outcome({"sum": i.result("b")["sum"] * 10}),
                     content=lambda res, results: [Markdown(f"inner {res['sum']}")], needs=("b",),
                     stored_at=("b", "inner"))
    sections = (_section("a", needs=("b",), reads=("b",)), _section("b", flies=["flight"]), nested)
    rep = run_all(sections=sections)
    assert rep.results["a"] == {"sum": 2} and rep.results["b"]["inner"] == {"sum": 10}
    assert rep.results["a_extra"] and rep.flights == {"a": None, "b": ["flight"], "inner": None}
    assert list(rep.results)[:2] == ["fxtquad_version", "generated"]
    md = render_markdown(document(rep.results, sections=sections))
    assert md.index("## A") < md.index("## B") < md.index("## INNER") and "inner 10" in md
    paths, figs = write_reports(rep, tmp_path, sections=sections)
    assert list(figs) == ["fig_b"] and "fig-fig_b" in paths["html"].read_text()


def test_the_registry_has_unique_keys_and_anchors_and_needs_it_can_meet():
    keys = [s.key for s in SECTIONS]
    assert len(set(keys)) == len(keys) and len({s.anchor for s in SECTIONS}) == len(SECTIONS)
    order = [s.key for s in run_order(SECTIONS)]
    from fxtquad.experiments.report import CLAIMS_NEED

    assert "beyond_the_paper_motors" in CLAIMS_NEED  # it needs the real-motor claim
    assert all(order.index(k) < order.index("claims") for k in CLAIMS_NEED)
    for s in SECTIONS:
        if s.stored_at:  # a section stored inside another comes after it in the list
            assert keys.index(s.stored_at[0]) < keys.index(s.key)


def test_a_report_without_results_names_every_section_it_skipped(tmp_path):
    md = render_markdown(document({}))
    for s in SECTIONS:
        assert f"## {s.title}\n\n*{s.title}: not in the results; section skipped.*" in md
    assert MISSING not in md
    paths, _ = write_reports(Reproduction({}), tmp_path, figures=False)
    assert set(paths) == {"json", "markdown"}


def test_plain_cells_skip_the_parser_and_come_out_as_the_parser_would_write_them():
    import random
    import string

    from fxtquad.reporting.format import inline_html, markdown_parser

    rng = random.Random(0)
    alphabet = string.ascii_letters + string.digits + " .,:;/-+=()'\"%#|^{}$?@\u221e\u2014\t"
    texts = ['a "quoted" word', "it's", "diverged at t = 0.003 s", "  lead", "trail  "]
    texts += ["".join(rng.choice(alphabet) for _ in range(rng.randint(1, 30))) for _ in range(3000)]
    for t in texts:
        assert inline_html(t) == markdown_parser().renderInline(t), t
    assert inline_html("**b** & <i>") == "<strong>b</strong> &amp; &lt;i&gt;"  # markup still goes through it


def test_the_real_motors_claim_names_the_other_laws_that_fly_where_fxt_ibs_flips():
    """The claim compares fxt-ibs and fxt-ibs-sat with pid and smc; its "only" must not read as "only law"."""
    from fxtquad.experiments.saturation import audit_motors

    def row(vehicle, controller, ok, x=0.01):
        return {"vehicle": vehicle, "controller": controller, "ok": ok, "flip": not ok, "status": "completed",
                "max_tilt_deg": 10.0 if ok else 150.0, "x_rms": x, "y_rms": x}

    rows = [row("paper", n, True) for n in ("fxt-ibs", "fxt-ibs-sat", "pid", "smc", "indi")]
    rows += [row("weak", "fxt-ibs", False), row("weak", "fxt-ibs-sat", True), row("weak", "pid", False),
             row("weak", "smc", False), row("weak", "indi", True), row("weak", "se3", False)]
    rows += [row("strong", "fxt-ibs", True, 0.001), row("strong", "fxt-ibs-sat", True, 0.1),
             row("strong", "pid", True, 0.05), row("strong", "smc", True, 0.2), row("strong", "indi", True)]
    claim = audit_motors({"rows": rows, "presets": ["paper", "weak", "strong"], "ideal": "paper"})
    assert claim["verdict"] == "holds" and "of fxt-ibs and fxt-ibs-sat only fxt-ibs-sat flies" in claim["reason"]
    assert "Other laws that fly there (not part of this claim): weak: indi" in claim["reason"]


def test_sections_side_by_side_give_what_they_give_one_after_the_other(tmp_path):
    """Sections in their own processes, two at once: the same results and extras, in list order, whatever
    order they finish in; their progress bars reach the caller's reporter; a failing section's error is raised."""
    import time

    from fxtquad.experiments.concurrent import run_sections

    def slow(key, wait, needs=(), reads=()):
        s = _section(key, needs=needs, reads=reads, flies=[key])
        run = s.run

        def later(inputs):
            (tmp_path / f"{key}.start").write_text(repr(time.time()))
            with inputs.progress.task(f"bar {key}", 2) as step:
                time.sleep(wait)
                step()
                step()
            (tmp_path / f"{key}.end").write_text(repr(time.time()))
            return run(inputs)

        return Section(s.key, s.title, s.anchor, run=later, content=s.content, figures=s.figures, needs=s.needs)

    sections = (slow("a", 0.6), slow("b", 0.0), slow("c", 0.1, needs=("a", "b"), reads=("a", "b")))

    class Bars:
        def __init__(self):
            self.steps = {}

        def task(self, name, total):
            from contextlib import contextmanager

            @contextmanager
            def bar():
                yield lambda n=1: self.steps.__setitem__(name, self.steps.get(name, 0) + n)

            return bar()

    def when(key, what):
        return float((tmp_path / f"{key}.{what}").read_text())

    bars = Bars()
    side = run_all(bars, sections=sections, workers=2)
    assert when("b", "start") < when("a", "end")  # side by side: b started while a was sleeping
    alone = run_all(sections=sections, workers=1)
    assert when("a", "end") <= when("b", "start")
    for rep in (side, alone):
        assert [k for k in rep.results if k in "abc"] == ["a", "b", "c"] and rep.results["c"] == {"sum": 3}
        assert rep.flights == {"a": ["a"], "b": ["b"], "c": ["c"]}
        assert set(rep.results["section_cpu_seconds"]) == {"a", "b", "c"}
    assert {k: v for k, v in side.results.items() if "seconds" not in k and k != "generated"} == \
        {k: v for k, v in alone.results.items() if "seconds" not in k and k != "generated"}
    assert bars.steps == {"bar a": 2, "bar b": 2, "bar c": 2}

    def broken(inputs):
        raise ValueError("no such condition")

    bad = Section("bad", "BAD", "bad", run=broken, content=lambda res, results: [])
    with pytest.raises(ValueError, match="no such condition"):
        list(run_sections([sections[0], bad], lambda s, p: s.run(Inputs(s, {}, {}, p)), Bars(), workers=2))


def test_a_section_reading_flights_runs_in_their_process_and_flights_stay_there(tmp_path):
    """``flights_of``: the reader runs right after the section whose flights it reads, in its process;
    without ``keep_flights`` no flights come back; reading flights not declared is an error."""
    import os

    from fxtquad.experiments.concurrent import chain_of

    def flier(inputs):
        return Outcome({"pid": os.getpid()}, ["big"])

    def reader(inputs):
        return Outcome({"pid": os.getpid(), "got": inputs.flights("f")})

    f = Section("f", "F", "f", run=flier, content=lambda r, a: [])
    g = Section("g", "G", "g", run=reader, content=lambda r, a: [], needs=("f",), flights_of=("f",))
    h = Section("h", "H", "h", run=lambda i: Outcome({"pid": os.getpid()}), content=lambda r, a: [])
    assert [s.key for s in chain_of(f, [f, g, h], set())] == ["f", "g"]
    for workers in (2, 1):
        rep = run_all(sections=(f, g, h), workers=workers, keep_flights=False)
        assert rep.results["g"]["got"] == ["big"] and rep.results["g"]["pid"] == rep.results["f"]["pid"]
        if workers == 2:
            assert rep.flights == {"f": None, "g": None, "h": None}
            assert len({rep.results[k]["pid"] for k in "fh"} | {os.getpid()}) == 3
    sneaky = Section("s", "S", "s", run=reader, content=lambda r, a: [], needs=("f",))
    with pytest.raises(KeyError, match="flights_of"):
        sneaky.run(Inputs(sneaky, {"f": {}}, {"f": ["big"]}))



def test_the_section_that_holds_up_the_longest_path_starts_first(tmp_path, monkeypatch):
    """Of the sections that can start, the one heading the longest path of expected work starts first: a
    cheap section that an expensive one needs goes before independent ones dearer than itself alone."""
    import time

    from fxtquad.experiments import concurrent
    from fxtquad.experiments.progress import SilentProgress

    monkeypatch.setattr(concurrent, "COST", {"gate": 2.0, "after": 50.0, "alone1": 10.0, "alone2": 10.0})

    def sec(key, needs=()):
        def run(inputs):
            (tmp_path / key).write_text(repr(time.time()))
            time.sleep(0.4 if key != "after" else 0.0)
            return Outcome({"key": key})

        return Section(key, key, key, run=run, content=lambda r, a: [], needs=needs)

    order = [sec("alone1"), sec("alone2"), sec("gate"), sec("after", needs=("gate",))]
    assert concurrent.critical_path(order) == {"after": 50.0, "gate": 52.0, "alone1": 10.0, "alone2": 10.0}
    done = [s.key for s, *_ in concurrent.run_sections(order, lambda s, p: s.run(Inputs(s, {}, {}, p)),
                                                         SilentProgress(), workers=2)]
    assert sorted(done) == ["after", "alone1", "alone2", "gate"]

    def start(key):
        return float((tmp_path / key).read_text())

    # two cores: the gate and the first independent section at once, the second one after either
    assert start("alone2") - start("gate") > 0.3 and abs(start("gate") - start("alone1")) < 0.3
