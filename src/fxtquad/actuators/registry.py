"""Which actuator a scenario flies: ``[actuators] model`` -> the builder of its block.

Every builder has the signature ``build(actuators, arm, u0, dt) -> Block`` (``actuators`` the
flown vehicle's :class:`~.motors.Actuators`, ``arm`` the eq. 5 arm l [m], ``u0`` the
controller's first command (4,), ``dt`` the step [s]) and returns a block of the actuator
signature (:data:`fxtquad.blocks.ACTUATOR_SIG`) whose signals include the actual motor forces
``f1..f4`` [N] (the metrics read them) and, if it has them, the commands ``f1_cmd..f4_cmd``.
What a builder can do beyond that it declares as capabilities (:meth:`~fxtquad.blocks.Registry.can`):

``"delay"``
    it applies ``[actuators] delay``; a scenario with a delay is refused for a model without it;
``"faults"``
    it takes ``faults=`` (a :class:`~.motors.Faults`, passed only when the scenario has
    ``[faults]``) and applies them; a scenario with faults is refused for a model without it.

The wiring (:func:`fxtquad.simulation.flight.wire`) looks the name up here.
"""

from __future__ import annotations

from ..blocks import Registry, builder_of
from .motors import actuator_block

#: Actuator models by name; an installed package adds its own under the entry-point group
#: ``fxtquad.actuators`` (a builder: a function, or a class or instance with a ``build`` method).
ACTUATORS = Registry("actuators.model", "actuator model", group="fxtquad.actuators",
                     coerce=lambda name, value: builder_of(value, "actuators.model"))
#: The actuator a scenario flies when ``[actuators] model`` is unset: eq. 5, limits, lag, delay, faults.
DEFAULT_ACTUATOR = "motors"
ACTUATORS.register(DEFAULT_ACTUATOR, actuator_block, capabilities={"delay", "faults"})


def actuator_block_of(model: str | None, actuators, arm: float, u0, dt: float, faults=None):
    """The wired actuator block of ``model`` (None: :data:`DEFAULT_ACTUATOR`).

    Parameters
    ----------
    model : str or None
        A name of :data:`ACTUATORS`.
    actuators : Actuators
        The flown vehicle's motors.
    arm : float
        Eq. 5 arm l [m].
    u0 : (4,) array_like
        The controller's first command.
    dt : float
        Step [s].
    faults : Faults, optional
        ``[faults]``; passed only when set, to a model that declares ``"faults"``.

    Returns
    -------
    Block

    Raises
    ------
    InputError
        Unknown model, or a delay or faults for a model that does not declare them.
    """
    model = DEFAULT_ACTUATOR if model is None else model
    build = ACTUATORS.get(model)
    if actuators.delay > 0.0:
        ACTUATORS.require(model, "delay", "actuators.delay", "does not apply a delay")
    if faults is None:
        return build(actuators, arm, u0, dt)
    ACTUATORS.require(model, "faults", "faults", "does not apply faults")
    return build(actuators, arm, u0, dt, faults=faults)
