"""The fixed-time laws with a disturbance observer: ``-do`` (smooth ESO) and ``-fxo`` (fixed-time).

``fxt-ibs-do``, ``fxt-ibs-sat-do``: each base law (:func:`fxtquad.control.fxt.fxt_law`,
:func:`fxtquad.control.fxt_sat.fxt_sat_law`) with the smooth extended state observer of
:mod:`.observer`; ``fxt-ibs-fxo``, ``fxt-ibs-sat-fxo``: the same with the fixed-time
observer of :mod:`.fxo` (exact estimate of a constant disturbance after a bound that does
not depend on the initial estimation error). The estimate of the lumped disturbance of every channel is
subtracted from that channel's virtual control, ``a_cmd = a - D_hat/m`` for x, y, z (before
the inverse solution) and ``M_cmd = J v - D_hat`` for roll, pitch, yaw (before the moment
inputs, and for ``-sat-do`` before the allocation). The observer reads the measured state
and the input the law finally commands (after allocation), lagged by the nominal motor lag.

Controller state: the base law's (6 integrals, 4 command-filter states), then the
observer's (22 for the ESO, :data:`fxtquad.control.observer.STATE_NAMES`; 16 for the
fixed-time one, :data:`fxtquad.control.fxo.STATE_NAMES`): one declared layout each
(:func:`fxtquad.control.fxt.state_layout`). ``dhat_*`` are among them and are logged with
every run (``SimulationResult.signals``, ``timeseries.csv``).

The ``-fxo`` kernels subtract the estimate corrected with the current measurement
(:func:`~fxtquad.control.fxo.fxo_correct`), then feed the observer the command
(:func:`~fxtquad.control.fxo.fxo_predict`); their implicit step needs the control period,
which a flight passes in (:meth:`FxtIBSFxo.with_period`).

The kernels are compositions of helpers that the plain laws call too (the base law with
nothing subtracted is the plain kernel), so the C export translates the same lines.
"""

from __future__ import annotations

import copy

import numpy as np

from .._jit import jit_controller
from ._common import MODEL_SIZE
from .fxt import FxtGains, FxtIBS, G, fxt_law, state_layout
from .fxt_sat import D, OFF, FxtIBSSat, FxtSatGains, fxt_sat_law
from .fxt_sat import G as GS
from .fxo import FD, SF, STATE_NAMES as FXO_STATES, FxoGains, fxo_correct, fxo_gains_of, fxo_initial_state, \
    fxo_predict, fxo_vector
from .observer import IM, OD, S, STATE_NAMES as OBS_STATES, ObserverGains, eso_update, observer_gains_of, \
    observer_initial_state, observer_vector

#: Offset of the observer's parameter block in fxt-ibs-do's and fxt-ibs-sat-do's parameters.
PO = MODEL_SIZE + len(G)
PO_SAT = OFF + D.size
#: State layouts of the ``-do`` laws: the base law's, then the observer's block ``observer``
#: (``DO_BS``: without the integrals, for gains with ``integral`` false).
DO_IBS, _ = state_layout(True, ("observer", OBS_STATES), name="FxtDoStates")
DO_BS, _ = state_layout(False, ("observer", OBS_STATES), name="FxtDoBsStates")
#: The same for the ``-fxo`` laws (the fixed-time observer's block).
FXO_IBS, _ = state_layout(True, ("observer", FXO_STATES), name="FxtFxoStates")
FXO_BS, _ = state_layout(False, ("observer", FXO_STATES), name="FxtFxoBsStates")


class FxtDoGains(FxtGains, ObserverGains):
    """Gains of fxt-ibs-do: those of :class:`~fxtquad.control.fxt.FxtGains` and of
    :class:`~fxtquad.control.observer.ObserverGains` (defaults defined there)."""


class FxtSatDoGains(FxtSatGains, ObserverGains):
    """Gains of fxt-ibs-sat-do: :class:`~fxtquad.control.fxt_sat.FxtSatGains` and
    :class:`~fxtquad.control.observer.ObserverGains` (defaults defined there)."""


class FxtFxoGains(FxtGains, FxoGains):
    """Gains of fxt-ibs-fxo: :class:`~fxtquad.control.fxt.FxtGains` and
    :class:`~fxtquad.control.fxo.FxoGains` (defaults defined there)."""


class FxtSatFxoGains(FxtSatGains, FxoGains):
    """Gains of fxt-ibs-sat-fxo: :class:`~fxtquad.control.fxt_sat.FxtSatGains` and
    :class:`~fxtquad.control.fxo.FxoGains` (defaults defined there)."""


def _host_part(gains, host_cls):
    return host_cls.model_construct(**{k: getattr(gains, k) for k in host_cls.model_fields})  # validated already


@jit_controller
def fxt_do_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs-do (module docstring): fxt-ibs with the observer's estimate subtracted."""
    xo = DO_IBS.observer if g[G.integral] > 0.5 else DO_BS.observer
    od = xo + S.dhat
    im = g[PO + OD.model + IM.inv_m]
    fxt_law(x, xc, r, g, xc[od] * im, xc[od + 1] * im, xc[od + 2] * im, xc[od + 3], xc[od + 4], xc[od + 5],
            u, dxc, aux)
    eso_update(x, xc, g, PO, xo, u, dxc)


@jit_controller
def fxt_sat_do_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs-sat-do (module docstring): fxt-ibs-sat with the observer's estimate subtracted."""
    xo = DO_IBS.observer if g[GS.integral] > 0.5 else DO_BS.observer
    od = xo + S.dhat
    im = g[PO_SAT + OD.model + IM.inv_m]
    fxt_sat_law(x, xc, r, g, xc[od] * im, xc[od + 1] * im, xc[od + 2] * im, xc[od + 3], xc[od + 4], xc[od + 5],
                u, dxc, aux)
    eso_update(x, xc, g, PO_SAT, xo, u, dxc)


@jit_controller
def fxt_fxo_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs-fxo (module docstring): fxt-ibs with the fixed-time observer's corrected estimate subtracted."""
    xo = FXO_IBS.observer if g[G.integral] > 0.5 else FXO_BS.observer
    fx, fy, fz, mx, my, mz = fxo_correct(x, xc, g, PO, xo, dxc)
    im = g[PO + FD.model + IM.inv_m]
    fxt_law(x, xc, r, g, fx * im, fy * im, fz * im, mx, my, mz, u, dxc, aux)
    fxo_predict(x, xc, g, PO, xo, u, dxc)


@jit_controller
def fxt_sat_fxo_kernel(t, x, xc, r, g, u, dxc, aux):
    """fxt-ibs-sat-fxo (module docstring): fxt-ibs-sat with the fixed-time observer's estimate subtracted."""
    xo = FXO_IBS.observer if g[GS.integral] > 0.5 else FXO_BS.observer
    fx, fy, fz, mx, my, mz = fxo_correct(x, xc, g, PO_SAT, xo, dxc)
    im = g[PO_SAT + FD.model + IM.inv_m]
    fxt_sat_law(x, xc, r, g, fx * im, fy * im, fz * im, mx, my, mz, u, dxc, aux)
    fxo_predict(x, xc, g, PO_SAT, xo, u, dxc)


def _eso_vector(gains, vehicle, clip):
    return observer_vector(observer_gains_of(gains), vehicle, clip)


def _fxo_vector(gains, vehicle, clip):
    return fxo_vector(fxo_gains_of(gains), vehicle, clip)


class _DoMixin:
    """State names, parameters and initial state shared by the controllers with an observer.

    A law is ``class L(_DoMixin, BaseLaw)``: its parameters are the base law's (packed by
    ``BaseLaw.params`` from the base law's part of the gains), then the observer's block.
    """


    #: Whether the observer clips the command to the nominal motors' limits (a base law that does
    #: not allocate: the motors cut what it commands); the -sat laws allocate, their commands fit.
    _clip_input = False
    #: The observer: its state names, offsets within them (``what``, ``ubar``), parameter
    #: block ``(gains, vehicle, clip) -> array`` and initial state ``(x0, u0) -> array``.
    observer_states = OBS_STATES
    observer_layout = S
    _observer_vector = staticmethod(_eso_vector)
    _observer_initial = staticmethod(observer_initial_state)

    def __init__(self, gains=None):
        self.gains = self.make_gains(gains).model_copy(update={"integral": self._integral})
        self.layout, self.state_names = state_layout(self._integral, ("observer", self.observer_states))

    @classmethod
    def _base_law(cls):
        """The base law's class: the first in the MRO past the observer mixins."""
        return next(c for c in cls.__mro__ if not issubclass(c, _DoMixin) and "gains_class" in vars(c))

    def params(self, vehicle) -> np.ndarray:
        """Packed parameters: the base law's, then the observer block (``OD`` or ``FD``)."""
        base = self._base_law()
        host = copy.copy(self)
        host.gains = _host_part(self.gains, base.gains_class)
        observer = self._observer_vector(self.gains, vehicle, self._clip_input)
        return np.concatenate([base.params(host, vehicle), observer])

    def initial_state(self, x0, r0, vehicle):
        """Base law's start (integrators 0, filter at the desired attitude); observer on the
        measured rates with no disturbance and its input model at the first command."""
        xc = np.zeros(self.state_size)
        xc[self.layout.observer:] = self._observer_initial(x0, np.zeros(4))  # on the measurement: no estimate
        _, _, aux = self.compute(0.0, x0, xc, r0, vehicle)
        xc[self.layout.filter] = aux[0]
        xc[self.layout.filter + 2] = aux[1]
        u, _, _ = self.compute(0.0, x0, xc, r0, vehicle)
        xc[self.layout.observer:] = self._observer_initial(x0, u)
        return xc


class _FxoMixin(_DoMixin):
    """The fixed-time observer (:mod:`.fxo`) in place of the ESO; its step needs the control period."""

    observer_states = FXO_STATES
    observer_layout = SF
    _observer_vector = staticmethod(_fxo_vector)
    _observer_initial = staticmethod(fxo_initial_state)

    @property
    def period(self) -> float:
        """The control period [s] the observer's implicit step is built for (``gains.fxo_period``)."""
        return self.gains.fxo_period

    def with_period(self, period: float):
        """This law built for a flight that updates it every ``period`` [s].

        A copy with ``fxo_period = period`` unless the gains give it; a given one that
        differs is refused (the implicit step would not be the flight's).

        Raises
        ------
        InputError
            ``gains.fxo_period`` was given and differs from ``period``.
        """
        return self._with_period_gain("fxo_period", period)


class FxtIBSDo(_DoMixin, FxtIBS):
    """``fxt-ibs-do``: :class:`~fxtquad.control.fxt.FxtIBS` with the disturbance observer.

    Parameters
    ----------
    gains : FxtDoGains, optional
    """

    name = "fxt-ibs-do"
    kernel = staticmethod(fxt_do_kernel)
    gains_class = FxtDoGains
    _clip_input = True


class FxtIBSSatDo(_DoMixin, FxtIBSSat):
    """``fxt-ibs-sat-do``: :class:`~fxtquad.control.fxt_sat.FxtIBSSat` with the disturbance observer.

    Parameters
    ----------
    gains : FxtSatDoGains, optional
    """

    name = "fxt-ibs-sat-do"
    kernel = staticmethod(fxt_sat_do_kernel)
    gains_class = FxtSatDoGains


class FxtIBSFxo(_FxoMixin, FxtIBS):
    """``fxt-ibs-fxo``: :class:`~fxtquad.control.fxt.FxtIBS` with the fixed-time disturbance observer.

    Parameters
    ----------
    gains : FxtFxoGains, optional
    """

    name = "fxt-ibs-fxo"
    kernel = staticmethod(fxt_fxo_kernel)
    gains_class = FxtFxoGains
    _clip_input = True


class FxtIBSSatFxo(_FxoMixin, FxtIBSSat):
    """``fxt-ibs-sat-fxo``: :class:`~fxtquad.control.fxt_sat.FxtIBSSat` with the fixed-time observer.

    Parameters
    ----------
    gains : FxtSatFxoGains, optional
    """

    name = "fxt-ibs-sat-fxo"
    kernel = staticmethod(fxt_sat_fxo_kernel)
    gains_class = FxtSatFxoGains
