"""The controller contract, run on any controller: what ``fxtquad check-controller`` prints.

(It flies the controller, so it lives above :mod:`fxtquad.control` and :mod:`fxtquad.simulation`;
``fxtquad.check_controller`` is this module's function.)

Every built-in passes these checks (tests/test_controller_contract.py runs them through
:func:`check_controller`, the very function the command calls); a controller of one's own
should too. The rules are those of :mod:`fxtquad.control.base`:

``state``      the declared state is consistent: ``initial_state`` has ``state_size`` entries,
               the state names are distinct, ``compute`` returns ``u`` (4,), ``dxc``
               (``state_size``,) and ``aux`` (``aux_size``,).
``finite``     outputs are finite for every finite input, including errors of exactly zero
               (``cases`` random states and references spanning zero, 1e-300, 1e-12, 1e-3, 1
               and 100 m of error, case 0 all zeros).
``memory``     all memory is the declared state: the same inputs give the same outputs
               (bit for bit) whatever was computed in between, and ``compute`` does not
               change its inputs.
``set-point``  exactly on a hover set-point with the initial controller state the law
               commands hover thrust ``m g``, no moments and no state change.
``twin``       the compiled and the Python twin agree: a kernel against its own Python
               source (``kernel.py_func``) on the first cases (1e-9 relative); a law written
               in Python flown by the compiled loop against the uncompiled engine.
``hover``      the shipped ``hover`` scenario is flown to completion with zero error.
``spiral``     the shipped ``spiral`` is flown to completion (a law in :data:`MAY_DIVERGE`: to
               a status).

A failed check reports its first counter-example in one line. A law that raises fails the
check it raised in, with the exception as the counter-example; in a flight it ends the flight
with status ``controller-error``, which fails the flight's check even for a law that
``may_diverge``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .control.base import Controller, KernelController
from .errors import InputError, one_line

#: Random cases of the ``finite`` check (and the seed they are drawn from).
CASES = 10_000
SEED = 12345
#: Cases of the ``twin`` check of a kernel, and its tolerances (relative, absolute).
TWIN_CASES = 1_000
TWIN_RTOL = 1e-9
TWIN_ATOL = 1e-12
#: Length of the twin flight of a law written in Python [s] (the uncompiled engine is slow).
TWIN_FLIGHT = 1.0
#: Relative tolerance of the hover thrust against m g.
HOVER_RTOL = 1e-12


@dataclass(frozen=True)
class Check:
    """One rule of the contract and its outcome.

    Attributes
    ----------
    name : str
        Short name (``"finite"``, ...; module docstring).
    rule : str
        What was checked.
    passed : bool
    detail : str
        The first counter-example when failed; what was covered when passed.
    """

    name: str
    rule: str
    passed: bool
    detail: str = ""


@dataclass(frozen=True)
class ContractReport:
    """What :func:`check_controller` found.

    Attributes
    ----------
    controller : str
        The name it was asked for.
    source : str
        Where that controller comes from.
    checks : tuple of Check
    """

    controller: str
    source: str
    checks: tuple

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return all(c.passed for c in self.checks)

    @property
    def failed(self) -> list:
        """The checks that failed."""
        return [c for c in self.checks if not c.passed]

    def lines(self) -> list[str]:
        """The report as ``fxtquad check-controller`` prints it: one line per check, then the verdict."""
        out = [f"controller {self.controller} ({self.source})"]
        for c in self.checks:
            out.append(one_line(f"{'pass' if c.passed else 'FAIL'}  {c.name}: {c.rule}"
                                + (f" -- {c.detail}" if c.detail else "")))
        n = sum(c.passed for c in self.checks)
        out.append(f"{n} of {len(self.checks)} checks passed" + ("" if self.ok else
                                                                   f"; failed: {', '.join(c.name for c in self.failed)}"))
        return out

    def text(self) -> str:
        """:meth:`lines` joined."""
        return "\n".join(self.lines())


def _fmt(a) -> str:
    a = np.atleast_1d(np.asarray(a, dtype=float))
    return "[" + ", ".join(f"{v:.6g}" for v in a) + "]"


def _case(i, t, x, xc, r, u=None, dxc=None, aux=None) -> str:
    s = f"case {i}: t = {t:g}, x = {_fmt(x)}, xc = {_fmt(xc)}, r = {_fmt(r)}"
    if u is not None:
        s += f" -> u = {_fmt(u)}, dxc = {_fmt(dxc)}, aux = {_fmt(aux)}"
    return s


def _raised(err: BaseException) -> str:
    return f"raised {type(err).__name__}: {err}"


def random_cases(rng: np.random.Generator, n: int):
    """States and references spanning tiny, zero, ordinary and large errors: ``(x (n, 12), r (n, 18))``.

    ``x`` is the eq. 7 state, ``r`` the reference (:mod:`fxtquad.reference.base`); for the
    scales 0, 1e-300 and 1e-12 the reference is centred on the origin so that every error is
    exactly +-scale.
    """
    from .plant.quadrotor import DPHI, DPSI, DTHETA, DX, DY, DZ, PHI, PSI, THETA, X, Y, Z
    from .reference.base import REF_SIZE

    x = np.zeros((n, 12))
    r = np.zeros((n, REF_SIZE))
    scale = rng.choice([0.0, 1e-300, 1e-12, 1e-3, 1.0, 100.0], size=(n, 1))
    ang_scale = np.minimum(scale, 1.5)
    r[:, 0:3] = rng.uniform(-50, 50, (n, 3))
    r[:, 3:6] = rng.uniform(-5, 5, (n, 3))
    r[:, 6:9] = rng.uniform(-3, 3, (n, 3))
    r[:, 9:15] = rng.uniform(-1, 1, (n, 6))
    r[:, 15] = rng.uniform(-np.pi, np.pi, n)
    r[:, 16:18] = rng.uniform(-0.5, 0.5, (n, 2))
    tiny = scale[:, 0] <= 1e-12
    r[tiny, 0:15] = 0.0
    r[tiny, 15:18] = 0.0
    sign = rng.choice([-1.0, 1.0], size=(n, 12))
    for j, i in enumerate((X, Y, Z, DX, DY, DZ)):
        x[:, i] = r[:, j] - sign[:, j] * scale[:, 0]
    x[:, PHI] = sign[:, 6] * ang_scale[:, 0] * rng.uniform(0, 1, n)
    x[:, THETA] = sign[:, 7] * ang_scale[:, 0] * rng.uniform(0, 1, n)
    x[:, PSI] = r[:, 15] - sign[:, 8] * ang_scale[:, 0]
    x[:, DPHI] = sign[:, 9] * np.minimum(scale[:, 0], 5.0)
    x[:, DTHETA] = sign[:, 10] * np.minimum(scale[:, 0], 5.0)
    x[:, DPSI] = sign[:, 11] * np.minimum(scale[:, 0], 5.0)
    return x, r


class _Evaluator:
    """One controller's law on arrays: the compiled kernel for a kernel controller, else ``compute``."""

    def __init__(self, ctrl: Controller, vehicle):
        self.ctrl = ctrl
        self.vehicle = vehicle
        self.kernel = isinstance(ctrl, KernelController)
        self.g = ctrl.params(vehicle) if self.kernel else None

    def __call__(self, t, x, xc, r, python: bool = False):
        c = self.ctrl
        if not self.kernel:
            u, dxc, aux = c.compute(t, x, xc, r, self.vehicle)
            return np.asarray(u, float), np.asarray(dxc, float), np.asarray(aux, float)
        u = np.zeros(4)
        dxc = np.zeros(c.state_size)
        aux = np.zeros(c.aux_size)
        fn = c.kernel.py_func if python else c.kernel
        fn(float(t), x, xc, r, self.g, u, dxc, aux)
        return u, dxc, aux


def with_measurements(ctrl, x, g: float, rng=None):
    """``x`` (12,) or (n, 12) with the plant measurements ``ctrl`` reads appended (contract rule 5).

    The only plant measurement is the specific force (``ax, ay, az``, body axes [m/s^2]):
    hover's ``(0, 0, g)``, plus with ``rng`` random offsets of up to 30 m/s^2 per axis, on the
    scales 0, 1e-12 and 1.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    extra = np.zeros((len(x), len(ctrl.measured)))
    if ctrl.measured:
        if tuple(ctrl.measured) != ("ax", "ay", "az"):
            raise ValueError(f"controller {ctrl.name!r}: measures {ctrl.measured}, the plants measure ax, ay, az")
        extra[:, 2] = g
        if rng is not None:
            extra += rng.uniform(-30, 30, extra.shape) * rng.choice([0.0, 1e-12, 1.0], size=(len(x), 1))
    out = np.concatenate([x, extra], axis=1)
    return out if out.shape[0] > 1 else out[0]


def _at_rest(ctrl, ev, vehicle):
    """``(x, r, xc0, (u, dxc, aux))`` on the origin's hover set-point with the initial controller state."""
    x = with_measurements(ctrl, np.zeros(12), vehicle.g)
    r = np.zeros(18)
    xc0 = np.asarray(ctrl.initial_state(x.copy(), r.copy(), vehicle), dtype=float)
    return x, r, xc0, ev(0.0, x, xc0, r) if xc0.shape == (ctrl.state_size,) else None


def _check_state(ctrl, ev, vehicle) -> Check:
    rule = "initial_state, state_names and the shapes compute returns agree"
    names = tuple(ctrl.state_names)
    try:
        _, _, xc0, out = _at_rest(ctrl, ev, vehicle)
        if out is None:
            return Check("state", rule, False, f"initial_state has shape {xc0.shape}, expected ({ctrl.state_size},)")
        if len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
            return Check("state", rule, False, f"state_names must be distinct non-empty strings: {names}")
        u, dxc, aux = out
    except Exception as err:  # noqa: BLE001
        return Check("state", rule, False, _raised(err))
    for what, arr, shape in (("u", u, (4,)), ("dxc", dxc, (ctrl.state_size,)), ("aux", aux, (ctrl.aux_size,))):
        if arr.shape != shape:
            return Check("state", rule, False, f"{what} has shape {arr.shape}, expected {shape}")
    return Check("state", rule, True, f"{ctrl.state_size} declared states" + (f" ({', '.join(names)})" if names else ""))


def _draw(ctrl, cases: int, seed: int, g: float = 9.81):
    """The cases of ``finite`` (and ``memory``, ``twin``): x, r and the controller states, case 0 all zeros."""
    rng = np.random.default_rng(seed)
    xs, rs = random_cases(rng, cases)
    xs[0] = 0.0
    rs[0] = 0.0  # every error exactly zero
    if ctrl.measured:
        xs = with_measurements(ctrl, xs, g, rng)
        xs[0, 12:] = 0.0
        xs[0, 14] = g  # hover's specific force
    xcs = np.empty((cases, ctrl.state_size))
    for i in range(cases):
        xcs[i] = rng.uniform(-1, 1, ctrl.state_size) * rng.choice([0.0, 1e-300, 1e-12, 1.0])
    return xs, rs, xcs


def _check_finite(ev, xs, rs, xcs) -> Check:
    rule = f"finite outputs on {len(xs)} random states (case 0: every error exactly zero)"
    i = 0
    try:
        for i in range(len(xs)):
            u, dxc, aux = ev(0.0, xs[i], xcs[i], rs[i])
            if not (np.all(np.isfinite(u)) and np.all(np.isfinite(dxc)) and np.all(np.isfinite(aux))):
                return Check("finite", rule, False, _case(i, 0.0, xs[i], xcs[i], rs[i], u, dxc, aux))
    except Exception as err:  # noqa: BLE001
        return Check("finite", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])} {_raised(err)}")
    return Check("finite", rule, True)


def _check_memory(ev, xs, rs, xcs, n: int = 50) -> Check:
    rule = "the same inputs give the same outputs whatever came between, and compute leaves its inputs alone"
    n = min(n, len(xs))
    i = 0
    try:
        first = [ev(0.0, xs[i].copy(), xcs[i].copy(), rs[i].copy()) for i in range(n)]
        for i in range(n):
            x, xc, r = xs[i].copy(), xcs[i].copy(), rs[i].copy()
            again = ev(0.0, x, xc, r)
            if not all(np.array_equal(a, b, equal_nan=True) for a, b in zip(first[i], again)):
                return Check("memory", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])}: first u = "
                             f"{_fmt(first[i][0])}, after {n} other calls u = {_fmt(again[0])}")
            for what, a, b in (("x", x, xs[i]), ("xc", xc, xcs[i]), ("r", r, rs[i])):
                if not np.array_equal(a, b, equal_nan=True):
                    return Check("memory", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])}: compute changed "
                                 f"its input {what} to {_fmt(a)}")
    except Exception as err:  # noqa: BLE001
        return Check("memory", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])} {_raised(err)}")
    return Check("memory", rule, True, f"{n} cases evaluated twice")


def _check_set_point(ctrl, ev, vehicle) -> Check:
    rule = "on a hover set-point with zero error: u = (m g, 0, 0, 0) and dxc = 0"
    try:
        x, r, xc0, (u, dxc, aux) = _at_rest(ctrl, ev, vehicle)
    except Exception as err:  # noqa: BLE001
        return Check("set-point", rule, False, _raised(err))
    mg = vehicle.m * vehicle.g
    ok = abs(u[0] - mg) <= HOVER_RTOL * mg and np.all(u[1:] == 0.0) and np.all(dxc == 0.0)
    return Check("set-point", rule, bool(ok), "" if ok else f"m g = {mg:.12g}: {_case(0, 0.0, x, xc0, r, u, dxc, aux)}")


def _check_twin(ctrl, ev, xs, rs, xcs, sc_short) -> Check:
    if isinstance(ctrl, KernelController):
        n = min(TWIN_CASES, len(xs))
        rule = f"the compiled kernel and its Python source agree on {n} cases (rtol {TWIN_RTOL:g})"
        i = 0
        try:
            for i in range(n):
                a = ev(0.0, xs[i], xcs[i], rs[i])
                if not all(np.all(np.isfinite(v)) for v in a):
                    continue  # the finite check reports these
                b = ev(0.0, xs[i], xcs[i], rs[i], python=True)
                for what, p, q in zip(("u", "dxc", "aux"), a, b):
                    if not np.allclose(p, q, rtol=TWIN_RTOL, atol=TWIN_ATOL):
                        return Check("twin", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])}: compiled "
                                     f"{what} = {_fmt(p)}, Python {what} = {_fmt(q)}")
        except Exception as err:  # noqa: BLE001
            return Check("twin", rule, False, f"{_case(i, 0.0, xs[i], xcs[i], rs[i])} {_raised(err)}")
        return Check("twin", rule, True)
    from .simulation import simulate

    rule = f"flown by the compiled loop and by the uncompiled engine ({TWIN_FLIGHT:g} s spiral) the flights agree"
    try:
        a = simulate(sc_short, ctrl)
        b = simulate(sc_short, ctrl, python=True)
    except Exception as err:  # noqa: BLE001
        return Check("twin", rule, False, _raised(err))
    if a.states.shape != b.states.shape or a.status != b.status:
        return Check("twin", rule, False, f"compiled loop: {a.message}; uncompiled: {b.message}")
    for what, p, q in (("state", a.states, b.states), ("input", a.inputs, b.inputs)):
        if not np.allclose(p, q, rtol=1e-12, atol=1e-12, equal_nan=True):
            k = int(np.argmax(np.any(~np.isclose(p, q, rtol=1e-12, atol=1e-12, equal_nan=True), axis=1)))
            return Check("twin", rule, False, f"t = {a.t[k]:g} s: compiled {what} {_fmt(p[k])}, uncompiled {_fmt(q[k])}")
    return Check("twin", rule, True)


#: Laws whose flights may leave the envelope (the paper's law as printed, and as evidently meant:
#: errata E8-E16): their ``spiral`` check asks for a status, not a completed flight.
MAY_DIVERGE = frozenset({"paper-literal", "paper-intended"})


def _check_flight(ctrl, scenario: str, exact: bool) -> Check:
    from .simulation import Status, simulate

    may = ctrl.name in MAY_DIVERGE
    rule = (f"the shipped {scenario!r} scenario completes with zero error" if exact else
            f"the shipped {scenario!r} scenario " + ("ends with a status (the law may diverge)" if may
                                                     else "completes"))
    try:
        res = simulate(scenario, ctrl)
    except Exception as err:  # noqa: BLE001
        return Check(scenario, rule, False, _raised(err))
    status = res.status.value
    if exact:
        if status != "completed":
            return Check(scenario, rule, False, f"{status}: {res.message}")
        m = res.metrics
        off = {ax: m[f"{ax}_max"] for ax in ("x", "y", "z", "yaw") if m[f"{ax}_max"] != 0.0}
        if off:
            return Check(scenario, rule, False, "largest errors: " + ", ".join(f"{k} {v:.3g}" for k, v in off.items()))
        return Check(scenario, rule, True, res.message)
    # a law that may diverge may end with any status but its own failure (it raised)
    ok = status == "completed" or (may and status != Status.CONTROLLER_ERROR.value)
    return Check(scenario, rule, ok, f"{status}: {res.message}")


def _source(spec) -> str:
    from .control.plugins import REGISTRY, is_reference

    if isinstance(spec, Controller):
        return f"{type(spec).__module__}:{type(spec).__qualname__}"
    if is_reference(spec):
        return "reference " + spec
    return REGISTRY.source(spec)


def check_controller(controller, *, cases: int = CASES, seed: int = SEED, vehicle=None,
                     flights: bool = True) -> ContractReport:
    """Run a controller through the contract (module docstring); the first counter-example of each failure.

    Parameters
    ----------
    controller : str or Controller
        A registered name, a ``"module:attr"`` reference, or a controller object.
    cases : int
        Random cases of the ``finite`` check.
    seed : int
        Seed of the random cases.
    vehicle : Vehicle, optional
        The nominal model the law is evaluated with (default: the paper's, Table 1).
    flights : bool
        Also fly ``twin`` (for a law written in Python), ``hover`` and ``spiral``.

    Returns
    -------
    ContractReport

    Raises
    ------
    InputError
        The name does not resolve to a controller.
    """
    from .control.plugins import make_controller
    from .plant.vehicle import PAPER

    if isinstance(controller, Controller):
        ctrl, label = controller, controller.name
    else:
        ctrl, label = make_controller(str(controller)), str(controller)
    if not isinstance(ctrl, Controller):
        raise InputError(f"controller: {controller!r} is not a fxtquad Controller")
    if isinstance(cases, bool) or not isinstance(cases, int) or cases < 1:
        raise InputError(f"--cases: expected a positive integer (got {cases!r})")
    vehicle = vehicle if vehicle is not None else PAPER
    ev = _Evaluator(ctrl, vehicle)
    checks = []
    with np.errstate(all="ignore"):
        checks.append(_check_state(ctrl, ev, vehicle))
        xs, rs, xcs = _draw(ctrl, cases, seed, vehicle.g)
        if checks[0].passed:
            checks.append(_check_finite(ev, xs, rs, xcs))
            checks.append(_check_memory(ev, xs, rs, xcs))
            checks.append(_check_set_point(ctrl, ev, vehicle))
            if flights or isinstance(ctrl, KernelController):
                from .scenario import load_scenario

                short = load_scenario("spiral").with_changes(scenario={"duration": TWIN_FLIGHT})
                checks.append(_check_twin(ctrl, ev, xs, rs, xcs, short))
            if flights:
                checks.append(_check_flight(ctrl, "hover", exact=True))
                checks.append(_check_flight(ctrl, "spiral", exact=False))
    return ContractReport(label, _source(controller), tuple(checks))


__all__ = ["CASES", "Check", "ContractReport", "SEED", "check_controller", "random_cases"]
