"""Plants, actuators, environments, turbulence models, sensors and references of one's own, installed
as a package's entry points.

As the controller plugins (tests/test_plugins.py), through the same ``install_dist`` fixture
(tests/conftest.py): a ``NAME.dist-info`` directory with ``METADATA`` and ``entry_points.txt`` on
``sys.path``, beside the package's module; the slot's registry finds the entries on first use,
lists them with their source, and a flight names them.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from fxtquad.actuators import ACTUATORS
from fxtquad.blocks import PluginWarning, Registry
from fxtquad.environment import ENVIRONMENTS
from fxtquad.environment.turbulence import TURBULENCE
from fxtquad.errors import InputError
from fxtquad.plant.registry import PLANTS
from fxtquad.reference import REFERENCES
from fxtquad.scenario import load_scenario, parse_scenario
from fxtquad.sensors import SENSORS
from fxtquad.simulation import simulate

_MODULE = '''
import math
from fxtquad.plant.quadrotor import eq6_plant
from fxtquad.sensors.state import sensor_block


def my_plant(vehicle, y0, drag=(0.0, 0.0, 0.0), environment=False, dt=0.0, payload=None):
    """eq. 6 under another name (no payload: it does not declare the capability)."""
    return eq6_plant(vehicle, y0, drag, environment, dt, payload)


def biased_sensor(spec, dt, n, x0, rng, **kw):
    # declared: it measures the specific force too (the state sensor's accelerometer)
    """The state sensor with a 0.1 m bias on x added to whatever the scenario gives."""
    return sensor_block(spec.model_copy(update={"position_bias": (spec.position_bias[0] + 0.1,
                                                                  *spec.position_bias[1:])}), dt, n, x0, rng, **kw)


biased_sensor.capabilities = ("specific_force",)


def dryden_again(component, time_scale):
    """MIL-F-8785C Dryden, from outside the package."""
    from fxtquad.environment.turbulence import dryden

    return dryden(component, time_scale)


def first_order(component, time_scale):
    """Every component through Dryden's u form, 1 / (T s + 1)."""
    return [1.0], [time_scale, 1.0]


class CappedMotors:
    """The built-in motors, capped at 2 N each whatever the vehicle says (no delay, no faults: not declared)."""

    @staticmethod
    def build(actuators, arm, u0, dt):
        from fxtquad.actuators import actuator_block

        return actuator_block(actuators.model_copy(update={"force_max": 2.0}), arm, u0, dt)


class SteadyEast:
    """A steady 1 m/s wind from the west, whatever [wind] says (it reads neither [wind] nor [disturbance])."""

    capabilities = ()

    def build(self, wind, disturbance, dt, n_steps, rngs):
        from fxtquad.environment.wind import Wind, environment_block

        return environment_block(Wind(mean=[1.0, 0.0, 0.0]), disturbance, dt, n_steps, rngs)


steady_east = SteadyEast()


from typing import Literal

from pydantic import BaseModel

from fxtquad.reference import SpiralSpec, spiral
from fxtquad.reference.base import SPEC_CONFIG


class CircleSpec(BaseModel):
    """A level circle of radius ``radius`` [m] at height ``z`` [m], ``omega`` [rad/s]."""

    model_config = SPEC_CONFIG
    kind: Literal["circle"]
    radius: float = 2.0
    omega: float = 0.5
    z: float = 1.0

    @staticmethod
    def build(spec, base_dir):
        import math

        return spiral(spec.radius, spec.omega, math.pi / 2, spec.z, 0.0, 0.0)
'''

_GROUPS = {"fxtquad.plants": {"my-eq6": "slotparts:my_plant"},
           "fxtquad.actuators": {"capped": "slotparts:CappedMotors"},
           "fxtquad.environments": {"steady-east": "slotparts:steady_east"},
           "fxtquad.sensors": {"biased": "slotparts:biased_sensor", "broken": "no_such_module_abc:thing"},
           "fxtquad.turbulence": {"first-order": "slotparts:first_order", "dryden-again": "slotparts:dryden_again"},
           "fxtquad.references": {"circle": "slotparts:CircleSpec"}}


@pytest.fixture
def installed(install_dist):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        yield install_dist("slot-parts", _GROUPS, {"slotparts.py": _MODULE})


def _short(**changes):
    return load_scenario("spiral").with_changes(scenario={"duration": 2.0}, **changes)


def test_every_slot_has_an_entry_point_group():
    groups = {r.group for r in Registry.with_groups()}
    assert {"fxtquad.controllers", "fxtquad.plants", "fxtquad.actuators", "fxtquad.environments",
            "fxtquad.turbulence", "fxtquad.sensors", "fxtquad.references"} <= groups


def test_each_slot_lists_its_plugin_with_its_source(installed):
    for reg, name, target in ((PLANTS, "my-eq6", "my_plant"), (ACTUATORS, "capped", "CappedMotors"),
                              (ENVIRONMENTS, "steady-east", "steady_east"), (SENSORS, "biased", "biased_sensor"),
                              (TURBULENCE, "first-order", "first_order"), (REFERENCES, "circle", "CircleSpec")):
        assert name in reg and reg.source(name) == f"slot-parts 0.1.0 (entry point slotparts:{target})"
    assert PLANTS.names()[:2] == ["paper-eq6", "rigid-body"]  # built-ins first


def test_a_plugin_plant_flies_by_name_as_the_plant_it_wraps(installed):
    a = simulate(_short(plant={"model": "my-eq6"}), "fxt-ibs")
    b = simulate(_short(), "fxt-ibs")
    assert a.status.value == "completed" and np.array_equal(a.states, b.states)


def test_a_plugin_sensor_measures_what_it_says(installed):
    sensors = {"rate": 1000.0}
    a = simulate(_short(sensors={"model": "biased", **sensors}), "fxt-ibs")
    b = simulate(_short(sensors={"position_bias": [0.1, 0.0, 0.0], **sensors}), "fxt-ibs")
    assert np.array_equal(a.states, b.states)  # the plugin's bias is the scenario's bias, bit for bit
    c = simulate(_short(sensors=sensors), "fxt-ibs")
    assert not np.array_equal(a.states, c.states)


def test_a_plugin_wind_model_shapes_the_turbulence(installed):
    wind = {"mean": [1.0, 0.0, 0.0], "intensity": "moderate", "altitude": 10.0}
    aero = {"drag": [0.01, 0.01, 0.02]}
    a = simulate(_short(wind={"turbulence": "dryden-again", **wind}, aero=aero), "fxt-ibs")
    d = simulate(_short(wind={"turbulence": "dryden", **wind}, aero=aero), "fxt-ibs")
    f = simulate(_short(wind={"turbulence": "first-order", **wind}, aero=aero), "fxt-ibs")
    # the plugin's filter is the one that shapes the wind: Dryden's gives Dryden's wind, bit for bit,
    # and a first-order filter on v and w another lateral wind
    for axis in ("wind_x", "wind_y", "wind_z"):
        assert np.array_equal(a.signals[axis], d.signals[axis])
    assert not np.array_equal(f.signals["wind_y"], d.signals["wind_y"])
    assert np.all(np.isfinite(f.signals["wind_y"])) and f.status.value == "completed"


def test_a_plugin_that_fails_to_load_is_one_line_and_the_rest_work(installed):
    from fxtquad.errors import InputError

    with pytest.warns(PluginWarning, match="sensor model plugin 'broken' from slot-parts 0.1.0"):
        SENSORS.reset_plugins()
        assert "biased" in SENSORS
    with pytest.raises(InputError, match="ModuleNotFoundError") as err:
        SENSORS.get("broken")
    assert "\n" not in str(err.value)


def test_capabilities_are_declared_not_guessed(installed):
    from fxtquad.errors import InputError

    assert SENSORS.can("biased", "specific_force") and SENSORS.can("state", "specific_force")
    assert PLANTS.can("paper-eq6", "payload") and not PLANTS.can("my-eq6", "payload")
    payload = {"mass": 0.1, "start": 1.0}
    with pytest.raises(InputError, match="the plant 'my-eq6' cannot carry a payload"):
        simulate(_short(plant={"model": "my-eq6"}, payload=payload), "fxt-ibs")
    assert simulate(_short(payload=payload), "fxt-ibs").status.value == "completed"


def test_a_plugin_actuator_is_the_block_that_flies(installed):
    # its cap is the scenario's own force_max, bit for bit; the uncapped flight differs
    sc = _short(actuators={"time_constant": 0.02})
    a = simulate(_short(actuators={"time_constant": 0.02, "model": "capped"}), "fxt-ibs")
    b = simulate(_short(actuators={"time_constant": 0.02, "force_max": 2.0}), "fxt-ibs")
    c = simulate(sc, "fxt-ibs")
    assert np.array_equal(a.states, b.states) and np.array_equal(a.motor_forces, b.motor_forces)
    assert a.motor_forces.max() <= 2.0 < c.motor_forces.max()
    # a class with a build method, declaring no capability: a delay or a fault is refused, not dropped
    assert not ACTUATORS.can("capped", "faults") and ACTUATORS.can("motors", "faults")
    with pytest.raises(InputError, match="faults: the actuator model 'capped' does not apply faults"):
        simulate(_short(actuators={"model": "capped"}, faults={"motors": [1], "efficiency": 0.5}), "fxt-ibs")
    with pytest.raises(InputError, match="actuators.delay: the actuator model 'capped' does not apply a delay"):
        simulate(_short(actuators={"model": "capped", "delay": 0.002}), "fxt-ibs")


def test_a_plugin_environment_blows_its_own_wind(installed):
    aero = {"drag": [0.01, 0.01, 0.02]}
    a = simulate(_short(environment={"model": "steady-east"}, aero=aero), "fxt-ibs")
    b = simulate(_short(wind={"mean": [1.0, 0.0, 0.0]}, aero=aero), "fxt-ibs")
    assert np.array_equal(a.states, b.states) and np.array_equal(a.signals["wind_x"], b.signals["wind_x"])
    assert np.all(a.signals["wind_x"] == 1.0)
    # it declares neither table it could read: a scenario setting one is refused
    with pytest.raises(InputError, match=r"wind: the environment model 'steady-east' does not read \[wind\]"):
        simulate(_short(environment={"model": "steady-east"}, wind={"mean": [0.0, 2.0, 0.0]}), "fxt-ibs")
    with pytest.raises(InputError, match="environment.model"):
        _short(environment={"model": "no-such-weather"})


def _flying(reference):
    """The short scenario flying ``reference`` (the table replaced, not merged into the spiral's)."""
    data = _short().model_dump()
    data["reference"] = reference
    return parse_scenario(data)


def test_a_plugin_reference_is_a_scenario_table_of_its_own(installed, tmp_path):
    circle = simulate(_flying({"kind": "circle", "radius": 1.5, "omega": 0.4, "z": 2.0}), "fxt-ibs")
    same = simulate(_flying({"kind": "spiral", "radius": 1.5, "omega": 0.4, "phase": math.pi / 2, "z0": 2.0,
                             "climb_rate": 0.0, "yaw": 0.0}), "fxt-ibs")
    assert np.array_equal(circle.states, same.states) and np.array_equal(circle.references, same.references)
    # its table is validated field by field, as a built-in's, and a written scenario reads back
    with pytest.raises(InputError, match="reference.radiuss"):
        _flying({"kind": "circle", "radiuss": 1.0})
    sc = _flying({"kind": "circle"})
    path = tmp_path / "circle.toml"
    path.write_text(sc.to_toml())
    assert load_scenario(str(path)).reference == sc.reference


def test_scenarios_that_choose_no_new_slot_dump_as_before():
    # an unset [actuators] model or [environment] is left out, so hashes of existing scenarios hold
    dump = load_scenario("spiral").model_dump()
    assert "environment" not in dump and "model" not in dump["actuators"]
    chosen = load_scenario("spiral").with_changes(actuators={"model": "motors"}, environment={"model": "standard"})
    assert chosen.model_dump()["actuators"]["model"] == "motors" and chosen.model_dump()["environment"] == {
        "model": "standard"}
    a, b = simulate(chosen.with_changes(scenario={"duration": 1.0}), "fxt-ibs"), simulate(
        _short().with_changes(scenario={"duration": 1.0}), "fxt-ibs")
    assert np.array_equal(a.states, b.states)


def test_a_builder_is_a_function_a_class_or_an_instance_with_build_and_nothing_else():
    from fxtquad.actuators import actuator_block

    class WithBuild:
        capabilities = ("faults",)

        @staticmethod
        def build(actuators, arm, u0, dt, faults=None):
            return actuator_block(actuators, arm, u0, dt, faults)

    try:
        for value in (actuator_block, WithBuild, WithBuild()):
            ACTUATORS.register("tmp-motors", value, replace=True)
            assert ACTUATORS.can("tmp-motors", "faults") == (value is not actuator_block)
        for bad in (3, "motors", type("NoBuild", (), {})):
            with pytest.raises(InputError, match="actuators.model: a builder must be a function, or a class or "
                                                 "instance with a 'build' method"):
                ACTUATORS.register("tmp-bad", bad)
        assert "tmp-bad" not in ACTUATORS
        with pytest.raises(InputError, match="reference.kind: 'oval' is registered with a table whose kind field "
                                             "is Literal\\['spiral'\\]"):
            from fxtquad.reference import SpiralSpec

            REFERENCES.register("oval", type("Oval", (SpiralSpec,), {"build": staticmethod(lambda s, d: None)}))
    finally:
        ACTUATORS.unregister("tmp-motors")
