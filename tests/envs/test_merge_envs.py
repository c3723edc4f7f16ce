"""The Gymnasium and PettingZoo faces of the merge task, checked with the libraries' own checkers.

Short scenarios (``sim.duration_s = 20``) keep each env's SUMO run well under a second; every env runs its
SUMO session in its own worker process, so several live in this one test process.
"""

from __future__ import annotations

import warnings

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test, parallel_seed_test

import rampmerge.envs
from rampmerge.envs import ENV_ID, MergeEnv, MergeParallelEnv
from rampmerge.errors import ConfigError

SHORT = {"sim": {"duration_s": 20.0}}


def rollout(env: gymnasium.Env, seed: int, steps: int = 40) -> tuple[list[np.ndarray], list[float], list[str]]:
    """Observations, rewards and outcomes of ``steps`` steps (resetting after each episode) with fixed actions."""
    obs, _ = env.reset(seed=seed)
    seen, rewards, outcomes = [obs], [], []
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(action)
        seen.append(obs)
        rewards.append(reward)
        if terminated or truncated:
            outcomes.append(info["outcome"])
            obs, _ = env.reset()
            seen.append(obs)
    return seen, rewards, outcomes


@pytest.fixture(scope="module")
def gym_env():
    env = gymnasium.make(ENV_ID, config=SHORT, render_mode="rgb_array")
    yield env
    env.close()


def test_registered_on_import() -> None:
    assert ENV_ID in gymnasium.registry
    assert gymnasium.registry[ENV_ID].entry_point == "rampmerge.envs.gym_env:MergeEnv"
    assert rampmerge.envs.MergeEnv is MergeEnv


def test_the_multi_lane_family_has_its_own_id_and_keeps_the_callers_tables() -> None:
    assert set(rampmerge.envs.ENV_IDS) <= set(gymnasium.registry)
    env = gymnasium.make("rampmerge/MergeMultiLane-v0", config=SHORT)
    try:
        scenario = env.unwrapped.scenario
        assert scenario.geometry.main_lanes == 3  # the family's table
        assert scenario.sim.duration_s == SHORT["sim"]["duration_s"]  # and the caller's over it
        obs, _ = env.reset(seed=3)
        assert env.observation_space.contains(obs)
        obs, *_ = env.step(env.action_space.sample())
        assert np.isfinite(obs).all()
    finally:
        env.close()
    paper = gymnasium.make(ENV_ID, config=SHORT)
    try:
        assert paper.unwrapped.scenario.geometry.main_lanes == 1
    finally:
        paper.close()


def test_the_layout_families_drive_their_roads_in_both_faces() -> None:
    for env_id, layout in (("rampmerge/MergeTaper-v0", "taper"), ("rampmerge/MergeLaneDrop-v0", "lane-drop")):
        env = gymnasium.make(env_id, config=SHORT)
        try:
            assert env.unwrapped.scenario.geometry.layout == layout
            obs, _ = env.reset(seed=3)
            assert env.observation_space.contains(obs)
        finally:
            env.close()
    parallel = rampmerge.envs.parallel_env("rampmerge/MergeLaneDrop-v0", config=SHORT)
    try:
        assert parallel.scenario.geometry.layout == "lane-drop"
        assert parallel.scenario.sim.duration_s == SHORT["sim"]["duration_s"]
        observations, _ = parallel.reset(seed=1)
        assert observations and set(observations) <= set(parallel.possible_agents)
    finally:
        parallel.close()


def test_gymnasium_env_checker_passes(gym_env) -> None:
    with warnings.catch_warnings():
        # the physical-unit action box and the unbounded observation are deliberate (docs/rl.md)
        warnings.filterwarnings("ignore", message=".*(symmetric and normalized|infinity).*")
        check_env(gym_env.unwrapped)


def test_episode_is_one_vehicle_until_it_finishes(gym_env) -> None:
    obs, info = gym_env.reset(seed=5)
    assert obs.shape == (9,) and obs.dtype == np.float32 and info["vehicle_id"].startswith("ramp.")
    assert info["scenario_seed"] == 5
    for _ in range(400):
        obs, reward, terminated, truncated, info = gym_env.step(gym_env.action_space.sample())
        assert np.isfinite(reward) and obs in gym_env.observation_space
        if terminated or truncated:
            break
    assert info["outcome"] in ("success", "collision", "road_edge", "timeout")
    assert terminated == (info["outcome"] != "timeout")
    with pytest.raises(RuntimeError, match="reset"):
        gym_env.step(gym_env.action_space.sample())


def test_render_draws_the_ground_truth(gym_env) -> None:
    gym_env.reset(seed=2)
    frame = gym_env.render()
    assert frame.shape == (320, 1000, 3) and frame.dtype == np.uint8
    # the learner is drawn in the RL colour
    assert (frame == np.array([240, 60, 60], dtype=np.uint8)).all(axis=-1).any()


def test_same_seed_same_episodes_across_instances_and_resets(gym_env) -> None:
    first = rollout(gym_env, seed=11)
    again = rollout(gym_env, seed=11)
    other = gymnasium.make(ENV_ID, config=SHORT)
    try:
        second = rollout(other, seed=11)
    finally:
        other.close()
    for run in (again, second):
        assert len(run[0]) == len(first[0])
        assert all(np.array_equal(a, b) for a, b in zip(first[0], run[0], strict=True))
        assert run[1] == first[1] and run[2] == first[2]
    assert first[2], "a rollout of 40 steps finishes at least one learner"


def test_two_instances_step_in_one_process() -> None:
    """libsumo allows one simulation per process: each env's worker process owns its own."""
    a, b = MergeEnv(config=SHORT), MergeEnv(config=SHORT)
    try:
        obs_a, _ = a.reset(seed=1)
        obs_b, _ = b.reset(seed=2)
        for _ in range(5):
            obs_a, *_ = a.step(np.zeros(2, dtype=np.float32))
            obs_b, *_ = b.step(np.zeros(2, dtype=np.float32))
        alone = MergeEnv(config=SHORT)
        try:
            obs, _ = alone.reset(seed=1)
            for _ in range(5):
                obs, *_ = alone.step(np.zeros(2, dtype=np.float32))
        finally:
            alone.close()
        assert np.array_equal(obs, obs_a)  # b's steps did not disturb a's simulation
        assert not np.array_equal(obs_a, obs_b)
    finally:
        a.close()
        b.close()
    a.close()  # closing twice is allowed


def test_async_vector_env_steps() -> None:
    # a spawned worker has not imported rampmerge.envs: "module:id" makes gymnasium import it first
    envs = gymnasium.vector.AsyncVectorEnv(
        [lambda: gymnasium.make(f"rampmerge.envs:{ENV_ID}", config=SHORT) for _ in range(2)], context="spawn"
    )
    try:
        obs, _ = envs.reset(seed=[3, 4])
        assert obs.shape == (2, 9)
        for _ in range(5):
            obs, reward, _, _, _ = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 9) and reward.shape == (2,) and np.isfinite(reward).all()
    finally:
        envs.close()


def test_v2x_beliefs_step() -> None:
    env = MergeEnv(config={**SHORT, "beliefs": {"mode": "v2x", "interferers": 5}})
    try:
        obs, _ = env.reset(seed=1)
        for _ in range(10):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            assert np.isfinite(obs).all() and np.isfinite(reward)
            if terminated or truncated:
                break
    finally:
        env.close()


def test_lateral_only_is_a_one_dimensional_steering_action() -> None:
    env = MergeEnv(config=SHORT, lateral_only=True)
    try:
        assert env.action_space.shape == (1,)
        assert env.action_space.high[0] == pytest.approx(np.radians(15.0))
        assert env.scenario.merge.lateral_only
        env.reset(seed=1)
        _, reward, *_ = env.step(env.action_space.sample())
        assert np.isfinite(reward)
    finally:
        env.close()


def test_bad_arguments_are_one_line_config_errors() -> None:
    with pytest.raises(ConfigError, match="render_mode"):
        MergeEnv(config=SHORT, render_mode="human")
    with pytest.raises(ConfigError, match="config"):
        MergeEnv(config=42)
    with pytest.raises(ConfigError, match=r"sim\.duration_s"):
        MergeEnv(config={"sim": {"duration_s": -1.0}})


def test_pettingzoo_parallel_api_test_passes() -> None:
    env = MergeParallelEnv(config=SHORT)
    try:
        assert env.possible_agents[0] == "ramp.0"
        with warnings.catch_warnings():
            # agents join late; most episodes draw fewer ramp vehicles than possible_agents bounds (docs/rl.md)
            warnings.filterwarnings("ignore", message="No agents present but not all possible_agents")
            parallel_api_test(env, num_cycles=300)
    finally:
        env.close()


def test_pettingzoo_seed_test_passes() -> None:
    parallel_seed_test(lambda: MergeParallelEnv(config=SHORT), num_cycles=30)


def test_parallel_agents_join_at_p_and_leave_with_an_outcome() -> None:
    env = MergeParallelEnv(config=SHORT)
    try:
        obs, infos = env.reset(seed=7)
        assert env.agents and set(obs) == set(env.agents) and set(infos) == set(env.agents)
        seen, finished = set(env.agents), {}
        while env.agents:
            actions = {a: env.action_space(a).sample() for a in env.agents}
            obs, rewards, terminated, truncated, infos = env.step(actions)
            assert set(rewards) == set(obs)
            for agent in obs:
                if terminated[agent] or truncated[agent]:
                    finished[agent] = infos[agent]["outcome"]
            seen |= set(env.agents)
            assert not set(env.agents) & set(finished)
        assert set(finished) == seen and len(seen) > 1
        with pytest.raises(ValueError, match="live agents"):
            env.reset(seed=7)
            env.step({})
    finally:
        env.close()


def test_the_extended_observation_reaches_the_gymnasium_space() -> None:
    """env.observation = "extended": the space and the observations have its 26 entries (the paper's 9 first)."""
    from rampmerge.control.mdp import EXTENDED_OBS_DIM

    env = MergeEnv(config=SHORT, env_config={"observation": "extended"}, lateral_only=True)
    try:
        obs, _ = env.reset(seed=1)
        assert env.observation_space.shape == obs.shape == (EXTENDED_OBS_DIM,)
        assert env.action_space.shape == (1,)
        obs, *_ = env.step(env.action_space.sample())
        assert obs.shape == (EXTENDED_OBS_DIM,)
    finally:
        env.close()
