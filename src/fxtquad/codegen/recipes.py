"""How the exported C computes a controller's ``initial_state``: the recipes, by controller class.

A law whose :meth:`~fxtquad.control.base.Controller.initial_state` is not the zero state needs a
recipe for ``export-c``: which calls of the exported step function, from ``xc = 0``, rebuild it
(:class:`InitRecipe`). The contract (:mod:`fxtquad.control.base`) knows nothing of C; the
recipes are kept here, one per class that defines an ``initial_state`` (:data:`RECIPES`), and a
law of one's own registers its own with :func:`c_init_recipe`::

    from fxtquad.codegen.recipes import InitRecipe, c_init_recipe

    @c_init_recipe(MyLaw)
    def _my_law(ctrl):
        return InitRecipe(passes=1, from_aux=((0, 0), (1, 1)))

The tests check every recipe against the ``initial_state`` it stands for (tests/test_codegen_c.py).
"""

from __future__ import annotations

from dataclasses import dataclass

from .translate import UnsupportedError


@dataclass(frozen=True)
class InitRecipe:
    """How the exported C computes ``initial_state`` from calls of the step function (``export-c``).

    ``passes`` calls of ``step(0, x0, xc, r0, ...)`` starting from ``xc = 0``; after
    each, ``xc[i] = aux[j]`` for every ``(i, j)`` in ``from_aux``, ``xc[i] = x0[j]`` for
    every ``(i, j)`` in ``from_state``, ``xc[i] = u[j]`` for every ``(i, j)`` in ``from_u``
    and ``xc[i] += gain * dxc[i]`` for ``i`` in ``relax`` (a fixed-point pass). The default
    (no pass) is the zero state of :meth:`~fxtquad.control.base.Controller.initial_state`.
    """

    passes: int = 0
    from_aux: tuple = ()
    from_state: tuple = ()
    from_u: tuple = ()
    relax: tuple = ()
    gain: float = 0.0


#: Controller class (the one that defines ``initial_state``) -> ``recipe(ctrl) -> InitRecipe``.
RECIPES: dict = {}


def c_init_recipe(*classes):
    """Decorator: ``recipe(ctrl) -> InitRecipe`` is how the exported C rebuilds ``initial_state`` of ``classes``."""

    def register(fn):
        for cls in classes:
            RECIPES[cls] = fn
        return fn

    return register


def init_recipe(ctrl) -> InitRecipe:
    """The :class:`InitRecipe` reproducing ``ctrl.initial_state`` (checked against it by the tests).

    The recipe of the class that defines the ``initial_state`` the controller uses; none is
    needed for the contract's zero state.

    Raises
    ------
    UnsupportedError
        A controller whose ``initial_state`` comes without a recipe.
    """
    _builtin_recipes()
    for klass in type(ctrl).__mro__:
        if "initial_state" in vars(klass):
            if klass in RECIPES:
                return RECIPES[klass](ctrl)
            if getattr(klass, "__module__", "") == "fxtquad.control.base":
                return InitRecipe()
            break
    raise UnsupportedError(f"controller {ctrl.name!r}: its initial_state has no C recipe (register one for "
                           f"{klass.__qualname__} with fxtquad.codegen.recipes.c_init_recipe)")


_LOADED = []


def _builtin_recipes() -> None:
    """Register the built-in laws' recipes, once (their classes imported on first need)."""
    if _LOADED:
        return
    _LOADED.append(True)
    from ..control import crazyflie, fxt, fxt_do, fxt_sat, indi, l1se3, observer, paper, smc

    @c_init_recipe(fxt.FxtIBS, fxt_sat.FxtIBSSat)
    def _fxt(ctrl):
        """One pass: the filter's attitude states from aux (as ``initial_state``)."""
        o = ctrl.layout.filter
        return InitRecipe(passes=1, from_aux=((o, 0), (o + 2, 1)))

    @c_init_recipe(fxt_do._DoMixin)
    def _fxt_do(ctrl):
        """Three passes, as ``initial_state``: the observer on the measurement (aux does not depend on
        the filter states, u not on the lag states), the filter at the desired attitude, the lag at
        the first command."""
        o, xo, ol = ctrl.layout.filter, ctrl.layout.observer, ctrl.observer_layout
        return InitRecipe(passes=3, from_aux=((o, 0), (o + 2, 1)),
                          from_state=tuple((xo + ol.what + i, j) for i, j in enumerate(observer.RATE_INDEX)),
                          from_u=tuple((xo + ol.ubar + j, j) for j in range(4)))

    @c_init_recipe(smc.SMC)
    def _smc(ctrl):
        """One pass: the filter states from aux (as ``initial_state``)."""
        return InitRecipe(passes=1, from_aux=((0, 0), (1, 1)))

    @c_init_recipe(indi.INDI)
    def _indi(ctrl):
        """One pass with the filters at zero, then the rate filter on the measured rates and the
        motor-lag states at the first command (as ``initial_state``)."""
        S = indi.S
        return InitRecipe(passes=1, from_state=tuple((S.w + i, j) for i, j in enumerate(indi.RATE_INDEX)),
                          from_u=tuple((S.mu + j, j) for j in range(4)))

    @c_init_recipe(l1se3.L1SE3)
    def _l1se3(ctrl):
        """One pass with the predictor at zero, then the predictor on the measured velocity and rates
        and the motor-lag states at the first command (as ``initial_state``)."""
        S = l1se3.S
        return InitRecipe(passes=1, from_state=tuple((S.v + i, j) for i, j in enumerate(l1se3.Z_INDEX)),
                          from_u=tuple((S.mu + j, j) for j in range(4)))

    @c_init_recipe(paper.PaperLaw)
    def _paper(ctrl):
        """Eight fixed-point passes over the filter states (as ``initial_state``)."""
        of = paper.N_CH if ctrl.gains.integral else 0
        return InitRecipe(passes=8, relax=tuple(range(of, ctrl.state_size)), gain=ctrl.gains.filter_tau)

    @c_init_recipe(crazyflie.FirmwareController)
    def _firmware(ctrl):
        """One pass from the zero state, then ``xc += period * dxc`` on every entry (entries set from a
        log, ``initial``, have no recipe)."""
        if getattr(ctrl, "initial", None):
            raise UnsupportedError(f"controller {ctrl.name!r}: its initial state set from a log "
                                   f"({', '.join(ctrl.initial)}) has no C recipe")
        return InitRecipe(passes=1, relax=tuple(range(ctrl.state_size)), gain=ctrl._period)


__all__ = ["InitRecipe", "RECIPES", "c_init_recipe", "init_recipe"]
