"""The FlightSet protocol (fxtquad.campaign.flightset): every implementation follows its rules."""

from __future__ import annotations

import json

import pytest

from fxtquad.bench import load_suite
from fxtquad.bench.flights import JobSet
from fxtquad.campaign.flightset import REFUSALS, FlightSet
from fxtquad.campaign.spec import campaign_from_data


def _campaign():
    return campaign_from_data({"campaign": {"name": "t", "base": "hover", "controllers": ["pid", "smc"], "samples": 2,
                                            "seed": 3},
                               "set": {"scenario.duration": 0.05},
                               "grid": {"wind.mean": [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]},
                               "random": {"initial.velocity": {"uniform": [[-0.1, -0.1, 0.0], [0.1, 0.1, 0.0]]}}})


def _jobset():
    su = load_suite("fxtquad-2")
    return JobSet.of(su.jobs("test", "pid", tasks=["hover"], vehicles=["crazyflie-nb"])[:3]
                     + su.jobs("test", "pid", tasks=["step"], vehicles=["crazyflie-nb"])[:2])


@pytest.mark.parametrize("make", [_campaign, _jobset], ids=["Campaign", "JobSet"])
def test_every_flight_set_follows_the_protocol(make):
    fs = make()
    assert isinstance(fs, FlightSet)  # every member the runner reads (rules 1-6)
    assert fs.refusals in REFUSALS
    assert fs.size > 0 and len(fs.hash) == 64 and make().hash == fs.hash  # rule 2: the same set, the same hash
    json.dumps(fs.data)  # rule 3: what the store records is JSON
    assert fs.base.reference is not None
    seen = []
    for k in range(fs.size):
        s, again = fs.sample(k), make().sample(k)  # rule 1: rebuilt from the set alone
        assert s.index == k and s.scenario == again.scenario and s.seed == again.seed
        c, point, _ = fs.decode(k)  # rule 4
        assert fs.controllers[c] == s.controller and point == s.point
        seen.append(s.controller)
    assert tuple(dict.fromkeys(seen)) == fs.controllers
    assert fs.plugins == ()  # rule 5: built-in controllers need no adoption


def test_a_campaign_refuses_and_a_bench_fails_a_flight_its_law_refuses():
    assert _campaign().refusals == "raise" and _jobset().refusals == "fail"
