"""A TorchRL collector over SlotEnv yields exactly collect()'s rollouts, episode stream and cursor state."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from rampmerge.rl import ppo
from rampmerge.rl.collector import SlotEnv, collect_with_collector, rollout_from_data, run_collector
from rampmerge.rl.cursor import EnvCursor, Rollout
from rampmerge.rl.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.rl.models import NetworkConfig, build_actor
from rampmerge.rl.parallel_env import _AutoReset
from rampmerge.rl.protocol import StepResult

CFG = KinematicMergeConfig(n_slots=2, merging_vehicles=3, main_vehicles=2)
NET = NetworkConfig()
FRAMES = 300  # two calls of 300 valid frames span ~30 episodes: ends, skips, slot reuse, a cut vehicle
TORCH_SEED, ENV_SEED = 1, 3


class CountingEnv:
    """The test bed, counting episode ends (to assert that the rollouts crossed some)."""

    def __init__(self) -> None:
        self.env = KinematicMergeEnv(CFG)
        self.n_slots, self.obs_dim = self.env.n_slots, self.env.obs_dim
        self.episode_overs = 0

    def reset(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        return self.env.reset(seed)

    def step(self, actions: np.ndarray) -> StepResult:
        res = self.env.step(actions)
        self.episode_overs += res.episode_over
        return res


@dataclass
class Run:
    rollouts: list[Rollout]
    cursors: list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]
    rng: torch.Tensor
    policy_calls: int
    counter: CountingEnv
    cursor: EnvCursor


def run(collect_fn, autoreset: bool, calls: int = 2, frames: int = FRAMES) -> Run:
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = build_actor(NET)
    policy_calls = []
    policy.register_forward_hook(lambda *_: policy_calls.append(1))
    counter = CountingEnv()
    # train_sumo.env_factory runs workers = 1 in-process as _AutoReset(env, 0): episode_over never reaches
    # the cursor, which then moves on only by skipping states with no valid slot.
    env = _AutoReset(counter, 0) if autoreset else counter
    torch.manual_seed(TORCH_SEED)
    cursor = EnvCursor(env, ENV_SEED)
    rollouts, cursors = [], []
    for _ in range(calls):
        rollouts.append(collect_fn(policy, cursor, frames))
        cursors.append((cursor.episode, cursor.obs.copy(), cursor.valid.copy(), cursor.returns.copy()))
    return Run(rollouts, cursors, torch.get_rng_state(), len(policy_calls), counter, cursor)


def assert_same_rollout(a: Rollout, b: Rollout) -> None:
    assert a.arrays.keys() == b.arrays.keys()
    for key in a.arrays:
        assert a.arrays[key].dtype == b.arrays[key].dtype, key
        np.testing.assert_array_equal(a.arrays[key], b.arrays[key], err_msg=key, strict=True)
    np.testing.assert_array_equal(a.valid, b.valid, strict=True)
    assert a.episode_returns == b.episode_returns
    assert a.outcomes == b.outcomes
    assert a.env_steps == b.env_steps


def assert_same_runs(ref: Run, got: Run) -> None:
    for a, b in zip(ref.rollouts, got.rollouts, strict=True):
        assert_same_rollout(a, b)
    for (ea, *sa), (eb, *sb) in zip(ref.cursors, got.cursors, strict=True):
        assert ea == eb  # the collector stepped no further than collect(): same episode stream afterwards
        for x, y in zip(sa, sb, strict=True):
            np.testing.assert_array_equal(x, y, strict=True)
    assert torch.equal(ref.rng, got.rng)
    # One policy evaluation per env step, as collect(): no probe call at the collector's construction.
    assert ref.policy_calls == got.policy_calls == sum(r.env_steps for r in ref.rollouts)


def collector_fn(policy, cursor, frames):
    return collect_with_collector(policy, cursor, frames, NET)


@pytest.mark.parametrize("autoreset", [False, True], ids=["env", "autoreset"])
def test_collector_rollouts_equal_collect_bit_for_bit(autoreset):
    ref = run(ppo.collect, autoreset)
    got = run(collector_fn, autoreset)
    assert_same_runs(ref, got)
    assert all(int(r.valid.sum()) >= FRAMES for r in ref.rollouts)

    # The rollouts cover what makes the slot protocol hard.
    assert ref.counter.episode_overs >= 1  # episodes ended inside the rollouts
    skips = ref.cursor.episode - (0 if autoreset else ref.counter.episode_overs)
    assert skips >= 1  # and states with no valid slot were skipped
    first = ref.rollouts[0]
    done = first.arrays["terminated"] | first.arrays["truncated"]
    reused = [s for t, s in zip(*np.nonzero(done), strict=True) if first.valid[t + 1 :, s].any()]
    assert reused  # a slot hosted a new vehicle after its vehicle finished
    assert (first.valid[-1] & ~done[-1]).any()  # a vehicle is cut by the first call and continued by the next
    assert ref.rollouts[1].valid[0][first.valid[-1] & ~done[-1]].all()


def test_torchrl_done_exactly_where_a_vehicle_finished():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = build_actor(NET)
    torch.manual_seed(TORCH_SEED)
    ref = ppo.collect(policy, EnvCursor(KinematicMergeEnv(CFG), ENV_SEED), FRAMES)
    torch.manual_seed(TORCH_SEED)
    data = run_collector(policy, EnvCursor(KinematicMergeEnv(CFG), ENV_SEED), FRAMES, NET)
    assert_same_rollout(ref, rollout_from_data(data))

    s, t = data.shape
    assert (s, t) == (CFG.n_slots, ref.env_steps)
    valid = data["valid"]
    done = data["next", "done"][..., 0]
    finished = torch.as_tensor((ref.arrays["terminated"] | ref.arrays["truncated"]).T)
    assert torch.equal(done, finished)
    assert int(done.sum()) == len(ref.outcomes)
    assert not (done & ~valid).any()  # padding (empty slots) never finishes
    assert torch.equal(done, data["next", "terminated"][..., 0] | data["next", "truncated"][..., 0])
    assert not data["done"].any()  # TorchRL's partial reset cleared done before the next decision
    assert torch.equal(data["next", "outcome"] >= 0, done)
    # ("next", "observation") is the acting vehicle's next_obs; the root is the decision input.
    assert torch.equal(
        data["next", "observation"],
        torch.as_tensor(ref.arrays["next_observation"], dtype=torch.float32).transpose(0, 1),
    )
    assert torch.equal(
        data["observation"], torch.as_tensor(ref.arrays["observation"], dtype=torch.float32).transpose(0, 1)
    )
    # The protocol's subtlety occurs here: a vehicle that keeps driving decides next on obs != its next_obs
    # (a neighbour spawned or finished), so the next root cannot be ("next", "observation").
    driving_on = valid[:, :-1] & ~done[:, :-1]
    differs = (data["next", "observation_f64"][:, :-1] != data["observation_f64"][:, 1:]).any(-1)
    assert (driving_on & differs).any()
    traj = data["collector", "traj_ids"]
    assert (traj[:, 1:] != traj[:, :-1])[done[:, :-1]].all()  # each finished vehicle closes a trajectory


def test_slot_env_specs_match_its_data():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    check_env_specs(SlotEnv(EnvCursor(KinematicMergeEnv(CFG), ENV_SEED), NET))


@pytest.mark.parametrize("autoreset", [False, True], ids=["env", "autoreset"])
def test_short_calls_leave_the_cursor_where_collect_does(autoreset):
    # collect() skips a state with no valid slot only when it needs another frame; a call that ends in
    # such a state leaves it to the next call (the episode counter, saved in checkpoints, shows it).
    ref = run(ppo.collect, autoreset, calls=16, frames=37)
    got = run(collector_fn, autoreset, calls=16, frames=37)
    assert_same_runs(ref, got)
    assert any(not valid.any() for _, _, valid, _ in ref.cursors)  # the case was exercised
