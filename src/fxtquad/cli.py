"""The ``fxtquad`` command line: parse, build objects, run, report. Logic lives in the library.

Exit codes: 0 for every run that ends with a status (completed, diverged,
control-non-finite: the status says which), 2 for bad input, usage errors included
(one line on stderr, no traceback unless ``--debug``; no output directory is created
or changed). Output directories are written whole or not at all (:mod:`fxtquad.outputs`).
"""

from __future__ import annotations

import shlex
import sys
from contextlib import contextmanager
from pathlib import Path
from typing import Optional

import typer
from typer.core import TyperGroup

from .bench.suite import DEFAULT_SUITE
from .bench.tools import LEADERBOARD_PAGE
from .errors import InputError, one_line
from .reporting.format import num


def _click_class(name: str):
    # typer raises click's exceptions (vendored in newer typer): find them without importing click
    return next((c for c in typer.BadParameter.__mro__ if c.__name__ == name), None)


_CLICK_EXCEPTION = _click_class("ClickException")
_USAGE_ERROR = _click_class("UsageError")


class _OneLineErrors(TyperGroup):
    """Usage errors (missing option, unknown option or command) as one line on stderr, exit 2.

    ``--help`` and ``fxtquad`` without arguments print help as before.
    """

    def main(self, args=None, prog_name=None, complete_var=None, standalone_mode=True, **extra):
        from .lifeline import end_quiet_start, exit_status

        end_quiet_start()  # from here a Ctrl-C is a KeyboardInterrupt that commands may handle
        try:
            rv = super().main(args=args, prog_name=prog_name, complete_var=complete_var,
                              standalone_mode=False, **extra)
        except _CLICK_EXCEPTION as err:
            if type(err).__name__ == "NoArgsIsHelpError":  # `fxtquad` alone: the help text
                err.show()
                code = err.exit_code
            else:
                ctx = getattr(err, "ctx", None)
                path = " ".join(["fxtquad"] + (ctx.command_path.split()[1:] if ctx is not None else []))
                where = f" (see '{path} --help')"
                typer.echo(f"error: {one_line(err.format_message())}{where}", err=True)
                code = 2 if isinstance(err, _USAGE_ERROR) else err.exit_code
        except (typer.Abort, EOFError, KeyboardInterrupt) as err:
            if isinstance(err, KeyboardInterrupt):
                code = exit_status(err)
                _state["interrupted"] = True
            else:
                typer.echo("error: aborted", err=True)
                code = 1
        else:
            code = rv if isinstance(rv, int) else 0
        if not standalone_mode:
            return code
        sys.exit(code)


app = typer.Typer(cls=_OneLineErrors, add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Quadrotor trajectory-tracking benchmark (fixed-time integral backstepping and baselines).")
_FORCE = typer.Option(False, "--force", help="Replace a non-empty output directory that is not an fxtquad output.")

_state = {"debug": False}


@app.callback()
def _main(debug: bool = typer.Option(False, "--debug", help="Show tracebacks for errors.")):
    _state["debug"] = debug
    _quiet_plugin_warnings()


def _quiet_plugin_warnings() -> None:
    """A plugin that fails to load does not disturb other commands: ``list`` names it (one
    ``warning:`` line each), and asking for it by name is the error (one line)."""
    import warnings

    from .control.plugins import PluginWarning

    warnings.filterwarnings("ignore", category=PluginWarning)


def _fail(err: Exception) -> None:
    if _state["debug"]:
        raise err
    typer.echo(f"error: {one_line(err)}", err=True)
    raise typer.Exit(2)


def _command(ctx: typer.Context) -> str:
    """The command as typer parsed it, e.g. ``fxtquad run --scenario=spiral ...`` (for manifest.json)."""
    words = ["fxtquad"] + ctx.command_path.split()[1:]  # the program's name, whatever runs it
    for name, value in ctx.params.items():
        for v in (value if isinstance(value, (list, tuple)) else [value]):
            words.append(f"--{name.replace('_', '-')}={v}")
    return shlex.join(words)


def _workers_note(workers, dask=None) -> None:
    """Say on stderr, in one line, that ``-j`` was capped at the cores (:func:`fxtquad._parallel.local_workers`)."""
    from ._parallel import capped_note

    note = capped_note(workers) if dask is None else None
    if note:
        typer.echo(note, err=True)


@contextmanager
def _bad_input(what: str):
    """Turn InputError (and file-system errors, labelled ``what``) into one line and exit code 2."""
    try:
        yield
    except InputError as err:
        _fail(err)
    except OSError as err:
        _fail(InputError(f"{what}: {err.strerror or err}: {str(err.filename or '')[:80]}"))


@app.command()
def run(ctx: typer.Context,
        scenario: str = typer.Option(..., "--scenario", "-s", help="Shipped scenario name or TOML file."),
        controller: Optional[str] = typer.Option(
            None, "--controller", "-c", help="Controller name (see `fxtquad list`) or module:attr; default: the "
            "scenario's [controller] name, else pid."),
        gains: Optional[str] = typer.Option(
            None, "--gains", "-g", help="TOML file of gains as top-level keys (k1_xy = 3.0), or tuned (the shipped "
            "tuned set for the scenario's vehicle); same as [controller] gains."),
        out: str = typer.Option(..., "--out", "-o", help="Output directory."),
        python: bool = typer.Option(False, "--python", help="Use the pure-Python engine path."),
        force: bool = _FORCE):
    """Fly one scenario with one controller; write timeseries.csv, metrics.json, scenario.toml."""
    from .outputs import check_target
    from .scenario import load_scenario, with_gains_file
    from .simulation import Status, simulate

    with _bad_input("--out"):
        check_target(out, force=force)
        sc = load_scenario(scenario)
        if gains is not None:
            sc = with_gains_file(sc, gains, controller)
        result = simulate(sc, controller, python=python or None)
        result.save(out, force=force, command=_command(ctx))
    m = result.metrics
    for w in result.warnings:  # an event the flight is too short to see (also in metrics.json)
        typer.echo(f"warning: {one_line(w)}", err=True)
    typer.echo(f"{result.status.value}: {result.message}")
    if result.status == Status.CONTROLLER_ERROR:  # the law's exception, one line, where errors go
        typer.echo(f"warning: {one_line(result.message)}", err=True)
    typer.echo(f"rms error x {num(m['x_rms'])} m, y {num(m['y_rms'])} m, z {num(m['z_rms'])} m, "
               f"yaw {num(m['yaw_rms'])} rad; written to {out}")


@app.command()
def plot(ctx: typer.Context,
         run_dir: Path = typer.Argument(..., help="A directory written by `fxtquad run`."),
         out: Optional[str] = typer.Option(None, "--out", "-o", help="Output directory (default RUN_DIR/figures)."),
         force: bool = _FORCE):
    """Draw the standard figures (3D, errors, tracking, motor forces; an observer's estimate vs the applied force) of one run; never re-simulates."""
    from .reporting import plot_run

    with _bad_input("plot"):
        written = plot_run(run_dir, out, force=force, command=_command(ctx))
    where = next(iter(written.values())).parent
    typer.echo(f"{len(written)} figures (PNG and SVG) written to {where}: {', '.join(written)}")


@app.command()
def compare(ctx: typer.Context,
            run_dirs: list[Path] = typer.Argument(..., help="Two or more directories written by `fxtquad run`."),
            out: str = typer.Option("compare", "--out", "-o", help="Output directory."),
            force: bool = _FORCE):
    """Overlay several runs: errors, 3D paths, and a metrics table (printed, and saved as compare.md)."""
    from rich.console import Console

    from .reporting import compare_runs

    with _bad_input("compare"):
        cmp = compare_runs(run_dirs, out, force=force, command=_command(ctx))
    Console().print(cmp.table.rich("Run comparison", transpose=True))
    typer.echo(f"written to {out}: {cmp.markdown.name}, " + ", ".join(f"{s}.png/.svg" for s in cmp.figures))


@app.command("list")
def list_():
    """Name the controllers (and where each plugin comes from), scenarios, vehicle presets, plants, objectives
    and tuned gain sets."""
    from .control import REGISTRY
    from .control.plugins import BUILTIN
    from .plant.registry import PLANTS
    from .plant.vehicle import PRESETS
    from .scenario import shipped_scenarios

    typer.echo("controllers: " + ", ".join(REGISTRY))
    plugins = [e for e in REGISTRY.entries() if e.source != BUILTIN]
    if plugins:
        typer.echo("plugins:     " + "; ".join(f"{e.name} from {e.source}" for e in plugins))
    for msg in REGISTRY.failures.values():
        typer.echo(f"warning: {msg}", err=True)
    typer.echo("scenarios:   " + ", ".join(shipped_scenarios()))
    typer.echo("presets:     " + ", ".join(PRESETS))
    typer.echo("plants:      " + ", ".join(PLANTS))
    from .tuning import shipped_objectives
    from .tuning.shipped import tuned_sets

    typer.echo("objectives:  " + ", ".join(shipped_objectives()))
    sets: dict = {}
    for t in tuned_sets():
        sets.setdefault((t.objective, t.vehicle), []).append(t.controller)
    typer.echo("tuned gains (--gains tuned):" + ("" if sets else " none"))
    for (obj, veh), names in sets.items():
        typer.echo(f"  {obj} / {veh}: " + ", ".join(sorted(names, key=lambda n: list(REGISTRY).index(n)
                                                           if n in REGISTRY else len(REGISTRY))))


@app.command("check-controller")
def check_controller(controller: str = typer.Argument(..., metavar="NAME|MODULE:ATTR",
                                                      help="A registered controller or a module:attr reference."),
                     cases: int = typer.Option(10_000, "--cases", min=1, help="Random states of the finite check."),
                     no_flights: bool = typer.Option(False, "--no-flights", help="Skip the hover, spiral and "
                                                     "twin flights (the per-call checks only).")):
    """Run a controller through the contract every built-in passes; exit 0 only when every check passes.

    Prints one line per check (pass/FAIL) with the first counter-example of each failure. A module:attr
    is first imported in a child process: a module that ends the process when imported is refused.
    """
    from .contract import check_controller as run_checks
    from .control.plugins import is_reference, probe_import

    with _bad_input("controller"):
        if is_reference(controller):
            probe_import(controller)
        report = run_checks(controller, cases=cases, flights=not no_flights)
    for line in report.lines():
        typer.echo(line)
    if not report.ok:
        raise typer.Exit(1)


@app.command("new-controller")
def new_controller(name: str = typer.Argument(..., help="Controller name, e.g. my-pd (letters, digits, -)."),
                   out: str = typer.Option(..., "--out", "-o", help="Directory for the new package (absent or empty)."),
                   force: bool = _FORCE):
    """Write a small installable package with a compiled controller of your own: the law, its gains model,
    the entry point that registers it, and a test that runs check-controller on it."""
    from .control.template import write_package

    with _bad_input("--out"):
        written = write_package(name, out, force=force)
    typer.echo(f"{name}: package written to {out} ({', '.join(written)})")
    typer.echo(f"next: pip install -e {out} && pytest {out} && fxtquad check-controller {name}")


@app.command()
def reproduce(ctx: typer.Context,
              out: str = typer.Option("out/reproduce", "--out", "-o", help="Output directory."),
              quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bars."),
              no_figures: bool = typer.Option(False, "--no-figures", help="Skip figures and report.html."),
              force: bool = _FORCE):
    """Re-run every experiment of the paper with every controller; write report.md, results.json,
    figures/ and report.html."""
    from .experiments.progress import RichProgress, SilentProgress
    from .experiments.reproduce import reproduce as run_reproduce
    from .outputs import check_target

    with _bad_input("--out"):
        check_target(out, force=force)
    progress = SilentProgress() if quiet else RichProgress()
    with _bad_input("--out"), progress:
        md = run_reproduce(out, progress=progress, figures=not no_figures, force=force, command=_command(ctx))
    out = Path(out)
    html = out / "report.html"
    typer.echo(f"report: {md}" + (f" and {html}" if html.exists() else "") + f"; data: {out / 'results.json'}")

# -- fxtquad campaign: Monte Carlo campaigns ---------------------------------------------
campaign_app = typer.Typer(no_args_is_help=True, help="Monte Carlo campaigns: many seeded flights, a store, a report.")
app.add_typer(campaign_app, name="campaign")


@campaign_app.command("run")
def campaign_run(campaign: str = typer.Argument(..., help="Campaign TOML file or shipped name (robustness)."),
                 out: str = typer.Option(..., "--out", "-o", help="Campaign directory (resumed if it holds this campaign)."),
                 dask: Optional[str] = typer.Option(None, "--dask", help="Address of a dask.distributed scheduler."),
                 workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="Local processes (default: all cores)."),
                 chunk: Optional[int] = typer.Option(None, "--chunk", min=1, help="Flights per task (never changes a result)."),
                 new: bool = typer.Option(False, "--new", help="Discard a store in --out that holds a different campaign."),
                 quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
                 no_report: bool = typer.Option(False, "--no-report", help="Skip report.html and summary.json."),
                 force: bool = typer.Option(False, "--force", help="Write into a directory that holds other files "
                                            "(they are left alone).")):
    """Fly every flight of a campaign into DIR/campaign.sqlite (kill it and run it again: it resumes)."""
    from .campaign import load_campaign
    from .campaign.runner import check_campaign_dir, check_store, run_campaign
    from .campaign.spec import check_flights

    with _bad_input("--out"):
        check_campaign_dir(out, force)  # the campaign resumes into its own DIR (docs/outputs.md)
        camp = load_campaign(campaign, check=False)
        check_store(camp, out, new)  # a different campaign in --out is refused before any work
        _workers_note(workers, dask)
        with _campaign_progress(quiet) as bar:
            check_flights(camp, bar.task("checking flights"))  # every flight valid before anything is written
            res = run_campaign(camp, out, workers=workers, chunk=chunk, dask=dask, new=new, force=force,
                               progress=bar.task(camp.name))
    cmd = shlex.join(["fxtquad", "campaign", "run", campaign, "--out", out] + (["--force"] if force else []))
    if res.interrupted:
        typer.echo(f"interrupted ({res.reason}): {res.stored} of {res.total} flights stored in {out}; "
                   f"resume with: {cmd}", err=True)
        _state["interrupted"] = True
        raise typer.Exit(res.exit_status)
    typer.echo(f"{res.flown} flights flown in {num(res.seconds, '.1f')} s; {res.stored} of {res.total} stored in {out}")
    if not no_report:
        from .campaign.report import write_report

        with _bad_input("report"):
            html = write_report(out)
        typer.echo(f"report: {html} and {html.with_name('summary.json')}")


class _Bar:
    """Tasks of one rich progress bar (or none): ``task(name)`` -> ``update(done, total)``."""

    def __init__(self, progress=None):
        self.progress = progress

    def task(self, name: str):
        if self.progress is None:
            return None
        tid = self.progress.add_task(name, total=None)

        def update(done, total):
            self.progress.update(tid, completed=done, total=total)

        return update


@contextmanager
def _campaign_progress(quiet: bool):
    if quiet:
        yield _Bar()
        return
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                               TimeRemainingColumn)

    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  TextColumn("ETA"), TimeRemainingColumn(), transient=False) as bar:
        yield _Bar(bar)


@campaign_app.command("replay")
def campaign_replay(ctx: typer.Context,
                    campaign_dir: Path = typer.Argument(..., help="A directory written by `fxtquad campaign run`."),
                    sample: int = typer.Option(..., "--sample", "-k", help="Flight index K."),
                    out: str = typer.Option(..., "--out", "-o", help="Output directory for the flight."),
                    force: bool = _FORCE):
    """Fly flight K again, alone: its full time series, and its metrics checked against the store."""
    from .campaign.runner import replay
    from .outputs import check_target

    with _bad_input("--out"):
        check_target(out, force=force)
        rep = replay(campaign_dir, sample, out, force=force, command=_command(ctx))
    s = rep.sample
    typer.echo(f"flight {sample}: {s.controller}, {s.grid}, seed {s.seed}; {rep.result.status.value}: "
               f"{rep.result.message}; written to {out}")
    _replay_verdict(rep.stored, rep.differ, "not in the store yet: nothing to compare")


def _replay_verdict(stored, differ, absent: str) -> None:
    """What a replay found against its stored row (exit 1 when a metric differs)."""
    if stored is None:
        typer.echo(absent)
    elif differ:
        typer.echo(f"metrics differ from the stored row: {', '.join(differ)}", err=True)
        raise typer.Exit(1)
    else:
        typer.echo("metrics equal the stored row bit for bit")


@campaign_app.command("export")
def campaign_export(campaign_dir: Path = typer.Argument(..., help="A directory written by `fxtquad campaign run`."),
                    format: str = typer.Option("csv", "--format", "-f", help="csv or parquet (needs pyarrow)."),
                    out: Optional[str] = typer.Option(None, "--out", "-o", help="Output file (default DIR/flights.FORMAT).")):
    """Write the store as one flat table (grid labels, drawn parameters, metrics) for pandas/polars."""
    from .campaign.export import export_store

    with _bad_input("export"):
        path = export_store(campaign_dir, format, out)
    typer.echo(f"written to {path}")


@campaign_app.command("report")
def campaign_report(campaign_dir: Path = typer.Argument(..., help="A directory written by `fxtquad campaign run`.")):
    """(Re)write DIR/report.html and DIR/summary.json from the store (never re-flies)."""
    from .campaign.report import write_report

    with _bad_input("report"):
        html = write_report(campaign_dir)
    typer.echo(f"report: {html} and {html.with_name('summary.json')}")


@app.command()
def tune(ctx: typer.Context,
         controller: str = typer.Option(..., "--controller", "-c", help="Controller name, or all (the objective's)."),
         objective: str = typer.Option(..., "--objective", help="Shipped objective (track-ideal, track-real) or TOML file."),
         budget: int = typer.Option(..., "--budget", "-n", help="Trials per study (trial 0 flies the default gains)."),
         seed: int = typer.Option(0, "--seed", help="Root of the sampler's seeds."),
         out: str = typer.Option(..., "--out", "-o", help="Tuning directory (resumed if it holds these studies)."),
         vehicle: Optional[str] = typer.Option(None, "--vehicle", help="Only this vehicle of the objective."),
         workers: Optional[int] = typer.Option(None, "--workers", "-j", min=1, help="Local processes (default: all cores)."),
         dask: Optional[str] = typer.Option(None, "--dask", help="Address of a dask.distributed scheduler."),
         quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar.")):
    """Tune controllers with equal budgets on an objective's training flights; judge them on its test flights."""
    from .tuning import load_objective, select_controllers, select_vehicles, tune as run_tune
    from .tuning.runner import check_budget, check_tune_dir

    with _bad_input("--out"):
        check_budget(budget)
        check_tune_dir(out)
        obj = load_objective(objective)
        names = select_controllers(obj, controller)
        vehicles = select_vehicles(obj, vehicle)
        _workers_note(workers, dask)
        with _campaign_progress(quiet) as bar:
            update = bar.task(f"tune {obj.name}")
            progress = None if update is None else (lambda done, total, label: update(done, total))
            res = run_tune(obj, names, out, budget=budget, seed=seed, workers=workers, dask=dask, vehicles=vehicles,
                           progress=progress, command=_command(ctx))
    if res.interrupted:
        typer.echo(f"interrupted ({res.reason}) after {res.trials_run} new trials; run the same command again to "
                   "continue", err=True)
        _state["interrupted"] = True
        raise typer.Exit(res.exit_status)
    done = [s for s in res.studies if s.complete]
    for s in done:
        typer.echo(f"{s.controller}{'@' + s.vehicle if s.vehicle else ''}: cost train {num(s.trials[0].value, '.4g')} -> "
                   f"{num(s.best.value, '.4g')} (trial {s.best.number}), test {num(s.test_default.cost, '.4g')} -> {num(s.test_best.cost, '.4g')}")
    typer.echo(f"{res.trials_run} trials in {num(res.seconds, '.1f')} s; written to {out}: tuning.json, report.html, "
               "<controller>/gains.toml")


# -- fxtquad bench: the benchmark suite, one scorecard per controller ----------------------
bench_app = typer.Typer(no_args_is_help=True, help="The benchmark suite: a scorecard for any controller (docs/benchmark.md).")
app.add_typer(bench_app, name="bench")
_BENCH_WORKERS = typer.Option(None, "--workers", "-j", min=1, help="Local processes (default: all cores).")
_BENCH_DASK = typer.Option(None, "--dask", help="Address of a dask.distributed scheduler.")
_BENCH_SUITE = typer.Option(DEFAULT_SUITE, "--suite", help="Shipped suite name or TOML file.")
_BENCH_GAINS = typer.Option(None, "--gains", help="A flat gains TOML file, or 'tuned' (each vehicle's shipped track-real set).")


@bench_app.command("run")
def bench_run(controller: str = typer.Option(..., "--controller", "-c", help="Controller name (built-in or plugin)."),
              out: str = typer.Option(..., "--out", "-o", help="Bench directory (resumed if it holds this bench)."),
              gains: Optional[str] = _BENCH_GAINS, suite: str = _BENCH_SUITE,
              quick: bool = typer.Option(False, "--quick", help="The suite's quick subset (a first look)."),
              workers: Optional[int] = _BENCH_WORKERS, dask: Optional[str] = _BENCH_DASK,
              quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar.")):
    """Fly the suite's test split and stress tests; write scorecard.json/.md/.html (kill it: it resumes)."""
    from .bench.run import fly_bench, plan_bench

    with _bad_input("--out"):
        plan = plan_bench(controller, out, suite=suite, gains=gains, quick=quick)  # bad input: before any output
    _workers_note(workers, dask)
    with _bad_input("--out"), _campaign_progress(quiet) as bar:
        res = fly_bench(plan, workers=workers, dask=dask, progress=_stage_progress(bar, controller))
    if res.interrupted:
        cmd = f"fxtquad bench run --controller {controller} --out {out}" + (" --quick" if quick else "")
        typer.echo(f"interrupted ({res.reason}): the flights flown are stored in {out}; resume with: {cmd}", err=True)
        _state["interrupted"] = True
        raise typer.Exit(res.exit_status or 130)
    card = res.scorecard
    from .bench.render import score_text, tracking_text

    typer.echo(f"{res.flown} flights flown in {num(res.seconds, '.1f')} s; success score {score_text(card)}, tracking score "
               f"{tracking_text(card)}; scorecard: {Path(out) / 'scorecard.json'}, .md, .html")


def _stage_progress(bar, name: str):
    """``progress(stage, done, total)`` drawing one bar per stage of a bench (None when quiet)."""
    if bar.progress is None:
        return None
    tasks: dict = {}

    def update(stage, done, total):
        if stage not in tasks:
            tasks[stage] = bar.task(f"{name} stage {stage}")
        tasks[stage](done, total)

    return update


@bench_app.command("compare")
def bench_compare(ctx: typer.Context,
                  bench_dirs: list[Path] = typer.Argument(..., help="Two or more bench directories."),
                  out: str = typer.Option("bench-compare", "--out", "-o", help="Output directory."),
                  force: bool = _FORCE):
    """Several scorecards of one suite side by side: compare.md and compare.html."""
    from .bench.tools import compare as bench_compare_dirs

    with _bad_input("bench compare"):
        md = bench_compare_dirs(bench_dirs, out, force=force, command=_command(ctx))
    typer.echo(md.read_text(encoding="utf-8"))
    typer.echo(f"written to {out}: compare.md, compare.html")


@bench_app.command("replay")
def bench_replay(ctx: typer.Context,
                 bench_dir: Path = typer.Argument(..., help="A directory written by `fxtquad bench run`."),
                 sample: str = typer.Option(..., "--sample", "-k", help="Flight id (as the scorecard names it)."),
                 out: str = typer.Option(..., "--out", "-o", help="Output directory for the flight."),
                 force: bool = _FORCE):
    """Fly one flight of a bench again, alone: its full time series, its metrics checked against the store."""
    from .bench.tools import replay
    from .outputs import check_target

    with _bad_input("--out"):
        check_target(out, force=force)
        rep = replay(bench_dir, sample, out, force=force, command=_command(ctx))
    typer.echo(f"{sample}: {rep.job.controller}, seed {rep.job.seed}; {rep.result.status.value}: {rep.result.message}; "
               f"written to {out}")
    _replay_verdict(rep.stored, rep.differ, f"{sample} is a flight of the suite that this bench did not fly "
                    f"({rep.why}): nothing to compare")


@bench_app.command("leaderboard")
def bench_leaderboard(root: Path = typer.Option(Path("out/leaderboard"), "--root", help="Where each controller's "
                                                "bench directory goes (resumed)."),
                      out: Path = typer.Option(LEADERBOARD_PAGE, "--out", "-o", help="The Markdown file."),
                      json_out: Optional[Path] = typer.Option(None, "--json", help="The ranking as data (rows, "
                                                              "score and rank intervals; the README's copy is "
                                                              "generated from it); default: docs/data/leaderboard.json "
                                                              "for the default --out, else beside --out."),
                      controllers: Optional[list[str]] = typer.Option(None, "--controller", "-c", help="Only these "
                                                                       "(default: every built-in controller)."),
                      gains: str = typer.Option("both", "--gains", help="Rows: both (default gains, and the "
                                                "shipped tuned sets where they exist), default, or tuned."),
                      suite: str = _BENCH_SUITE, quick: bool = typer.Option(False, "--quick", help="The quick subset."),
                      workers: Optional[int] = _BENCH_WORKERS, dask: Optional[str] = _BENCH_DASK,
                      stability_seed: Optional[int] = typer.Option(None, "--stability-seed", help="Also fly every "
                                                                   "row under this second seed root (into "
                                                                   "ROOT/seed-S) and report Kendall's tau between "
                                                                   "the two orders and the rows that left their "
                                                                   "rank interval."),
                      stability_gains: Optional[str] = typer.Option(None, "--stability-gains", help="Which rows "
                                                                    "fly under the second seed root: both, "
                                                                    "default or tuned (default: every row)."),
                      stability_controllers: Optional[list[str]] = typer.Option(
                          None, "--stability-controller", help="Only these controllers' rows fly under the second "
                          "seed root (default: every row's); the stability is then measured on them, ranked on "
                          "their own, and says so."),
                      quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar.")):
    """Bench every built-in controller, with its default gains and its shipped tuned sets, and write the
    ranking (docs/leaderboard.md)."""
    from .bench.tools import check_leaderboard_outputs, leaderboard, leaderboard_json_path
    from .control import builtin_names

    with _bad_input("--out"):
        check_leaderboard_outputs(root, out)  # before any bench is flown
    _workers_note(workers, dask)
    json_out = json_out or leaderboard_json_path(out)

    names = list(controllers) if controllers else list(builtin_names())
    cmd = "fxtquad bench leaderboard" + "".join(f" -c {c}" for c in (controllers or [])) + (
        " --quick" if quick else "") + (f" --gains {gains}" if gains != "both" else "") + (
        f" --suite {suite}" if suite != DEFAULT_SUITE else "") + (
        f" --stability-seed {stability_seed}" if stability_seed is not None else "") + (
        f" --stability-gains {stability_gains}" if stability_gains else "") + "".join(
        f" --stability-controller {c}" for c in (stability_controllers or [])) + (
        f" --root {root} --out {out} --json {json_out}")
    with _bad_input("--out"), _campaign_progress(quiet) as bar:
        stages: dict = {}

        def progress(c, stage, done, total):
            stages.setdefault(c, _stage_progress(bar, c))(stage, done, total)

        md, times = leaderboard(names, root, out, suite=suite, quick=quick, workers=workers, dask=dask, gains=gains,
                                progress=None if bar.progress is None else progress, command=cmd,
                                json_path=json_out, stability_seed=stability_seed,
                                stability_gains=stability_gains,
                                stability_controllers=stability_controllers)  # -q: no bars
    for c, t in times:
        typer.echo(f"{c}: {num(t, '.1f')} s")
    typer.echo(f"leaderboard: {md}, {json_out}")
    if stability_seed is not None:
        import json

        from .bench.tools import stability_text

        typer.echo(stability_text(json.loads(Path(json_out).read_text())["stability"]).replace("**", ""))


@app.command("export-c")
def export_c(ctx: typer.Context,
             controller: str = typer.Option(..., "--controller", "-c",
                                            help="Compiled controller: a name or module:attr (a kernel law)."),
             out: str = typer.Option(..., "--out", "-o", help="Output directory for NAME.h, NAME.c, README.md."),
             gains: Optional[str] = typer.Option(None, "--gains", help="TOML file of gains (top-level keys)."),
             vehicle: str = typer.Option("paper", "--vehicle", help="Vehicle preset baked in as constants."),
             name: Optional[str] = typer.Option(None, "--name", help="C prefix (default from the controller)."),
             check: bool = typer.Option(False, "--check", help="Compile both builds with the system C compiler "
                                        "and compare them with the simulator's kernel on 100,000 random states."),
             target: str = typer.Option("c99", "--target", help="c99 (the files), or cortex-m4f: also build "
                                        "float/double -O2/-Os test images, run them under QEMU and write "
                                        "embedded.json (instructions per step, flash, RAM, stack, float error)."),
             closed_loop: bool = typer.Option(True, "--closed-loop/--no-closed-loop",
                                              help="With --target cortex-m4f: fly the float build against the "
                                              "double kernel (spiral and benchmark hover)."),
             force: bool = _FORCE):
    """Export a controller with its gains as dependency-free C99 (double and float builds)."""
    from .codegen import check_export, export_c as run_export

    with _bad_input("--out"):
        done = run_export(controller, out, gains=gains, vehicle=vehicle, name=name, force=force,
                          command=_command(ctx), target=target, closed_loop=closed_loop)
    exp = done["export"]
    typer.echo(f"{exp.controller} (NC = {exp.nc}) written to {out}: {', '.join(exp.files)}")
    if done["embedded"] is not None:
        from .codegen.cortex_m4 import summary_lines

        for line in summary_lines(done["embedded"]):
            typer.echo(line)
        typer.echo(f"embedded.json written to {out}")
    if not check:
        return
    with _bad_input("--check"):
        rep = check_export(done["controller"], done["vehicle"], exp)
    for line in rep.lines():
        typer.echo(line)
    if not rep.ok:
        typer.echo(f"error: --check: {one_line(rep.why())}", err=True)
        raise typer.Exit(1)


@app.command("identify")
def identify_cmd(ctx: typer.Context,
                 data: Optional[str] = typer.Option(None, "--data", help="Folder of NanoBench flights "
                                                    "(default: the shipped ones)."),
                 out: str = typer.Option(..., "--out", "-o", help="Output directory (identified.json)."),
                 force: bool = _FORCE):
    """Identify the Crazyflie from the train flights of the fixed split (docs/validation.md).

    Writes identified.json: mass, inertia, thrust map, motor delay and lag, drag, the flights used
    and the fit errors (the shipped preset crazyflie-nb is this command's result on the shipped flights).
    """
    from .outputs import staged_output
    from .realdata import read_directory, shipped_data
    from .realdata.identify import identify, read_split, write_identified

    with _bad_input("--data"):
        flights, _ = read_directory(data if data is not None else shipped_data())
        train, _ = read_split()
        model = identify(flights, train)
        with staged_output(out, command=_command(ctx), force=force) as tmp:
            write_identified(model, tmp / "identified.json")
    typer.echo(f"mass {num(model.mass * 1e3, '.2f')} g, delay {num(model.delay * 1e3, '.0f')} ms, lag "
               f"{num(model.time_constant * 1e3, '.0f')} ms, closed-loop delay "
               f"{num((model.closed_loop_delay or model.delay) * 1e3, '.0f')} ms, battery term "
               f"{num(model.battery_coefficient, '+.3f')}/V, motor gains "
               + ", ".join(num(k, '.3f') for k in model.motor_gains) + f"; {len(train)} train flights -> {out}")


@app.command("validate")
def validate_cmd(ctx: typer.Context,
                 data: str = typer.Option(..., "--data", help="Folder of NanoBench flights (read recursively)."),
                 out: str = typer.Option(..., "--out", "-o", help="Output directory."),
                 controller: str = typer.Option("auto", "--controller", help="auto (cf-mellinger when the path "
                                                "says mellinger or _mell, else cf-pid) or a controller name."),
                 vehicle: str = typer.Option("crazyflie-nb", "--vehicle", help="Vehicle preset flown."),
                 ablations: bool = typer.Option(False, "--ablations", help="Also fly each flight with one cause "
                                                "changed at a time (battery at its median, integrals at hover, "
                                                "four equal motors, the motor gains measured before the window, "
                                                "the open loop's delay): 6x the flights."),
                 force: bool = _FORCE):
    """The simulator against real flights: open-loop specific force, closed-loop tracking (docs/validation.md).

    Writes validation.json, report.md and report.html (with figures) atomically with the manifest.
    """
    from . import __version__
    from .outputs import staged_output
    from .realdata.report import write_validation
    from .realdata.validate import validate

    with _bad_input("--data"):
        from .errors import check_out_dir

        check_out_dir(out)
        rows, refused, summary = validate(data, controller=controller, vehicle=vehicle, ablations=ablations)
        with staged_output(out, command=_command(ctx), force=force) as tmp:
            write_validation(rows, summary, tmp, version=__version__, vehicle=vehicle)
    for r in refused:
        typer.echo(f"refused {r.file}: {r.reason}", err=True)
    cl = summary.get("closed_loop", {})
    typer.echo(f"{summary['completed']} flights validated, {summary['excluded']} excluded, {len(refused)} refused; "
               f"closed-loop median |sim/real - 1| {num(cl.get('median_abs_ratio_minus_1', float('nan')), '.3f')} -> {out}")


def main() -> None:
    """Console-script entry point (usage errors: one line, exit 2; see :class:`_OneLineErrors`)."""
    from .lifeline import exit_now, exit_status

    try:
        app()
    except KeyboardInterrupt as err:  # pragma: no cover
        exit_now(exit_status(err))
    except SystemExit as done:
        if _state.get("interrupted"):  # the command has cleaned up: skip the interpreter's finalisation
            exit_now(done.code if isinstance(done.code, int) else 1)
        raise


if __name__ == "__main__":  # pragma: no cover
    main()

