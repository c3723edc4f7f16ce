"""A merge controller added from outside the package drives a short SUMO episode, named by config alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.config import config_from_dict
from rampmerge.control.controller_registry import controller_names, register_controller, unregister_controller
from rampmerge.errors import ConfigError
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import run_episode

from .toy_controller import STEER_RATE_DEG_PER_S, toy_controller

TARGET = f"{toy_controller.__module__}:toy_controller"


def _run_toy(controller: str, default_net):
    config = config_from_dict({"merge": {"controller": controller}, "sim": {"duration_s": 14.0}})
    return config, run_episode(config, split_seed(1), default_net)


def _assert_the_toy_drove(controller: str, config, result) -> None:
    handovers = [e for e in result.events if e[1] == "handover" and e[4] == f"cacc->{controller}"]
    assert handovers, "no vehicle was taken over by the toy"
    rows = [r for r in result.trajectory_rows if r[12] == controller]
    assert len(rows) > 20
    step_rad = math.radians(STEER_RATE_DEG_PER_S) * config.sim.step_length_s
    for vid in {e[2] for e in handovers}:
        steer = np.array([r[11] for r in rows if r[1] == vid])
        # its signature: the wheels turn by exactly the fixed rate every step (bang-bang towards the lane centre)
        np.testing.assert_allclose(np.abs(np.diff(steer)), step_rad, rtol=0, atol=1e-12)
    assert set(result.merge_outcomes) >= {e[2] for e in handovers}


def test_a_module_function_controller_drives_an_episode(default_net):
    config, result = _run_toy(TARGET, default_net)
    _assert_the_toy_drove(TARGET, config, result)


@pytest.fixture
def toy():
    register_controller("toy", toy_controller)
    yield "toy"
    unregister_controller("toy")


def test_a_registered_controller_is_a_merge_controller_by_name(toy, default_net):
    assert "toy" in controller_names()
    config, result = _run_toy(toy, default_net)
    _assert_the_toy_drove(toy, config, result)


def test_an_unregistered_name_is_refused():
    with pytest.raises(ConfigError, match=r"merge\.controller"):
        config_from_dict({"merge": {"controller": "toy"}})
    with pytest.raises(ConfigError):
        register_controller("cacc-tp", toy_controller)
