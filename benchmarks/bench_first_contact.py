"""A newcomer's first minutes: a fresh venv, ``pip install .``, ``fxtquad reproduce``, from an empty JIT cache.

Run: ``python benchmarks/bench_first_contact.py`` from a clone. What it measures, each in a fresh
subprocess with ``NUMBA_CACHE_DIR`` pointing at an empty temporary directory (what a fresh install
has), so nothing compiled by an earlier run is reused:

* **the target** (120 s on 2 cores): ``python -m venv`` + ``pip install .`` (pip's own cache as it
  is) + ``fxtquad reproduce`` with figures, timed together and apart; then each section's wall and
  CPU seconds as the reproduction recorded them (``results.json``: ``section_seconds``,
  ``section_cpu_seconds``; the sections run side by side, so their walls add up to more than the
  whole), the figures' and the whole run's CPU seconds;
* ``python -c "import fxtquad"`` and ``fxtquad --help``: median of ``--repeat`` runs (targets 2 s);
* the first ``fxtquad run --scenario spiral --controller fxt-ibs`` with an empty cache (target
  20 s), then the same command again with the cache it left (what every later run pays).

Beside each wall time, the CPU time (user + sys of the process tree): on a shared machine the
wall time includes waiting for a core, the CPU time does not. The load average is printed before
and after: wall times under a load above ~1.5 on 2 cores are not the machine's own (project them
from the CPU seconds and the longest section instead).

``--reuse-env`` skips the venv and ``pip install .`` and runs this interpreter's fxtquad (what
changed in the reproduction alone, faster); ``--skip-reproduce`` measures only the small commands.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(cmd: list[str], env: dict, cwd=None) -> tuple[float, float]:
    """Wall and CPU seconds (the child's user + sys, its children included) of one command, which must succeed."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, env=env, cwd=cwd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def first_reproduce(tmp: Path, env: dict, reuse_env: bool) -> list:
    """The target: (fresh venv +) ``pip install .`` + ``fxtquad reproduce``; rows of the table."""
    rows = []
    if reuse_env:
        python = sys.executable
    else:
        venv = tmp / "venv"
        w1, c1 = timed([sys.executable, "-m", "venv", str(venv)], env)
        python = str(venv / "bin" / "python")
        w2, c2 = timed([python, "-m", "pip", "install", "-q", str(ROOT)], env)
        rows.append(("python -m venv + pip install .", w1 + w2, c1 + c2, ""))
    out = tmp / "reproduce"
    wall, cpu = timed([python, "-m", "fxtquad.cli", "reproduce", "--quiet", "--out", str(out)], env, cwd=tmp)
    rows.append(("fxtquad reproduce (empty cache)", wall, cpu, ""))
    if not reuse_env:
        rows.append(("**pip install . && fxtquad reproduce**", sum(r[1] for r in rows), sum(r[2] for r in rows),
                     "120 s"))
    res = json.loads((out / "results.json").read_text())
    walls, cpus = res.get("section_seconds", {}), res.get("section_cpu_seconds", {})
    for key in cpus:
        rows.append((f"  section {key}", walls.get(key, float("nan")), cpus[key], ""))
    rows.append(("  sections' processes, all (figures drawn in them included)", res["simulation_seconds"],
                 res.get("simulation_cpu_seconds", float("nan")), ""))
    rows.append(("  report.html and what the sections did not draw", res.get("figure_seconds", float("nan")),
                 float("nan"), ""))
    if cpus:
        longest = max((k for k in cpus if k != "figures"), key=cpus.get)
        total = res.get("simulation_cpu_seconds", sum(cpus.values()))
        print(f"reproduction: {total:.1f} CPU s in all; longest section {longest} {cpus[longest]:.1f} CPU s; "
              f"on 2 idle cores at least max({total:.1f} / 2, {cpus[longest]:.1f}) = "
              f"{max(total / 2, cpus[longest]):.1f} s wall")
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5, help="runs of the import and --help commands (median)")
    ap.add_argument("--reuse-env", action="store_true", help="no venv, no pip install: this interpreter's fxtquad")
    ap.add_argument("--skip-reproduce", action="store_true", help="only the import, --help and first-flight rows")
    ap.add_argument("--record", metavar="JSON", help="store the tables as the records 'first-contact' (the small "
                    "commands) and, with the reproduction, 'first-three-minutes' in this file "
                    "(docs/data/benchmarks.json; the docs' tables are generated from it)")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()[0]
    print(f"load average {load0:.2f} at the start")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp / "cache"), PYTHONDONTWRITEBYTECODE="1")
        if not args.reuse_env:
            env.pop("PYTHONPATH", None)  # the fresh venv's fxtquad, nothing else
        if not args.skip_reproduce:
            rows += first_reproduce(tmp, env, args.reuse_env)
        env["NUMBA_CACHE_DIR"] = str(tmp / "cache-small")  # empty again for the rows below
        cli = [sys.executable, "-m", "fxtquad.cli"]
        for label, cmd in (("import fxtquad", [sys.executable, "-c", "import fxtquad"]),
                           ("fxtquad --help", [*cli, "--help"])):
            runs = [timed(cmd, env) for _ in range(args.repeat)]
            rows.append((label, statistics.median(w for w, _ in runs), statistics.median(c for _, c in runs),
                         "2 s"))
        flight = [*cli, "run", "--scenario", "spiral", "--controller", "fxt-ibs", "--out", str(tmp / "run")]
        wall, cpu = timed(flight, env)
        rows.append(("first `fxtquad run` spiral fxt-ibs (empty cache)", wall, cpu, "20 s"))
        wall, cpu = timed([*flight, "--force"], env)
        rows.append(("the same again (cache filled)", wall, cpu, ""))
    print("\n| what | wall [s] | CPU [s] | target |\n|---|---|---|---|")
    for label, wall, cpu, target in rows:
        print(f"| {label} | {wall:.2f} | {cpu:.2f} | {target} |")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")
    if args.record:
        record(args, rows, load0)
    return 0


#: The targets [s, wall]: the whole first contact, the small commands, the first flight.
TARGETS = {"120 s": 120.0, "2 s": 2.0, "20 s": 20.0}
#: The rows of the small commands (the record ``first-contact``); the rest is the reproduction's.
SMALL = ("import fxtquad", "fxtquad --help", "first `fxtquad run`", "the same again")


def record(args, rows, load0) -> None:
    """Store the rows as the records ``first-contact`` and ``first-three-minutes`` (with the reproduction)."""
    from fxtquad.reporting.benchmarks import write_record

    def as_row(label, wall, cpu, target):
        out = {"what": label.strip(), "values": [wall, cpu], "spec": ".1f"}
        if target:
            out.update(judge="wall [s]", target=TARGETS[target], sense="<=", unit="s")
        return out

    small = [as_row(*r) for r in rows if r[0].startswith(SMALL)]
    big = [as_row(*r) for r in rows if not r[0].startswith(SMALL)]
    load = [round(load0, 2), round(os.getloadavg()[0], 2)]
    cmd = "python benchmarks/bench_first_contact.py" + (f" --repeat {args.repeat}" if args.repeat != 5 else "") + (
        " --reuse-env" if args.reuse_env else "")
    write_record(args.record, "first-contact", command=cmd + (" --skip-reproduce" if args.skip_reproduce else ""),
                 columns=["wall [s]", "CPU [s]"], rows=small, load=load,
                 note="Each command in a fresh process with an empty numba cache, as after `pip install`.")
    if big:
        write_record(args.record, "first-three-minutes", command=cmd, columns=["wall [s]", "CPU [s]"], rows=big,
                     load=load, note=("A fresh venv, `pip install .`, `fxtquad reproduce` with figures from an empty "
                                      "cache" + (" (--reuse-env: this interpreter, no venv or install)."
                                                 if args.reuse_env else ".")))
    print(f"recorded in {args.record}")


if __name__ == "__main__":
    raise SystemExit(main())
