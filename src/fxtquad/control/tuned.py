"""The tuned gain sets that ship with fxtquad, and ``gains = "tuned"``: resolved here, under control.

A controller is built from a name and gains (:func:`fxtquad.control.make_controller`); ``"tuned"``
is one more way of writing its gains, so it is resolved where controllers are built, not by the
tuning package that writes the sets (:func:`fxtquad.tuning.shipped.install`).

Each set is ``fxtquad/control/data/gains/<objective>/<vehicle>/<controller>.toml``: a
``[provenance]`` table (command, seed, budget, fxtquad version, objective and its hash, best
trial, default and tuned cost on train and test) and a ``[gains]`` table (the complete gains,
flat keys). They are written by :func:`fxtquad.tuning.shipped.install` from a finished ``fxtquad tune`` directory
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
import re
import tomllib
from dataclasses import dataclass
from importlib import resources

from ..errors import InputError

GAINS_DIR = "data/gains"
#: Trials per study of the shipped sets: every one flattened well before it (docs/tuning.md).
SHIPPED_BUDGET = 300
#: Objectives whose shipped sets have another budget (equal across their studies): a
#: ``track-real`` trial flies 14 suite flights of 12 s on three vehicles for 15 controllers, so
#: 300 trials each did not fit the time of a regeneration (docs/tuning.md).
SHIPPED_BUDGETS = {"track-real": 100}


def shipped_budget(objective: str) -> int:
    """Trials per study of the shipped sets of ``objective``."""
    return SHIPPED_BUDGETS.get(objective, SHIPPED_BUDGET)

#: Seed of the shipped sets.
SHIPPED_SEED = 0
#: A study counts as converged when its best cost fell by less than this share over the last third
#: of its budget (the shipped sets' ``last_third_gain``; tuning's report and the docs judge by it).
LAST_THIRD_SHARE = 0.02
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


def gains_root():
    """Where the shipped sets are (the package's data directory)."""
    return resources.files(__package__).joinpath(GAINS_DIR)


def tuned_sets() -> list[TunedSet]:
    """Every shipped set, sorted by objective, vehicle and controller."""
    return list(_read_sets())


@functools.cache
def _read_sets() -> tuple:
    out = []
    root = gains_root()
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


def set_conditions(t: TunedSet) -> tuple[str, ...] | None:
    """The conditions ``t`` was tuned under (its provenance's ``conditions``, which
    :func:`fxtquad.tuning.shipped.install` writes); None for a set written without them."""
    if "conditions" in t.provenance:
        return tuple(t.provenance["conditions"])
    return None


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
    conditions = set_conditions(t)
    if conditions is None:  # a set installed without its conditions: nothing to check against
        return
    covered = set(conditions)
    extra = [c for c in flight_conditions(sc) if c not in covered]
    if extra:
        had = ", ".join(covered) if covered else "none (ideal flights)"
        raise InputError(f"gains: the tuned set of {controller!r} for vehicle {t.vehicle!r} was tuned for objective "
                         f"{t.objective!r}, whose training flights have no {', '.join(extra)} (their conditions: "
                         f"{had}); fly default gains, or gains = \"tuned:{t.objective}\" to fly this set anyway")


__all__ = ["GAINS_DIR", "LAST_THIRD_SHARE", "SHIPPED_BUDGET", "SHIPPED_BUDGETS", "shipped_budget", "SHIPPED_SEED", "TUNED_PATTERN", "TunedSet", "check_fits",
           "flight_conditions", "gains_root", "is_tuned_ref", "resolve", "set_conditions", "tuned_set", "tuned_sets"]
