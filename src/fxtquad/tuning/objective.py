"""Tuning objectives, as data: what a trial flies, what it costs, and the flights held out.

An objective is a TOML file (shipped ones by name: ``track-ideal``, ``track-real``)::

    [objective]
    name = "track-real"
    controllers = "all"               # or a list of registry names
    vehicles = ["paper-limited", "crazyflie"]   # one study (one gain set) per vehicle; omit: one study
    cost = "position_rms"             # any indicator of docs/metrics.md
    aggregate = "mean"                # mean | median | cvar90 over the training flights
    failure_cost = 10.0               # a failed flight (diverged, > 2 m off) costs this or more
    constraint_cost = 5.0             # default failure_cost / 2 (see flight_cost)
    constraints = { saturation_share = 0.2 }   # indicator -> largest allowed value
    tune_limits = []                  # limits (tilt_max, ...) tuned as well

    [train]                           # the flights every trial flies
    seed = 1
    [[train.flights]]                 # a campaign-style group: base, samples, set, grid, random
    base = "spiral"
    samples = 2
    [train.flights.set]
    "scenario.duration" = 20.0
    [train.flights.random]
    "reference.radius" = { uniform = [4.0, 8.0] }

    [test]                            # flown only after tuning (default and tuned gains)
    seed = 2
    [[test.flights]]
    ...

A split is either such a list of groups (each one validated as a campaign file would be,
:func:`fxtquad.campaign.campaign_from_data`; group ``g`` of a split with seed ``s`` draws from
the campaign seed ``flight_seed(s, g)``) or the benchmark suite's split::

    [train]
    suite = "fxtquad-1"
    split = "train"                   # default: the table's name
    tasks = ["spiral", "step"]        # optional filters, passed to Suite.jobs
    quick = false

(:func:`fxtquad.scenario.suite.load_suite`: the suites are scenario data, below tuning and bench). With ``vehicles`` every flight of a
study flies that preset (``vehicle.preset``; a group may not set it). The train and test
flights of a study must be disjoint: no test flight may equal a training flight (the same
scenario, and the same seed where the flight draws random numbers).
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError

AGGREGATES = ("mean", "median", "cvar90")
_OBJECTIVE_KEYS = {"name", "description", "controllers", "vehicles", "cost", "aggregate", "failure_cost",
                   "constraint_cost", "constraints", "tune_limits"}
_GROUP_KEYS = {"base", "samples", "set", "grid", "random"}
_SUITE_KEYS = {"suite", "split", "tasks", "quick"}
_CAMPAIGN_SPLIT_KEYS = {"seed", "flights"}
#: Most flights one split may hold for one study.
MAX_SPLIT_FLIGHTS = 10_000
SHIPPED_DIR = "data/objectives"


def _fail(where: str, msg: str):
    raise InputError(f"{where}: {msg}")


def _hash(obj) -> str:
    return hashlib.sha256(json.dumps(obj, sort_keys=True, default=str).encode()).hexdigest()


def aggregate(costs, how: str) -> float:
    """Mean, median or CVaR(0.9) (the mean of the worst ``ceil(0.1 n)``) of flight costs."""
    c = np.asarray(costs, dtype=float)
    if c.size == 0:
        return math.nan
    if how == "mean":
        return float(np.mean(c))
    if how == "median":
        return float(np.median(c))
    from ..campaign.report import _tail_mean  # the campaign report's CVaR(0.9), the same definition

    return float(_tail_mean(c))


# --------------------------------------------------------------------- splits
@dataclass(frozen=True)
class CampaignSplit:
    """A split given as campaign-style groups (module docstring).

    Attributes
    ----------
    name : str
        ``"train"`` or ``"test"``.
    seed : int
    groups : tuple of dict
        Each group's mapping (base, samples, set, grid, random).
    base_dir : str
        Directory that relative ``base`` paths are resolved against.
    """

    name: str
    seed: int
    groups: tuple
    base_dir: str = "."
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def _campaigns(self, vehicle):
        from ..campaign.spec import campaign_from_data, flight_seed

        key = ("camps", vehicle)
        if key in self._cache:
            return self._cache[key]
        out = []
        for g, grp in enumerate(self.groups):
            where = f"{self.name}.flights[{g}]"
            settings = dict(grp.get("set", {}))
            if vehicle is not None:
                settings["vehicle.preset"] = vehicle
            data = {"campaign": {"name": f"{self.name}-{g}", "base": grp["base"], "controllers": ["pid"],
                                 "samples": grp.get("samples", 1), "seed": flight_seed(self.seed, g)},
                    "set": settings, "grid": grp.get("grid", {}), "random": grp.get("random", {})}
            try:
                out.append(campaign_from_data(data, self.base_dir))
            except InputError as err:
                msg = str(err).replace("campaign.base", "base").replace("campaign.samples", "samples")
                raise InputError(f"{where}.{msg}") from None
        self._cache[key] = out
        return out

    def flights(self, vehicle=None) -> list:
        """The split's flights (validated :class:`~fxtquad.scenario.Scenario` objects), in group and
        campaign-flight order; every one flies ``vehicle`` when given."""
        key = ("flights", vehicle)
        if key not in self._cache:
            scs = []
            for camp in self._campaigns(vehicle):
                scs += [camp.sample(k).scenario for k in range(camp.size)]
            if len(scs) > MAX_SPLIT_FLIGHTS:
                _fail(self.name, f"{len(scs)} flights, more than the {MAX_SPLIT_FLIGHTS} allowed")
            self._cache[key] = scs
        return self._cache[key]

    def hash(self, vehicle=None) -> str:
        """SHA-256 of everything that decides the flights (the groups, their base scenarios, the vehicle)."""
        return _hash({"split": self.name, "seed": self.seed, "vehicle": vehicle,
                      "groups": [c.hash for c in self._campaigns(vehicle)]})

    def describe(self) -> dict:
        """JSON-able description (for tuning.json)."""
        return {"kind": "campaign", "seed": self.seed, "groups": list(self.groups)}


@dataclass(frozen=True)
class SuiteSplit:
    """A split of a benchmark suite (:mod:`fxtquad.scenario.suite`): ``suite.jobs(split, controller, ...)``."""

    name: str
    suite: str
    split: str
    tasks: tuple | None = None
    quick: bool = False
    _cache: dict = field(default_factory=dict, compare=False, repr=False)

    def _suite(self):
        if "suite" not in self._cache:
            self._cache["suite"] = load_bench_suite(self.suite, f"{self.name}.suite")
        return self._cache["suite"]

    def flights(self, vehicle=None) -> list:
        """The suite's flights of this split (scenarios), for ``vehicle`` (None: all of the suite's)."""
        key = ("flights", vehicle)
        if key not in self._cache:
            jobs = self._suite().jobs(split=self.split, controller="pid", gains=None, quick=self.quick,
                                      vehicles=None if vehicle is None else [vehicle],
                                      tasks=None if self.tasks is None else list(self.tasks))
            self._cache[key] = [job_scenario(j) for j in jobs]
            if not self._cache[key]:
                _fail(self.name, f"suite {self.suite!r} split {self.split!r} has no flights for vehicle {vehicle!r}")
        return self._cache[key]

    def hash(self, vehicle=None) -> str:
        """SHA-256 of the suite's hash, the split, the filters and the vehicle."""
        return _hash({"suite": self.suite, "suite_hash": self._suite().hash, "split": self.split,
                      "tasks": self.tasks, "quick": self.quick, "vehicle": vehicle})

    def describe(self) -> dict:
        """JSON-able description (for tuning.json)."""
        return {"kind": "suite", "suite": self.suite, "split": self.split, "tasks": self.tasks, "quick": self.quick}


def load_bench_suite(name: str, where: str):
    """The benchmark suite ``name`` (:func:`fxtquad.scenario.suite.load_suite`; ``where``: the field that names it)."""
    from ..scenario.suite import load_suite

    return load_suite(name)


def job_scenario(job):
    """The scenario of a campaign-runner job: a ``(scenario, controller)`` pair or an object with ``.scenario``."""
    if isinstance(job, tuple):
        return job[0]
    return job.scenario


def _parse_split(name: str, data, base_dir) -> CampaignSplit | SuiteSplit:
    from ..scenario.config import MAX_SEED

    if not isinstance(data, dict):
        _fail(name, "must be a table")
    if "suite" in data:
        for key in set(data) - _SUITE_KEYS:
            _fail(f"{name}.{key}", f"unknown key; a suite split has {', '.join(sorted(_SUITE_KEYS))}")
        suite, split = data["suite"], data.get("split", name)
        if not isinstance(suite, str) or not suite:
            _fail(f"{name}.suite", "expected a suite name")
        if split not in ("train", "test"):
            _fail(f"{name}.split", f"expected 'train' or 'test' (got {split!r})")
        tasks = data.get("tasks")
        if tasks is not None and (not isinstance(tasks, list) or not all(isinstance(t, str) for t in tasks)):
            _fail(f"{name}.tasks", "expected a list of task names")
        quick = data.get("quick", False)
        if not isinstance(quick, bool):
            _fail(f"{name}.quick", "expected true or false")
        return SuiteSplit(name, suite, split, None if tasks is None else tuple(tasks), quick)
    for key in set(data) - _CAMPAIGN_SPLIT_KEYS:
        _fail(f"{name}.{key}", "unknown key; a split has seed and [[flights]] groups (or suite, split, tasks, quick)")
    seed = data.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        _fail(f"{name}.seed", f"expected an integer in 0..2^63-1 (got {seed!r})")
    groups = data.get("flights")
    if not isinstance(groups, list) or not groups:
        _fail(f"{name}.flights", "expected one or more [[" + name + ".flights]] groups")
    for g, grp in enumerate(groups):
        where = f"{name}.flights[{g}]"
        if not isinstance(grp, dict):
            _fail(where, "must be a table")
        for key in set(grp) - _GROUP_KEYS:
            _fail(f"{where}.{key}", f"unknown key; a group has {', '.join(sorted(_GROUP_KEYS))}")
        if "base" not in grp:
            _fail(f"{where}.base", "missing (a shipped scenario name or a TOML path)")
    return CampaignSplit(name, seed, tuple(groups), str(base_dir))


# --------------------------------------------------------------------- the objective
@dataclass(frozen=True)
class FlightCost:
    """What one flight costs (see :meth:`Objective.flight_cost`)."""

    cost: float
    failed: bool
    violated: tuple  # names of the constraints the flight breaks


@dataclass(frozen=True)
class Objective:
    """A parsed objective (module docstring). Build with :func:`load_objective` or :func:`objective_from_data`."""

    name: str
    data: dict
    controllers: tuple
    vehicles: tuple  # (None,) for one study over the flights' own vehicles
    cost: str
    aggregate: str
    failure_cost: float
    constraint_cost: float
    constraints: dict
    tune_limits: tuple
    train: object
    test: object
    description: str = ""

    @property
    def per_vehicle(self) -> bool:
        """Whether each vehicle is its own study (``[objective] vehicles``)."""
        return self.vehicles != (None,)

    def hash(self) -> str:
        """SHA-256 of the objective's mapping and of every flight of both splits (all vehicles)."""
        return _hash({"objective": self.data, "train": [self.train.hash(v) for v in self.vehicles],
                      "test": [self.test.hash(v) for v in self.vehicles]})

    def flight_cost(self, status: str, metrics: dict, flown: float = 1.0) -> FlightCost:
        """A flight's cost (docs/tuning.md, "Cost of a trial").

        * Failed (did not complete, went more than 2 m off, or its cost indicator or a
          constrained one is not finite): ``failure_cost * (2 - flown)``, ``flown`` the share of
          the flight flown before it failed [0..1] (``survival_time`` / duration: until the
          position error first exceeded 2 m) -- ``failure_cost`` for a flight that failed in its
          last step, twice that for one that failed at once;
        * breaking a constraint: ``constraint_cost + (failure_cost - constraint_cost) x / (1 + x)``,
          ``x`` the sum over the broken constraints of (value - limit) / limit (value - limit for
          a limit of 0): just above ``constraint_cost`` for a flight barely over, tending to
          ``failure_cost`` for one far over;
        * else its ``cost`` indicator.

        Feasible flights therefore cost their indicator, infeasible ones more than
        ``constraint_cost``, failed ones the most, each graded (how far a constraint is broken,
        how soon a flight failed) so that a search can find its way back -- as long as the
        indicator stays below ``constraint_cost``.
        """
        value = metrics.get(self.cost, math.nan)
        failed = status != "completed" or bool(metrics.get("failed", True)) or not math.isfinite(float(value))
        broken, excess = [], 0.0
        for name, limit in self.constraints.items():
            v = float(metrics.get(name, math.nan))
            if not math.isfinite(v):
                failed = True
                broken.append(name)
            elif v > limit:
                broken.append(name)
                excess += (v - limit) / limit if limit > 0 else v - limit
        if failed:
            share = min(1.0, max(0.0, float(flown)))
            return FlightCost(self.failure_cost * (2.0 - share), True, tuple(broken))
        if broken:
            span = self.failure_cost - self.constraint_cost
            return FlightCost(self.constraint_cost + span * excess / (1.0 + excess), False, tuple(broken))
        return FlightCost(float(value), False, ())

    def total(self, costs) -> float:
        """The trial's cost: :attr:`aggregate` over its flights' costs."""
        return aggregate(costs, self.aggregate)

    def check_disjoint(self, vehicle) -> None:
        """Refuse a test flight equal to a training flight (module docstring)."""
        tr, te = self.train, self.test
        if isinstance(tr, SuiteSplit) and isinstance(te, SuiteSplit) and (tr.suite, tr.split) == (te.suite, te.split):
            _fail("test", f"the test flights are the training flights' split ({te.suite} {te.split}); use the "
                          "suite's other split")
        seen = {_flight_key(sc) for sc in self.train.flights(vehicle)}
        for i, sc in enumerate(self.test.flights(vehicle)):
            if _flight_key(sc) in seen:
                _fail("test", f"flight {i} (vehicle {vehicle}) is also a training flight; the test flights must "
                              "differ (other seeds, or other trajectory parameters for flights without randomness)")

    def describe(self) -> dict:
        """JSON-able description (for tuning.json)."""
        return {"name": self.name, "description": self.description, "hash": self.hash(), "cost": self.cost,
                "aggregate": self.aggregate, "failure_cost": self.failure_cost,
                "constraint_cost": self.constraint_cost, "constraints": self.constraints,
                "tune_limits": list(self.tune_limits),
                "vehicles": [v for v in self.vehicles if v is not None], "train": self.train.describe(),
                "test": self.test.describe()}


def _flight_key(sc) -> str:
    """What makes a flight this flight: the scenario, with its seed only where it draws random numbers."""
    from ..environment.wind import noise_size

    data = sc.model_dump(mode="json")
    data["controller"] = None  # the tuned law's, not the flight's
    random = noise_size(sc.wind, sc.disturbance, sc.n_steps) > 0 or sc.sensors is not None
    if not random:
        data["scenario"] = {k: v for k, v in data["scenario"].items() if k not in ("seed", "name")}
    return json.dumps(data, sort_keys=True)


def _number(where, v, positive=True) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
        _fail(where, f"expected a {'positive ' if positive else ''}finite number (got {v!r})")
    return float(v)


def objective_from_data(data: dict, base_dir: str | Path = ".") -> Objective:
    """Validate an objective mapping (as read from TOML); paths relative to ``base_dir``.

    Raises
    ------
    InputError
        One line naming the first bad field (``objective.cost: unknown indicator 'x' ...``).
    """
    from ..campaign.spec import metric_names
    from ..control import REGISTRY
    from ..plant.vehicle import PRESETS
    from .space import declared_limits

    if not isinstance(data, dict) or "objective" not in data:
        _fail("objective", "the file needs an [objective] table")
    for key in set(data) - {"objective", "train", "test"}:
        _fail(key, "unknown table; an objective file has [objective], [train] and [test]")
    head = data["objective"]
    if not isinstance(head, dict):
        _fail("objective", "must be a table")
    for key in set(head) - _OBJECTIVE_KEYS:
        _fail(f"objective.{key}", f"unknown key; choose from {', '.join(sorted(_OBJECTIVE_KEYS))}")
    for key in ("name", "cost"):
        if key not in head:
            _fail(f"objective.{key}", "missing")
    for key in ("train", "test"):
        if key not in data:
            _fail(key, f"missing: the objective needs [{key}] flights")
    name = head["name"]
    if not isinstance(name, str) or not name or "/" in name:
        _fail("objective.name", "expected a non-empty name without '/'")
    names = metric_names()
    cost = head["cost"]
    if cost not in names or cost == "failed":
        _fail("objective.cost", f"unknown indicator {cost!r} (see docs/metrics.md)")
    agg = head.get("aggregate", "mean")
    if agg not in AGGREGATES:
        _fail("objective.aggregate", f"expected one of {', '.join(AGGREGATES)} (got {agg!r})")
    failure = _number("objective.failure_cost", head.get("failure_cost", 10.0))
    constraint_cost = _number("objective.constraint_cost", head.get("constraint_cost", failure / 2))
    if constraint_cost > failure:
        _fail("objective.constraint_cost", f"must not exceed failure_cost ({failure:g})")
    cons = head.get("constraints", {})
    if not isinstance(cons, dict):
        _fail("objective.constraints", "expected a table indicator -> largest allowed value")
    constraints = {}
    for k, v in cons.items():
        if k not in names or k == "failed":
            _fail(f"objective.constraints.{k}", "unknown indicator (see docs/metrics.md)")
        constraints[k] = _number(f"objective.constraints.{k}", v, positive=False)
    ctrls = head.get("controllers", "all")
    if ctrls == "all":
        from .space import controller_space

        def tunable(n):
            try:
                controller_space(n)
                return True
            except InputError:
                return False

        ctrls = [n for n in REGISTRY if tunable(n)]
    elif not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        _fail("objective.controllers", 'expected "all" or a non-empty list of controller names')
    for c in ctrls:
        if c not in REGISTRY:
            _fail("objective.controllers", f"unknown controller {c!r}; choose from {', '.join(REGISTRY)}")
    vehicles = head.get("vehicles")
    if vehicles is None:
        vehicles = (None,)
    else:
        if not isinstance(vehicles, list) or not vehicles or not all(isinstance(v, str) for v in vehicles):
            _fail("objective.vehicles", "expected a non-empty list of vehicle presets")
        if len(set(vehicles)) != len(vehicles):
            _fail("objective.vehicles", "presets must be distinct")
        for v in vehicles:
            if v not in PRESETS:
                _fail("objective.vehicles", f"unknown preset {v!r}; choose from {', '.join(PRESETS)}")
        vehicles = tuple(vehicles)
    limits = head.get("tune_limits", [])
    if not isinstance(limits, list) or not all(isinstance(n, str) for n in limits):
        _fail("objective.tune_limits", "expected a list of field names")
    known = declared_limits()
    for n in limits:
        if n not in known:
            _fail("objective.tune_limits", f"{n!r} is not a limit with a search range in any controller's gains "
                                           f"(those are: {', '.join(sorted(known))})")
    desc = head.get("description", "")
    if not isinstance(desc, str):
        _fail("objective.description", "expected a string")
    train = _parse_split("train", data["train"], base_dir)
    test = _parse_split("test", data["test"], base_dir)
    for split in (train, test):
        if isinstance(split, CampaignSplit) and vehicles != (None,):
            for g, grp in enumerate(split.groups):
                for table in ("set", "grid", "random"):
                    paths = grp.get(table, {})
                    if isinstance(paths, dict) and ("vehicle.preset" in paths or "vehicle" in paths):
                        _fail(f"{split.name}.flights[{g}].{table}", "sets the vehicle preset, which "
                              "[objective] vehicles decides for each study")
    obj = Objective(name, data, tuple(ctrls), vehicles, cost, agg, failure, constraint_cost, constraints,
                    tuple(limits), train, test, desc)
    for v in vehicles:  # every flight validates now, not in the middle of a study
        if not obj.train.flights(v):
            _fail("train", "has no flights")
        obj.test.flights(v)
        obj.check_disjoint(v)
    return obj


def shipped_objectives() -> list[str]:
    """Names of the objectives that ship with the package."""
    root = resources.files(__package__).joinpath(SHIPPED_DIR)
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def load_objective(name_or_path: str | Path) -> Objective:
    """An objective from a shipped name (``"track-real"``) or a TOML path.

    Raises
    ------
    InputError
        Unknown name, unreadable or invalid TOML, or an invalid field (one line).
    """
    from ..validation import MAX_SCENARIO_BYTES, looks_like_path, read_text_file

    text = str(name_or_path)
    if text in shipped_objectives() and not looks_like_path(text):
        raw = resources.files(__package__).joinpath(SHIPPED_DIR, text + ".toml").read_text(encoding="utf-8")
        base_dir = "."
    else:
        try:
            exists = Path(text).is_file()
        except (OSError, ValueError) as err:
            raise InputError(f"--objective: {text[:60]!r}: not a usable path ({err})") from None
        if not exists:
            raise InputError(f"--objective: {text!r} is neither a shipped objective "
                             f"({', '.join(shipped_objectives())}) nor an existing file")
        raw = read_text_file(text, "--objective", MAX_SCENARIO_BYTES)
        base_dir = Path(text).parent
    try:
        data = tomllib.loads(raw.removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, RecursionError) as err:
        raise InputError(f"--objective: {text} is not valid TOML: {err}") from None
    return objective_from_data(data, base_dir)


__all__ = ["AGGREGATES", "CampaignSplit", "FlightCost", "Objective", "SuiteSplit", "aggregate", "load_objective",
           "objective_from_data", "shipped_objectives"]
