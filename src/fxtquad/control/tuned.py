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



__all__ = ["GAINS_DIR", "SHIPPED_BUDGET", "SHIPPED_SEED", "TUNED_PATTERN", "TunedSet", "gains_root", "is_tuned_ref",
           "resolve", "tuned_set", "tuned_sets"]
