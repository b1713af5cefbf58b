"""The code examples in the docs run and do what they say."""

from __future__ import annotations

import re
from pathlib import Path

import fxtquad

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _writing_your_own():
    return (DOCS / "controllers.md").read_text().split("## Writing your own", 1)[1].split("\n## ", 1)[0]


def test_the_law_written_both_ways_flies_the_same_flight_and_passes_check_controller(tmp_path, monkeypatch):
    import sys
    import tomllib

    import numpy as np
    from typer.testing import CliRunner

    from fxtquad.cli import app
    from fxtquad.control import ENTRY_POINT_GROUP

    section = _writing_your_own()
    law_file, usage = re.findall(r"```python\n(.*?)```", section, re.S)[:2]
    assert law_file.startswith("# my_law.py\n")
    (tmp_path / "my_law.py").write_text(law_file)
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.chdir(tmp_path)
    monkeypatch.delitem(sys.modules, "my_law", raising=False)
    short = 'fxtquad.load_scenario("spiral").with_changes(scenario={"duration": 3.0})'
    code = usage.replace('fxtquad.simulate("spiral", ', f"fxtquad.simulate({short}, ")
    assert code.count(short) == 2
    ns: dict = {}
    exec(compile(code, "controllers.md", "exec"), ns)
    a, b = ns["a"], ns["b"]
    assert a.status == b.status == fxtquad.Status.COMPLETED
    assert a.metrics["x_rms"] < 1.0
    np.testing.assert_array_equal(a.states, b.states)  # "bit for bit", as the text says
    assert b.controller == "my-pd-compiled" and b.scenario.controller.name == "my-pd-compiled"
    # step 2 of the tutorial, as written
    cmd = re.search(r"```bash\n(fxtquad check-controller my_law:my_pd)\n", section).group(1)
    res = CliRunner().invoke(app, cmd.split()[1:])
    assert res.exit_code == 0, res.output
    assert res.stdout.splitlines()[-1] == "7 of 7 checks passed"
    # the entry point the text shows is the group fxtquad reads
    toml = re.search(r"```toml\n(.*?)```", section, re.S).group(1)
    assert list(tomllib.loads(toml)["project"]["entry-points"]) == [ENTRY_POINT_GROUP]
    monkeypatch.delitem(sys.modules, "my_law", raising=False)


def test_documented_default_gains_and_ranges_are_the_generated_table():
    from fxtquad.tuning.space import gains_table_md

    src = (DOCS / "controllers.md").read_text()
    section = src.split("<!-- generated: fxtquad.tuning.space.gains_table_md() -->\n", 1)[1]
    assert section.split("<!-- end of generated section -->", 1)[0] == gains_table_md()


def test_batch_example_in_campaigns_md_runs_and_matches_simulate(capsys):
    src = (DOCS / "campaigns.md").read_text()
    code = re.search(r"### From Python.*?```python\n(.*?)```", src, re.S).group(1)
    code = code.replace('"duration": 20.0', '"duration": 12.0')  # 2 s after the transient window
    ns: dict = {}
    exec(compile(code, "campaigns.md", "exec"), ns)
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 8 and all(line.split()[2] == "completed" for line in lines)
    sc, law = ns["jobs"][5]
    assert lines[5].split()[-1] != "nan"
    assert lines[5].split()[-1] == str(round(fxtquad.simulate(sc, law, online_metrics=True).metrics["position_rms_after"], 4))


def _md_table(text: str, first_header: str) -> list[list[str]]:
    """The rows (cells stripped, header and rule dropped) of the Markdown table whose header starts with ``first_header``."""
    lines = text.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith(f"| {first_header}"))
    rows = []
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip().strip("*") for c in line.strip().strip("|").split("|")])
    return rows


def test_documented_settling_bounds_are_settling_bound():
    """docs/fxt-ibs.md's Lemma 1 table is `settling_bound()` of the default gains, to its 2 decimals."""
    from fxtquad.control import make_controller
    from fxtquad.control.fxt import settling_bound

    rows = _md_table((DOCS / "fxt-ibs.md").read_text(), "bound [s]")
    keys = {"horizontal position": "position_xy", "altitude": "altitude", "roll / pitch": "attitude", "yaw": "yaw",
            "position, whole cascade (T_max)": "position"}
    assert [r[0] for r in rows] == list(keys)
    for law, col in (("fxt-ibs", 1), ("fxt-bs", 2)):
        b = settling_bound(make_controller(law).gains)
        for r in rows:
            assert r[col] == f"{b[keys[r[0]]]:.2f}", (law, r[0])


def test_documented_saturation_design_is_derived_gains():
    """docs/fxt-ibs.md's table of what `FxtSatGains()` gives on each preset is `derived_gains` and
    `settling_bound_sat`, to the digits shown."""
    import math

    from fxtquad.control.fxt_sat import FxtSatGains, derived_gains, settling_bound_sat
    from fxtquad.plant.vehicle import PRESETS

    rows = _md_table((DOCS / "fxt-ibs.md").read_text(), "preset | roll authority")
    assert len(rows) == 4

    def close(text, value):
        if text.startswith("∞"):
            return math.isinf(value)
        shown = float(text.split()[0])
        digits = len(text.split()[0].replace(".", "").lstrip("0"))
        return math.isclose(shown, value, rel_tol=0.6 * 10 ** (1 - max(digits, 1)))

    for r in rows:
        preset = r[0].split()[0]
        veh = PRESETS[preset]
        d = derived_gains(FxtSatGains(), veh)
        ibs, bs = settling_bound_sat(FxtSatGains(integral=True), veh), settling_bound_sat(FxtSatGains(integral=False), veh)
        t_ibs, t_bs = r[8].split(" / ")
        want = [d["authority"]["roll"], d["att"]["omega"], d["xy"]["omega"], d["att"]["L1"], d["att"]["L2"],
                math.degrees(d["tilt_max"]), d["xy"]["L1"], ibs["position"], bs["position"], ibs["region_xy"],
                ibs["reach_speed_xy"]]
        cells = r[1:8] + [t_ibs, t_bs] + r[9:11]
        for text, value in zip(cells, want):
            assert close(text, value), (preset, text, value)
