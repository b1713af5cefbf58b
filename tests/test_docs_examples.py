"""The code examples in the docs run and do what they say."""

from __future__ import annotations

import re
from pathlib import Path

import fxtquad

DOCS = Path(__file__).resolve().parents[1] / "docs"


def test_custom_controller_example_flies(capsys):
    src = (DOCS / "controllers.md").read_text()
    code = re.search(r"```python\n(.*?)```", src, re.S).group(1)
    short = 'fxtquad.load_scenario("spiral").with_changes(scenario={"duration": 3.0})'
    code = code.replace('fxtquad.simulate("spiral", MyPD())', f"fxtquad.simulate({short}, MyPD())")
    ns: dict = {}
    exec(compile(code, "controllers.md", "exec"), ns)
    result = ns["result"]
    assert result.status == fxtquad.Status.COMPLETED
    assert result.metrics["x_rms"] < 1.0
