"""Campaign files: a base scenario, controllers, a grid of conditions and random draws.

A campaign file (TOML; every table but ``[campaign]`` optional)::

    [campaign]   name, base (shipped scenario or TOML path, relative to the file),
                 controllers (registry names or "module:attr", or "all": every
                 registered controller, plugins included), samples (draws per grid point and
                 controller), seed, metrics (what the summary shows first)
    [set]        dotted scenario paths set for every flight ("scenario.duration" = 20.0)
    [grid]       dotted paths -> list of values, or a table label -> value; every
                 combination is flown
    [random]     dotted paths -> {uniform = [lo, hi]} | {normal = {mean, std}} |
                 {choice = [...]}; drawn independently per sample (scalars or vectors)

Paths and distributions are the scenario patch language (:mod:`fxtquad.scenario.patch`): a path
``"table.key"`` sets one key of a scenario table; a bare ``"table"`` sets the whole table: a
table value replaces it, ``"off"`` removes it (the table's default: no sensors, no wind), and
for ``"actuators"`` a vehicle preset name takes that preset's motors.

Flight numbering: flight ``K = (c * n_points + g) * samples + s`` for controller ``c``,
grid point ``g`` (row-major over the ``[grid]`` axes in file order) and sample ``s``.
Its random draws come from ``SeedSequence(seed, spawn_key=(K, 0))`` and its scenario seed
(every random block of the flight: turbulence, noise) from ``SeedSequence(seed,
spawn_key=(K, 1))``; ``SeedSequence(seed, spawn_key=(K,))`` is ``SeedSequence(seed).spawn(K + 1)[K]``
and its children are ``(K, 0)`` and ``(K, 1)`` (numpy, "Parallel random number
generation", SeedSequence spawning), so any flight is rebuilt from ``(seed, K)`` alone.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..scenario.config import MAX_SEED, Scenario, load_scenario, parse_scenario
from ..scenario.patch import Dist, apply, check_path, parse_dist  # noqa: F401  (Dist: what [random] entries are)
from ..validation import MAX_CAMPAIGN_BYTES, looks_like_path, read_text_file

#: Metrics the summary shows when the file names none.
DEFAULT_METRICS = ("position_rms", "max_position_error", "max_tilt")
#: Largest number of flights a campaign may hold.
MAX_FLIGHTS = 10_000_000
#: Campaigns of at most this many flights are validated flight by flight (every draw, every
#: combination); larger ones by field ranges (:func:`check_flights`).
EXACT_FLIGHTS = 20_000
#: Deepest nesting of lists and tables in a campaign file.
MAX_DEPTH = 32
#: Scenario tables whose keys meet in one check (steps and rates; the reference kind and the
#: start on it; the vehicle, its motors, plant and nominal model): a large campaign's axes in
#: one group are validated jointly, every combination. Keys of the tables in
#: :data:`INDEPENDENT_KEYS` are checked each on its own range, so two axes of one such table are
#: not combined (``vehicle.m`` x ``vehicle.Jx``); tests/test_campaign_hardening.py compares
#: this with the flight-by-flight check.
JOINT_TABLES = (frozenset({"scenario", "output", "wind", "disturbance", "sensors", "controller"}),
                frozenset({"reference", "initial"}),
                frozenset({"vehicle", "model", "actuators", "plant"}))
INDEPENDENT_KEYS = frozenset({"vehicle", "limits", "aero", "initial"})
_TOP = {"campaign", "set", "grid", "random"}
_KEYS = {"name", "base", "controllers", "samples", "seed", "metrics"}


@dataclass(frozen=True)
class Sample:
    """Flight ``index`` of a campaign, fully described.

    Attributes
    ----------
    index : int
        K, unique over controllers, grid points and samples.
    controller : str
    point : int
        Grid point index.
    grid : dict
        Axis path -> label of the grid point.
    params : dict
        ``[random]`` path -> drawn value.
    seed : int
        The flight's scenario seed (every random block of the flight).
    scenario : Scenario
    """

    index: int
    controller: str
    point: int
    grid: dict
    params: dict
    seed: int
    scenario: Scenario


@dataclass(frozen=True)
class Campaign:
    """A parsed campaign: the file's mapping, its base scenario, the grid and the draws.

    Build with :func:`load_campaign` (a file or shipped name) or :func:`campaign_from_data`.
    Grid points are never materialised: point ``g`` is decoded from the axis lengths
    (:meth:`point_index`), so a campaign's size is checked before anything is built.
    """

    name: str
    data: dict
    base: Scenario
    controllers: tuple
    samples: int
    seed: int
    metrics: tuple
    settings: dict
    axes: tuple  # ((path, ((label, value), ...)), ...)
    random: tuple  # Dist, ...
    #: (name, factory) of the controllers registered at run time or by plugins, for worker processes
    plugins: tuple = field(default=(), compare=False)
    #: FlightSet rule 6 (:mod:`fxtquad.campaign.flightset`): a flight the law refuses is bad input
    refusals = "raise"

    @property
    def shape(self) -> tuple:
        """Number of values of each grid axis, in file order."""
        return tuple(len(vals) for _, vals in self.axes)

    @property
    def n_points(self) -> int:
        """Number of grid points (1 without a grid)."""
        return math.prod(self.shape)

    @property
    def size(self) -> int:
        """Number of flights: controllers x grid points x samples."""
        return len(self.controllers) * self.n_points * self.samples

    @property
    def hash(self) -> str:
        """SHA-256 of the campaign mapping and the base scenario (what decides every flight)."""
        blob = json.dumps({"campaign": self.data, "base": self.base.model_dump(mode="json")}, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()

    def point_index(self, point: int) -> tuple:
        """Value index on each axis of grid point ``point`` (row-major: the last axis varies fastest)."""
        out = []
        for n in reversed(self.shape):
            point, i = divmod(point, n)
            out.append(i)
        return tuple(reversed(out))

    def grid_labels(self, point: int) -> dict:
        """Axis path -> label at grid point ``point``."""
        return {path: vals[i][0] for (path, vals), i in zip(self.axes, self.point_index(point))}

    def index(self, controller: int, point: int, sample: int) -> int:
        """Flight index K of controller ``controller``, grid point ``point``, sample ``sample``."""
        return (controller * self.n_points + point) * self.samples + sample

    def decode(self, k: int) -> tuple[int, int, int]:
        """``(controller, point, sample)`` of flight K."""
        if not 0 <= k < self.size:
            raise InputError(f"--sample: {k} is not a flight of this campaign (0..{self.size - 1})")
        cp, s = divmod(k, self.samples)
        c, p = divmod(cp, self.n_points)
        return c, p, s

    def draws(self, k: int) -> dict:
        """``[random]`` path -> the value drawn for flight K."""
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(self.seed, spawn_key=(k, 0))))
        return {d.path: d.draw(rng) for d in self.random}

    def sample(self, k: int) -> Sample:
        """Flight K: controller, grid point, draws, seed and the validated scenario."""
        c, p, _ = self.decode(k)
        params = self.draws(k)
        seed = flight_seed(self.seed, k)
        sc = self.scenario(c, self.point_index(p), params, seed, where=f"flight {k}")
        return Sample(k, self.controllers[c], p, self.grid_labels(p), params, seed, sc)

    def scenario(self, c: int, index: tuple, params: dict, seed: int = 0, where: str = "flight") -> Scenario:
        """The validated scenario of controller ``c`` at axis indices ``index`` with draws ``params``.

        Raises
        ------
        InputError
            ``<where> (axis=label, ...): <field>: <problem>``.
        """
        data = self.base.model_dump()
        changes = list(self.settings.items())
        changes += [(path, vals[i][1]) for (path, vals), i in zip(self.axes, index)]
        changes += list(params.items())
        changes.append(("scenario.seed", seed))
        for path, value in changes:
            apply(data, path, value)
        ctrl = data.get("controller") or {}
        if ctrl.get("name") not in (None, self.controllers[c]):
            data["controller"] = {**ctrl, "name": None, "gains": {}}  # its gains belong to another law
        try:
            sc = parse_scenario(data, base_dir=self.base.base_dir)
            _check_controller(sc, self.controllers[c])
        except InputError as err:
            labels = [f"{a}={vals[i][0]}" for (a, vals), i in zip(self.axes, index)]
            labels += [f"{a}={_label(v)}" for a, v in params.items()]
            raise InputError(f"{where}{' (' + ', '.join(labels) + ')' if labels else ''}: {err}") from None
        return sc


def _check_controller(sc: Scenario, controller: str) -> None:
    """What a flight builds beyond the scenario that bad input can break: the controller with its gains."""
    from ..simulation.simulate import resolve_controller

    own = sc.controller.name in (None, controller)
    # "tuned" is the set of the flight's vehicle (checked against the paper's, it refused laws with no
    # set for the ideal vehicle, and checked the wrong set for the others)
    resolve_controller(controller, sc.controller.gains if own else None, vehicle=sc.vehicle.preset)


def flight_seed(seed: int, k: int) -> int:
    """Scenario seed of flight K: 63 bits of ``SeedSequence(seed, spawn_key=(K, 1))``."""
    word = np.random.SeedSequence(seed, spawn_key=(k, 1)).generate_state(1, np.uint64)[0]
    return int(word >> np.uint64(1))


def _fail(where: str, msg: str):
    raise InputError(f"{where}: {msg}")


def _label(v) -> str:
    """A grid value's label: strings as they are, anything else as compact JSON (0.05, [1,2])."""
    return v if isinstance(v, str) else json.dumps(v, separators=(",", ":"))


def _parse_axis(path: str, vals) -> tuple:
    where = f"grid.{path}"
    if isinstance(vals, dict):
        items = tuple((str(k), v) for k, v in vals.items())
    elif isinstance(vals, list):
        items = tuple((_label(v), v) for v in vals)
    else:
        _fail(where, "expected a list of values or a table label -> value")
    if not items:
        _fail(where, "needs at least one value")
    labels = [lab for lab, _ in items]
    if len(set(labels)) != len(labels):
        _fail(where, "values must be distinct")
    return items


def campaign_from_data(data: dict, base_dir: str | Path = ".", base: Scenario | None = None, *,
                       check: bool = True, progress=None) -> Campaign:
    """Validate a campaign mapping (as read from TOML); ``base`` paths are relative to ``base_dir``.

    ``base`` (a Scenario) replaces loading ``[campaign] base``: a store rebuilds its
    campaign from the scenario it recorded, whatever the file says today. ``check``
    validates the flights too (:func:`check_flights`, with ``progress``); without it only
    the file's structure, its size and the base scenario are.

    Raises
    ------
    InputError
        One line naming the first bad field (``campaign.samples: ...``, ``grid.wind.intensity: ...``).
    """
    from ..control import controller_names, make_controller
    from ..control.plugins import plugin_factories

    if not isinstance(data, dict) or "campaign" not in data:
        _fail("campaign", "the file needs a [campaign] table")
    _check_depth(data)
    extra = set(data) - _TOP
    if extra:
        _fail(sorted(extra)[0], f"unknown table; a campaign file has {', '.join(sorted(_TOP))}")
    head = data["campaign"]
    if not isinstance(head, dict):
        _fail("campaign", "must be a table")
    for key in set(head) - _KEYS:
        _fail(f"campaign.{key}", f"unknown key; choose from {', '.join(sorted(_KEYS))}")
    for key in ("name", "base", "controllers", "samples"):
        if key not in head:
            _fail(f"campaign.{key}", "missing")
    name, base_name = head["name"], head["base"]
    if not isinstance(name, str) or not name:
        _fail("campaign.name", "expected a non-empty string")
    if not isinstance(base_name, str) or not base_name:
        _fail("campaign.base", "expected a shipped scenario name or a TOML path")
    ctrls = head["controllers"]
    if ctrls == "all":  # recorded as the list it means here, so that the store's hash says which
        ctrls = controller_names()
        data = {**data, "campaign": {**head, "controllers": ctrls}}
    if not isinstance(ctrls, list) or not ctrls or not all(isinstance(c, str) for c in ctrls):
        _fail("campaign.controllers", 'expected "all" or a non-empty list of controller names (or module:attr)')
    if len(set(ctrls)) != len(ctrls):
        _fail("campaign.controllers", "names must be distinct")
    for c in ctrls:
        try:
            make_controller(c)
        except InputError as err:
            _fail("campaign.controllers", str(err).removeprefix("controller: "))
    samples, seed = head["samples"], head.get("seed", 0)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        _fail("campaign.samples", f"expected a positive integer (got {samples!r})")
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        _fail("campaign.seed", f"expected an integer in 0..2^63-1 (got {seed!r})")
    metrics = head.get("metrics", list(DEFAULT_METRICS))
    if not isinstance(metrics, list) or not metrics or not all(isinstance(m, str) for m in metrics):
        _fail("campaign.metrics", "expected a non-empty list of metric names")
    for table in ("set", "grid", "random"):
        if not isinstance(data.get(table, {}), dict):
            _fail(table, "must be a table")
    settings = dict(data.get("set", {}))
    for path in settings:
        check_path(f"set.{path}", path)
    axes = []
    for path, vals in data.get("grid", {}).items():
        check_path(f"grid.{path}", path)
        axes.append((path, _parse_axis(path, vals)))
    dists = []
    for path, spec in data.get("random", {}).items():
        check_path(f"random.{path}", path)
        dists.append(parse_dist(path, spec))
    n = len(ctrls) * math.prod(len(vals) for _, vals in axes) * samples  # Python ints: no overflow
    if n > MAX_FLIGHTS:
        _fail("campaign.samples" if not axes else "grid",
              f"the campaign would fly {n:.3g} flights, more than the {MAX_FLIGHTS:.0e} allowed")
    used = [p for p in settings] + [p for p, _ in axes] + [d.path for d in dists]
    for p in used:
        if used.count(p) > 1 or any(q.startswith(p + ".") for q in used):
            _fail(p, "is set twice (in [set], [grid] or [random], or as a table and one of its keys)")
    unknown = [m for m in metrics if m not in metric_names()]
    if unknown:
        _fail("campaign.metrics", f"unknown metric {unknown[0]!r} (see docs/metrics.md)")
    base_sc = base
    if base_sc is None:
        base_path = Path(base_name)
        if base_path.suffix == ".toml" and not base_path.is_absolute():
            base_name = str(Path(base_dir) / base_path)
        try:
            base_sc = load_scenario(base_name)
        except InputError as err:
            _fail("campaign.base", str(err))
    camp = Campaign(name, data, base_sc, tuple(ctrls), samples, seed, tuple(metrics), settings, tuple(axes),
                    tuple(dists), plugin_factories(ctrls))
    if check:
        check_flights(camp, progress)
    return camp


def _check_depth(data) -> None:
    """Refuse lists and tables nested deeper than :data:`MAX_DEPTH` (without recursing)."""
    stack = [(data, 0, "campaign")]
    while stack:
        node, depth, where = stack.pop()
        if depth > MAX_DEPTH:
            _fail(where, f"nested more than {MAX_DEPTH} levels deep")
        if isinstance(node, dict):
            stack.extend((v, depth + 1, k if depth == 0 else f"{where}.{k}") for k, v in node.items())
        elif isinstance(node, list):
            stack.extend((v, depth + 1, where) for v in node)


def _coupled(a: str, b: str) -> bool:
    """Whether two dotted paths may meet in one check (module data :data:`JOINT_TABLES`)."""
    ta, tb = a.split(".")[0], b.split(".")[0]
    if ta == tb:
        return ta not in INDEPENDENT_KEYS or "." not in a or "." not in b
    return any(ta in g and tb in g for g in JOINT_TABLES)


def _components(paths: list) -> list:
    """Groups of indices of ``paths`` connected by :func:`_coupled` (union-find)."""
    parent = list(range(len(paths)))

    def root(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i in range(len(paths)):
        for j in range(i):
            if _coupled(paths[i], paths[j]):
                parent[root(i)] = root(j)
    groups: dict = {}
    for i in range(len(paths)):
        groups.setdefault(root(i), []).append(i)
    return list(groups.values())


def check_flights(camp: Campaign, progress=None) -> None:
    """Validate every flight of a campaign before anything is flown or written.

    Up to :data:`EXACT_FLIGHTS` flights: each flight's scenario (its grid point, its draws)
    and controller, one by one. Larger campaigns by field ranges: each grid value and each
    possible draw (every choice, a uniform's ``lo`` and ``hi``, the smallest and largest
    normal draw of all flights, drawn here) against the base, and every combination of
    values whose tables meet in one check (:data:`JOINT_TABLES`); the rest of the campaign at
    its first grid value and flight 0's draws. A rule that only some draws break (a random
    duration that is not a whole number of steps) is then found when its flight is reached,
    and the run refuses it there (docs/campaigns.md, "Validation").

    Parameters
    ----------
    camp : Campaign
    progress : callable, optional
        ``progress(done, total)`` as the check advances.

    Raises
    ------
    InputError
        The first bad flight: ``flight K (axis=label, ...): field: problem``.
    """
    step = max(1, camp.size // 200)
    if camp.size <= EXACT_FLIGHTS:
        for k in range(camp.size):
            camp.sample(k)
            if progress is not None and (k % step == 0 or k == camp.size - 1):
                progress(k + 1, camp.size)
        return
    # by field ranges: every axis (grid, then random) with the values it can take
    paths = [p for p, _ in camp.axes] + [d.path for d in camp.random]
    first = camp.draws(0)
    values = [list(range(len(vals))) for _, vals in camp.axes]
    normal = [j for j, d in enumerate(camp.random) if d.bounds() is None]
    lows: dict = {}
    highs: dict = {}
    total_draws = camp.size if normal else 0
    groups = _components(paths)
    sizes = [len(v) for v in values] + [len(d.bounds() or (0, 0)) for d in camp.random]
    total = total_draws + sum(math.prod(sizes[i] for i in g) for g in groups)
    step = max(1, total // 200)
    done = 0
    for k in range(total_draws):  # a normal's extremes are those of every flight's draws
        d = camp.draws(k)
        for j in normal:
            path = camp.random[j].path
            v = np.asarray(d[path], dtype=float)
            lows[path] = v if path not in lows else np.fmin(lows[path], v)
            highs[path] = v if path not in highs else np.fmax(highs[path], v)
        done += 1
        if progress is not None and (done % step == 0):
            progress(done, total)
    for j, dist in enumerate(camp.random):
        b = dist.bounds()
        if b is None:
            b = [lows[dist.path].tolist(), highs[dist.path].tolist()]
        values.append(b)

    def fly_check(assign: dict) -> None:
        index = tuple(assign.get(i, 0) for i in range(len(camp.axes)))
        params = dict(first)
        for j, dist in enumerate(camp.random):
            i = len(camp.axes) + j
            if i in assign:
                params[dist.path] = values[i][assign[i]]
        for c in range(len(camp.controllers)):
            camp.scenario(c, index, params, where="campaign")

    for group in groups:
        for combo in np.ndindex(*[len(values[i]) for i in group]):
            fly_check(dict(zip(group, combo)))
            done += 1
            if progress is not None and done % step == 0:
                progress(done, total)
    if progress is not None:
        progress(total, total)


@functools.cache
def metric_names() -> tuple:
    """Names of the metrics every flight records (those of :func:`fxtquad.metrics.compute_metrics`)."""
    from ..simulation import simulate

    sc = parse_scenario({"scenario": {"duration": 0.002, "dt": 0.001}, "reference": {"kind": "hover"}})
    return tuple(simulate(sc, "pid").metrics)


SHIPPED_CAMPAIGNS_DIR = "data"


def shipped_campaigns() -> list[str]:
    """Names of the campaigns that ship with the package."""
    return sorted(p.name[:-5] for p in resources.files(__package__).joinpath(SHIPPED_CAMPAIGNS_DIR).iterdir()
                  if p.name.endswith(".toml"))


def load_campaign(name_or_path: str | Path, *, check: bool = True, progress=None) -> Campaign:
    """A campaign from a shipped name (``"robustness"``) or a TOML path (at most
    :data:`~fxtquad.validation.MAX_CAMPAIGN_BYTES` bytes); ``check``, ``progress`` as
    :func:`campaign_from_data`.

    Raises
    ------
    InputError
        Unknown name, unreadable or invalid TOML, or an invalid field (one line).
    """
    text = str(name_or_path)
    try:
        exists = os.path.lexists(text)
    except (OSError, ValueError) as err:
        raise InputError(f"campaign: {text[:60]!r}: not a usable path ({err})") from None
    if text in shipped_campaigns() and not looks_like_path(text):  # a shipped name wins, as for scenarios
        raw = resources.files(__package__).joinpath(SHIPPED_CAMPAIGNS_DIR, text + ".toml").read_text(encoding="utf-8")
        base_dir = "."
    elif not exists:
        raise InputError(f"campaign: {text!r} is neither a shipped campaign ({', '.join(shipped_campaigns())}) "
                         "nor an existing file")
    else:
        raw = read_text_file(text, "campaign", MAX_CAMPAIGN_BYTES)
        base_dir = Path(text).parent
    try:
        data = tomllib.loads(raw.removeprefix("\ufeff"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"campaign: {text} is not valid TOML: {err}") from None
    except RecursionError:
        raise InputError(f"campaign: {text} is not valid TOML: nested too deeply") from None
    return campaign_from_data(data, base_dir, check=check, progress=progress)
