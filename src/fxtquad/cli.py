"""The ``fxtquad`` command line: parse, build objects, run, report. Logic lives in the library.

Exit codes: 0 for every run that ends with a status (completed, diverged,
control-non-finite: the status says which), 2 for bad input (one line on stderr,
no traceback unless ``--debug``; no output directory is created or changed).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import typer

from .errors import InputError

app = typer.Typer(add_completion=False, no_args_is_help=True, pretty_exceptions_enable=False,
                  help="Quadrotor trajectory-tracking benchmark (fixed-time integral backstepping and baselines).")

_state = {"debug": False}


@app.callback()
def _main(debug: bool = typer.Option(False, "--debug", help="Show tracebacks for errors.")):
    _state["debug"] = debug


def _fail(err: Exception) -> None:
    if _state["debug"]:
        raise err
    typer.echo(f"error: {err}", err=True)
    raise typer.Exit(2)


def _check_out_dir(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise InputError(f"--out: {out} exists and is not a directory")


@app.command()
def run(scenario: str = typer.Option(..., "--scenario", "-s", help="Shipped scenario name or TOML file."),
        controller: str = typer.Option("pid", "--controller", "-c", help="Controller name (see `fxtquad list`)."),
        out: Path = typer.Option(..., "--out", "-o", help="Output directory."),
        python: bool = typer.Option(False, "--python", help="Use the pure-Python engine path.")):
    """Fly one scenario with one controller; write timeseries.csv, metrics.json, scenario.toml."""
    from .control import make_controller
    from .scenario import load_scenario
    from .simulation import simulate

    try:
        _check_out_dir(out)
        sc = load_scenario(scenario)
        ctrl = make_controller(controller)
        result = simulate(sc, ctrl, python=python or None)
        result.save(out)
    except InputError as err:
        _fail(err)
        return
    m = result.metrics
    typer.echo(f"{result.status.value}: {result.message}")
    typer.echo(f"rms error x {m['x_rms']:.4g} m, y {m['y_rms']:.4g} m, z {m['z_rms']:.4g} m, "
               f"yaw {m['yaw_rms']:.4g} rad; written to {out}")


@app.command("list")
def list_():
    """Name the controllers, scenarios and vehicle presets."""
    from .control import REGISTRY
    from .plant.vehicle import PRESETS
    from .scenario import shipped_scenarios

    typer.echo("controllers: " + ", ".join(REGISTRY))
    typer.echo("scenarios:   " + ", ".join(shipped_scenarios()))
    typer.echo("presets:     " + ", ".join(PRESETS))


def main() -> None:
    """Console-script entry point."""
    try:
        app()
    except KeyboardInterrupt:  # pragma: no cover
        sys.exit(130)


if __name__ == "__main__":  # pragma: no cover
    main()
