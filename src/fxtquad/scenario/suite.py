"""Benchmark suites: versioned TOML files of tasks, vehicles, conditions and stress tests.

A suite (``fxtquad-2`` and ``fxtquad-1`` ship with the package, ``scenario/data/suites/*.toml``) is data: the
flights it describes are decided by its file alone, and its :attr:`Suite.hash` (of the file's
mapping and of every file it names) goes into every scorecard. The format, section by section
(dotted *scenario paths* as in campaign files: ``"wind.mean"`` sets one key, ``"wind"`` a whole
table; docs/benchmark.md)::

    [suite]       name ("fxtquad-1"), version (int), seed (root of every draw), description
    [set]         paths set for every flight ("scenario.dt" = 0.001)
    [random]      path = {uniform|normal|choice} drawn for every flight (its initial state)
    [vehicles.NAME]            paths for that vehicle ("vehicle.preset", "aero.drag")
    [tasks.NAME]  recovery (bool: success needs a recovery after an event), quick (bool),
                  set = {paths}, test = {paths}, train = {paths} (the split's own parameters),
                  random = {...} (drawn for every flight of the task)
    [conditions.NAME]  samples (flights per task x vehicle), quick_samples, quick (bool),
                  event (bool: it has a gust, a force step, a fault or a payload),
                  set = {paths}, random = {path = {uniform|normal|choice}}
    [stress.NAME] task, samples, quick_samples, lo, hi, resolution, quick_resolution, unit,
                  quantity (what the number is), points (values per round), event (bool),
                  set = {paths, "@value" where the bisected number goes}, random = {...}
    [quick]       what ``--quick`` flies: tasks, vehicles (lists of names); conditions with
                  ``quick = true`` fly ``quick_samples`` flights

Paths, distributions, variables and values relative to the flown vehicle are the scenario
patch language (:mod:`fxtquad.scenario.patch`): a one-key table ``{times_weight = x}`` is
``x * m * g`` [N], ``{times_mass = x}`` is ``x * m`` [kg], ``{times_arm = x}`` is ``x * l`` [m]
(``x`` a number or a list), ``{one_minus = x}`` is ``1 - x``; a ``random`` entry whose path is
a variable (``"@t0" = {uniform = [2.0, 4.0]}``) binds a number that the ``set`` values use
wherever they write ``"@t0"`` (a gust's start inside its list of gusts), and ``"@value"`` is the
stress test's number. They are resolved after every path is set, innermost first.

Draws. A flight's draws come from one generator, the suite's ``[random]`` first, then its
task's, then its condition's (or stress test's), each in file order.

Splits. ``test`` is what ``fxtquad bench run`` flies; ``train`` is for tuning. They differ in
their task parameters (each task's ``test``/``train`` table) and in their random numbers:
flight ``(split, task t, vehicle v, condition c, sample i)`` draws from
``SeedSequence(seed, spawn_key=(s, 0, t, v, c, i, 0))`` and its scenario seed (every
random block: turbulence, noise) is 63 bits of the child ``(..., 1)``, with ``s`` = 0 for
test, 1 for train and t, v, c the positions in the file. A stress flight uses
``(s, 1, q, v, 0, i)``: the same seeds at every value the bisection tries. Every flight is
rebuilt from the suite and its :attr:`Job.id` alone.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from .patch import apply, check_path, is_variable, parse_dist, resolve, substitute, variables, vehicle_scales

#: The splits, in seed order.
SPLITS = ("test", "train")
#: The suite ``fxtquad bench run`` flies by default.
DEFAULT_SUITE = "fxtquad-2"
#: Where the bisected number goes in a stress test's paths.
VALUE = "@value"
_SHIPPED_DIR = "data/suites"
_TOP = {"suite", "set", "random", "vehicles", "tasks", "conditions", "stress", "quick"}
_HEAD = {"name", "version", "seed", "description"}
_TASK_KEYS = {"recovery", "quick", "set", "test", "train", "doc", "random"}
_COND_KEYS = {"samples", "quick_samples", "quick", "event", "set", "random", "doc"}
_STRESS_KEYS = {"task", "samples", "quick_samples", "lo", "hi", "resolution", "quick_resolution", "unit",
                "quantity", "set", "random", "doc", "points", "event"}
_QUICK_KEYS = {"tasks", "vehicles"}


@dataclass(frozen=True)
class Task:
    """A flight task: its scenario paths, per split, and whether an event must be recovered from."""

    name: str
    settings: dict
    splits: dict  # split -> {path: value}
    recovery: bool
    quick: bool
    doc: str = ""
    random: tuple = ()  # scenario.patch.Dist, ... (drawn for every flight of the task)


@dataclass(frozen=True)
class Condition:
    """What the environment, the vehicle or the controller's inputs do to a task."""

    name: str
    settings: dict
    random: tuple  # scenario.patch.Dist, ...
    samples: int
    quick_samples: int
    quick: bool
    event: bool
    doc: str = ""


@dataclass(frozen=True)
class StressTest:
    """One quantity whose largest survivable value is found by bisection (docs/benchmark.md)."""

    name: str
    task: str
    quantity: str
    unit: str
    settings: dict  # with VALUE where the number goes
    random: tuple
    samples: int
    quick_samples: int
    lo: float
    hi: float
    resolution: float
    quick_resolution: float
    points: int  # values flown per round inside the bracket (1: bisection)
    event: bool = False
    doc: str = ""


@dataclass(frozen=True)
class Job:
    """One flight of a suite: a scenario, a controller and an identity that replays.

    Attributes
    ----------
    id : str
        ``split/task/vehicle/condition/sample`` for a suite cell, or
        ``split/stress/NAME/vehicle/value/sample`` for a stress flight: with the suite, all that
        is needed to fly it again (:meth:`Suite.job`).
    split, task, vehicle, condition : str
        ``condition`` is the stress test's name for a stress flight.
    sample : int
        Index of the flight among its cell's (its seed).
    controller : str
        Controller name (resolved by :func:`fxtquad.control.make_controller`).
    gains : tuple of (str, value)
        Gains given to the controller (empty: its defaults).
    stress : str or None
        The stress test, if this is a stress flight.
    value : float or None
        The stress test's number for this flight.
    """

    id: str
    split: str
    task: str
    vehicle: str
    condition: str
    sample: int
    controller: str
    gains: tuple = ()
    stress: str | None = None
    value: float | None = None
    suite: "Suite" = field(default=None, compare=False, repr=False)

    @property
    def spawn_key(self) -> tuple:
        """The flight's ``SeedSequence`` spawn key (module docstring)."""
        return self.suite._spawn_key(self)

    @property
    def draws(self) -> dict:
        """Path -> value drawn for this flight (the condition's or stress test's ``random``)."""
        return self.suite._draws(self)

    @property
    def seed(self) -> int:
        """The flight's scenario seed (63 bits of the spawn key's child 1)."""
        word = np.random.SeedSequence(self.suite.seed, spawn_key=self.spawn_key + (1,)).generate_state(1, np.uint64)[0]
        return int(word >> np.uint64(1))

    @property
    def scenario(self):
        """The validated :class:`~fxtquad.scenario.Scenario` this job flies (built on each call)."""
        return self.suite.scenario(self)


@dataclass(frozen=True)
class Suite:
    """A parsed benchmark suite (module docstring). Build with :func:`load_suite`.

    Attributes
    ----------
    name : str
        ``fxtquad-1``: name and version together, what scorecards are compared by.
    version : int
    seed : int
    data : dict
        The file's mapping (what :attr:`hash` covers, with the files it names).
    tasks, vehicles, conditions, stress : dict
        Name -> :class:`Task` / paths / :class:`Condition` / :class:`StressTest`, in file order.
    quick_tasks, quick_vehicles : tuple of str
    base_dir : str
        Where relative file names (waypoint CSVs) are resolved.
    """

    name: str
    version: int
    seed: int
    description: str
    data: dict
    settings: dict
    vehicles: dict
    tasks: dict
    conditions: dict
    stress: dict
    quick_tasks: tuple
    quick_vehicles: tuple
    base_dir: str
    random: tuple = ()  # scenario.patch.Dist, ... drawn for every flight (the suite's [random])

    # -- identity -------------------------------------------------------------------------
    @cached_property
    def hash(self) -> str:
        """SHA-256 of the suite's mapping and of the content of every file it names."""
        files = {}
        for path in sorted(_named_files(self.data)):
            p = Path(path) if Path(path).is_absolute() else Path(self.base_dir) / path
            try:
                files[path] = hashlib.sha256(p.read_bytes()).hexdigest()
            except OSError as err:
                raise InputError(f"suite {self.name}: cannot read {path}: {err.strerror or err}") from None
        blob = json.dumps({"suite": self.data, "files": files}, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()

    @cached_property
    def vehicles_digest(self) -> str:
        """SHA-256 of every number of the presets the suite's vehicles name (mass, inertia, motors, delay...).

        :attr:`hash` covers the suite's file, not the presets it names: a preset edited in the package
        would fly other vehicles under the same suite hash. ``tests/test_bench.py`` pins this digest
        per shipped suite, so such an edit fails until the suite gets a new version.
        """
        from ..plant.vehicle import get_vehicle  # scenario data names blocks; the preset table is the plant's

        presets = {name: v.get("vehicle.preset", "paper") for name, v in sorted(self.vehicles.items())}
        blob = {name: get_vehicle(p).model_dump(mode="json") for name, p in presets.items()}
        return hashlib.sha256(json.dumps({"presets": presets, "values": blob}, sort_keys=True).encode()).hexdigest()

    # -- the flights ----------------------------------------------------------------------
    def jobs(self, split: str, controller: str, gains=None, quick: bool = False, vehicles=None, tasks=None) -> list:
        """The suite's flights of one split for one controller (the stress tests excluded).

        This is the tuner's entry point: ``load_suite("fxtquad-1").jobs("train", "fxt-ibs",
        gains)`` is the training set, the same flights in the same order on every call.

        Parameters
        ----------
        split : {"test", "train"}
            ``test`` is what ``fxtquad bench run`` scores; ``train`` has its own task
            parameters and seeds (module docstring).
        controller : str
            Controller name (:func:`fxtquad.control.make_controller`: built-in or plugin).
        gains : mapping, optional
            Gains for the controller (validated against its gains class when flown); default:
            its defaults.
        quick : bool
            Only what ``--quick`` flies (the ``[quick]`` tasks and vehicles, ``quick``
            conditions with ``quick_samples`` flights each).
        vehicles, tasks : sequence of str, optional
            Restrict to these names (file order is kept).

        Returns
        -------
        list of Job
            Ordered task, vehicle, condition, sample. Fly them with
            :func:`fxtquad.bench.fly_jobs` (the campaign runner: processes or Dask, a kill-safe
            store) or ``fly_batch([(j.scenario, j.controller) for j in jobs])``.

        Raises
        ------
        InputError
            Unknown split, vehicle or task name.
        """
        self._check_split(split)
        g = _gains_tuple(gains)
        out = []
        for t in self._select(tasks, self.tasks, self.quick_tasks if quick else None, "task"):
            for v in self._select(vehicles, self.vehicles, self.quick_vehicles if quick else None, "vehicle"):
                for c in self.conditions.values():
                    if quick and not c.quick:
                        continue
                    for i in range(c.quick_samples if quick else c.samples):
                        out.append(Job(f"{split}/{t}/{v}/{c.name}/{i}", split, t, v, c.name, i, controller, g,
                                       suite=self))
        return out

    def stress_jobs(self, name: str, vehicle: str, value: float, controller: str, gains=None, quick: bool = False,
                    split: str = "test") -> list:
        """The flights of stress test ``name`` at one value of its quantity (one per sample)."""
        self._check_split(split)
        st = self._entry(self.stress, name, "stress test")
        self._entry(self.vehicles, vehicle, "vehicle")
        g = _gains_tuple(gains)
        n = st.quick_samples if quick else st.samples
        v = float(value)
        return [Job(f"{split}/stress/{name}/{vehicle}/{_num(v)}/{i}", split, st.task, vehicle, name, i, controller, g,
                    stress=name, value=v, suite=self) for i in range(n)]

    def job(self, job_id: str, controller: str, gains=None) -> Job:
        """The job of an id (as :attr:`Job.id` writes it), for ``controller`` with ``gains``.

        Raises
        ------
        InputError
            An id that is not one of this suite's flights.
        """
        parts = str(job_id).split("/")
        try:
            if len(parts) == 6 and parts[1] == "stress":
                split, _, name, vehicle, value, i = parts
                st = self._entry(self.stress, name, "stress test")
                job = Job(job_id, split, st.task, vehicle, name, int(i), controller, _gains_tuple(gains),
                          stress=name, value=float(value), suite=self)
                self._entry(self.vehicles, vehicle, "vehicle")
            elif len(parts) == 5:
                split, task, vehicle, cond, i = parts
                for reg, name, what in ((self.tasks, task, "task"), (self.vehicles, vehicle, "vehicle"),
                                        (self.conditions, cond, "condition")):
                    self._entry(reg, name, what)
                job = Job(job_id, split, task, vehicle, cond, int(i), controller, _gains_tuple(gains), suite=self)
            else:
                raise ValueError
            self._check_split(job.split)
        except ValueError:
            raise InputError(f"sample: {job_id!r} is not a flight id of suite {self.name} "
                             "(split/task/vehicle/condition/i or split/stress/NAME/vehicle/value/i)") from None
        if job.sample < 0:
            raise InputError(f"sample: {job_id!r}: the sample index must be >= 0")
        return job

    def scenario(self, job: Job):
        """The validated scenario of ``job`` (module docstring: paths, then relative values).

        Raises
        ------
        InputError
            ``<job id>: <field>: <problem>`` (a suite or gains that do not fit).
        """
        from .config import parse_scenario

        task = self.tasks[job.task]
        draws = job.draws
        bound = {k: v for k, v in draws.items() if is_variable(k)}
        changes = list(self.settings.items()) + list(self.vehicles[job.vehicle].items())
        changes += list(task.settings.items()) + list(task.splits.get(job.split, {}).items())
        if job.stress is not None:
            st = self.stress[job.stress]
            bound[VALUE] = job.value
            changes += list(st.settings.items())
        else:
            changes += list(self.conditions[job.condition].settings.items())
        changes += [(p, v) for p, v in draws.items() if not is_variable(p)]
        changes += [("scenario.seed", job.seed), ("scenario.name", job.id), ("controller.name", job.controller),
                    ("controller.gains", dict(job.gains))]
        data: dict = {}
        for path, value in changes:
            apply(data, path, substitute(copy.deepcopy(value), bound))
        try:
            data = resolve(data, vehicle_scales(data))
            return parse_scenario(data, base_dir=self.base_dir)
        except InputError as err:
            raise InputError(f"{job.id}: {err}") from None

    # -- helpers --------------------------------------------------------------------------
    def _spawn_key(self, job: Job) -> tuple:
        s = SPLITS.index(job.split)
        v = list(self.vehicles).index(job.vehicle)
        if job.stress is not None:
            return (s, 1, list(self.stress).index(job.stress), v, 0, job.sample)
        return (s, 0, list(self.tasks).index(job.task), v, list(self.conditions).index(job.condition), job.sample)

    def _draws(self, job: Job) -> dict:
        own = self.stress[job.stress].random if job.stress is not None else self.conditions[job.condition].random
        dists = self.random + self.tasks[job.task].random + own
        if not dists:
            return {}
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=self._spawn_key(job)
                                                                         + (0,))))
        return {d.path: d.draw(rng) for d in dists}

    def _check_split(self, split) -> None:
        if split not in SPLITS:
            raise InputError(f"split: {split!r} is not a split; choose test or train")

    @staticmethod
    def _entry(reg: dict, name, what: str):
        if name not in reg:
            raise InputError(f"{what}: unknown {what} {name!r}; choose one of {', '.join(reg)}")
        return reg[name]

    def _select(self, names, reg: dict, quick, what: str) -> list:
        keep = list(reg)
        if quick is not None:
            keep = [n for n in keep if n in quick]
        if names is not None:
            for n in names:
                self._entry(reg, n, what)
            keep = [n for n in keep if n in set(names)]
        return keep


def _num(v: float) -> str:
    """A number as ids and tables write it: the shortest repr that reads back to the same float."""
    return repr(float(v))


def _gains_tuple(gains) -> tuple:
    if gains is None:
        return ()
    items = gains.model_dump().items() if hasattr(gains, "model_dump") else dict(gains).items()
    return tuple(sorted(items))


def _named_files(data) -> set:
    """Every ``file = "..."`` value of the mapping (waypoint CSVs), wherever it sits."""
    out = set()
    if isinstance(data, dict):
        for k, v in data.items():
            if k == "file" and isinstance(v, str):
                out.add(v)
            else:
                out |= _named_files(v)
    elif isinstance(data, list):
        for v in data:
            out |= _named_files(v)
    return out


# --- parsing ---------------------------------------------------------------------------------
def _fail(where: str, msg: str):
    raise InputError(f"suite: {where}: {msg}")


def _paths(where: str, table) -> dict:
    if not isinstance(table, dict):
        _fail(where, "must be a table of scenario paths")
    for p in table:
        try:
            check_path(where, p)
        except InputError as err:
            _fail(where, str(err).split(": ", 1)[-1])
    return dict(table)


def _random(where: str, table) -> tuple:
    """A ``random`` table: scenario paths or variables (``"@name"``) -> distributions."""
    if not isinstance(table, dict):
        _fail(where, "must be a table of path = {uniform|normal|choice}")
    _paths(where, {p: v for p, v in table.items() if not is_variable(p)})
    out = []
    for p, spec in table.items():
        if p == VALUE:
            _fail(f"{where}.{p}", f"{VALUE!r} is the stress test's number; name the variable otherwise")
        try:
            out.append(parse_dist(p, spec))
        except InputError as err:
            _fail(f"{where}.{p}", str(err).split(": ", 1)[-1])
    return tuple(out)


def _check_bound(where: str, settings: dict, dists: tuple, extra=()) -> None:
    """Every variable the ``set`` values use is drawn (by the suite, the task or here) or is ``extra``."""
    have = {d.path for d in dists if is_variable(d.path)} | set(extra)
    for p, v in settings.items():
        for name in sorted(variables(v) - have):
            _fail(f"{where}.{p}", f"uses {name!r}, which no random table draws")


def _count(where: str, v, lo: int = 1) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= 100_000:
        _fail(where, f"expected an integer in {lo}..100000 (got {v!r})")
    return v


def _flag(where: str, v) -> bool:
    if not isinstance(v, bool):
        _fail(where, f"expected true or false (got {v!r})")
    return v


def _number(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        _fail(where, f"expected a finite number (got {v!r})")
    return float(v)


def _keys(where: str, table, allowed: set) -> dict:
    if not isinstance(table, dict):
        _fail(where, "must be a table")
    for k in table:
        if k not in allowed:
            _fail(f"{where}.{k}", f"unknown key; choose from {', '.join(sorted(allowed))}")
    return table


def _named(where: str, table) -> dict:
    if not isinstance(table, dict) or not table:
        _fail(where, "needs at least one entry")
    for name in table:
        if not name or "/" in name:
            _fail(f"{where}.{name}", "a name must be non-empty and contain no '/'")
    return table


def suite_from_data(data: dict, base_dir: str | Path = ".") -> Suite:
    """Validate a suite mapping (as read from TOML); relative file names resolve in ``base_dir``.

    Every flight's scenario is built once here (with the first sample's draws), so a suite
    that cannot fly fails now, in one line, not in the middle of a run.

    Raises
    ------
    InputError
        ``suite: <where>: <problem>`` for the first bad entry.
    """
    _keys("(top level)", data, _TOP)
    head = _keys("suite", data.get("suite"), _HEAD)
    for k in ("name", "version", "seed"):
        if k not in head:
            _fail(f"suite.{k}", "missing")
    name, version, seed = head["name"], head["version"], head["seed"]
    if not isinstance(name, str) or not name or "/" in name:
        _fail("suite.name", "expected a non-empty name without '/'")
    _count("suite.version", version)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
        _fail("suite.seed", f"expected an integer in 0..2^63-1 (got {seed!r})")
    settings = _paths("set", data.get("set", {}))
    everywhere = _random("random", data.get("random", {}))
    _check_bound("set", settings, everywhere)
    vehicles = {n: _paths(f"vehicles.{n}", t) for n, t in _named("vehicles", data.get("vehicles")).items()}
    tasks = {}
    for n, t in _named("tasks", data.get("tasks")).items():
        w = f"tasks.{n}"
        _keys(w, t, _TASK_KEYS)
        own = _random(f"{w}.random", t.get("random", {}))
        tasks[n] = Task(n, _paths(f"{w}.set", t.get("set", {})),
                        {s: _paths(f"{w}.{s}", t.get(s, {})) for s in SPLITS},
                        _flag(f"{w}.recovery", t.get("recovery", False)), _flag(f"{w}.quick", t.get("quick", True)),
                        str(t.get("doc", "")), own)
        for part in ("set", *SPLITS):
            _check_bound(f"{w}.{part}", t.get(part, {}), everywhere + own)
    conditions = {}
    for n, c in _named("conditions", data.get("conditions")).items():
        w = f"conditions.{n}"
        _keys(w, c, _COND_KEYS)
        samples = _count(f"{w}.samples", c.get("samples", 1))
        own = _random(f"{w}.random", c.get("random", {}))
        conditions[n] = Condition(n, _paths(f"{w}.set", c.get("set", {})), own,
                                  samples, _count(f"{w}.quick_samples", c.get("quick_samples", min(samples, 3))),
                                  _flag(f"{w}.quick", c.get("quick", True)), _flag(f"{w}.event", c.get("event", False)),
                                  str(c.get("doc", "")))
        _check_bound(f"{w}.set", conditions[n].settings, everywhere + own)
    stress = {}
    for n, s in (data.get("stress") or {}).items():
        w = f"stress.{n}"
        _keys(w, s, _STRESS_KEYS)
        for k in ("task", "lo", "hi", "resolution", "quantity", "unit"):
            if k not in s:
                _fail(f"{w}.{k}", "missing")
        if s["task"] not in tasks:
            _fail(f"{w}.task", f"unknown task {s['task']!r}; choose one of {', '.join(tasks)}")
        lo, hi, res = (_number(f"{w}.{k}", s[k]) for k in ("lo", "hi", "resolution"))
        qres = _number(f"{w}.quick_resolution", s.get("quick_resolution", res))
        if not hi > lo:
            _fail(f"{w}.hi", "must exceed lo")
        if not (0 < res <= hi - lo and 0 < qres <= hi - lo):
            _fail(f"{w}.resolution", "must be positive and at most hi - lo")
        sets = _paths(f"{w}.set", s.get("set", {}))
        if VALUE not in json.dumps(sets):
            _fail(f"{w}.set", f"must place the bisected number somewhere ({VALUE!r})")
        samples = _count(f"{w}.samples", s.get("samples", 1))
        own = _random(f"{w}.random", s.get("random", {}))
        _check_bound(f"{w}.set", sets, everywhere + own, (VALUE,))
        stress[n] = StressTest(n, s["task"], str(s["quantity"]), str(s["unit"]), sets, own, samples,
                               _count(f"{w}.quick_samples", s.get("quick_samples", min(samples, 2))), lo, hi, res, qres,
                               _count(f"{w}.points", s.get("points", 1)), _flag(f"{w}.event", s.get("event", False)),
                               str(s.get("doc", "")))
    quick = _keys("quick", data.get("quick", {}), _QUICK_KEYS)
    qt = tuple(quick.get("tasks", [n for n, t in tasks.items() if t.quick]))
    qv = tuple(quick.get("vehicles", list(vehicles)))
    for what, names, reg in (("tasks", qt, tasks), ("vehicles", qv, vehicles)):
        for n in names:
            if n not in reg:
                _fail(f"quick.{what}", f"unknown name {n!r}")
    suite = Suite(name, version, seed, str(head.get("description", "")), data, settings, vehicles, tasks, conditions,
                  stress, qt, qv, str(base_dir), everywhere)
    suite.hash  # every named file must be readable
    for t in tasks:
        for v in vehicles:
            for c in conditions:
                for split in SPLITS:
                    suite.scenario(Job(f"{split}/{t}/{v}/{c}/0", split, t, v, c, 0, "pid", suite=suite))
    for n, st in stress.items():
        for v in vehicles:
            for x in (st.lo, st.hi):
                suite.scenario(suite.stress_jobs(n, v, x, "pid")[0])
    return suite


def shipped_suites() -> list[str]:
    """Names of the suites that ship with the package."""
    return sorted(p.name[:-5] for p in resources.files(__package__).joinpath(*_SHIPPED_DIR.split("/")).iterdir()
                  if p.name.endswith(".toml"))


_CACHE: dict = {}


def load_suite(name: str | Path = DEFAULT_SUITE) -> Suite:
    """A suite from a shipped name (``"fxtquad-1"``) or a TOML path.

    The public entry point of the benchmark's data (``fxtquad bench``, the tuner): see
    :meth:`Suite.jobs`. Shipped suites are parsed once per process.

    Raises
    ------
    InputError
        Unknown name, unreadable or invalid file, or an entry that does not fit (one line).
    """
    text = str(name)
    if text in _CACHE:
        return _CACHE[text]
    if text in shipped_suites() and not Path(text).suffix:
        root = resources.files(__package__).joinpath(*_SHIPPED_DIR.split("/"))
        raw = root.joinpath(text + ".toml").read_text(encoding="utf-8")
        base_dir, cache = str(root), True
    else:
        from ..validation import MAX_SCENARIO_BYTES, read_text_file

        if not Path(text).is_file():
            raise InputError(f"--suite: {text!r} is neither a shipped suite ({', '.join(shipped_suites())}) "
                             "nor an existing file")
        raw = read_text_file(text, "--suite", MAX_SCENARIO_BYTES)
        base_dir, cache = str(Path(text).parent), False
    try:
        data = tomllib.loads(raw.removeprefix("\ufeff"))
    except (tomllib.TOMLDecodeError, RecursionError) as err:
        raise InputError(f"--suite: {text} is not valid TOML: {err}") from None
    suite = suite_from_data(data, base_dir)
    if cache:
        _CACHE[text] = suite
    return suite


__all__ = ["Job", "Suite", "Task", "Condition", "StressTest", "SPLITS", "DEFAULT_SUITE", "load_suite",
           "shipped_suites", "suite_from_data"]
