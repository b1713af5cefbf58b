"""The documentation site builds with ``mkdocs build --strict``, offline, and its API pages come from the docstrings."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    if shutil.which("mkdocs") is None and not os.environ.get("FXTQUAD_REQUIRE_DOCS"):
        pytest.skip("mkdocs not installed ('.[test]' installs it)")
    out = tmp_path_factory.mktemp("site")
    # no -q: quiet mode hides the warnings that strict mode counts; any WARNING line fails the build here
    res = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)], cwd=ROOT,
                         capture_output=True, text=True, env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    log = res.stdout + res.stderr
    warnings = warning_lines(log)
    assert res.returncode == 0 and not warnings, "\n".join(warnings[:40]) or log[-4000:]
    return out


def warning_lines(log: str) -> list[str]:
    """The WARNING (and ERROR) lines of a mkdocs build log."""
    return [line for line in log.splitlines() if re.match(r"\s*(WARNING|ERROR)\b", line)]


def test_the_build_check_sees_warnings_that_quiet_mode_would_hide():
    """The check above cannot pass a build that warns: a log with one griffe warning is caught."""
    log = ("INFO    -  Cleaning site directory\n"
           "WARNING -  griffe: src/fxtquad/control/indi.py:97: Parameter 'att_share' does not appear in the "
           "function signature\nINFO    -  Documentation built in 3.1 seconds\n")
    assert warning_lines(log) == [log.splitlines()[1]]
    assert warning_lines("INFO    -  Building documentation...\n") == []


def test_every_docs_page_is_in_the_site(site):
    pages = sorted(p.relative_to(ROOT / "docs").with_suffix("") for p in (ROOT / "docs").rglob("*.md"))
    for page in pages:
        target = site / ("index.html" if page.name == "index" and page.parent == Path(".") else page / "index.html")
        if page.name == "index" and page.parent != Path("."):
            target = site / page.parent / "index.html"
        assert target.exists(), f"docs/{page}.md is not in the site (missing from mkdocs.yml nav?)"


def test_the_site_loads_nothing_from_the_network(site):
    for html in site.rglob("*.html"):
        text = html.read_text(encoding="utf-8")
        # scripts, styles, images and fonts must be local (links to other sites are fine)
        for tag in re.findall(r"<(?:script|img|link|source)\b[^>]*>", text):
            assert not re.search(r"""(?:src|href)=["']https?://""", tag) or "rel=\"canonical\"" in tag, \
                f"{html.relative_to(site)} loads {tag}"


def test_the_api_reference_is_generated_from_the_docstrings(site):
    text = (site / "api" / "simulation" / "index.html").read_text(encoding="utf-8")
    # the numpydoc sections of simulate() are rendered (parameters, returns), not copied by hand
    assert "online_metrics" in text and "SimulationResult" in text
    assert "Fly one scenario with one controller" in text
