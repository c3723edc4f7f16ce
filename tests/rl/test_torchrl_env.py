"""The public TorchRL env over SUMO: its specs hold, it rolls out, seeds reproduce, lateral-only and V2X work."""

from __future__ import annotations

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rampmerge.errors import ConfigError
from rampmerge.rl.torchrl_env import MergeTorchEnv

pytest.importorskip("libsumo")

SHORT = {"sim": {"duration_s": 20.0}}
SLOTS = {"n_slots": 2}


@pytest.fixture
def make_env():
    """Build envs one at a time (libsumo runs one session per process) and close them after the test."""
    made: list[MergeTorchEnv] = []

    def make(scenario=SHORT, **kwargs) -> MergeTorchEnv:
        for env in made:
            env.close()
        made.append(MergeTorchEnv(scenario, SLOTS, seed=3, **kwargs))
        return made[-1]

    yield make
    for env in made:
        env.close()


def rollout(env: MergeTorchEnv, seed: int, steps: int = 3, actions: torch.Tensor | None = None):
    env.set_seed(seed)
    torch.manual_seed(0)  # the random actions of rollout() come from torch's generator
    if actions is None:
        return env.rollout(steps, break_when_any_done=False)
    td = env.reset()
    out = []
    for t in range(steps):
        td["action"] = actions[:, t]
        data, td = env.step_and_maybe_reset(td)
        out.append(data)
    return torch.stack(out, dim=-1)


def test_check_env_specs_on_the_sumo_env(make_env):
    env = make_env()
    torch.manual_seed(0)
    check_env_specs(env)
    assert env.action_spec.shape == (2, 2)
    assert env.batch_size == (2,)


def test_three_step_rollout_and_same_seed_same_rollout(make_env):
    env = make_env()
    first = rollout(env, 5)
    assert first.shape == (2, 3)
    assert first["valid"][:, 0].any()  # a full reset starts at a state with a vehicle to control
    assert torch.isfinite(first["next", "observation_f64"]).all()
    assert (first["next", "reward"][~first["valid"]] == 0).all()  # padding slots earn nothing
    again = rollout(env, 5)
    assert (first == again).all()
    other = rollout(env, 6)
    assert not torch.equal(first["observation_f64"], other["observation_f64"])  # another episode stream


def test_lateral_only_has_a_one_dimensional_action_and_cacc_drives(make_env):
    env = make_env(action_mode="lateral_only")
    torch.manual_seed(0)
    check_env_specs(env)
    assert env.action_spec.shape == (2, 1)
    assert env.cursor.env.config.merge.lateral_only
    steer = torch.full((2, 3, 1), 0.01)
    lateral = rollout(env, 5, actions=steer)
    # The same steering with a = 0 in the full action mode: the lateral-only env did not use the padded a = 0.
    full = make_env()
    zero_a = rollout(full, 5, actions=torch.cat([torch.zeros_like(steer), steer], dim=-1))
    assert torch.equal(lateral["observation_f64"][:, 0], zero_a["observation_f64"][:, 0])
    assert not torch.equal(lateral["next", "observation_f64"], zero_a["next", "observation_f64"])


def test_lateral_only_scenario_needs_the_lateral_only_mode():
    with pytest.raises(ConfigError, match="action_mode"):
        MergeTorchEnv({"merge": {"lateral_only": True}}, SLOTS)
    with pytest.raises(ConfigError, match="action_mode"):
        MergeTorchEnv(SHORT, SLOTS, action_mode="longitudinal")
    with pytest.raises(ConfigError, match=r"scenario\.sim\.bogus"):
        MergeTorchEnv({"sim": {"bogus": 1}}, SLOTS)


def test_v2x_beliefs_step(make_env):
    perfect = rollout(make_env(), 5, steps=6)
    env = make_env({**SHORT, "beliefs": {"mode": "v2x"}})
    assert type(env.cursor.env._episode.provider).__name__ == "V2XBeliefs"
    v2x = rollout(env, 5, steps=6)
    assert v2x.shape == (2, 6)
    assert torch.isfinite(v2x["next", "observation_f64"]).all()
    # Same traffic and actions; the observation is made of what the radio delivered, not the truth.
    assert torch.equal(v2x["valid"], perfect["valid"])
    assert not torch.equal(v2x["next", "observation_f64"], perfect["next", "observation_f64"])
