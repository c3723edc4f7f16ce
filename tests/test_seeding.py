"""Every derivation of rampmerge.seeding equals the formula it replaced, written out here literally.

The old formulas are copied from the modules that used to hold them (seeding.split_seed with four streams,
sim.v2x_beliefs.child_seed, v2x.sidelink's per-vehicle keys, v2x.cli's pdr streams, studies.aoi_merge's streams,
envs.cursor.EnvCursor.episode_seed, envs.workers.episode_seed). Equal here means the shipped policy's training,
fig-aor's common random numbers and the regression hashes cannot have moved.
"""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge import seeding
from rampmerge.envs.cursor import EnvCursor
from rampmerge.envs.protocol import StepResult
from rampmerge.envs.workers import _AutoReset
from rampmerge.v2x.rng import key_from

SEEDS = (0, 1, 2, 7, 123_456, 2**31 - 1, 2**40 + 5)


def assert_same_stream(new: np.random.SeedSequence, old: np.random.SeedSequence) -> None:
    assert (new.entropy, new.spawn_key, new.pool_size) == (old.entropy, old.spawn_key, old.pool_size)
    np.testing.assert_array_equal(new.generate_state(8), old.generate_state(8))
    np.testing.assert_array_equal(np.random.default_rng(new).random(5), np.random.default_rng(old).random(5))


@pytest.mark.parametrize("root", SEEDS)
def test_split_seed_equals_the_four_stream_spawn(root):
    old = np.random.SeedSequence(root).spawn(4)  # the old sumo/traffic/v2x/policy split
    new = seeding.split_seed(root)
    assert new.root == root
    assert new.sumo_seed == int(old[0].generate_state(1, dtype=np.uint32)[0] >> 1)
    assert 0 <= new.sumo_seed < 2**31
    assert_same_stream(new.traffic, old[1])
    assert_same_stream(new.v2x, old[2])
    np.testing.assert_array_equal(new.traffic_rng().random(4), np.random.default_rng(old[1]).random(4))


def test_run_seeds_have_no_policy_stream():
    assert seeding.STREAMS == ("sumo", "traffic", "v2x")
    assert not hasattr(seeding.split_seed(0), "policy")


@pytest.mark.parametrize("root", SEEDS)
def test_child_seed_is_spawns_child_without_the_counter(root):
    parent = seeding.split_seed(root).v2x
    for index in (0, 1, 2, 1 << 30):
        old = np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, index))  # v2x_beliefs' formula
        assert_same_stream(seeding.child_seed(parent, index), old)
    spawned = np.random.SeedSequence(root).spawn(3)
    for index in range(3):
        assert_same_stream(seeding.child_seed(np.random.SeedSequence(root), index), spawned[index])
    # Asking twice gives the same stream (spawn would hand out the next child).
    assert_same_stream(seeding.child_seed(parent, 1), seeding.child_seed(parent, 1))


def test_v2x_belief_streams_keep_their_indices():
    assert (seeding.V2X_ENGINE, seeding.V2X_PHASES, seeding.V2X_INTERFERERS) == (0, 1, 2)


@pytest.mark.parametrize("root", SEEDS)
def test_sidelink_vehicle_and_shadow_streams(root):
    engine = seeding.child_seed(seeding.split_seed(root).v2x, seeding.V2X_ENGINE)
    sk = engine.spawn_key
    for uid in (0, 1, 5, 200):
        for purpose, old_purpose in ((seeding.SIDELINK_MAC, 0), (seeding.SIDELINK_CHANNEL, 1)):
            old = np.random.SeedSequence(engine.entropy, spawn_key=(*sk, uid, old_purpose))
            new = seeding.vehicle_seed(engine, uid, purpose)
            assert_same_stream(new, old)
            assert key_from(new) == key_from(old)
    old_shadow = np.random.SeedSequence(engine.entropy, spawn_key=(*sk, 1 << 30))
    assert key_from(seeding.shadow_seed(engine)) == key_from(old_shadow)
    # A bare engine seed (the pdr command, the tests) works the same way.
    bare = np.random.SeedSequence(root)
    assert key_from(seeding.vehicle_seed(bare, 3, 1)) == key_from(np.random.SeedSequence(root, spawn_key=(3, 1)))


@pytest.mark.parametrize("seed", SEEDS)
def test_pdr_streams_equal_spawn_two(seed):
    old_mobility, old_engine = np.random.SeedSequence(seed).spawn(2)
    mobility, engine = seeding.pdr_streams(seed)
    assert_same_stream(mobility, old_mobility)
    assert_same_stream(engine, old_engine)


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("interferers", [0, 20, 40])
def test_aoi_merge_streams_equal_merge_aoi_spawn_three(seed, interferers):
    old = np.random.SeedSequence([seed, interferers]).spawn(3)  # studies.aoi_merge.control_instant_samples, before
    new = seeding.aoi_merge_streams(seed, interferers)
    assert len(new) == 3
    for n, o in zip(new, old, strict=True):
        assert_same_stream(n, o)
    # The control phases fig-aor draws from its third stream.
    np.testing.assert_array_equal(
        np.random.default_rng(new[2]).integers(0, 100, 12), np.random.default_rng(old[2]).integers(0, 100, 12)
    )


def test_aoi_merge_streams_share_traffic_across_schemes_not_interferer_levels():
    a, b = seeding.aoi_merge_streams(3, 20), seeding.aoi_merge_streams(3, 40)
    assert not np.array_equal(a[0].generate_state(4), b[0].generate_state(4))


@pytest.mark.parametrize("seed", SEEDS)
def test_cursor_episode_seed_equals_old_formula(seed):
    for episode in (0, 1, 2, 17, 10_000):
        old = int(np.random.SeedSequence([seed, episode]).generate_state(1)[0])
        assert seeding.cursor_episode_seed(seed, episode) == old


@pytest.mark.parametrize("seed", SEEDS)
def test_worker_episode_seed_equals_old_formula_and_stays_above_evaluation(seed):
    for worker in (0, 1, 3):
        for k in (0, 1, 9):
            old = 2**40 + int(np.random.SeedSequence([seed, worker, k]).generate_state(1)[0])
            got = seeding.worker_episode_seed(seed, worker, k)
            assert got == old
            assert got >= seeding.TRAINING_SEED_BASE > 1_000_000 + 10_000  # evaluation seeds: 1_000_000 + i


class _Recorder:
    """An env that records its reset seeds and ends its episode on every step."""

    n_slots, obs_dim = 1, 2

    def __init__(self) -> None:
        self.resets: list[int] = []

    def reset(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        self.resets.append(seed)
        return np.zeros((1, 2)), np.ones(1, dtype=bool)

    def step(self, actions: np.ndarray) -> StepResult:
        z = np.zeros(1)
        f = np.zeros(1, dtype=bool)
        return StepResult(np.zeros((1, 2)), z, f, f, ("",), np.zeros((1, 2)), ~f, True, ())


def test_env_cursor_resets_with_the_old_episode_seeds():
    env = _Recorder()
    cursor = EnvCursor(env, 5, episode=3)
    cursor.next_episode()
    cursor.next_episode()
    assert env.resets == [int(np.random.SeedSequence([5, e]).generate_state(1)[0]) for e in (3, 4, 5)]


def test_autoreset_worker_resets_with_the_old_worker_seeds():
    env = _Recorder()
    worker = _AutoReset(env, 2)
    worker.reset(99)
    worker.step(np.zeros((1, 2)))
    worker.step(np.zeros((1, 2)))
    assert env.resets == [2**40 + int(np.random.SeedSequence([99, 2, k]).generate_state(1)[0]) for k in (0, 1, 2)]
