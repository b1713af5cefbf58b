"""What the benchmarks measured, kept as data so that the docs' verdicts on their targets are computed.

``docs/data/benchmarks.json`` holds one *record* per benchmark table of the docs (``first-contact``,
``first-three-minutes``, ``gym``, ``suite-cost``, ...): the command that measured it, when, at what
load on how many cores, the table's columns and its rows. A row may carry a target: the column it
judges, the bound and its sense (``"<="`` or ``">="``), the unit, and whether the judged number is a
projection (CPU seconds over cores) rather than a wall time. The benchmark scripts write their
record with ``--record`` (:func:`write_record`); :mod:`fxtquad.reporting.readme` renders every
``<!-- generated:bench-NAME -->`` block from it, with the verdict computed from the number by
:func:`fxtquad.reporting.claims.benchmark_claims`, and the README test fails when a block and its
record differ. Nothing here times anything: a record is what a run on one machine, on one day, gave.

Record layout (JSON)::

    {"command": "python benchmarks/bench_gym.py", "date": "2026-12-19", "load": [5.0, 5.2], "cores": 2,
     "note": "free text shown under the table", "columns": ["env steps/s", "whole runs"],
     "rows": [{"what": "single, hover action", "values": [126000, 121000],
               "judge": "env steps/s", "target": 20000, "sense": ">=", "unit": "steps/s",
               "projected": false, "spec": ",.0f"}]}

``values`` are finite numbers or null (not measured); ``spec`` is the format the table shows them in
(:func:`fxtquad.reporting.format.num`, default ``.4g``).
"""

from __future__ import annotations

import datetime as _dt
import json
import math
import os
import tempfile
from pathlib import Path

from ..errors import InputError

#: The repository file the records live in (relative to the repository root).
BENCHMARKS = Path("docs/data/benchmarks.json")
#: The senses a target may have: the judged value must be at most / at least the target.
SENSES = ("<=", ">=")


def _value_ok(v) -> bool:
    return v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v))


def check_record(name: str, rec: dict) -> dict:
    """``rec`` if it is a well-formed record for ``name``; otherwise :class:`~fxtquad.errors.InputError` in one line."""
    if not isinstance(rec, dict):
        raise InputError(f"benchmark record {name!r}: not an object")
    for key in ("command", "date", "load", "cores", "columns", "rows"):
        if key not in rec:
            raise InputError(f"benchmark record {name!r}: no {key!r}")
    cols = rec["columns"]
    if not isinstance(cols, list) or not all(isinstance(c, str) for c in cols):
        raise InputError(f"benchmark record {name!r}: 'columns' must be a list of names")
    if not isinstance(rec["rows"], list):
        raise InputError(f"benchmark record {name!r}: 'rows' must be a list")
    if not isinstance(rec["load"], list) or not all(_value_ok(x) and x is not None for x in rec["load"]):
        raise InputError(f"benchmark record {name!r}: 'load' must be a list of load averages")
    for i, row in enumerate(rec["rows"]):
        where = f"benchmark record {name!r}, row {i}"
        if not isinstance(row, dict) or "what" not in row or "values" not in row:
            raise InputError(f"{where}: needs 'what' and 'values'")
        if not isinstance(row["values"], list) or len(row["values"]) != len(cols):
            raise InputError(f"{where}: {len(row['values']) if isinstance(row['values'], list) else 'no list of'} "
                             f"values for {len(cols)} columns")
        if not all(_value_ok(v) for v in row["values"]):
            raise InputError(f"{where}: a value is not a finite number or null (not measured)")
        if row.get("target") is not None:
            if not _value_ok(row["target"]):
                raise InputError(f"{where}: 'target' must be a finite number")
            if row.get("sense") not in SENSES:
                raise InputError(f"{where}: 'sense' must be one of {', '.join(SENSES)}")
            if row.get("judge") not in cols:
                raise InputError(f"{where}: 'judge' must name one of the columns {cols}")
    return rec


def load_records(path) -> dict:
    """Every record of ``path`` (``{}`` when the file does not exist), each checked."""
    p = Path(path)
    if not p.is_file():
        return {}
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise InputError(f"{p}: not a benchmark records file ({err})") from None
    if not isinstance(data, dict):
        raise InputError(f"{p}: not a benchmark records file (an object of records expected)")
    return {name: check_record(name, rec) for name, rec in data.items()}


def load_average() -> list[float]:
    """The 1-minute load average now (one value; a benchmark stores it before and after it ran)."""
    return [round(os.getloadavg()[0], 2)]


def write_record(path, name: str, *, command: str, columns: list[str], rows: list[dict], note: str = "",
                 load: list[float] | None = None, cores: int | None = None, date: str | None = None) -> dict:
    """Store the record ``name`` in ``path`` (the other records kept), atomically; returns it.

    Parameters
    ----------
    path : str or Path
        The records' file (:data:`BENCHMARKS` in a clone).
    name : str
        The record's name (the docs' block is ``bench-NAME``).
    command : str
        The command that measured it, as a reader would type it.
    columns : list of str
        The table's value columns (the first column, ``what``, is implied).
    rows : list of dict
        ``what``, ``values`` (one per column; None where nothing was measured; a NaN is stored as None) and
        optionally ``judge``,
        ``target``, ``sense``, ``unit`` [the target's unit, e.g. ``"s"``], ``projected``.
    note : str
        A sentence shown under the table (what the rows mean, what the load did).
    load : list of float, optional
        Load averages (before, after) [1]; default: now.
    cores : int, optional
        Cores of the machine; default: ``os.cpu_count()``.
    date : str, optional
        When (UTC, ``YYYY-MM-DD HH:MM``); default: now.
    """
    nan = lambda v: None if isinstance(v, float) and math.isnan(v) else v  # noqa: E731 (not measured)
    rec = check_record(name, {
        "command": command, "date": date or _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "load": list(load) if load is not None else load_average(), "cores": int(cores or os.cpu_count() or 1),
        "note": note, "columns": list(columns),
        "rows": [dict(r, values=[nan(v) for v in r["values"]]) for r in rows]})
    p = Path(path)
    records = load_records(p)
    records[name] = rec
    p.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(dict(sorted(records.items())), indent=1, allow_nan=False) + "\n"  # checked: no NaN
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=p.name, suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, p)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return rec


__all__ = ["BENCHMARKS", "SENSES", "check_record", "load_average", "load_records", "write_record"]
