"""An observation set added from outside the package runs the kinematic env and travels in a policy file."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.control import mdp
from rampmerge.control.policy_numpy import FORMAT_VERSION, NumpyPolicy, spec_arrays
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.envs.sumo_env import SumoEnvConfig
from rampmerge.errors import ConfigError

from .toy_observation import NAME, TOY_OBSERVATION


@pytest.fixture
def toy_registered():
    mdp.register_observation(TOY_OBSERVATION)
    yield
    mdp.unregister_observation(NAME)


def _episode(observation_set: str, steps: int = 60) -> list[np.ndarray]:
    config = KinematicMergeConfig(
        n_slots=2,
        merging_vehicles=3,
        main_vehicles=3,
        observation=mdp.ObservationConfig(observation_set=observation_set),
    )
    env = KinematicMergeEnv(config)
    obs, _valid = env.reset(4)
    out = [obs]
    for _ in range(steps):
        res = env.step(np.tile([0.3, 0.01], (env.n_slots, 1)))
        out.append(res.obs)
        if res.episode_over:
            break
    assert env.obs_dim == out[0].shape[1]
    return out


def test_the_toy_set_is_unknown_until_registered():
    assert NAME not in mdp.observation_sets()
    with pytest.raises(ConfigError, match=r"env\.observation"):
        mdp.ObservationConfig(observation_set=NAME)


def test_the_kinematic_env_observes_the_toy_set(toy_registered):
    assert mdp.observation_names(NAME) == (*mdp.OBS_NAMES, "dy_prev")
    toy, paper = _episode(NAME), _episode("paper")
    assert len(toy) == len(paper) > 10
    for t, p in zip(toy, paper, strict=True):
        assert t.shape == (2, mdp.OBS_DIM + 1)
        np.testing.assert_array_equal(t[:, : mdp.OBS_DIM], p)  # the same episode, the paper's entries first
    dy = np.concatenate([t[:, -1] for t in toy])
    assert np.isfinite(dy).all() and (dy != 0).any()  # a leader's lateral offset was seen
    assert SumoEnvConfig(observation=NAME).observation == NAME


def test_a_policy_file_of_the_toy_set_loads(toy_registered):
    spec = mdp.ObservationConfig(observation_set=NAME).spec()
    rng = np.random.default_rng(0)
    arrays = {
        "W0": rng.normal(size=(4, spec.dim)),
        "b0": rng.normal(size=4),
        "n_layers": np.array(1),
        "action_low": np.array([-3.0, -0.26]),
        "action_high": np.array([3.0, 0.26]),
        "action_mode": np.array("full"),
        "format_version": np.array(FORMAT_VERSION),
        "steer_rate_limit_deg_per_s": np.array(0.0),
        **spec_arrays(spec),
    }
    policy = NumpyPolicy.from_arrays(arrays)
    assert policy.observation == spec and policy.obs_dim == mdp.OBS_DIM + 1
