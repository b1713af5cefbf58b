"""Users cannot see the project's tracker: no "issue 12" in the docs pages or in any CLI help text.

The generated report (report.md, report.html) is checked on a full reproduction in
tests/test_reproduce.py (``test_the_report_names_no_tracker_issue``), with the same pattern.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from fxtquad.cli import app

ROOT = Path(__file__).resolve().parents[1]
#: "issue 12", "Issue #9", "issues 8, 10": a reference to the tracker.
TRACKER_REF = re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE)


def tracker_references(text: str) -> list[str]:
    """Every "issue <number>" in ``text``, with a little context around it."""
    return [text[max(0, m.start() - 40):m.end() + 20].replace("\n", " ") for m in TRACKER_REF.finditer(text)]


def test_the_pattern_finds_what_it_must_and_nothing_else():
    assert tracker_references("see (issue 12) and Issue #9, issues 8, 10")
    assert len(tracker_references("issue 12; ISSUE 3")) == 2
    assert not tracker_references("the resource tracker; a known issue; tissue 3 is not one")


PAGES = sorted(p.relative_to(ROOT) for p in (ROOT / "docs").rglob("*.md")) + [Path(n) for n in ("README.md", "CHANGELOG.md")]


@pytest.mark.parametrize("page", PAGES, ids=str)
def test_no_docs_page_names_a_tracker_issue(page):
    assert not tracker_references((ROOT / page).read_text(encoding="utf-8")), page


def _commands(cmd, path=()):
    yield path, cmd
    if hasattr(cmd, "commands"):  # a group (typer's own click)
        for name, sub in sorted(cmd.commands.items()):
            yield from _commands(sub, path + (name,))


COMMANDS = list(_commands(typer.main.get_command(app)))


def test_every_command_is_walked():
    names = {" ".join(p) for p, _ in COMMANDS}
    assert {"", "run", "reproduce", "campaign", "campaign run", "bench", "bench run"} <= names


@pytest.mark.parametrize("path, cmd", COMMANDS, ids=[" ".join(p) or "fxtquad" for p, _ in COMMANDS])
def test_no_help_text_names_a_tracker_issue(path, cmd):
    # the raw texts (a rich panel may break a line between "issue" and its number) ...
    texts = [cmd.help or "", cmd.short_help or "", cmd.epilog or ""]
    texts += [getattr(p, "help", None) or "" for p in cmd.params]
    found = [r for t in texts for r in tracker_references(t)]
    # ... and what `fxtquad ... --help` prints
    res = CliRunner().invoke(app, [*path, "--help"], terminal_width=200)
    assert res.exit_code == 0, res.output
    found += tracker_references(res.output)
    assert not found, (" ".join(path), found)
