"""Which plant a scenario flies: ``[plant] model`` -> the builder of its block.

Every builder has the signature ``build(vehicle, y0, drag, environment, dt) -> PlantBlock``
(``y0`` the initial eq. 7 state (12,), ``drag`` the body-axis quadratic drag
coefficients [N/(m/s)^2], ``environment`` whether wind, drag and external force and
torque act, ``dt`` the integration step [s]; a plant that can carry a ``[payload]`` also
takes ``payload=``, :mod:`.payload`) and returns a block whose output map gives the eq. 7 state. The wiring
(:func:`fxtquad.simulation.flight.wire`) looks the name up here; the engine never
knows which plant it flies.
"""

from __future__ import annotations

from ..blocks import Registry, builder_of
from .quadrotor import eq6_plant
from .rigid_body import rigid_body_plant

#: Plant model name -> block builder. ``"paper-eq6"`` (the default) is the paper's design model.
#: Plants by name; an installed package adds its own under the entry-point group ``fxtquad.plants``
#: (a builder of the signature of :func:`~.quadrotor.eq6_plant`, returning a PlantBlock).
PLANTS = Registry("plant.model", "plant", group="fxtquad.plants",
                  coerce=lambda name, value: builder_of(value, "plant.model"))
PLANTS.register("paper-eq6", eq6_plant, capabilities={"payload"})
PLANTS.register("rigid-body", rigid_body_plant, capabilities={"payload"})
#: The plant a scenario flies when ``[plant]`` is absent.
DEFAULT_PLANT = "paper-eq6"


def plant_block(model: str, vehicle, y0, drag=(0.0, 0.0, 0.0), environment: bool = False, dt: float = 0.0,
                payload=None):
    """The wired plant block of ``model`` (see :data:`PLANTS`).

    Parameters
    ----------
    model : str
        A key of :data:`PLANTS`.
    vehicle : Vehicle
    y0 : (12,) array_like
        Initial eq. 7 state.
    drag : (3,) array_like
        Quadratic drag coefficients, body axes [N/(m/s)^2].
    environment : bool
        Whether wind, drag and external force/torque act.
    dt : float
        Integration step [s] (the rigid body's singularity look-ahead).
    payload : Payload, optional
        ``[payload]``; passed only when set, to a plant that declares the ``"payload"`` capability
        (:meth:`~fxtquad.blocks.Registry.can`), so a builder without the keyword still serves
        scenarios without one.

    Returns
    -------
    PlantBlock

    Raises
    ------
    InputError
        Unknown model name, or a payload for a plant that cannot carry one.
    """
    build = PLANTS.get(model)
    if payload is None:
        return build(vehicle, y0, drag, environment, dt)
    PLANTS.require(model, "payload", "payload", "cannot carry a payload")
    return build(vehicle, y0, drag, environment, dt, payload=payload)
