"""``fxtquad bench run``: the suite's test split and its stress tests for one controller, into a scorecard.

A bench directory holds::

    bench.json            what it is a bench of: suite (name, file, hash), controller, gains, quick
    flights/stage-00/     campaign store: every suite cell and both ends of every stress range
    flights/stage-NN/     campaign store of stress round NN (the values inside the brackets)
    scorecard.json        the scorecard (docs/benchmark.md; byte-identical on a rerun)
    timing.json           wall times (kept apart so that the scorecard repeats)
    scorecard.md, scorecard.html

Each stage's flights are decided by the suite and the stages before it, so a killed bench
started again on the same directory rebuilds the same stages, finds their stores and flies
only what is missing (the campaign runner's resume); a finished one rewrites the same
scorecard without flying.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

from .. import __version__
from ..errors import InputError
from ..jsonsafe import json_safe
from . import score as S
from .flights import run_jobs
from .stress import searches
from .suite import DEFAULT_SUITE, load_suite

BENCH_FILE = "bench.json"
FLIGHTS_DIR = "flights"
SCORECARD = "scorecard.json"
TIMING = "timing.json"
#: The split ``fxtquad bench run`` scores.
SPLIT = "test"
#: What ``bench.json`` and a bench directory's other files may be (anything else is a user's file).
BENCH_FILES = frozenset({BENCH_FILE, FLIGHTS_DIR, SCORECARD, TIMING, "scorecard.md", "scorecard.html"})


@dataclass
class BenchOutcome:
    """What :func:`run_bench` did.

    Attributes
    ----------
    out_dir : Path
    scorecard : dict
        The ``scorecard.json`` content (None if interrupted).
    flown : int
        Flights flown by this call (the rest were in the stores).
    seconds : float
        Wall time of this call [s].
    interrupted : bool
        Ctrl-C or SIGTERM stopped it; the stores keep what was committed.
    reason : str
    exit_status : int
        0, or what the CLI exits with after an interrupt (128 + signal).
    """

    out_dir: Path
    scorecard: dict | None
    flown: int
    seconds: float
    interrupted: bool = False
    reason: str = ""
    exit_status: int = 0


def resolve_gains(suite, controller: str, gains=None) -> dict:
    """The gains every vehicle flies and where they come from.

    Parameters
    ----------
    gains : None, path or "tuned"
        None: the controller's defaults; a path: a flat gains TOML (as ``fxtquad run
        --gains``); ``"tuned"``: the shipped tuned set of each vehicle (objective
        :data:`TUNED_OBJECTIVE`, trained on the suite's train split).

    Returns
    -------
    dict
        ``{"source": "default"|"file"|"tuned", "file": ..., "sha256": ..., "given": {vehicle:
        gains given}, "values": {vehicle: every gain's value}}``; a tuned source adds
        ``"objective"`` and ``"provenance"`` (per vehicle: command, seed, budget, version).

    Raises
    ------
    InputError
        An unknown controller, an unreadable or invalid gains file, or no tuned set.
    """
    from ..control import make_controller

    vehicles = list(suite.vehicles)
    out: dict = {"source": "default"}
    if gains is None:
        given = {v: {} for v in vehicles}
    elif str(gains) == "tuned":
        sets = {v: _tuned(controller, v) for v in vehicles}
        out.update(source="tuned", objective=TUNED_OBJECTIVE,
                   provenance={v: {k: t.provenance.get(k) for k in ("command", "seed", "budget", "fxtquad_version",
                                                                   "objective_hash", "best_trial")}
                               for v, t in sets.items()})
        given = {v: dict(t.gains) for v, t in sets.items()}
    else:
        from ..scenario.config import parse_scenario, with_gains_file

        sc = with_gains_file(parse_scenario({"reference": {"kind": "hover"}}), gains, controller)
        data = Path(gains).read_bytes()
        out.update(source="file", file=str(gains), sha256=hashlib.sha256(data).hexdigest())
        given = {v: dict(sc.controller.gains) for v in vehicles}
    values = {}
    for v in vehicles:
        ctrl = make_controller(controller, given[v] or None)
        g = getattr(ctrl, "gains", None)
        values[v] = g.model_dump() if g is not None and hasattr(g, "model_dump") else {}
    out["given"], out["values"] = given, values
    return out


#: The tuning objective whose shipped sets ``--gains tuned`` flies: the one trained on the suite's train split.
TUNED_OBJECTIVE = "track-real"


def _tuned(controller: str, vehicle: str):
    """The shipped ``track-real`` set of ``controller`` for ``vehicle`` (:mod:`fxtquad.tuning.shipped`)."""
    from ..tuning.shipped import tuned_set

    try:
        return tuned_set(controller, vehicle, TUNED_OBJECTIVE)
    except InputError as err:
        raise InputError(f"--gains tuned: {str(err).removeprefix('gains: ')} (tune it with `fxtquad tune "
                         f"--objective {TUNED_OBJECTIVE}`, or pass --gains FILE)") from None


def has_tuned(controller: str, vehicles) -> bool:
    """Whether a shipped ``track-real`` set exists for ``controller`` on every one of ``vehicles``."""
    from ..tuning.shipped import tuned_sets

    have = {t.vehicle for t in tuned_sets() if t.controller == controller and t.objective == TUNED_OBJECTIVE}
    return set(vehicles) <= have


def _write(path: Path, text: str) -> None:
    """Write a file whole or not at all (:func:`fxtquad.outputs.staged_file`)."""
    from ..outputs import staged_file

    with staged_file(path) as tmp:
        Path(tmp).write_text(text, encoding="utf-8")


def check_bench_dir(out_dir, spec: dict) -> Path:
    """Refuse a directory holding another bench, or a user's files; nothing is written.

    Raises
    ------
    InputError
        One line naming what differs.
    """
    from ..errors import check_out_dir

    check_out_dir(out_dir, "--out")
    out = Path(out_dir)
    if not out.is_dir():
        return out
    mine = out / BENCH_FILE
    if mine.is_file():
        try:
            old = json.loads(mine.read_text(encoding="utf-8"))
        except (OSError, ValueError) as err:
            raise InputError(f"--out: {mine} is not readable bench metadata ({err}); choose another --out") from None
        for key in ("suite", "suite_hash", "controller", "gains", "quick"):
            if old.get(key) != spec.get(key):
                raise InputError(f"--out: {out} holds a bench with another {key.replace('_', ' ')} "
                                 f"({json.dumps(old.get(key))[:60]}); choose another --out")
        return out
    other = sorted(e.name for e in out.iterdir() if e.name not in BENCH_FILES and not e.name.startswith("."))
    if other:
        raise InputError(f"--out: {out} holds files that are not a bench's ({other[0]!r}); choose another --out")
    return out


@dataclass
class BenchPlan:
    """A checked bench, before anything is flown or written (:func:`plan_bench`)."""

    suite: object
    controller: str
    gains: dict
    quick: bool
    out: Path
    spec: dict


def plan_bench(controller: str, out_dir, *, suite: str = DEFAULT_SUITE, gains=None, quick: bool = False) -> BenchPlan:
    """Check a bench's input (suite, controller, gains, directory); writes nothing.

    Raises
    ------
    InputError
        One line naming the first bad input.
    """
    from ..control import make_controller

    su = load_suite(suite)
    make_controller(controller)
    g = resolve_gains(su, controller, gains)
    spec = {"format": "fxtquad-bench/1", "suite": su.name, "suite_file": str(suite), "suite_hash": su.hash,
            "controller": controller,
            "gains": json_safe({k: g[k] for k in ("source", "file", "sha256", "given") if k in g}), "quick": bool(quick)}
    return BenchPlan(su, controller, g, bool(quick), check_bench_dir(out_dir, spec), spec)


def run_bench(controller: str, out_dir, *, suite: str = DEFAULT_SUITE, gains=None, quick: bool = False,
              workers: int | None = None, dask: str | None = None, progress=None) -> BenchOutcome:
    """Fly the suite's test split and its stress tests for ``controller``; write the scorecard.

    Parameters
    ----------
    controller : str
        A controller name (:func:`fxtquad.control.make_controller`: built-in or plugin).
    out_dir : str or Path
        The bench directory (module docstring); resumed if it holds this bench.
    suite : str
        Shipped suite name or TOML path.
    gains : None, path or "tuned"
        See :func:`resolve_gains`.
    quick : bool
        The suite's ``[quick]`` subset, fewer samples, coarser stress resolution.
    workers, dask
        As :func:`fxtquad.campaign.run_campaign`.
    progress : callable, optional
        ``progress(stage, done, total)`` after each committed chunk.

    Returns
    -------
    BenchOutcome

    Raises
    ------
    InputError
        Bad input (one line), before anything is flown.
    """
    return fly_bench(plan_bench(controller, out_dir, suite=suite, gains=gains, quick=quick), workers=workers,
                     dask=dask, progress=progress)


def fly_bench(plan: BenchPlan, *, workers: int | None = None, dask: str | None = None, progress=None) -> BenchOutcome:
    """Fly a checked bench (:func:`plan_bench`); arguments and result as :func:`run_bench`'s."""
    from ..campaign.runner import WorkerPool

    t0 = time.perf_counter()
    su, controller, g, quick, out, spec = plan.suite, plan.controller, plan.gains, plan.quick, plan.out, plan.spec
    out.mkdir(parents=True, exist_ok=True)
    if not (out / BENCH_FILE).is_file():
        _write(out / BENCH_FILE, json.dumps(spec, indent=1, sort_keys=True) + "\n")
    vehicles = list(su.quick_vehicles if quick else su.vehicles)
    cells = [j for v in vehicles for j in su.jobs(SPLIT, controller, g["given"][v] or None, quick, vehicles=[v])]
    order = {name: i for i, name in enumerate(su.tasks)}
    cells.sort(key=lambda j: (order[j.task], vehicles.index(j.vehicle), list(su.conditions).index(j.condition),
                              j.sample))
    found = searches(su, vehicles, quick)
    rows: dict = {}
    timing, flown, stage = [], 0, 0
    stage_jobs = list(cells)
    with WorkerPool(workers, dask) as pool:  # one pool for the cells and every stress round
        card = _fly_stages(plan, su, controller, g, quick, out, vehicles, cells, found, rows, timing, stage_jobs,
                           pool, progress, t0)
    if isinstance(card, BenchOutcome):
        return card
    _write(out / SCORECARD, json.dumps(json_safe(card), indent=1, allow_nan=False) + "\n")
    total = time.perf_counter() - t0
    _write(out / TIMING, json.dumps({"seconds": total, "stages": timing, "workers": workers, "dask": dask,
                                     "flights": len(rows)}, indent=1) + "\n")
    from .render import write_reports

    write_reports(out, card)
    return BenchOutcome(out, card, sum(t["flown"] for t in timing), total)


def _fly_stages(bench, su, controller, g, quick, out, vehicles, cells, found, rows, timing, stage_jobs, pool,
                progress, t0):
    """Fly stage after stage on ``pool`` until every stress search is over; the scorecard, or the
    :class:`BenchOutcome` of an interrupted bench."""
    from .flights import Interrupted

    flown, stage = 0, 0
    while True:
        plan = [(s, n) for s in found for n in s.next_points()]
        for s, n in plan:
            stage_jobs += su.stress_jobs(s.stress, s.vehicle, s.value(n), controller, g["given"][s.vehicle] or None,
                                         quick)
        if not stage_jobs:
            break
        ts = time.perf_counter()
        cb = None if progress is None else (lambda done, total, _s=stage: progress(_s, done, total))
        try:
            got, o = run_jobs(stage_jobs, out / FLIGHTS_DIR / f"stage-{stage:02d}", progress=cb,
                              name=f"bench {su.name} {controller} stage {stage}", pool=pool)
        except Interrupted as err:
            o = err.outcome
            return BenchOutcome(out, None, flown + o.flown, time.perf_counter() - t0, True,
                                getattr(o, "reason", "Ctrl-C"), getattr(o, "exit_status", 130))
        flown += o.flown
        rows.update(got)
        timing.append({"stage": stage, "flights": len(stage_jobs), "flown": o.flown,
                       "seconds": time.perf_counter() - ts,
                       "worker_seconds": float(sum(r["wall_time"] for r in got.values()))})
        for s, n in plan:
            ids = [j.id for j in su.stress_jobs(s.stress, s.vehicle, s.value(n), controller, None, quick)]
            rec = S.needs_recovery(su, su.stress[s.stress].task, stress=s.stress)
            s.results[n] = all(S.success(rows[i], rec) for i in ids)
        for s in found:
            if any(p[0] is s for p in plan):
                s.rounds += 1
        stage += 1
        stage_jobs = []
    return scorecard(su, controller, g, quick, vehicles, cells, found, rows)


def scorecard(su, controller, gains: dict, quick: bool, vehicles, cells, found, rows) -> dict:
    """The ``scorecard.json`` mapping (schema :data:`~.score.SCHEMA`, docs/benchmark.md)."""
    by_cell: dict = {}
    for j in cells:
        by_cell.setdefault((j.task, j.vehicle, j.condition), []).append((j.id, rows[j.id]))
    summaries = [S.cell_summary(su, t, v, c, items) for (t, v, c), items in by_cell.items()]
    margins = []
    for s in found:
        rec = S.needs_recovery(su, su.stress[s.stress].task, stress=s.stress)
        ids = {n: [(j.id, S.success(rows[j.id], rec))
                   for j in su.stress_jobs(s.stress, s.vehicle, s.value(n), controller, None, quick)]
               for n in s.results}
        margins.append(S.margin_summary(su, s, ids))
    score, tracking = S.scores(summaries, su.hash)
    return {
        "schema": S.SCHEMA,
        "suite": {"name": su.name, "version": su.version, "hash": su.hash, "split": SPLIT, "quick": bool(quick)},
        "fxtquad_version": __version__,
        "controller": controller,
        "gains": {k: gains[k] for k in ("source", "file", "sha256", "objective", "provenance", "values") if k in gains},
        "vehicles": list(vehicles),
        "tasks": [t for t in su.tasks if any(c["task"] == t for c in summaries)],
        "conditions": [c for c in su.conditions if any(x["condition"] == c for x in summaries)],
        "success_rule": S.SUCCESS_RULE,
        "flights": len(rows),
        "cells": summaries,
        "by_task": S.pooled(summaries, "task"),
        "by_vehicle": S.pooled(summaries, "vehicle"),
        "by_condition": S.pooled(summaries, "condition"),
        "margins": margins,
        "interval_widths": S.interval_widths(summaries),
        "score": score,
        "tracking_score": tracking,
        "bootstrap": {"resamples": S.BOOTSTRAP, "confidence": S.CONFIDENCE},
        "refused": sum((c["refused"] or {}).get("flights", 0) for c in summaries),
    }


def read_scorecard(bench_dir) -> dict:
    """The ``scorecard.json`` of a bench directory.

    Raises
    ------
    InputError
        No scorecard there, not one of this schema, or one whose derived numbers are not
        those of its own cells (:func:`fxtquad.bench.consistency.check_scorecard`).
    """
    from .consistency import check_scorecard

    p = Path(bench_dir) / SCORECARD
    try:
        card = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"bench: {bench_dir} holds no {SCORECARD} (run `fxtquad bench run --out {bench_dir}`)") from None
    except (OSError, ValueError) as err:
        raise InputError(f"bench: {p} is not a readable scorecard ({err})") from None
    if not isinstance(card, dict) or card.get("schema") != S.SCHEMA:
        raise InputError(f"bench: {p} is not a {S.SCHEMA} scorecard (schema {card.get('schema')!r})"
                         if isinstance(card, dict) else f"bench: {p} is not a scorecard")
    return check_scorecard(card, str(p))


__all__ = ["run_bench", "plan_bench", "fly_bench", "BenchPlan", "BenchOutcome", "resolve_gains", "scorecard", "read_scorecard", "check_bench_dir",
           "BENCH_FILE", "SCORECARD", "TIMING"]
