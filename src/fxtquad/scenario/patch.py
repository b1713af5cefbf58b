"""The scenario patch language: dotted paths, distributions, variables and relative values.

Campaign files, benchmark suites and tuning objectives all describe flights as changes to a
scenario mapping; this module is the one language they share (docs/campaigns.md,
docs/benchmark.md):

* **paths** (:func:`apply`, :func:`check_path`): ``"table.key"`` sets one key of a scenario
  table; a bare ``"table"`` sets the whole table: a table value replaces it, ``"off"`` removes
  it (the table's default: no sensors, no wind), and for ``"actuators"`` a vehicle preset name
  takes that preset's motors;
* **distributions** (:class:`Dist`, :func:`parse_dist`): ``{uniform = [lo, hi]}``,
  ``{normal = {mean, std}}`` or ``{choice = [...]}``, scalars or equal-length vectors, drawn
  from a ``numpy.random.Generator`` the caller seeds;
* **variables** (:func:`substitute`, :func:`is_variable`): a string ``"@name"`` anywhere in a
  value is replaced by the number bound to ``name`` (a stress test's bisected ``@value``, or a
  draw whose path is ``"@name"``), so a random number can sit inside a list of tables (a gust's
  start time) where no path reaches;
* **relative values** (:func:`resolve`, :func:`vehicle_scales`): a one-key table
  ``{times_weight = x}`` is ``x * m * g`` [N], ``{times_mass = x}`` is ``x * m`` [kg],
  ``{times_arm = x}`` is ``x * l`` [m], ``{times_force_limit = x}`` is ``x`` times the
  vehicle's motor-force limit [N] (``Vehicle.force_limit``), ``{plus_delay = x}`` is ``x`` plus
  the input delay of the vehicle preset's own motors [s] (``x`` a number or a list),
  ``{one_minus = x}`` is ``1 - x``; resolved after every path is set, innermost first, with the
  scales of the vehicle the mapping names. A suite's delay condition written with
  ``plus_delay`` adds latency to a vehicle that has its own (the identified Crazyflie's 15 ms)
  instead of replacing it.

Everything here is a pure function of its arguments (no clock, no global random state).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError

#: A bare table path with this value removes the table (its default).
TABLE_OFF = "off"
#: Relative-value keys (module docstring).
TRANSFORMS = ("times_weight", "times_mass", "times_arm", "times_force_limit", "plus_delay", "one_minus")
#: What starts a variable's name in a value.
VARIABLE = "@"


def _fail(where: str, msg: str):
    raise InputError(f"{where}: {msg}")


def scenario_tables() -> set:
    """The scenario's top-level tables: the first word of every path."""
    from .config import Scenario

    return set(Scenario.model_fields) - {"base_dir"}


def check_path(where: str, path) -> None:
    """Refuse ``path`` unless it is a dotted scenario path (``table`` or ``table.key...``).

    Raises
    ------
    InputError
        ``<where>: '<path>' is not a scenario path (...)``.
    """
    fields = scenario_tables()
    if not isinstance(path, str) or not path or path.split(".")[0] not in fields or "" in path.split("."):
        _fail(where, f"{path!r} is not a scenario path (table.key, tables: {', '.join(sorted(fields))})")


def apply(data: dict, path: str, value) -> None:
    """Set the dotted scenario path ``path`` to ``value`` in the scenario mapping ``data`` (in place)."""
    keys = path.split(".")
    if len(keys) == 1:
        if value == TABLE_OFF:
            data.pop(path, None)
        elif path == "actuators" and isinstance(value, str):
            from ..plant.vehicle import get_vehicle

            data["actuators"] = get_vehicle(value).actuators.model_dump()
        else:
            data[path] = value
        return
    node = data
    for key in keys[:-1]:
        if not isinstance(node.get(key), dict):
            node[key] = {}
        node = node[key]
    node[keys[-1]] = value


@dataclass(frozen=True)
class Dist:
    """One distribution: ``kind`` in uniform/normal/choice and its arguments, for ``path``."""

    path: str
    kind: str
    a: object
    b: object = None

    def draw(self, rng: np.random.Generator):
        """One draw (a float, a list of floats, or one of the choices)."""
        if self.kind == "choice":
            return self.a[int(rng.integers(len(self.a)))]
        lo, hi = np.asarray(self.a, dtype=float), np.asarray(self.b, dtype=float)
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is refused by the field's range
            v = np.asarray(rng.uniform(lo, hi) if self.kind == "uniform" else rng.normal(lo, hi))
        return float(v) if v.ndim == 0 else [float(x) for x in v]

    def bounds(self):
        """What a draw can be, without drawing: every choice, or ``[lo, hi]`` of a uniform
        (``lo + (hi - lo) u`` with ``0 <= u < 1``); None for a normal (unbounded support)."""
        if self.kind == "choice":
            return list(self.a)
        if self.kind == "uniform":
            return [self.a, self.b]
        return None


def _number_or_vector(v) -> bool:
    if isinstance(v, bool):
        return False
    if isinstance(v, (int, float)):
        return math.isfinite(v)
    return isinstance(v, list) and len(v) > 0 and all(_number_or_vector(x) and not isinstance(x, list) for x in v)


def parse_dist(path: str, spec, where: str | None = None) -> Dist:
    """The :class:`Dist` of one ``path = {uniform|normal|choice}`` entry.

    Raises
    ------
    InputError
        ``<where>: <problem>`` (``where`` defaults to ``random.<path>``).
    """
    where = where or f"random.{path}"
    if not isinstance(spec, dict) or len(spec) != 1:
        _fail(where, "expected one of {uniform = [lo, hi]}, {normal = {mean, std}}, {choice = [...]}")
    (kind, arg), = spec.items()
    if kind == "choice":
        if not isinstance(arg, list) or not arg:
            _fail(where, "choice needs a non-empty list")
        return Dist(path, "choice", tuple(arg))
    if kind == "uniform":
        if not isinstance(arg, list) or len(arg) != 2 or not all(_number_or_vector(x) for x in arg):
            _fail(where, "uniform needs [lo, hi] (numbers or equal-length lists)")
        lo, hi = arg
    elif kind == "normal":
        if not isinstance(arg, dict) or set(arg) != {"mean", "std"} or not all(map(_number_or_vector, arg.values())):
            _fail(where, "normal needs {mean = ..., std = ...} (numbers or equal-length lists)")
        lo, hi = arg["mean"], arg["std"]
    else:
        _fail(where, f"unknown distribution {kind!r}; choose uniform, normal or choice")
    if np.shape(lo) != np.shape(hi):
        _fail(where, f"{kind} arguments differ in length ({np.size(lo)} and {np.size(hi)})")
    if kind == "uniform" and np.any(np.asarray(hi, float) < np.asarray(lo, float)):
        _fail(where, "uniform needs lo <= hi")
    with np.errstate(over="ignore"):
        width = np.asarray(hi, float) - np.asarray(lo, float)
    if kind == "uniform" and not np.all(np.isfinite(width)):
        _fail(where, f"uniform needs hi - lo to be a finite float (got [{lo}, {hi}])")
    if kind == "normal" and np.any(np.asarray(hi, float) < 0):
        _fail(where, "normal needs std >= 0")
    return Dist(path, kind, lo, hi)


def is_variable(name) -> bool:
    """Whether ``name`` is a variable (``"@t0"``), not a scenario path."""
    return isinstance(name, str) and len(name) > 1 and name.startswith(VARIABLE) and "." not in name


def variables(value) -> set:
    """The variable names (``"@x"``) a value uses, wherever they sit."""
    if is_variable(value):
        return {value}
    if isinstance(value, dict):
        return set().union(*(variables(v) for v in value.values())) if value else set()
    if isinstance(value, list):
        return set().union(*(variables(v) for v in value)) if value else set()
    return set()


def substitute(value, bound: dict):
    """``value`` with every variable string of ``bound`` (``{"@x": 0.3}``) replaced by its number."""
    if isinstance(value, str) and value in bound:
        return bound[value]
    if isinstance(value, dict):
        return {k: substitute(v, bound) for k, v in value.items()}
    if isinstance(value, list):
        return [substitute(v, bound) for v in value]
    return value


def vehicle_scales(data: dict) -> dict:
    """The scales of the relative values (module docstring) of the vehicle a scenario mapping names.

    ``times_weight`` [N], ``times_mass`` [kg], ``times_arm`` [m], ``times_force_limit`` [N]
    multiply; ``plus_delay`` [s] (the preset's own motors' input delay, 0 without one) adds.
    """
    from ..plant.vehicle import get_vehicle

    veh = dict(data.get("vehicle", {}))
    preset = veh.pop("preset", "paper")
    v = get_vehicle(preset, **{k: val for k, val in veh.items() if val is not None})
    return {"times_weight": v.m * v.g, "times_mass": v.m, "times_arm": v.l, "times_force_limit": v.force_limit,
            "plus_delay": v.actuators.delay or 0.0}


def resolve(value, scales: dict):
    """Replace the one-key relative tables (module docstring) by their numbers, innermost first."""
    if isinstance(value, list):
        return [resolve(v, scales) for v in value]
    if not isinstance(value, dict):
        return value
    inner = {k: resolve(v, scales) for k, v in value.items()}
    if len(inner) == 1:
        (key, x), = inner.items()
        if key in TRANSFORMS:
            if key == "one_minus":
                return _elementwise(lambda a: 1.0 - a, x, key)
            if key == "plus_delay":
                return _elementwise(lambda a: a + scales[key], x, key)
            return _elementwise(lambda a: a * scales[key], x, key)
    return inner


def _elementwise(fn, x, key):
    if isinstance(x, list):
        return [_elementwise(fn, a, key) for a in x]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise InputError(f"{{{key} = ...}}: expected a number or a list of numbers, got {x!r}")
    return fn(float(x))


__all__ = ["Dist", "TABLE_OFF", "TRANSFORMS", "apply", "check_path", "parse_dist", "is_variable", "variables",
           "substitute", "vehicle_scales", "resolve", "scenario_tables"]
