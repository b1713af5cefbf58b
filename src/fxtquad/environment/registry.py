"""Which environment a scenario flies: ``[environment] model`` -> the builder of its block.

Every builder has the signature ``build(wind, disturbance, dt, n_steps, rngs) -> Block``
(``wind`` and ``disturbance`` the scenario's ``[wind]`` and ``[disturbance]`` tables, ``dt`` the
step [s], ``n_steps`` the flight's steps, ``rngs`` its random streams by name,
:func:`fxtquad.simulation.random.streams`) and returns a discrete block
(:data:`fxtquad.blocks.DISCRETE_SIG`, evaluated once per step k = 0..n_steps) that writes the
environment layout (:mod:`fxtquad.layout`: wind velocity, world frame [m/s]; external force,
world frame [N]; external torque, body frame [N m]). What it models it declares as capabilities
(:meth:`~fxtquad.blocks.Registry.can`): ``"wind"`` (it reads ``[wind]``) and ``"disturbance"``
(it reads ``[disturbance]``); a scenario that sets a table its model does not read is refused
rather than flown without it.
"""

from __future__ import annotations

from ..blocks import Registry, builder_of
from .wind import environment_block

#: Environment models by name; an installed package adds its own under the entry-point group
#: ``fxtquad.environments`` (a builder: a function, or a class or instance with a ``build`` method).
ENVIRONMENTS = Registry("environment.model", "environment model", group="fxtquad.environments",
                        coerce=lambda name, value: builder_of(value, "environment.model"))
#: The environment a scenario flies when ``[environment]`` is absent: mean wind, gusts, turbulence, loads.
DEFAULT_ENVIRONMENT = "standard"
ENVIRONMENTS.register(DEFAULT_ENVIRONMENT, environment_block, capabilities={"wind", "disturbance"})


def environment_block_of(model: str | None, wind, disturbance, dt: float, n_steps: int, rngs):
    """The wired environment block of ``model`` (None: :data:`DEFAULT_ENVIRONMENT`).

    Parameters
    ----------
    model : str or None
        A name of :data:`ENVIRONMENTS`.
    wind : Wind
    disturbance : Disturbance
    dt : float
        Step [s].
    n_steps : int
        Steps of the flight.
    rngs : mapping of numpy.random.Generator
        The flight's streams.

    Returns
    -------
    Block

    Raises
    ------
    InputError
        Unknown model, or ``[wind]`` / ``[disturbance]`` set for a model that does not read it.
    """
    model = DEFAULT_ENVIRONMENT if model is None else model
    build = ENVIRONMENTS.get(model)
    for table, spec in (("wind", wind), ("disturbance", disturbance)):
        if spec.active:
            ENVIRONMENTS.require(model, table, table, f"does not read [{table}]")
    return build(wind, disturbance, dt, n_steps, rngs)
