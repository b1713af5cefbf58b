"""``fxtquad tune``: every controller tuned by the same procedure, at the same budget, on the same flights.

One *study* per controller (and per vehicle when the objective has ``vehicles``), all in
``DIR/study.sqlite`` (Optuna's RDB storage: optuna-dashboard opens it). A study's trial ``n``:

1. ``n = 0`` flies the controller's default gains; every later trial takes its point from a
   multivariate TPE sampler seeded by ``SeedSequence(seed, spawn_key=(n,))`` over the trials
   0 .. n-1 (sampled in memory from the stored history, so a trial's point depends only on
   the seed and the history);
2. the trial flies every training flight (:class:`~.evaluate.Evaluator`: the batch engine,
   spread over the workers), costs them (:meth:`~.objective.Objective.flight_cost`) and
   aggregates;
3. only then is the trial written, whole, in one transaction (``Study.add_trial``).

A kill at any moment therefore leaves trials 0 .. k-1 complete and nothing else; the same
command continues with trial k and ends with the same trials, bit for bit, as a run that was
never killed (no trial counted twice, none lost). One process at a time may run on a
directory (a lock file). With the same seed the same trials and the same best gains come
out, bit for bit, for any number of workers (a flight's numbers do not depend on where it
flies).

When a study has its ``budget`` trials, its best trial (lowest cost, the earliest among
equal ones: the defaults win ties) and the defaults fly the test flights; both results are
kept in the store. Outputs: ``DIR/<controller>[/<vehicle>]/gains.toml``, ``DIR/tuning.json``,
``DIR/report.html`` (:mod:`.report`).
"""

from __future__ import annotations

import fcntl
import math
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import InputError
from .evaluate import KEPT, Evaluator
from .objective import Objective
from .space import controller_space, default_point, distributions

STORE_NAME = "study.sqlite"
LOCK_NAME = ".study.lock"
#: Largest budget (trials per study).
MAX_BUDGET = 100_000
#: Files and directories of a tuning directory besides the per-controller ones.
OWN_FILES = {STORE_NAME, STORE_NAME + "-journal", STORE_NAME + "-wal", STORE_NAME + "-shm", LOCK_NAME,
             "tuning.json", "report.html"}


def study_name(controller: str, vehicle: str | None) -> str:
    """The study's name in the store: ``pid`` or ``pid@crazyflie``."""
    return controller if vehicle is None else f"{controller}@{vehicle}"


def study_dir(controller: str, vehicle: str | None, nested: bool) -> Path:
    """Where a study's gains.toml goes, relative to the tuning directory: ``<controller>``, or
    ``<controller>/<vehicle>`` when the objective has several vehicles (``nested``)."""
    return Path(controller) / vehicle if (nested and vehicle is not None) else Path(controller)


def trial_seed(seed: int, n: int) -> int:
    """The TPE sampler's seed for trial ``n``: 32 bits of ``SeedSequence(seed, spawn_key=(n,))``."""
    return int(np.random.SeedSequence(seed, spawn_key=(n,)).generate_state(1)[0])


@dataclass(frozen=True)
class Evaluation:
    """A gain set flown on a split: the aggregate cost and what it rests on."""

    cost: float
    costs: tuple
    failed: int
    violated: int
    flights: int
    steps: int
    seconds: float

    def as_dict(self) -> dict:
        """JSON-able form (stored as a trial's or a study's user attribute)."""
        return {"cost": self.cost, "costs": list(self.costs), "failed": self.failed, "violated": self.violated,
                "flights": self.flights, "steps": self.steps, "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d: dict) -> "Evaluation":
        """Inverse of :meth:`as_dict`."""
        return cls(d["cost"], tuple(d["costs"]), d["failed"], d["violated"], d["flights"], d["steps"], d["seconds"])


def survived(outcome, scenario) -> float:
    """The share of a flight flown before it failed [0..1]: ``survival_time`` over the scenario's
    duration (for a refused flight, 0)."""
    t = outcome.metrics.get("survival_time", math.nan)
    if not math.isfinite(t):
        return outcome.steps / max(1, scenario.n_steps)
    return min(1.0, max(0.0, t / scenario.scenario.duration))


def evaluate(objective: Objective, evaluator: Evaluator, controller: str, gains: dict, scenarios) -> Evaluation:
    """Fly ``gains`` on ``scenarios`` and cost them with ``objective``."""
    t0 = time.perf_counter()
    keep = tuple(dict.fromkeys(KEPT + (objective.cost,) + tuple(objective.constraints)))
    out = evaluator.fly(controller, gains, scenarios, keep)
    fc = [objective.flight_cost(r.status, r.metrics, survived(r, sc)) for r, sc in zip(out, scenarios)]
    costs = tuple(float(f.cost) for f in fc)
    return Evaluation(objective.total(costs), costs, sum(f.failed for f in fc), sum(bool(f.violated) for f in fc),
                      len(out), int(sum(r.steps for r in out)), time.perf_counter() - t0)


@dataclass
class StudyResult:
    """One finished (or unfinished) study."""

    controller: str
    vehicle: str | None
    space: dict
    trials: list  # FrozenTrial, in number order (at most the budget)
    test_default: Evaluation | None = None
    test_best: Evaluation | None = None
    best: object = None  # the best FrozenTrial
    subdir: str = ""  # where its gains.toml goes (:func:`study_dir`)

    @property
    def complete(self) -> bool:
        """Whether the study has its budget's trials and its test flights flown."""
        return self.test_best is not None


@dataclass
class TuneOutcome:
    """What :func:`tune` did."""

    objective: Objective
    budget: int
    seed: int
    studies: list = field(default_factory=list)
    trials_run: int = 0
    interrupted: bool = False
    seconds: float = 0.0
    command: str = ""
    reason: str = ""  # what stopped an interrupted run: "Ctrl-C", "SIGTERM"
    exit_status: int = 0  # what the CLI exits with: 0, or 128 + the signal

    @property
    def complete(self) -> bool:
        """Whether every study is finished."""
        return not self.interrupted and all(s.complete for s in self.studies)


def _optuna():
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def check_tune_dir(out_dir) -> Path:
    """Refuse a directory that holds files other than a tuning directory's (nothing is changed).

    Raises
    ------
    InputError
        One line.
    """
    from ..errors import check_out_dir

    check_out_dir(out_dir)
    out = Path(out_dir)
    if out.is_dir() and not (out / STORE_NAME).is_file():
        other = sorted(p.name for p in out.iterdir() if p.name not in OWN_FILES)
        if other:
            raise InputError(f"--out: {out} holds files that are not a tuning study's ({other[0]!r}); "
                             "name a new directory")
    return out


@contextmanager
def _locked(out: Path):
    out.mkdir(parents=True, exist_ok=True)
    fd = open(out / LOCK_NAME, "a+")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            raise InputError(f"--out: another fxtquad tune is running on {out}") from None
        yield
    finally:
        fd.close()


def _storage(out: Path):
    optuna = _optuna()
    url = f"sqlite:///{(out / STORE_NAME).resolve()}"
    try:
        return optuna.storages.RDBStorage(url, engine_kwargs={"connect_args": {"timeout": 60}})
    except Exception as err:  # a damaged or foreign database
        raise InputError(f"--out: {out / STORE_NAME} is not an Optuna study store ({type(err).__name__}: "
                         f"{str(err).splitlines()[0][:200]})") from None


def _open_study(storage, objective: Objective, controller: str, vehicle, seed: int, space: dict):
    """The study of (controller, vehicle), created or resumed; refuses one of another objective or seed."""
    optuna = _optuna()
    name = study_name(controller, vehicle)
    want = {"objective": objective.name, "objective_hash": objective.hash(), "seed": seed,
            "controller": controller, "vehicle": vehicle, "params": list(space)}
    names = {s.study_name for s in storage.get_all_studies()}
    if name in names:
        study = optuna.load_study(study_name=name, storage=storage)
        attrs = study.user_attrs
        for key, val in want.items():
            if attrs.get(key) != val:
                raise InputError(f"--out: the store's study {name!r} was tuned with another {key} "
                                 f"({attrs.get(key)!r}, now {val!r}); name another --out")
        bad = [t.number for t in study.get_trials(deepcopy=False) if t.state != optuna.trial.TrialState.COMPLETE]
        if bad:
            raise InputError(f"--out: the store's study {name!r} holds trial {bad[0]} that is not complete "
                             "(written by another program?)")
        return study
    study = optuna.create_study(study_name=name, storage=storage, direction="minimize")
    for key, val in {**want, "fxtquad_version": __version__}.items():
        study.set_user_attr(key, val)
    return study


def _sampler(seed: int, n: int):
    """Trial ``n``'s sampler: multivariate TPE seeded for ``n``, blind to unfinished trials (no
    constant liar), so its point depends on the seed and the finished trials alone."""
    optuna = _optuna()
    return optuna.samplers.TPESampler(seed=trial_seed(seed, n), multivariate=True, constant_liar=False)


def _history(trials, dists):
    """An in-memory study holding copies of ``trials`` (the sampler's view of the store)."""
    optuna = _optuna()
    mem = optuna.create_study(direction="minimize")
    for t in trials:
        mem.add_trial(optuna.trial.create_trial(params=t.params, distributions=dists, value=t.value))
    return mem


def gains_of(controller: str, params: dict) -> dict:
    """The complete gains table of ``controller`` with ``params`` set (what the law flies)."""
    from ..control import make_controller

    return make_controller(controller, params).gains.model_dump()


def run_study(objective: Objective, controller: str, vehicle, *, budget: int, seed: int, storage, evaluator,
              train, test, progress=None) -> tuple[StudyResult, int]:
    """Bring one study to ``budget`` trials and fly its test flights; ``(result, trials run now)``.

    A KeyboardInterrupt propagates after the last whole trial is stored.
    """
    optuna = _optuna()
    space = controller_space(controller, objective.tune_limits)
    dists = distributions(space)
    study = _open_study(storage, objective, controller, vehicle, seed, space)
    stored = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    done = len(stored)
    # the sampler's view: the stored trials, then each new one as it is told (the same trials, in
    # the same order, whether this run started at trial 0 or resumed a killed one)
    mem = _history(stored, dists)
    ran = 0
    if progress is not None:
        progress(min(done, budget))
    t0 = time.perf_counter()  # a trial's seconds run from the end of the last one's write (so they add up)
    for n in range(done, budget):
        asked = None
        if n == 0:
            params = default_point(space)
        else:
            mem.sampler = _sampler(seed, n)
            asked = mem.ask(dists)
            params = dict(asked.params)
        ev = evaluate(objective, evaluator, controller, gains_of(controller, params), train)
        attrs = {"train": ev.as_dict(), "seconds": time.perf_counter() - t0}
        if study._storage.get_n_trials(study._study_id) != n:  # the lock makes this impossible; never write twice
            raise InputError(f"--out: the store's study {study.study_name!r} changed under this run")
        study.add_trial(optuna.trial.create_trial(params=params, distributions=dists, value=ev.cost,
                                                  user_attrs=attrs))
        if asked is None:
            mem.add_trial(optuna.trial.create_trial(params=params, distributions=dists, value=ev.cost))
        else:
            mem.tell(asked, ev.cost)
        t0 = time.perf_counter()
        ran += 1
        if progress is not None:
            progress(n + 1)
    if ran:
        stored = sorted(study.get_trials(deepcopy=False), key=lambda t: t.number)
    trials = stored[:budget]
    best = min(trials, key=lambda t: (t.value, t.number))
    res = StudyResult(controller, vehicle, space, trials, best=best)
    attrs = study.user_attrs
    for key, params in (("test:default", default_point(space)), (f"test:{best.number}", best.params)):
        if key not in attrs:
            ev = evaluate(objective, evaluator, controller, gains_of(controller, params), test)
            study.set_user_attr(key, ev.as_dict())
            attrs = study.user_attrs
    res.test_default = Evaluation.from_dict(attrs["test:default"])
    res.test_best = Evaluation.from_dict(attrs[f"test:{best.number}"])
    return res, ran


def check_budget(budget) -> int:
    """The budget as an int, or a one-line error (0, negative, too large)."""
    if isinstance(budget, bool) or not isinstance(budget, int) or not 1 <= budget <= MAX_BUDGET:
        raise InputError(f"--budget: expected a number of trials in 1..{MAX_BUDGET} (got {budget!r}); trial 0 "
                         "flies the default gains")
    return budget


def select_controllers(objective: Objective, controller: str) -> tuple:
    """``--controller NAME|module:attr|all``: the objective's controllers, or one controller (its space checked)."""
    from ..control import REGISTRY
    from ..control.plugins import is_reference

    if controller == "all":
        names = objective.controllers
    else:
        if controller not in REGISTRY and not is_reference(controller):
            raise InputError(f"--controller: unknown controller {controller!r}; choose from {', '.join(REGISTRY)} "
                             "or all")
        names = (controller,)
    for n in names:
        controller_space(n, objective.tune_limits)  # an empty space fails now
    return tuple(names)


def select_vehicles(objective: Objective, vehicle: str | None) -> tuple:
    """``--vehicle NAME``: one of the objective's vehicles (default: all of them)."""
    if vehicle is None:
        return objective.vehicles
    if vehicle not in objective.vehicles:
        raise InputError(f"--vehicle: {vehicle!r} is not a vehicle of objective {objective.name!r} "
                         f"({', '.join(v for v in objective.vehicles if v) or 'it has none'})")
    return (vehicle,)


def tune(objective: Objective, controllers, out_dir, *, budget: int, seed: int = 0, workers: int | None = None,
         dask: str | None = None, vehicles=None, progress=None, command: str = "", write: bool = True) -> TuneOutcome:
    """Tune ``controllers`` on ``objective``; resume whatever ``out_dir`` already holds.

    Parameters
    ----------
    objective : Objective
    controllers : sequence of str
        Registry names (:func:`select_controllers`).
    out_dir : str or Path
        The tuning directory (created): ``study.sqlite`` and the outputs.
    budget : int
        Trials per study, trial 0 (the defaults) included.
    seed : int
        Root of every sampler seed.
    workers, dask
        Where flights fly (:class:`~.evaluate.Evaluator`).
    vehicles : sequence, optional
        The objective's vehicles to tune for (default: all).
    progress : callable, optional
        ``progress(done, total, label)`` after each trial (over every study).
    command : str
        Recorded in the outputs.
    write : bool
        Write gains.toml, tuning.json and report.html at the end.

    Returns
    -------
    TuneOutcome
        Ctrl-C or SIGTERM (inside this call SIGTERM is a KeyboardInterrupt, :mod:`fxtquad.lifeline`)
        stops after the last whole trial (``interrupted=True``, ``reason``); it is not re-raised.
        Worker processes never outlive this call, however it ends.
    """
    from ..scenario.config import MAX_SEED

    t_start = time.perf_counter()
    budget = check_budget(budget)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise InputError(f"--seed: expected an integer in 0..2^63-1 (got {seed!r})")
    vehicles = tuple(vehicles) if vehicles is not None else objective.vehicles
    for c in controllers:
        controller_space(c, objective.tune_limits)
    out = check_tune_dir(out_dir)
    outcome = TuneOutcome(objective, budget, seed, command=command)
    jobs = [(c, v) for v in vehicles for c in controllers]
    total = budget * len(jobs)
    from concurrent.futures.process import BrokenProcessPool

    from ..lifeline import exit_status, signal_name, terminate_as_interrupt

    with _locked(out), terminate_as_interrupt(), Evaluator(workers, dask) as ev:
        storage = _storage(out)
        try:
            for i, (c, v) in enumerate(jobs):
                label = f"{objective.name}: {study_name(c, v)}"

                def step(done, i=i, label=label):
                    if progress is not None:
                        progress(i * budget + done, total, label)

                res, ran = run_study(objective, c, v, budget=budget, seed=seed, storage=storage, evaluator=ev,
                                     train=objective.train.flights(v), test=objective.test.flights(v),
                                     progress=step)
                res.subdir = str(study_dir(c, v, len(objective.vehicles) > 1))
                outcome.studies.append(res)
                outcome.trials_run += ran
        except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM (fxtquad.lifeline): the last whole trial is stored
            outcome.interrupted = True
            outcome.reason, outcome.exit_status = signal_name(err), exit_status(err)
        except BrokenProcessPool:  # a worker was killed (the OOM killer, kill -9): the trials stored are kept
            outcome.interrupted = True
            outcome.reason, outcome.exit_status = "a worker process died (killed by a signal or out of memory)", 1
        finally:
            storage.remove_session()
            storage.engine.dispose()
    outcome.seconds = time.perf_counter() - t_start
    if write and outcome.studies:
        from .report import write_outputs

        write_outputs(out, outcome)
    return outcome


__all__ = ["Evaluation", "StudyResult", "TuneOutcome", "check_budget", "check_tune_dir", "evaluate", "gains_of",
           "run_study", "select_controllers", "select_vehicles", "study_dir", "study_name", "trial_seed", "tune"]
