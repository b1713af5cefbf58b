"""Writing the shipped tuned gain sets from a ``fxtquad tune`` directory, and their table.

The sets themselves, and ``gains = "tuned"``, are :mod:`fxtquad.control.tuned`'s (a controller's
gains are resolved where controllers are built); their names are re-exported here.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path

from ..control.tuned import (GAINS_DIR, SHIPPED_BUDGET, SHIPPED_BUDGETS, SHIPPED_SEED, TUNED_PATTERN,  # noqa: F401
                             TunedSet, _read_sets, shipped_budget,
                             check_fits, flight_conditions, gains_root, is_tuned_ref, resolve, set_conditions,
                             tuned_set, tuned_sets)
from ..errors import InputError


@functools.cache
def objective_conditions(objective: str, vehicle: str) -> tuple[str, ...]:
    """The conditions of a shipped objective's training flights for ``vehicle`` (union, sorted): what
    :func:`install` writes into a set's provenance (``conditions``, which :func:`check_fits` reads)."""
    from .objective import load_objective

    flights = load_objective(objective).train.flights(None if vehicle == "any" else vehicle)
    return tuple(sorted({c for sc in flights for c in flight_conditions(sc)}))


def install(tune_dir, dest=None) -> list[Path]:
    """Write every finished study of a ``fxtquad tune`` directory as a shipped set.

    Parameters
    ----------
    tune_dir : path
        Holds ``tuning.json`` (from :func:`fxtquad.tuning.tune`).
    dest : path, optional
        Root of the sets (default: this package's data directory).

    Returns
    -------
    list of Path
        The files written.
    """
    import tomli_w

    src = Path(tune_dir)
    data = json.loads((src / "tuning.json").read_text(encoding="utf-8"))
    root = Path(dest) if dest is not None else Path(str(gains_root()))
    obj = data["objective"]
    written = []
    for e in data["studies"]:
        if not e.get("complete"):
            continue
        vehicle = e["vehicle"] or "any"
        prov = {"objective": obj["name"], "objective_hash": obj["hash"], "vehicle": vehicle,
                "controller": e["controller"], "command": data["command"], "seed": data["seed"],
                "budget": data["budget"], "fxtquad_version": data["fxtquad_version"], "best_trial": e["best_trial"],
                "n_params": e["n_params"], "cost": obj["cost"], "aggregate": obj["aggregate"],
                "train_default": e["default"]["train"], "train_tuned": e["tuned"]["train"],
                "test_default": e["default"]["test"], "test_tuned": e["tuned"]["test"],
                "wall_time": e["wall_time"], "flattened_at": e["flattened_at"],
                "last_third_gain": e["last_third_gain"]}
        try:  # what the set is tuned for (check_fits); a custom objective outside the package has no name to load
            prov["conditions"] = list(objective_conditions(obj["name"], vehicle))
        except InputError:
            pass
        path = root / obj["name"] / vehicle / f"{e['controller']}.toml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(tomli_w.dumps({"provenance": prov, "gains": e["best_gains"]}), encoding="utf-8")
        written.append(path)
    _read_sets.cache_clear()
    return written


def shipped_table_md() -> str:
    """A markdown table of the shipped sets: per controller and objective/vehicle, the objective's
    test cost with the default and with the tuned gains (held-out flights), and where the search
    flattened. Empty string without sets."""
    sets = tuned_sets()
    if not sets:
        return ""
    cols = list(dict.fromkeys((t.objective, t.vehicle) for t in sets))
    from ..control import REGISTRY

    have = {t.controller for t in sets}
    names = [n for n in REGISTRY if n in have] + sorted(have - set(REGISTRY))  # registry order
    by = {(t.objective, t.vehicle, t.controller): t.provenance for t in sets}
    head = ["controller"] + [f"{o} / {v}: test cost default -> tuned" for o, v in cols]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in names:
        cells = [f"`{n}`"]
        for o, v in cols:
            p = by.get((o, v, n))
            if p is None:
                cells.append("-")
                continue
            d, t = p["test_default"], p["test_tuned"]
            mark = "" if t < d else " (not better)"
            cells.append(f"{d:.3g} -> **{t:.3g}**{mark}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


__all__ = ["SHIPPED_BUDGET", "SHIPPED_BUDGETS", "SHIPPED_SEED", "shipped_budget", "TUNED_PATTERN", "TunedSet", "check_fits", "flight_conditions", "install",
           "is_tuned_ref", "objective_conditions", "resolve", "set_conditions", "shipped_table_md", "tuned_set",
           "tuned_sets"]
