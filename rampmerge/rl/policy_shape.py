"""What a training run's policy looks like, from its scenario and env config (torch-free).

The actor's input width follows ``env.observation`` and its action mode follows the scenario's
``merge.lateral_only``, so a training TOML states each once; ``ppo.network.obs_dim`` and
``ppo.network.action_mode`` may be left out, and a value that contradicts the env is refused.
"""

from __future__ import annotations

import dataclasses
from typing import TypeVar

from rampmerge.config import ExperimentConfig
from rampmerge.control.mdp import OBS_DIM, ObservationSpec
from rampmerge.envs.sumo_env import SumoEnvConfig
from rampmerge.errors import ConfigError

N = TypeVar("N")


def action_mode_of(scenario: ExperimentConfig) -> str:
    return "lateral_only" if scenario.merge.lateral_only else "full"


def network_for(network: N, scenario: ExperimentConfig, env: SumoEnvConfig) -> N:
    """``network`` (a :class:`rampmerge.rl.models.NetworkConfig`) with the observation width and action mode of
    the env; a non-default value that differs is a :class:`ConfigError` naming the field."""
    obs_dim = env.observation_config(scenario).dim
    mode = action_mode_of(scenario)
    if network.obs_dim not in (OBS_DIM, obs_dim):
        raise ConfigError("ppo.network.obs_dim", network.obs_dim, f"{obs_dim} (env.observation = {env.observation!r})")
    if network.action_mode not in ("full", mode):
        raise ConfigError(
            "ppo.network.action_mode", network.action_mode, f"{mode} (scenario.merge.lateral_only = false)"
        )
    return dataclasses.replace(network, obs_dim=obs_dim, action_mode=mode)


def observation_spec(scenario: ExperimentConfig, env: SumoEnvConfig) -> ObservationSpec:
    """The observation (set and every divisor) the policy trained on ``scenario`` with ``env`` expects."""
    return env.observation_config(scenario).spec()
