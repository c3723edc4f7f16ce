"""The kinematic test bed honours the slot protocol; a short PPO run learns; checkpoints resume."""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest
import torch

from rampmerge.config_io import from_mapping
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.rl import ppo, ppo_io


def test_env_protocol_slot_reuse_and_outcomes():
    env = KinematicMergeEnv(KinematicMergeConfig(n_slots=2, merging_vehicles=3, main_vehicles=3))
    obs, valid = env.reset(1)
    assert obs.shape == (2, 9) and valid.tolist() == [True, False]
    outcomes: list[str] = []
    for _ in range(2000):
        straight = np.tile([0.5, 0.0], (2, 1))  # drive straight: never merges, fails past O in the accel lane
        res = env.step(straight)
        assert res.next_obs.shape == (2, 9)
        ended = res.terminated | res.truncated
        outcomes += [o for o, e in zip(res.outcome, ended, strict=True) if e]
        assert not (res.valid & ~np.isfinite(res.obs).all(axis=1)).any()
        if res.episode_over:
            break
    assert len(outcomes) == 3  # three vehicles, two slots: one slot was reused
    assert all(o in ("road_edge", "collision") for o in outcomes)


def test_env_same_seed_same_episode():
    def roll(seed):
        env = KinematicMergeEnv(KinematicMergeConfig(main_vehicles=4))
        out = [env.reset(seed)[0]]
        for _ in range(20):
            out.append(env.step(np.zeros((4, 2))).obs)
        return np.stack(out)

    np.testing.assert_array_equal(roll(5), roll(5))


def smoke_cfg(iterations: int) -> ppo.PPOConfig:
    return ppo.PPOConfig(frames_per_batch=600, minibatch_size=200, epochs=4, lr=3e-4, iterations=iterations, seed=0)


def env_factory() -> KinematicMergeEnv:
    return KinematicMergeEnv(KinematicMergeConfig(n_slots=2, merging_vehicles=2, main_vehicles=0))


def test_training_smoke_value_loss_drops_and_reward_improves(tmp_path):
    torch.set_num_threads(1)
    rows: list[dict[str, float]] = []
    ppo.train(env_factory, smoke_cfg(6), tmp_path, on_iteration=rows.append)
    for key in ("approx_kl", "clip_fraction", "explained_variance", "entropy", "env_steps_per_s"):
        assert all(math.isfinite(r[key]) for r in rows), key
    assert rows[-1]["value_loss"] < 0.5 * rows[0]["value_loss"]
    assert max(r["mean_episode_reward"] for r in rows[2:]) > rows[0]["mean_episode_reward"]
    with (tmp_path / ppo_io.PROGRESS_NAME).open() as fh:
        assert len(list(csv.DictReader(fh))) == 6


def test_checkpoint_weights_only_and_resume(tmp_path):
    torch.set_num_threads(1)
    first = ppo.train(env_factory, smoke_cfg(1), tmp_path)
    state = torch.load(tmp_path / ppo_io.CHECKPOINT_NAME, weights_only=True)
    assert state["iteration"] == 1
    resumed = ppo.train(env_factory, smoke_cfg(2), tmp_path)
    assert resumed.iteration == 2
    assert resumed.env_steps > first.env_steps
    with (tmp_path / ppo_io.PROGRESS_NAME).open() as fh:
        assert [r["iteration"] for r in csv.DictReader(fh)] == ["1.0", "2.0"]


def test_linear_learning_rate_schedule_and_checkpoint_metadata(tmp_path):
    torch.set_num_threads(1)
    cfg = dataclasses.replace(smoke_cfg(2), lr=1e-3, lr_schedule="linear")
    rows: list[dict[str, float]] = []
    ppo.train(env_factory, cfg, tmp_path, on_iteration=rows.append, metadata={"observation_gap_scale_m": 20.0})
    assert [r["lr"] for r in rows] == [1e-3, 0.5e-3]  # lr x (1 - i / iterations) for i = 0, 1
    state = torch.load(tmp_path / ppo_io.CHECKPOINT_NAME, weights_only=True)
    assert state["observation_gap_scale_m"] == 20.0
    from rampmerge.control.policy_numpy import NumpyPolicy
    from rampmerge.rl.export import export_checkpoint_npz

    policy = NumpyPolicy.load(export_checkpoint_npz(tmp_path / ppo_io.CHECKPOINT_NAME, tmp_path / "p.npz"))
    assert policy.observation_gap_scale_m == 20.0


def test_evaluate_accepts_a_checkpoint_and_matches_its_export(tmp_path):
    """`rampmerge evaluate --policy checkpoint.pt` exports on the fly: the same episodes as the .npz."""
    from rampmerge.cli import main
    from rampmerge.rl.export import export_checkpoint_npz

    torch.set_num_threads(1)
    ppo.train(env_factory, smoke_cfg(1), tmp_path / "run")
    ckpt = tmp_path / "run" / ppo_io.CHECKPOINT_NAME
    npz = export_checkpoint_npz(ckpt, tmp_path / "p.npz")
    common = ["--seeds", "1", "--config", str(tmp_path / "c.toml")]
    (tmp_path / "c.toml").write_text("[sim]\nduration_s = 12.0\n")
    assert main(["evaluate", "--policy", str(ckpt), "--out", str(tmp_path / "a"), *common]) == 0
    assert main(["evaluate", "--policy", str(npz), "--out", str(tmp_path / "b"), *common]) == 0
    episodes = [(tmp_path / d / "evaluation_episodes.csv").read_text() for d in ("a", "b")]
    assert episodes[0] == episodes[1] and "1000000" in episodes[0]


def test_same_seed_same_training(tmp_path):
    """Two runs with one seed give the same log (but wall-clock columns) and the same weights."""
    torch.set_num_threads(1)
    runs = [ppo.train(env_factory, smoke_cfg(2), tmp_path / name) for name in ("a", "b")]
    for key, value in runs[0].actor.state_dict().items():
        assert torch.equal(value, runs[1].actor.state_dict()[key]), key
    logs = [list(csv.DictReader((tmp_path / n / ppo_io.PROGRESS_NAME).open())) for n in ("a", "b")]
    for row_a, row_b in zip(*logs, strict=True):
        for key in row_a:
            if key not in ("wall_s", "env_steps_per_s"):
                assert row_a[key] == row_b[key], key


def test_one_rollout_path_so_ppo_collector_is_an_unknown_key():
    """The slot loop is PPO's one rollout path: a config that still chooses one gets the unknown-key error."""
    with pytest.raises(ConfigError, match=r"ppo\.collector"):
        from_mapping(ppo.PPOConfig, {"collector": "torchrl"}, "ppo")
