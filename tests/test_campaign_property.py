"""Proof for campaign files: documents generated from the campaign schema, valid and mutated.

A campaign is a ``[campaign]`` head, a base scenario, ``[set]``, ``[grid]`` and ``[random]``;
the values of ``[set]``, of grid axes and of choices are drawn from the scenario's own JSON
schema (``Scenario.model_json_schema()``, walked by tests/test_contract_property.py), so tables
added to the schema later are covered without touching this file. For every document the
contract of ``fxtquad campaign run`` must hold, as for scenarios:

* exit 0: every flight stored, nothing on stderr; or
* exit 2: exactly one printable line on stderr, nothing on stdout, no traceback, and no
  output directory (nothing partial: a store is never left half-written by a refusal).

Half of the documents run with the flight-by-flight check, half with the field-range check of
large campaigns (``EXACT_FLIGHTS = 0``), whose misses the run itself must refuse cleanly.
The Python API agrees: a document :func:`campaign_from_data` refuses exits 2 with that line,
and one it accepts with the flight-by-flight check flies.
"""

from __future__ import annotations

import math
import tempfile
import tomllib
import warnings
from collections import Counter
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_contract_property import DEFS, HOSTILE, SCHEMA, from_schema
from test_contract_property import SETTINGS as SCENARIO_SETTINGS
from typer.testing import CliRunner

from fxtquad.campaign import campaign_from_data
from fxtquad.campaign import spec as campaign_spec
from fxtquad.campaign.store import Store
from fxtquad.cli import app
from fxtquad.errors import InputError
from test_campaign_hardening import refused  # exit 2, one printable line, no traceback

runner = CliRunner()
BASE_OK = '[scenario]\nduration = 0.05\n[reference]\nkind = "hover"\n'
BASES = ["hover", "step-x", "spiral", "windy-spiral", "base.toml", "bad.toml", "missing.toml", "/dev/zero", "", 3]
CONTROLLERS = ["pid", "fxt-ibs", "smc", "se3", "lqr"]


def _resolve(node):
    while "$ref" in node:
        node = DEFS[node["$ref"].rsplit("/", 1)[-1]]
    return node


def _members(node):
    node = _resolve(node)
    for key in ("anyOf", "oneOf"):
        if key in node:
            return [m for n in node[key] for m in _members(n)]
    return [node]


def _leaves():
    """(path, schema node) of every ``table.key`` of the scenario, and of every table."""
    out = []
    for table, tnode in SCHEMA["properties"].items():
        out.append((table, tnode))
        for member in _members(tnode):
            for key, knode in member.get("properties", {}).items():
                out.append((f"{table}.{key}", knode))
    return out


LEAVES = _leaves()
PATHS = st.sampled_from(LEAVES)
#: Numeric keys: the values a campaign usually varies (the tame half of the documents).
NUMERIC = st.sampled_from([(p, n) for p, n in LEAVES if "." in p and any(
    m.get("type") in ("number", "integer", "array") for m in _members(n))])


def _value(path, node):
    keys = tuple(path.split("."))
    if len(keys) == 1:
        return st.one_of(from_schema(node, keys), st.sampled_from(["off", "paper", "paper-limited", "nope"]))
    return from_schema(node, keys)


@st.composite
def entries(draw, kind, tame=False):
    path, node = draw(NUMERIC if tame else PATHS)
    if kind == "set":
        return path, draw(_value(path, node))
    if kind == "grid":
        vals = draw(st.lists(_value(path, node), min_size=1, max_size=3))
        if draw(st.booleans()):
            return path, {f"v{i}": v for i, v in enumerate(vals)}
        return path, vals
    num = st.one_of(st.floats(-2, 2, allow_nan=False), st.sampled_from([0.0, 0.25, 1e-3, 1e308, -1e308, math.nan]))
    vec = st.one_of(num, st.lists(num, min_size=1, max_size=3))
    if tame:
        num = st.floats(0.05, 0.5)
        vec = st.one_of(num, st.lists(num, min_size=3, max_size=3))
    dist = draw(st.sampled_from(["uniform", "normal", "choice"] + ([] if tame else ["bad"])))
    if dist == "uniform":
        lo, hi = draw(vec), draw(vec)
        if tame and isinstance(lo, float) and isinstance(hi, float):
            lo, hi = min(lo, hi), max(lo, hi)
        return path, {"uniform": [lo, hi]}
    if dist == "normal":
        return path, {"normal": {"mean": draw(vec), "std": draw(vec)}}
    if dist == "choice":
        return path, {"choice": draw(st.lists(_value(path, node), min_size=1, max_size=3))}
    return path, draw(st.sampled_from([{"uniform": 1}, {"gauss": [0, 1]}, {}, "x", {"choice": []}]))


@st.composite
def campaigns(draw):
    tame = draw(st.booleans())  # half the documents as a user writes them, half hostile
    if tame:
        head = {"name": "c", "base": draw(st.sampled_from(BASES[:5])),
                "controllers": draw(st.lists(st.sampled_from(CONTROLLERS[:4]), min_size=1, max_size=2, unique=True)),
                "samples": draw(st.integers(1, 3))}
    else:
        head = {"name": draw(st.one_of(st.just("c"), st.text(max_size=6))),
                "base": draw(st.sampled_from(BASES)),
                "controllers": draw(st.lists(st.sampled_from(CONTROLLERS), min_size=1, max_size=2, unique=True)),
                "samples": draw(st.one_of(st.integers(1, 3), st.sampled_from([0, -1, 2**63, 1.5, "2"])))}
    if draw(st.booleans()):
        head["seed"] = draw(st.one_of(st.integers(0, 2**63 - 1), st.sampled_from([-1, 2**64])))
    if draw(st.booleans()):
        head["metrics"] = draw(st.lists(st.sampled_from(["x_rms", "failed", "max_tilt", "nope"]), min_size=1,
                                        max_size=2))
    doc = {"campaign": head}
    for table, n in (("set", 2), ("grid", 2), ("random", 2)):
        items = draw(st.lists(entries(table, tame), max_size=n))
        if items:
            doc[table] = dict(items)
    # the run length: short flights unless the document sets them itself
    used = [p for t in ("set", "grid", "random") for p in doc.get(t, {})]
    if not any(p == "scenario" or p.startswith("scenario.duration") for p in used):
        doc.setdefault("set", {})["scenario.duration"] = 0.05
    for _ in range(0 if tame else draw(st.integers(0, 2))):  # hostile edits of the head or a table
        where = draw(st.sampled_from(["campaign"] + [t for t in ("set", "grid", "random") if t in doc]))
        op = draw(st.sampled_from(["replace", "delete", "add"]))
        keys = list(doc[where])
        if op == "add" or not keys:
            doc[where][draw(st.sampled_from(["x", "base_dir", "scenario.foo", "nope.key", ""]))] = draw(
                st.sampled_from(HOSTILE))
        elif op == "replace":
            doc[where][draw(st.sampled_from(keys))] = draw(st.sampled_from(HOSTILE))
        else:
            del doc[where][draw(st.sampled_from(keys))]
    return doc


def check_contract(doc: dict, ranges: bool, monkeypatch) -> str:
    """Run one campaign document through the CLI and the API; 'ok', 'refused' or 'skipped'."""
    try:
        text = tomli_w.dumps(doc)
    except (TypeError, ValueError):  # what TOML cannot express (None in a list, ...)
        return "skipped"
    monkeypatch.setattr(campaign_spec, "EXACT_FLIGHTS", 0 if ranges else 20_000)
    with tempfile.TemporaryDirectory() as d:
        d = Path(d)
        (d / "base.toml").write_text(BASE_OK)
        (d / "bad.toml").write_text('[reference]\nkind = "circle"\n')
        (d / "c.toml").write_text(text, encoding="utf-8")
        before = sorted(p.name for p in d.iterdir())
        out = d / "out"
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # a RuntimeWarning would be stderr noise
            res = runner.invoke(app, ["campaign", "run", str(d / "c.toml"), "--out", str(out), "-j", "1", "-q",
                                      "--no-report"])
        assert "Traceback" not in res.output, res.output
        if res.exit_code == 0:
            assert res.stderr == "" and "stored in" in res.stdout, res.output
            st_ = Store.open(out)
            try:
                n = st_.count()
            finally:
                st_.close()
            assert f"{n} of {n} stored" in res.stdout, res.stdout
            outcome = "ok"
        else:
            refused(res)
            assert not out.exists(), (res.output, text)
            assert sorted(p.name for p in d.iterdir()) == before
            outcome = "refused"
        # the Python API agrees with the CLI
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error")
                campaign_from_data(tomllib.loads(text), d)
        except InputError as err:
            assert outcome == "refused", (str(err), text)
            field = str(err).split(":")[0]
            assert res.stderr.startswith(f"error: {field}"), (res.stderr, str(err))
        else:
            if not ranges:  # the flight-by-flight check leaves nothing for the run to refuse
                assert outcome == "ok", (res.stderr, text)
    return outcome


# the scenario property's settings; monkeypatch (function-scoped) only sets a module constant
SETTINGS = {**SCENARIO_SETTINGS,
            "suppress_health_check": SCENARIO_SETTINGS["suppress_health_check"] + [HealthCheck.function_scoped_fixture]}


def _run_property(n: int, monkeypatch) -> Counter:
    seen: Counter = Counter()

    @settings(max_examples=n, **SETTINGS)
    @given(doc=campaigns(), ranges=st.booleans())
    def prop(doc, ranges):
        seen[check_contract(doc, ranges, monkeypatch)] += 1

    prop()
    return seen


def test_every_generated_campaign_keeps_the_contract(monkeypatch):
    seen = _run_property(120, monkeypatch)
    print(dict(seen))
    # the property means something only if real runs and refusals both occur often
    assert seen["ok"] >= 12 and seen["refused"] >= 40, seen


@pytest.mark.slow
def test_every_generated_campaign_keeps_the_contract_long(monkeypatch):
    seen = _run_property(1500, monkeypatch)
    assert seen["ok"] >= 150 and seen["refused"] >= 500, seen
