"""Plants, sensors and turbulence models of one's own, installed as a package's entry points.

As the controller plugins (tests/test_plugins.py): a ``NAME.dist-info`` directory with ``METADATA``
and ``entry_points.txt`` on ``sys.path``, beside the package's module; the slot's registry finds
the entries on first use, lists them with their source, and a flight names them.
"""

from __future__ import annotations

import importlib
import warnings

import numpy as np
import pytest

from fxtquad.blocks import PluginWarning
from fxtquad.environment.turbulence import TURBULENCE
from fxtquad.plant.registry import PLANTS
from fxtquad.scenario import load_scenario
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
'''

_GROUPS = {"fxtquad.plants": {"my-eq6": "slotparts:my_plant"},
           "fxtquad.sensors": {"biased": "slotparts:biased_sensor", "broken": "no_such_module_abc:thing"},
           "fxtquad.turbulence": {"first-order": "slotparts:first_order", "dryden-again": "slotparts:dryden_again"}}
_REGISTRIES = (PLANTS, SENSORS, TURBULENCE)


@pytest.fixture
def installed(tmp_path, monkeypatch):
    site = tmp_path / "site"
    info = site / "slot_parts-0.1.0.dist-info"
    info.mkdir(parents=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: slot-parts\nVersion: 0.1.0\n")
    (info / "entry_points.txt").write_text("".join(
        f"[{g}]\n" + "".join(f"{k} = {v}\n" for k, v in entries.items()) for g, entries in _GROUPS.items()))
    (site / "slotparts.py").write_text(_MODULE)
    monkeypatch.syspath_prepend(str(site))
    importlib.invalidate_caches()
    for reg in _REGISTRIES:
        reg.reset_plugins()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PluginWarning)
        yield site
    for reg in _REGISTRIES:
        reg.reset_plugins()


def _short(**changes):
    return load_scenario("spiral").with_changes(scenario={"duration": 2.0}, **changes)


def test_each_slot_lists_its_plugin_with_its_source(installed):
    assert "my-eq6" in PLANTS and "biased" in SENSORS and "first-order" in TURBULENCE
    assert PLANTS.source("my-eq6") == "slot-parts 0.1.0 (entry point slotparts:my_plant)"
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
