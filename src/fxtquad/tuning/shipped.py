"""The tuned gain sets that ship with fxtquad, and ``gains = "tuned"``.

Each set is ``fxtquad/tuning/data/gains/<objective>/<vehicle>/<controller>.toml``: a
``[provenance]`` table (command, seed, budget, fxtquad version, objective and its hash, best
trial, default and tuned cost on train and test) and a ``[gains]`` table (the complete gains,
flat keys). They are written by :func:`install` from a finished ``fxtquad tune`` directory
(``benchmarks/regenerate_tuned.py`` regenerates every one; docs/tuning.md).

``gains = "tuned"`` (``[controller] gains``, ``fxtquad run --gains tuned``,
``make_controller(name, "tuned", vehicle=...)``) takes the set of the controller for the
flight's vehicle preset; ``"tuned:OBJECTIVE"`` names the objective when several have a set for
that vehicle (today each vehicle has one: ``track-ideal`` for ``paper``, ``track-real`` for the
real-motor presets).

A set is tuned for its objective's training flights, and only for them. A flight that
``gains = "tuned"`` would give a set to, and that has a condition those flights never had
(wind, a sensor model, drag, ...: :func:`flight_conditions`), is refused in one line naming the
objective (:func:`check_fits`); ``"tuned:OBJECTIVE"`` names the set and flies it anyway. Each set
keeps its training flights' conditions in its provenance (``conditions``).
"""

from __future__ import annotations

import functools
import json
import re
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from ..errors import InputError

GAINS_DIR = "data/gains"
#: Trials per study of the shipped sets: every one flattened well before it (docs/tuning.md).
SHIPPED_BUDGET = 300
#: Seed of the shipped sets.
SHIPPED_SEED = 0
#: What ``gains = ...`` accepts instead of a table: ``tuned`` or ``tuned:<objective>``.
TUNED_PATTERN = r"^tuned(:[A-Za-z0-9._-]+)?$"
_TUNED = re.compile(TUNED_PATTERN)


@dataclass(frozen=True)
class TunedSet:
    """One shipped set: where it applies, its gains and where they come from."""

    objective: str
    vehicle: str
    controller: str
    gains: dict
    provenance: dict


def is_tuned_ref(value) -> bool:
    """Whether ``value`` is ``"tuned"`` or ``"tuned:<objective>"``."""
    return isinstance(value, str) and _TUNED.match(value) is not None


def _root():
    return resources.files(__package__).joinpath(GAINS_DIR)


def tuned_sets() -> list[TunedSet]:
    """Every shipped set, sorted by objective, vehicle and controller."""
    return list(_read_sets())


@functools.cache
def _read_sets() -> tuple:
    out = []
    root = _root()
    if not root.is_dir():
        return out
    for obj in sorted(root.iterdir(), key=lambda p: p.name):
        if not obj.is_dir():
            continue
        for veh in sorted(obj.iterdir(), key=lambda p: p.name):
            if not veh.is_dir():
                continue
            for f in sorted(veh.iterdir(), key=lambda p: p.name):
                if f.name.endswith(".toml"):
                    data = tomllib.loads(f.read_text(encoding="utf-8"))
                    out.append(TunedSet(obj.name, veh.name, f.name[:-5], dict(data["gains"]),
                                        dict(data.get("provenance", {}))))
    return tuple(out)


def tuned_set(controller: str, vehicle: str, objective: str | None = None) -> TunedSet:
    """The shipped set of ``controller`` for ``vehicle`` (of ``objective``, or the only objective with one).

    Raises
    ------
    InputError
        No set, or several objectives with one and none named.
    """
    sets = [s for s in tuned_sets() if s.controller == controller and s.vehicle == vehicle
            and (objective is None or s.objective == objective)]
    if len(sets) == 1:
        return sets[0]
    if not sets:
        have = sorted({f"{s.objective}/{s.vehicle}" for s in tuned_sets() if s.controller == controller})
        what = f" of objective {objective!r}" if objective else ""
        raise InputError(f"gains: no tuned gains of {controller!r}{what} for vehicle {vehicle!r} "
                         f"(tuned sets of {controller!r}: {', '.join(have) or 'none'}; see fxtquad list)")
    raise InputError(f"gains: {controller!r} has tuned gains for vehicle {vehicle!r} from several objectives "
                     f"({', '.join(s.objective for s in sets)}); write gains = \"tuned:OBJECTIVE\"")


def resolve(ref: str, controller: str, vehicle: str) -> dict:
    """The gains table ``ref`` (``"tuned"`` or ``"tuned:OBJECTIVE"``) stands for."""
    objective = ref.split(":", 1)[1] if ":" in ref else None
    return dict(tuned_set(controller, vehicle, objective).gains)


def flight_conditions(sc) -> tuple[str, ...]:
    """What a flight adds to the paper's ideal case (sorted names; empty for Table 2's spiral).

    Parameters
    ----------
    sc : Scenario
    """
    from ..plant.registry import DEFAULT_PLANT

    act = sc.actuators
    vehicle = sc.vehicle.model_dump(exclude={"preset"}, exclude_none=True)
    found = {
        "wind": sc.wind.active, "drag": sc.aero.active, "force or torque disturbance": sc.disturbance.active,
        "sensor model": sc.sensors is not None, "rotor faults": sc.faults is not None,
        "payload": sc.payload is not None, "model error": not sc.model.is_plant,
        "input delay": bool(act.delay), "motor overrides": any(v is not None for v in
                                                               (act.force_min, act.force_max, act.time_constant)),
        "vehicle overrides": bool(vehicle), f"plant {sc.plant.model}": sc.plant.model != DEFAULT_PLANT,
        "controller rate below 1/dt": sc.controller_every() != 1,
    }
    return tuple(sorted(k for k, v in found.items() if v))


@functools.cache
def objective_conditions(objective: str, vehicle: str) -> tuple[str, ...]:
    """The conditions of a shipped objective's training flights for ``vehicle`` (union, sorted)."""
    from .objective import load_objective

    flights = load_objective(objective).train.flights(None if vehicle == "any" else vehicle)
    return tuple(sorted({c for sc in flights for c in flight_conditions(sc)}))


def set_conditions(t: TunedSet) -> tuple[str, ...]:
    """The conditions ``t`` was tuned under: its provenance's, else its objective's training flights'."""
    if "conditions" in t.provenance:
        return tuple(t.provenance["conditions"])
    return objective_conditions(t.objective, t.vehicle)


def check_fits(ref: str, controller: str, sc) -> None:
    """Refuse ``gains = "tuned"`` for a flight outside what the set was tuned for (module docstring).

    Parameters
    ----------
    ref : str
        ``"tuned"`` (checked) or ``"tuned:OBJECTIVE"`` (the caller named the set: not checked).
    controller : str
    sc : Scenario
        The flight.

    Raises
    ------
    InputError
        No set, or the flight has a condition the set's training flights do not (one line).
    """
    if ":" in ref:
        return
    t = tuned_set(controller, sc.vehicle.preset)
    covered = set(set_conditions(t))
    extra = [c for c in flight_conditions(sc) if c not in covered]
    if extra:
        had = ", ".join(covered) if covered else "none (ideal flights)"
        raise InputError(f"gains: the tuned set of {controller!r} for vehicle {t.vehicle!r} was tuned for objective "
                         f"{t.objective!r}, whose training flights have no {', '.join(extra)} (their conditions: "
                         f"{had}); fly default gains, or gains = \"tuned:{t.objective}\" to fly this set anyway")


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
    root = Path(dest) if dest is not None else Path(str(_root()))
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


__all__ = ["SHIPPED_BUDGET", "SHIPPED_SEED", "TUNED_PATTERN", "TunedSet", "install", "is_tuned_ref", "resolve",
           "shipped_table_md", "tuned_set", "tuned_sets"]
