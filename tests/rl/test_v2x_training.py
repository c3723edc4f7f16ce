"""Training on V2X beliefs: the belief mixture, fine-tuning from an exported policy, the critic warm-up."""

from __future__ import annotations

import collections

import numpy as np
import pytest
import torch

from rampmerge.config import ExperimentConfig
from rampmerge.control.mdp import ObservationSpec
from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.envs.belief_mixture import (
    PAPER_MIXTURE,
    BeliefCondition,
    condition_config,
    draw_condition,
    parse_condition,
)
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.envs.sumo_env import SumoEnvConfig, SumoMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.rl import ppo
from rampmerge.rl.export import check_init_policy, export_actor_npz, load_actor_npz
from rampmerge.rl.models import NetworkConfig, build_actor
from rampmerge.seeding import belief_mixture_rng, level_start_rng

# -- the belief conditions --------------------------------------------------------------------------------


def test_conditions_parse_by_hand_and_name_themselves_back():
    assert parse_condition("perfect") == BeliefCondition()
    assert parse_condition("enhanced/20") == BeliefCondition("enhanced", 20)
    assert parse_condition("standard/0") == BeliefCondition("standard", 0)
    assert [parse_condition(text).name for text in PAPER_MIXTURE] == list(PAPER_MIXTURE)
    assert len(PAPER_MIXTURE) == 7  # perfect, and both schemes with 0 / 20 / 40 interferers


@pytest.mark.parametrize(
    "text", ["", "v2x", "enhanced", "enhanced/", "enhanced/-1", "enhanced/501", "esb/20", "perfect/0", "enhanced/2.5"]
)
def test_a_bad_condition_names_the_field_and_what_is_allowed(text):
    with pytest.raises(ConfigError) as err:
        SumoEnvConfig(belief_mixture=("perfect", text))
    assert "env.belief_mixture" in str(err.value) and "<scheme>/<interferers>" in str(err.value)


def test_a_condition_sets_the_provider_the_interferers_and_the_scheme_only():
    base = ExperimentConfig()
    v2x = condition_config(base, BeliefCondition("standard", 40))
    assert (v2x.beliefs.mode, v2x.beliefs.interferers, v2x.v2x.mac.scheme) == ("v2x", 40, "standard")
    assert (v2x.traffic, v2x.merge, v2x.sim) == (base.traffic, base.merge, base.sim)
    back = condition_config(v2x, BeliefCondition())
    assert (back.beliefs.mode, back.beliefs.interferers) == ("perfect", 0)


def test_the_draw_is_uniform_reproducible_and_on_its_own_stream():
    conditions = tuple(parse_condition(text) for text in PAPER_MIXTURE)
    seeds = range(2**40, 2**40 + 7000)
    drawn = [draw_condition(conditions, s) for s in seeds]
    assert drawn == [draw_condition(conditions, s) for s in seeds]
    counts = collections.Counter(c.name for c in drawn)
    assert set(counts) == set(PAPER_MIXTURE)
    assert all(abs(n - 1000) < 4 * np.sqrt(1000 * 6 / 7) for n in counts.values())  # 4 sigma of a binomial
    # its stream is child 4 of the root: not the level start's (3), nor the run's sumo/traffic/v2x (0..2)
    root = 2**40 + 5
    own = np.random.default_rng(np.random.SeedSequence(root).spawn(5)[4]).random(3)
    np.testing.assert_array_equal(belief_mixture_rng(root).random(3), own)
    assert not np.array_equal(level_start_rng(root).random(3), own)


def test_a_mixture_episode_runs_under_its_drawn_condition_on_the_same_traffic():
    """One SUMO reset per seed (libsumo runs one simulation per process: one env at a time): the drawn condition
    reaches the episode's provider, and the traffic is the one drawn without a mixture (the draw consumes no
    traffic randomness)."""
    seeds = range(2**40, 2**40 + 6)
    conditions = (BeliefCondition(), BeliefCondition("enhanced", 20))

    def episodes(env_config: SumoEnvConfig) -> list[tuple[str, str, int, str, list]]:
        env = SumoMergeEnv(ExperimentConfig(), env_config)
        out = []
        try:
            for seed in seeds:
                env.reset(seed)
                ep = env.episode
                kind = type(ep.provider).__name__
                out.append((env.condition, ep.config.beliefs.mode, ep.config.beliefs.interferers, kind, ep.specs))
        finally:
            env.close()
        return out

    mixed = episodes(SumoEnvConfig(belief_mixture=("perfect", "enhanced/20")))
    plain = episodes(SumoEnvConfig())
    for seed, got, base in zip(seeds, mixed, plain, strict=True):
        want = draw_condition(conditions, seed)
        assert got[0] == want.name
        assert got[1:3] == (("v2x", 20) if want.scheme else ("perfect", 0))
        assert got[4] == base[4]
    kinds = {got[0]: got[3] for got in mixed}
    assert set(kinds) == {"perfect", "enhanced/20"} and kinds["perfect"] == plain[0][3] != kinds["enhanced/20"]


# -- fine-tuning from an exported policy ----------------------------------------------------------------------


def _network(mode: str = "full") -> NetworkConfig:
    return NetworkConfig(obs_dim=KinematicMergeEnv.obs_dim, action_mode=mode)


def test_an_exported_actor_loads_back_bit_for_bit(tmp_path):
    torch.manual_seed(1)
    cfg = _network()
    first = export_actor_npz(build_actor(cfg), cfg, tmp_path / "a.npz")
    torch.manual_seed(2)  # another initialisation, overwritten by the file
    actor = build_actor(cfg)
    load_actor_npz(actor, first)
    second = export_actor_npz(actor, cfg, tmp_path / "b.npz")
    a, b = NumpyPolicy.load(first, obs_dim=None), NumpyPolicy.load(second, obs_dim=None)
    for wa, wb in zip(a.weights + a.biases, b.weights + b.biases, strict=True):
        np.testing.assert_array_equal(wa, wb)


def test_a_policy_that_cannot_start_this_training_is_refused_naming_the_field(tmp_path):
    cfg = _network()
    path = export_actor_npz(build_actor(cfg), cfg, tmp_path / "p.npz", ObservationSpec(gap_scale_m=20.0))
    check_init_policy(path, cfg, ObservationSpec(gap_scale_m=20.0))  # accepted
    for network, observation, what in (
        (_network("lateral_only"), ObservationSpec(gap_scale_m=20.0), "action_mode"),
        (cfg, ObservationSpec(gap_scale_m=100.0), "observation"),
        (NetworkConfig(obs_dim=cfg.obs_dim, hidden=(32, 32)), ObservationSpec(gap_scale_m=20.0), "layer widths"),
    ):
        with pytest.raises(ConfigError) as err:
            check_init_policy(path, network, observation)
        assert "ppo.init_policy" in str(err.value) and what in str(err.value)
    with pytest.raises(ConfigError, match=r"ppo\.init_policy"):
        check_init_policy(tmp_path / "missing.npz", cfg, ObservationSpec())


def _actor_arrays(trainer) -> list[np.ndarray]:
    return [p.detach().numpy().copy() for p in trainer.actor.parameters()]


def test_fine_tuning_starts_from_the_file_and_the_warm_up_moves_the_critic_only(tmp_path):
    torch.set_num_threads(1)
    cfg = _network()
    torch.manual_seed(5)
    start = export_actor_npz(build_actor(cfg), cfg, tmp_path / "start.npz")
    base = ppo.PPOConfig(frames_per_batch=300, minibatch_size=100, epochs=2, iterations=3, seed=0, network=cfg)
    env = KinematicMergeEnv(KinematicMergeConfig(n_slots=2, merging_vehicles=2, main_vehicles=0))
    trainer = ppo.PPOTrainer(
        env, ppo.PPOConfig(**{**base.__dict__, "init_policy": str(start), "critic_warmup_iterations": 1})
    )
    loaded = _actor_arrays(trainer)
    fresh = ppo.PPOTrainer(env, base)  # same seed, no file: torch's initialisation differs from the file's
    assert any(not np.array_equal(a, b) for a, b in zip(loaded, _actor_arrays(fresh), strict=True))
    want = NumpyPolicy.load(start, obs_dim=None)
    np.testing.assert_array_equal(loaded[0], want.weights[0])
    critic0 = [p.detach().numpy().copy() for p in trainer.critic.parameters()]
    trainer.iterate()  # warm-up: the critic learns, the actor keeps the file's weights
    assert all(np.array_equal(a, b) for a, b in zip(loaded, _actor_arrays(trainer), strict=True))
    assert any(
        not np.array_equal(a, p.detach().numpy()) for a, p in zip(critic0, trainer.critic.parameters(), strict=True)
    )
    trainer.iterate()  # after the warm-up the actor trains
    assert any(not np.array_equal(a, b) for a, b in zip(loaded, _actor_arrays(trainer), strict=True))


def test_the_warm_up_leaves_an_iteration_for_the_actor():
    with pytest.raises(ConfigError, match=r"ppo\.critic_warmup_iterations"):
        ppo.PPOConfig(iterations=3, critic_warmup_iterations=3)
    with pytest.raises(ConfigError, match=r"ppo\.critic_warmup_iterations"):
        ppo.PPOConfig(critic_warmup_iterations=-1)
