"""Issue 8, proof: scenario documents generated from the pydantic schema, valid and mutated.

For every document the CLI contract must hold: exit 0 with a status line and a complete
output directory, or exit 2 with exactly one printable line on stderr, nothing on stdout,
no traceback, no output directory (and no leftovers). The Python API must agree: a document
that ``parse_scenario`` refuses exits 2 with the same message.

The generator walks ``Scenario.model_json_schema()``, so tables added to the schema later are
covered without touching this file. Only the run length is steered (``duration`` and ``dt``
drawn from short, mostly whole-step values): the property is about input handling, and the
schema's limit of 5e7 steps would make single examples take seconds.
"""

from __future__ import annotations

import math
import tempfile
from collections import Counter
import warnings
from pathlib import Path

import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

import pytest

from fxtquad.cli import app
from fxtquad.errors import InputError
from fxtquad.outputs import verify_output
from fxtquad.scenario import parse_scenario
from fxtquad.scenario.config import Scenario
from test_campaign_hardening import refused  # exit 2, one printable line, no traceback

runner = CliRunner()
SCHEMA = Scenario.model_json_schema()
DEFS = SCHEMA.get("$defs", {})
STATUSES = ("completed", "diverged", "control-non-finite", "output-non-finite")
WAYPOINTS = "t,x,y,z,yaw\n0,0,0,0,0\n0.05,0.1,0,0,0\n0.2,0.1,0.1,0,0.1\n"

# the run length: short flights, mostly whole numbers of steps (the rest must be refused)
OVERRIDES = {
    ("scenario", "duration"): st.sampled_from([0.01, 0.05, 0.1, 0.2, 0.15, 0.001, 0.0]),
    ("scenario", "dt"): st.sampled_from([1e-3, 2e-3, 5e-3, 0.01, 0.03, 0.2, 1.5, -1e-3]),
    ("reference", "file"): st.sampled_from(["w.csv", "missing.csv", "/dev/zero", "", "."]),
}
HOSTILE = [2**63, 10**30, -(2**63) - 1, 0, -1, 1e308, -1e308, 5e-324, math.inf, -math.inf, math.nan,
           "", "x\ny", "spi\nral", "\u2028", "\x1b[31m", True, [], [1.0] * 5, {}, {"a": 1}, "hover"]


def _number(node):
    lo = node.get("minimum", node.get("exclusiveMinimum"))
    hi = node.get("maximum", node.get("exclusiveMaximum"))
    excl_lo, excl_hi = "exclusiveMinimum" in node, "exclusiveMaximum" in node
    wide = st.floats(lo, hi, exclude_min=excl_lo and lo is not None, exclude_max=excl_hi and hi is not None,
                     allow_nan=False, allow_infinity=False)
    small_lo = -10.0 if lo is None else max(lo, -10.0)
    small_hi = 10.0 if hi is None else min(hi, 10.0)
    small_hi = max(small_lo, small_hi)
    small = st.floats(small_lo, small_hi, exclude_min=excl_lo and small_lo == lo and small_hi > small_lo,
                      allow_nan=False, allow_infinity=False)
    edges = [v for v in (lo, hi) if v is not None]
    return st.one_of(small, wide, st.sampled_from(edges)) if edges else st.one_of(small, wide)


def from_schema(node: dict, path: tuple = ()) -> st.SearchStrategy:
    """A strategy for values of a JSON-schema node (pydantic's dialect)."""
    if path in OVERRIDES:
        return OVERRIDES[path]
    if "$ref" in node:
        return from_schema(DEFS[node["$ref"].rsplit("/", 1)[-1]], path)
    for key in ("anyOf", "oneOf"):
        if key in node:
            return st.one_of([from_schema(n, path) for n in node[key]])
    if "const" in node:
        return st.just(node["const"])
    if "enum" in node:
        return st.sampled_from(node["enum"])
    kind = node.get("type")
    if kind == "object":
        props = node.get("properties", {})
        required = set(node.get("required", ()))
        return st.fixed_dictionaries({k: from_schema(v, path + (k,)) for k, v in props.items() if k in required},
                                     optional={k: from_schema(v, path + (k,)) for k, v in props.items()
                                               if k not in required})
    if kind == "number":
        s = _number(node)
    elif kind == "integer":
        s = st.integers(node.get("minimum"), node.get("maximum"))
        if "minimum" in node:
            s = st.one_of(s, st.integers(node["minimum"], node["minimum"] + 3))
    elif kind == "string":
        s = st.text(st.characters(codec="utf-8"), max_size=12)
    elif kind == "array":
        s = st.lists(from_schema(node.get("items", {}), path), min_size=node.get("minItems", 0),
                     max_size=node.get("maxItems", 5))
    elif kind == "boolean":
        s = st.booleans()
    elif kind == "null":
        s = st.none()
    else:
        s = st.one_of(st.floats(-10, 10), st.text(max_size=5))
    if "default" in node and node["default"] is not None:
        s = st.one_of(st.just(node["default"]), s)
    return s


def _drop_none(v):
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_drop_none(x) for x in v if x is not None]
    return v


def _paths(doc, prefix=()):
    out = []
    for k, v in doc.items():
        out.append(prefix + (k,))
        if isinstance(v, dict):
            out += _paths(v, prefix + (k,))
    return out


@st.composite
def mutated(draw, valid):
    """One to three hostile edits of a schema-generated document."""
    doc = draw(valid)
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        op = draw(st.sampled_from(["add", "replace", "delete"] if paths else ["add"]))
        if op == "add":
            tables = [()] + [p for p in paths if isinstance(_get(doc, p), dict)]
            where = draw(st.sampled_from(tables))
            key = draw(st.one_of(st.sampled_from(["base_dir", "foo", "x\ny", "kind", "seed", "_base_dir"]),
                                 st.text(min_size=1, max_size=8)))
            _get(doc, where)[key] = draw(st.sampled_from(HOSTILE))
        elif op == "replace":
            p = draw(st.sampled_from(paths))
            _get(doc, p[:-1])[p[-1]] = draw(st.sampled_from(HOSTILE))
        else:
            p = draw(st.sampled_from(paths))
            del _get(doc, p[:-1])[p[-1]]
    return doc


def _get(doc, path):
    for k in path:
        doc = doc[k]
    return doc


VALID = from_schema(SCHEMA).map(_drop_none)
DOCUMENTS = st.one_of(VALID, mutated(VALID))
CONTROLLERS = st.sampled_from(["pid", "fxt-ibs", "smc", "se3", "paper-literal", "lqr"])


def check_contract(doc: dict, controller: str) -> str:
    """Run one document through the CLI and the API; return 'ok' or 'refused'."""
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):  # a mutation TOML cannot express (e.g. a key in an array)
        return "skipped"
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "w.csv").write_text(WAYPOINTS)
        (d / "s.toml").write_text(text, encoding="utf-8")
        out = d / "out"
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning would be stderr noise: fail
            res = runner.invoke(app, ["run", "-s", str(d / "s.toml"), "-c", controller, "-o", str(out)])
        assert "Traceback" not in res.output, res.output
        if res.exit_code == 0:
            first = res.stdout.splitlines()[0]
            assert first.split(":")[0] in STATUSES, res.stdout
            # the only stderr of a flight that ran: one warning line per event it never reaches
            assert all(line.startswith("warning: ") and line.endswith("it never happens")
                       for line in res.stderr.splitlines()), res.stderr
            assert verify_output(out)["complete"] is True
            outcome = "ok"
        else:
            refused(res)
            assert not out.exists()
            outcome = "refused"
        assert sorted(p.name for p in d.iterdir()) == sorted(["s.toml", "w.csv"] + (["out"] if out.exists() else []))
        # the Python API agrees with the CLI
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                import tomllib

                parse_scenario(tomllib.loads(text), base_dir=d)
        except InputError as err:
            field = str(err).split(":")[0]  # same field named (the CLI may say which file)
            assert outcome == "refused" and res.stderr.startswith(f"error: {field}:"), (res.stderr, str(err))
    return outcome


SETTINGS = dict(derandomize=True, database=None, deadline=None, print_blob=True,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large, HealthCheck.filter_too_much])


def _run_property(n: int) -> Counter:
    seen: Counter = Counter()

    @settings(max_examples=n, **SETTINGS)
    @given(doc=DOCUMENTS, controller=CONTROLLERS)
    def prop(doc, controller):
        seen[check_contract(doc, controller)] += 1

    prop()
    return seen


def test_every_generated_scenario_keeps_the_contract():
    seen = _run_property(250)
    print(dict(seen))
    # the property means something only if real flights and refusals both occur often (about 20
    # of the 250 documents fly: most generated documents carry at least one bad value)
    assert seen["ok"] >= 10 and seen["refused"] >= 25, seen


@pytest.mark.slow
def test_every_generated_scenario_keeps_the_contract_long():
    seen = _run_property(3000)
    assert seen["ok"] >= 300 and seen["refused"] >= 300, seen
