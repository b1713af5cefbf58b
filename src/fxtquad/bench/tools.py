"""``bench replay``, ``bench compare`` and ``bench leaderboard``: what the CLI calls.

* :func:`replay`: fly one flight of a bench again, alone, with its full time series, and check
  its metrics against the store bit for bit (as ``campaign replay``);
* :func:`compare`: several scorecards of one suite side by side (``compare.md``,
  ``compare.html``), refusing scorecards of different suites;
* :func:`leaderboard`: every built-in controller's scorecard, one bench directory each, and
  the ranking as Markdown (``docs/leaderboard.md``).
"""

from __future__ import annotations

import json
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
    from .ids import not_flown_reason, suite_job
    from ..campaign.runner import same_value
    from ..campaign.spec import metric_names
    from ..campaign.store import Store
    from ..simulation import simulate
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
    res = simulate(job.scenario, job.controller, online_metrics=True)  # the store's metrics, bit for bit
    differ = [] if stored is None else [m for m in metric_names() if not same_value(res.metrics[m], stored[m])]
    if run_dir is not None:
        res.save(run_dir, force=force, command=command)
    return BenchReplay(job, res, stored, differ, "" if stored is not None else not_flown_reason(su, job, spec))


def compare(bench_dirs, out_dir, *, force: bool = False, command: str = "fxtquad.bench.compare") -> Path:
    """Write ``compare.md`` and ``compare.html`` for several bench directories into ``out_dir``.

    Raises
    ------
    InputError
        Fewer than two directories, a missing scorecard, or scorecards of different suites.
    """
    from ..outputs import staged_output
    from .render import check_comparable, compare_figures, compare_markdown, html_page

    dirs = [Path(d) for d in bench_dirs]
    if len(dirs) < 2:
        raise InputError("bench compare: give at least two bench directories")
    cards = [read_scorecard(d) for d in dirs]
    check_comparable(cards, [str(d) for d in dirs])
    md = compare_markdown(cards)
    with staged_output(out_dir, command=command, force=force) as tmp:
        (tmp / "compare.md").write_text(md + "\n", encoding="utf-8")
        (tmp / "compare.html").write_text(html_page(f"fxtquad: scorecards on {cards[0]['suite']['name']}", md,
                                                    compare_figures(cards)), encoding="utf-8")
    return Path(out_dir) / "compare.md"


def leaderboard_markdown(cards: list, command: str) -> str:
    """The ranking table (by summary score), with what each column is and the command that regenerates it."""
    from .render import _margin_text, _pct, fmt

    su = cards[0]["suite"]
    ranked = sorted(cards, key=lambda c: (-(c["score"]["value"] if c["score"]["value"] is not None else -1),
                                          c["controller"]))
    stresses = list(dict.fromkeys(m["stress"] for m in cards[0]["margins"]))
    head = ["rank", "controller", "gains", "score", *[f"success: {c}" for c in cards[0]["conditions"]],
            *[f"margin: {s} (median over vehicles)" for s in stresses]]
    rows = []
    for i, c in enumerate(ranked, 1):
        row = [i, f"`{c['controller']}`", c["gains"]["source"], fmt(c["score"]["value"], 3)]
        row += [_pct(c["by_condition"][k]["success_rate"]) for k in cards[0]["conditions"]]
        for s in stresses:
            ms = [m for m in c["margins"] if m["stress"] == s]
            vals = sorted(m["margin"] if m["margin"] is not None else float("-inf") for m in ms)
            med = vals[len(vals) // 2] if vals else None
            unit = ms[0]["unit"] if ms and ms[0]["unit"] != "1" else ""
            row.append("fails at lo" if med == float("-inf") else f"{fmt(med)} {unit}".strip())
        rows.append(row)
    from .render import _table

    lines = [f"# Leaderboard ({su['name']}{', quick subset' if su['quick'] else ''})", "",
             f"Every built-in controller on the benchmark suite {su['name']} (hash `{su['hash'][:16]}`, test split), "
             f"fxtquad {cards[0]['fxtquad_version']}. Score: {cards[0]['score']['definition']}; the columns after it "
             "are what it summarises (success per condition: the mean over tasks and vehicles), then each stress "
             "test's margin (the median over the vehicles). Definitions: docs/benchmark.md; each controller's full "
             "scorecard is in its bench directory.", "",
             "Gains: `default` -- each controller's hand-picked defaults (how each was chosen: docs/controllers.md); "
             "`tuned` -- its shipped `track-real` set for each vehicle, every controller tuned by the same procedure "
             "at the same budget on the suite's train split (docs/tuning.md), so this test-split ranking is on "
             "flights none was tuned on.", "",
             *(["This is the suite's **quick** subset (`--quick`: the hover and medium figure-eight tasks under "
                "four conditions, coarser stress tests; docs/benchmark.md, \"Quick\"), a first look: the full "
                "suite is the same command without `--quick`.", ""] if su["quick"] else []),
             _table(head, rows), "", f"Regenerate with: `{command}`"]
    return "\n".join(lines) + "\n"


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


def leaderboard(controllers, root, md_path, *, suite: str | None = None, quick: bool = False,
                workers: int | None = None, dask: str | None = None, gains: str | None = "both", progress=None,
                command: str = "fxtquad bench leaderboard") -> tuple[Path, list]:
    """Bench every controller into ``root/<controller>`` and ``root/<controller>@tuned`` (resuming), then
    write the ranking to ``md_path``.

    Parameters
    ----------
    gains : {"both", "default", "tuned"}
        Which rows (:func:`leaderboard_entries`); None means ``both``.

    Returns
    -------
    (Path, list)
        The Markdown file and ``(row label, seconds)`` per bench.

    Raises
    ------
    InputError
        Bad input; a controller's bench that was interrupted stops the whole (``KeyboardInterrupt``).
    """
    from .run import run_bench
    from .suite import DEFAULT_SUITE, load_suite

    su = load_suite(suite or DEFAULT_SUITE)
    entries = leaderboard_entries(controllers, gains or "both", su.vehicles)
    cards, times = [], []
    for c, g, name in entries:
        t0 = time.perf_counter()
        cb = None if progress is None else (lambda s, d, t, _c=name: progress(_c, s, d, t))
        o = run_bench(c, Path(root) / name, suite=suite or DEFAULT_SUITE, gains=g, quick=quick, workers=workers,
                      dask=dask, progress=cb)
        if o.interrupted:
            raise KeyboardInterrupt(o.reason)
        cards.append(o.scorecard)
        times.append((name, time.perf_counter() - t0))
    md = Path(md_path)
    from .run import _write

    md.parent.mkdir(parents=True, exist_ok=True)
    _write(md, leaderboard_markdown(cards, command))
    return md, times


__all__ = ["replay", "BenchReplay", "LEADERBOARD_GAINS", "check_leaderboard_outputs", "compare", "leaderboard", "leaderboard_entries", "leaderboard_markdown"]
