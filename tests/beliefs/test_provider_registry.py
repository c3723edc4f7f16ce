"""A provider added from outside the package runs a whole episode through the seam, by name."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from delayed_provider import DELAY_STEPS, delayed_provider

from rampmerge.beliefs.provider import is_provider, provider_names, register_provider, unregister_provider
from rampmerge.config import config_from_dict
from rampmerge.errors import ConfigError
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import TRAJECTORY_COLUMNS, run_episode
from rampmerge.sim.outputs import table
from rampmerge.sim.runner import summary_of


@pytest.fixture
def delayed():
    register_provider("delayed", delayed_provider)
    yield "delayed"
    unregister_provider("delayed")


def test_a_registered_provider_is_a_belief_mode(delayed):
    assert "delayed" in provider_names() and is_provider("delayed")
    assert config_from_dict({"beliefs": {"mode": "delayed"}}).beliefs.mode == "delayed"


def test_an_unknown_provider_is_refused_in_one_line():
    with pytest.raises(ConfigError, match=r"^beliefs\.mode: 'radio' is invalid; allowed: one of perfect, v2x"):
        config_from_dict({"beliefs": {"mode": "radio"}})


def test_an_old_mode_names_the_new_keys():
    with pytest.raises(ConfigError) as err:
        config_from_dict({"beliefs": {"mode": "v2x-enhanced-resource"}})
    assert 'beliefs.mode = "v2x" and v2x.mac.scheme = "enhanced-resource"' in str(err.value)


def test_built_in_names_cannot_be_taken():
    with pytest.raises(ConfigError):
        register_provider("perfect", delayed_provider)


def test_an_episode_runs_on_the_registered_provider(delayed, default_net):
    config = config_from_dict({"beliefs": {"mode": "delayed"}, "sim": {"duration_s": 12.0}})
    result = run_episode(config, split_seed(3), default_net)
    summary = summary_of(config, 3, result, table(result.trajectory_rows, TRAJECTORY_COLUMNS))
    # every heard belief is exactly DELAY_STEPS steps old at its control instant
    aoi, _, _ = result.belief_samples.arrays()
    heard = aoi[np.isfinite(aoi)]
    assert heard.size > 1000 and np.allclose(heard, DELAY_STEPS * config.sim.step_length_s * 1000.0)
    assert summary["mean_aoi_ms"] == pytest.approx(300.0)
    # and the controllers acted on those beliefs: the gaps they report differ from ground truth's
    perfect = run_episode(dataclasses.replace(config, beliefs=dataclasses.replace(config.beliefs, mode="perfect")),
                          split_seed(3), default_net)  # fmt: skip
    gaps = [r[14] for r in result.trajectory_rows]
    true_gaps = [r[14] for r in perfect.trajectory_rows]
    assert len(gaps) == len(true_gaps) and not np.allclose(gaps, true_gaps, equal_nan=True)


def test_a_module_function_string_names_a_provider_without_registration(default_net):
    mode = "delayed_provider:delayed_provider"
    assert is_provider(mode)
    config = config_from_dict({"beliefs": {"mode": mode}, "sim": {"duration_s": 2.0}})
    result = run_episode(config, split_seed(3), default_net)
    aoi, _, _ = result.belief_samples.arrays()
    assert np.isfinite(aoi).any()
