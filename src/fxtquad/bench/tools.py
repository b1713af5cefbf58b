"""``bench replay``, ``bench compare`` and ``bench leaderboard``: what the CLI calls.

* :func:`replay`: fly one flight of a bench again, alone, with its full time series, and check
  its metrics against the store bit for bit (as ``campaign replay``);
* :func:`compare`: several scorecards of one suite side by side, each paired with the first
  over the same flights (``compare.md``, ``compare.html``, ``compare.json``), refusing
  scorecards of different suites;
* :func:`leaderboard`: every built-in controller's scorecard, one bench directory each, and
  the ranking with score and rank intervals as Markdown (``docs/leaderboard.md``) and as data
  (``leaderboard.json``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import InputError
from .run import BENCH_FILE, FLIGHTS_DIR, read_scorecard


@dataclass
class BenchReplay:
    """What :func:`replay` flew: the job, its result, its stored row (or None), the metrics that differ,
    and, when there is no stored row, why the bench did not fly it."""

    job: object
    result: object
    stored: dict | None
    differ: list
    why: str = ""


def replay(bench_dir, job_id: str, run_dir=None, *, force: bool = False,
           command: str = "fxtquad.bench.replay") -> BenchReplay:
    """Fly flight ``job_id`` of the bench in ``bench_dir`` again (``fxtquad run``'s output in ``run_dir``).

    Raises
    ------
    InputError
        Not a bench directory, or an id that is not one of its suite's flights
        (:func:`fxtquad.bench.ids.suite_job`). A valid id the bench did not fly is flown,
        with ``stored`` None and :attr:`BenchReplay.why` saying why it is not in the stores.
    """
    from ..campaign.runner import replay_flight
    from .ids import not_flown_reason, suite_job
    from ..campaign.store import Store
    from .suite import load_suite

    bench = Path(bench_dir)
    try:
        spec = json.loads((bench / BENCH_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        raise InputError(f"bench: {bench_dir} is not a bench directory (no readable {BENCH_FILE})") from None
    su = load_suite(spec.get("suite_file", spec["suite"]))
    if su.hash != spec["suite_hash"]:
        raise InputError(f"bench: {bench_dir} was flown with another version of suite {spec['suite']} "
                         f"(hash {spec['suite_hash'][:12]}, this one {su.hash[:12]})")
    probe = suite_job(su, job_id, spec["controller"])  # a flight the suite has, or refused
    gains = spec["gains"]["given"].get(probe.vehicle) or None
    job = su.job(job_id, spec["controller"], gains)
    stored = None
    for st_dir in sorted((bench / FLIGHTS_DIR).glob("stage-*")):
        st = Store.open(st_dir)
        try:
            for r in st.rows():
                if json.loads(r["grid"]).get("job") == job_id:
                    stored = r
        finally:
            st.close()
        if stored is not None:
            break
    res, differ = replay_flight(job.scenario, job.controller, stored, run_dir, force=force, command=command)
    return BenchReplay(job, res, stored, differ, "" if stored is not None else not_flown_reason(su, job, spec))


def compare(bench_dirs, out_dir, *, force: bool = False, command: str = "fxtquad.bench.compare") -> Path:
    """Write ``compare.md``, ``compare.html`` and ``compare.json`` for several bench directories into ``out_dir``.

    The first directory is A; every other one is compared with it, paired over the same flights
    and seeds (:func:`fxtquad.bench.ranking.paired`: per cell and overall, in words and in
    ``compare.json``).

    Raises
    ------
    InputError
        Fewer than two directories, a missing scorecard, or scorecards of different suites.
    """
    from ..jsonsafe import json_safe
    from ..outputs import staged_output
    from .ranking import check_comparable, paired
    from .render import compare_document, render_html, render_markdown

    dirs = [Path(d) for d in bench_dirs]
    if len(dirs) < 2:
        raise InputError("bench compare: give at least two bench directories")
    cards = [read_scorecard(d) for d in dirs]
    check_comparable(cards, [str(d) for d in dirs])
    pairs = [paired(cards[0], c) for c in cards[1:]]
    doc, figures = compare_document(cards, pairs)
    with staged_output(out_dir, command=command, force=force) as tmp:
        (tmp / "compare.md").write_text(render_markdown(doc), encoding="utf-8")
        (tmp / "compare.html").write_text(render_html(doc, figures), encoding="utf-8")
        (tmp / "compare.json").write_text(json.dumps(json_safe({"schema": COMPARE_SCHEMA, "benches": [str(d) for d in dirs],
                                                                "pairs": pairs}), indent=1, allow_nan=False) + "\n",
                                          encoding="utf-8")
    return Path(out_dir) / "compare.md"


#: Layout of ``compare.json`` (docs/benchmark.md).
COMPARE_SCHEMA = "fxtquad-compare/1"
#: Layout of ``leaderboard.json`` (docs/benchmark.md).
LEADERBOARD_SCHEMA = "fxtquad-leaderboard/1"


def leaderboard_data(cards: list, command: str) -> dict:
    """``leaderboard.json``: the suite, the version, the rows in rank order with their intervals.

    Raises
    ------
    InputError
        Scorecards of different suites (never ranked together).
    """
    from .. import __version__
    from .ranking import check_comparable, rank_rows

    check_comparable(cards, [label_of(c) for c in cards], "bench leaderboard")
    su = cards[0]["suite"]
    rows = rank_rows(cards)
    stresses = list(dict.fromkeys(m["stress"] for m in cards[0]["margins"]))
    out_rows = []
    for r in rows:
        c = r.pop("card")
        margins = {}
        for st in stresses:
            ms = [m for m in c["margins"] if m["stress"] == st]
            vals = sorted(ms, key=lambda m: m["margin"] if m["margin"] is not None else -math.inf)
            margins[st] = vals[len(vals) // 2] if vals else None
        r["success_by_condition"] = {k: c["by_condition"][k]["success_rate"] for k in c["conditions"]}
        r["margins"] = {st: None if m is None else {"margin": m["margin"], "text": m.get("text"), "vehicle": m["vehicle"],
                                                    "bracket": m["bracket"]}
                        for st, m in margins.items()}
        r["refused"] = c.get("refused", 0)
        out_rows.append(r)
    flights = sorted({r["flights"] for r in out_rows})
    return {"schema": LEADERBOARD_SCHEMA, "fxtquad_version": __version__,
            "suite": {k: su[k] for k in ("name", "version", "hash", "split", "quick")},
            "flights_per_row": flights[0] if len(flights) == 1 else flights,
            "cell_flights": sum(c["n"] for c in cards[0]["cells"]), "cells": len(cards[0]["cells"]),
            "conditions": cards[0]["conditions"], "stresses": stresses,
            "score_definition": cards[0]["score"]["definition"],
            "tracking_definition": cards[0]["tracking_score"]["definition"],
            "resamples": cards[0]["bootstrap"]["resamples"], "command": command, "tuned_on": tuned_origin(),
            "rows": out_rows}


def tuned_origin() -> str:
    """What the ``tuned`` rows' sets were tuned on: the shipped objective's training split, in words."""
    from ..tuning import load_objective
    from .run import TUNED_OBJECTIVE

    obj = load_objective(TUNED_OBJECTIVE)
    tr = obj.train
    if getattr(tr, "suite", None) is None:
        return f"the `{obj.name}` objective's training flights"
    what = f"the {tr.split} split of {tr.suite}" + ("'s quick subset" if tr.quick else "")
    if tr.tasks:
        what += " (" + ", ".join(f"`{t}`" for t in tr.tasks) + ")"
    return f"{what}, objective `{obj.name}`" + _earlier_definition(obj)


def _earlier_definition(obj) -> str:
    """A clause when the shipped sets of objective ``obj`` were tuned under another definition of it (their
    provenance keeps another objective hash), else ""."""
    from ..tuning.shipped import tuned_sets

    hashes = {str(t.provenance.get("objective_hash")) for t in tuned_sets() if t.objective == obj.name}
    if not hashes or hashes == {obj.hash()}:
        return ""
    return (f" -- as defined now: the shipped sets were tuned under an earlier definition of it (provenance "
            f"objective hash {', '.join(sorted(h[:12] for h in hashes))}, now {obj.hash()[:12]})")


def label_of(card: dict) -> str:
    """A row's label (controller and gains source)."""
    from .ranking import label

    return label(card)


def leaderboard_markdown(data: dict) -> str:
    """``docs/leaderboard.md``: the ranking (from :func:`leaderboard_data`), what each column is, and the command."""
    from ..reporting.leaderboard import leaderboard_caption, leaderboard_table

    su = data["suite"]
    lines = [f"# Leaderboard ({su['name']}{', quick subset' if su['quick'] else ''})", "",
             leaderboard_caption(data), "",
             f"{len({r['controller'] for r in data['rows']})} controllers (the command's, below) on the benchmark suite "
             f"{su['name']} (hash `{su['hash'][:16]}`, {su['split']} "
             f"split), fxtquad {data['fxtquad_version']}. Success score: {data['score_definition']}; tracking score: "
             f"{data['tracking_definition']}. Rows are ordered by success score, then tracking score. A rank is shown "
             "where the paired bootstrap separates a row from both its neighbours (the 95 % interval of the score "
             "difference excludes 0); 'tied (a-b)' marks the others, a-b the ranks the row may hold (its rank "
             "interval, widened to the neighbours it is tied with). "
             "The rank interval holds the middle 95 % of the row's ranks over the resamples. The columns after it are "
             "what the score summarises (success per condition: the mean over tasks and vehicles), then each stress "
             "test's margin (the median over the vehicles). Definitions: docs/benchmark.md; each controller's full "
             "scorecard is in its bench directory; `docs/data/leaderboard.json` holds these rows with their "
             "intervals.", "",
             "Gains: `default` -- each controller's hand-picked defaults (how each was chosen: docs/controllers.md); "
             "`tuned` -- its shipped set for each vehicle, every controller tuned by the same procedure at the same "
             f"budget on {data.get('tuned_on') or 'its objective'} (docs/tuning.md), so this ranking is on flights "
             "none was tuned on.", "",
             *([stability_text(data["stability"]), ""] if data.get("stability") else []),
             *(["This is the suite's **quick** subset (`--quick`), a first look: the full suite is the same command "
                "without `--quick`.", ""] if su["quick"] else []),
             leaderboard_table(data).markdown(), "", f"Regenerate with: `{data['command']}`"]
    return "\n".join(lines) + "\n"


def stability_text(st: dict) -> str:
    """A paragraph: the order under a second seed root (:func:`~fxtquad.bench.ranking.order_stability`)."""
    from ..reporting.format import num

    a, b = st["seed_roots"]
    tau = st["kendall_tau"]
    moved = st["moved"]
    verdict = ("no row's rank under one root left its rank interval under the other" if not moved else
               f"{len(moved)} rows left the other root's rank interval: " + "; ".join(
                   f"`{m['controller']}` ({m['gains']}) rank {m['rank'][0]} in {m['rank_interval'][0][0]}-"
                   f"{m['rank_interval'][0][1]}, rank {m['rank'][1]} in {m['rank_interval'][1][0]}-"
                   f"{m['rank_interval'][1][1]}" for m in moved))
    rows = "The same rows" if st.get("gains", "both") == "both" else f"The {st['gains']}-gains rows"
    if st.get("controllers"):
        rows += (" of " + ", ".join(f"`{c}`" for c in st["controllers"]) + " (the others flown under one root "
                 "only; this subset ranked on its own under both)")
    return (f"**Stability.** {rows} flown on the suite under a second seed root ({b} instead of {a}: the "
            "same tasks, vehicles and conditions, other draws, turbulence and noise) rank in an order whose "
            f"Kendall's tau with this one is {num(tau, '.3f')} over {st['rows']} rows (target >= "
            f"{num(st['targets']['kendall_tau'], '.1f')}: {'met' if st['met']['kendall_tau'] else 'not met'}); "
            f"{verdict} (target: none, {'met' if st['met']['moved'] else 'not met'}).")


#: The leaderboard's page and its data in the repository (``fxtquad bench leaderboard``'s defaults).
LEADERBOARD_PAGE = Path("docs/leaderboard.md")
LEADERBOARD_JSON = Path("docs/data/leaderboard.json")


def leaderboard_json_path(md_path) -> Path:
    """Where the data of the page ``md_path`` goes: :data:`LEADERBOARD_JSON` for the repository's page,
    else ``leaderboard.json`` beside it."""
    md = Path(md_path)
    return LEADERBOARD_JSON if md == LEADERBOARD_PAGE else md.with_suffix(".json")


#: What ``leaderboard(gains=...)`` accepts: the rows it benches.
LEADERBOARD_GAINS = ("both", "default", "tuned")


def leaderboard_entries(controllers, gains: str, vehicles) -> list[tuple[str, str | None, str]]:
    """``(controller, gains, directory name)`` of every leaderboard row.

    ``gains``: ``default`` (every controller's defaults, in ``<controller>``), ``tuned`` (its
    shipped tuned sets, in ``<controller>@tuned``; a controller without one is an error) or
    ``both`` (a default row for every controller, a tuned row for each that has a set for every
    vehicle of the suite: the paper's laws keep the paper's gains and have none).
    """
    from .run import has_tuned

    if gains not in LEADERBOARD_GAINS:
        raise InputError(f"--gains: expected one of {', '.join(LEADERBOARD_GAINS)} (got {gains!r})")
    out = []
    for c in controllers:
        if gains in ("both", "default"):
            out.append((c, None, c))
        if gains == "tuned" or (gains == "both" and has_tuned(c, vehicles)):
            out.append((c, "tuned", f"{c}@tuned"))
    return out


def check_leaderboard_outputs(root, md_path) -> None:
    """Refuse a leaderboard's outputs before any bench is flown: ``root`` a directory (never the
    current or the home one), ``md_path`` a file (never a directory, ``.`` or empty).

    Raises
    ------
    InputError
        One line naming ``--root`` or ``--out``.
    """
    from ..errors import check_out_dir
    from ..outputs import check_output_file

    check_out_dir(root, "--root")
    if not str(md_path).strip():
        raise InputError("--out: empty path (give a file name)")
    md = Path(md_path)
    if md.is_dir():
        raise InputError(f"--out: {md} is a directory; the leaderboard is one Markdown file (e.g. docs/leaderboard.md)")
    parent = md.parent
    while not parent.exists():  # leaderboard() creates the missing parents
        parent = parent.parent
    if parent == md.parent:
        check_output_file(md, field="--out")
    elif not parent.is_dir():
        raise InputError(f"--out: {parent} is not a directory, so {md} cannot be created")


def _bench_rows(entries, root: Path, suite: str, quick: bool, workers, dask, progress, tag: str = "") -> tuple:
    """Bench each ``(controller, gains, directory)`` of ``entries`` into ``root/directory``; (cards, times)."""
    from .run import run_bench

    cards, times = [], []
    for c, g, name in entries:
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda s, d, t, _c=tag + name: progress(_c, s, d, t))
        o = run_bench(c, root / name, suite=suite, gains=g, quick=quick, workers=workers, dask=dask, progress=cb)
        if o.interrupted:
            raise KeyboardInterrupt(o.reason)
        cards.append(o.scorecard)
        times.append((tag + name, time.perf_counter() - t0))
    return cards, times


def leaderboard(controllers, root, md_path, *, suite: str | None = None, quick: bool = False,
                workers: int | None = None, dask: str | None = None, gains: str | None = "both", progress=None,
                command: str = "fxtquad bench leaderboard", json_path=None,
                stability_seed: int | None = None, stability_gains: str | None = None,
                stability_controllers=None) -> tuple[Path, list]:
    """Bench every controller into ``root/<controller>`` and ``root/<controller>@tuned`` (resuming), then
    write the ranking to ``md_path`` and its data to ``json_path`` (default: ``leaderboard.json`` beside
    ``md_path``).

    Parameters
    ----------
    gains : {"both", "default", "tuned"}
        Which rows (:func:`leaderboard_entries`); None means ``both``.
    stability_seed : int, optional
        Also bench every row on the suite under this seed root (:func:`~fxtquad.bench.ranking.seed_variant`,
        into ``root/seed-<S>``, its own ``leaderboard.json`` there) and put the order's stability
        (:func:`~fxtquad.bench.ranking.order_stability`) in the data and the page.
    stability_gains : {"both", "default", "tuned"}, optional
        Which of the rows fly under the second seed root (default: every row); with a subset the
        order compared is that subset's, ranked on its own under both roots.
    stability_controllers : list of str, optional
        Only these controllers' rows fly under the second seed root (e.g. every row but the costly
        online-solving ones); the subset is ranked on its own under both roots, as with
        ``stability_gains``, and the stability names it (``controllers``).

    Returns
    -------
    (Path, list)
        The Markdown file and ``(row label, seconds)`` per bench.

    Raises
    ------
    InputError
        Bad input; a controller's bench that was interrupted stops the whole (``KeyboardInterrupt``).
    """
    from ..jsonsafe import json_safe
    from .ranking import order_stability, seed_variant
    from .run import _write
    from .suite import DEFAULT_SUITE, load_suite

    suite = suite or DEFAULT_SUITE
    su = load_suite(suite)
    if stability_seed is not None:
        if isinstance(stability_seed, bool) or not isinstance(stability_seed, int) or not 0 <= stability_seed < 2**63:
            raise InputError(f"--stability-seed: expected an integer in 0..2^63-1 (got {stability_seed!r})")
        if stability_seed == su.seed:
            raise InputError(f"--stability-seed: {stability_seed} is the suite's own seed root; give another")
    entries = leaderboard_entries(controllers, gains or "both", su.vehicles)
    sub = stability_gains or gains or "both"
    if sub not in LEADERBOARD_GAINS:
        raise InputError(f"--stability-gains: expected one of {', '.join(LEADERBOARD_GAINS)} (got {sub!r})")
    again = [e for e in entries if sub == "both" or (e[1] or "default") == sub]
    if stability_controllers and stability_seed is None:
        raise InputError("--stability-controller: needs --stability-seed (the second seed root it flies under)")
    if stability_controllers:
        unknown = sorted(set(stability_controllers) - {e[0] for e in entries})
        if unknown:
            raise InputError(f"--stability-controller: no row in this leaderboard for {', '.join(unknown)}")
        again = [e for e in again if e[0] in set(stability_controllers)]
    if stability_seed is not None and not again:
        raise InputError(f"--stability-gains: {sub} selects none of the rows"
                         + (" of the --stability-controller controllers" if stability_controllers else ""))
    root = Path(root)
    cards, times = _bench_rows(entries, root, suite, quick, workers, dask, progress)
    data = leaderboard_data(cards, command)
    if stability_seed is not None:
        other = root / f"seed-{int(stability_seed)}"
        variant = seed_variant(suite, int(stability_seed), other / "suite")
        cards_b, times_b = _bench_rows(again, other, str(variant), quick, workers, dask, progress,
                                       tag=f"seed {int(stability_seed)}: ")
        times += times_b
        data_b = leaderboard_data(cards_b, command + " (second seed root)")
        _write(other / "leaderboard.json", json.dumps(json_safe(data_b), indent=1, allow_nan=False) + "\n")
        # the same rows ranked on their own under both roots
        base = data if len(again) == len(entries) else leaderboard_data(
            [c for c, e in zip(cards, entries) if e in again], command)
        data["stability"] = order_stability(base, data_b, seeds=[su.seed, int(stability_seed)])
        data["stability"]["gains"] = sub
        if stability_controllers:
            data["stability"]["controllers"] = sorted({e[0] for e in again})
    md = Path(md_path)
    md.parent.mkdir(parents=True, exist_ok=True)
    jp = Path(json_path) if json_path is not None else leaderboard_json_path(md)
    jp.parent.mkdir(parents=True, exist_ok=True)
    _write(jp, json.dumps(json_safe(data), indent=1, allow_nan=False) + "\n")
    _write(md, leaderboard_markdown(data))
    return md, times


__all__ = ["replay", "BenchReplay", "LEADERBOARD_GAINS", "COMPARE_SCHEMA", "LEADERBOARD_SCHEMA", "check_leaderboard_outputs",
           "compare", "leaderboard", "leaderboard_entries", "leaderboard_data", "leaderboard_markdown", "stability_text",
           "tuned_origin"]
