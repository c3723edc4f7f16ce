"""The public TorchRL env rolls out exactly as the slot loop: a TorchRL ``Collector`` over
:class:`~rampmerge.rl.torchrl_env.MergeTorchEnv` (batch = the agent slots) driven by the same policy and seeds
yields :func:`rampmerge.rl.ppo.collect`'s rollouts bit for bit (observations, actions, rewards, done flags,
episode stream, cursor state, level-start flags), and its specs pass TorchRL's ``check_env_specs``.

The collector part: a batch ends through the collector's interruptor, right after the step that completes the
frame count or at a decision state with no valid slot; :func:`collect_with_collector` then calls
``Collector.reset()`` if more frames are needed (the env's full reset skips such states). So the collector never
steps beyond the step that completes the frame count and leaves the cursor where ``collect`` leaves it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pytest
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType, check_env_specs

from rampmerge.envs.cursor import EnvCursor, Rollout
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.envs.protocol import OUTCOMES, StepResult
from rampmerge.envs.sumo_env import START_FIRST, START_LEVEL
from rampmerge.envs.workers import _AutoReset
from rampmerge.rl import ppo
from rampmerge.rl.models import ACTION_KEY, LOG_PROB_KEY, NetworkConfig, build_actor
from rampmerge.rl.torchrl_env import OBS_F64_KEY, OUTCOME_KEY, RETURN_KEY, START_LEVEL_KEY, VALID_KEY, MergeTorchEnv

CFG = KinematicMergeConfig(n_slots=2, merging_vehicles=3, main_vehicles=2)
NET = NetworkConfig()
FRAMES = 300  # two calls of 300 valid frames span ~30 episodes: ends, skips, slot reuse, a cut vehicle
TORCH_SEED, ENV_SEED = 1, 3


class _FrameBudget:
    """The collector's interruptor: a batch ends once ``frames`` valid transitions are stepped, or at a decision
    state with no valid slot (which only a full reset may skip, and only if frames are still needed)."""

    def __init__(self, env: MergeTorchEnv, frames: int) -> None:
        self.env = env
        self.stop_at = env.transitions + frames

    def collection_stopped(self) -> bool:
        return self.env.transitions >= self.stop_at or not self.env.cursor.valid.any()


def run_collector(actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig) -> TensorDictBase:
    """The collector's batches until ``frames`` valid transitions, concatenated: a TensorDict [S, T]."""
    env = MergeTorchEnv(cursor=cursor, network=network, action_mode=network.action_mode)
    # use_buffers=False: with preallocated buffers the collector calls the policy once at construction (to
    # find its output keys, outside the exploration context); collect() evaluates it only when it acts.
    # Every step has a valid slot, so `frames` steps are the most a batch needs; the interruptor ends it first.
    collector = Collector(
        env,
        actor,
        frames_per_batch=env.batch_size.numel() * frames,
        total_frames=-1,
        exploration_type=ExplorationType.RANDOM,
        use_buffers=False,
        auto_register_policy_transforms=False,
        interruptor=_FrameBudget(env, frames),
    )
    # TorchRL 0.15's interrupted rollout reads _final_rollout before it stacks the steps, and only
    # use_buffers=True makes one; without buffers the stacked steps replace it, so None is all it needs.
    if not hasattr(collector, "_final_rollout"):
        collector._final_rollout = None
    batches: list[TensorDictBase] = []
    n = 0
    try:
        it = iter(collector)
        while n < frames:
            batch = next(it)
            batches.append(batch)
            n += int(batch.get(VALID_KEY).sum())
            if n < frames and not cursor.valid.any():
                collector.reset()  # the env's full reset skips to an episode state with a valid slot
    finally:
        collector.shutdown()
    return batches[0] if len(batches) == 1 else torch.cat(batches, dim=-1)


def rollout_from_data(data: TensorDictBase, wall_s: float = 0.0) -> Rollout:
    """A collector TensorDict [S, T] as the slot-major :class:`Rollout` ([T, S, ...]) that ``collect`` builds."""

    def tm(key: str | tuple[str, str]) -> np.ndarray:
        a = data.get(key).numpy()
        if a.ndim == 3 and a.shape[-1] == 1:  # reward/done entries carry a trailing 1
            a = a[..., 0]
        return np.ascontiguousarray(np.swapaxes(a, 0, 1))

    arrays = {
        "observation": tm(OBS_F64_KEY),
        "action": tm(ACTION_KEY).astype(np.float64),
        "sample_log_prob": tm(LOG_PROB_KEY),
        "reward": tm(("next", "reward")),
        "next_observation": tm(("next", OBS_F64_KEY)),
        "terminated": tm(("next", "terminated")),
        "truncated": tm(("next", "truncated")),
    }
    outcome = tm(("next", OUTCOME_KEY))
    returns = tm(("next", RETURN_KEY))
    start_level = tm(("next", START_LEVEL_KEY))
    t_idx, s_idx = np.nonzero(outcome >= 0)  # time-major, slot order within a step: collect()'s order
    first = [(t, s) for t, s in zip(t_idx, s_idx, strict=True) if start_level[t, s] >= 0]
    return Rollout(
        arrays=arrays,
        valid=tm(VALID_KEY),
        episode_returns=[float(returns[t, s]) for t, s in zip(t_idx, s_idx, strict=True)],
        outcomes=[OUTCOMES[outcome[t, s]] for t, s in zip(t_idx, s_idx, strict=True)],
        env_steps=int(data.shape[-1]),
        wall_s=wall_s,
        first_vehicles=[(bool(start_level[t, s]), OUTCOMES[outcome[t, s]]) for t, s in first],
    )


def collect_with_collector(actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig) -> Rollout:
    """:func:`~rampmerge.rl.ppo.collect` through a TorchRL collector: the same Rollout and cursor state."""
    start = time.perf_counter()
    data = run_collector(actor, cursor, frames, network)
    return rollout_from_data(data, time.perf_counter() - start)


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


def test_torchrl_env_specs_match_its_data():
    torch.set_num_threads(1)
    torch.manual_seed(0)
    check_env_specs(MergeTorchEnv(cursor=EnvCursor(KinematicMergeEnv(CFG), ENV_SEED), network=NET))


@pytest.mark.parametrize("autoreset", [False, True], ids=["env", "autoreset"])
def test_short_calls_leave_the_cursor_where_collect_does(autoreset):
    # collect() skips a state with no valid slot only when it needs another frame; a call that ends in
    # such a state leaves it to the next call (the episode counter, saved in checkpoints, shows it).
    ref = run(ppo.collect, autoreset, calls=16, frames=37)
    got = run(collector_fn, autoreset, calls=16, frames=37)
    assert_same_runs(ref, got)
    assert any(not valid.any() for _, _, valid, _ in ref.cursors)  # the case was exercised


# The SUMO env flags the first ramp vehicle's last transition (``start_first``, ``start_level`` in its terms);
# MergeTorchEnv carries them as its next-only ``start_level``, so the progress columns come out the same.
class FlaggingEnv:
    """The kinematic env with sumo_env's flags on the first finished vehicle of each episode (level on odd
    episodes), so both values and the vehicles without flags occur."""

    def __init__(self) -> None:
        self.env = KinematicMergeEnv(CFG)
        self.n_slots, self.obs_dim = self.env.n_slots, self.env.obs_dim
        self.episodes = 0
        self.flagged = False

    def reset(self, seed: int) -> tuple[np.ndarray, np.ndarray]:
        self.episodes += 1
        self.flagged = False
        return self.env.reset(seed)

    def step(self, actions: np.ndarray) -> StepResult:
        res = self.env.step(actions)
        terms = [dict(t) for t in res.terms]
        for i in np.nonzero(res.terminated | res.truncated)[0]:
            if not self.flagged:
                terms[i].update({START_FIRST: 1.0, START_LEVEL: float(self.episodes % 2)})
                self.flagged = True
        return StepResult(
            res.next_obs,
            res.reward,
            res.terminated,
            res.truncated,
            res.outcome,
            res.obs,
            res.valid,
            res.episode_over,
            tuple(terms),
        )


def flagged_rollouts(collect_fn, calls: int = 2, frames: int = 300):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = build_actor(NET)
    torch.manual_seed(1)
    cursor = EnvCursor(FlaggingEnv(), 3)
    return [collect_fn(policy, cursor, frames) for _ in range(calls)]


def test_both_paths_give_the_same_first_vehicles_and_progress_columns():
    ref = flagged_rollouts(ppo.collect)
    got = flagged_rollouts(lambda policy, cursor, frames: collect_with_collector(policy, cursor, frames, NET))
    for a, b in zip(ref, got, strict=True):
        assert a.outcomes == b.outcomes
        assert a.first_vehicles == b.first_vehicles
        assert ppo.level_start_columns(a.first_vehicles) == ppo.level_start_columns(b.first_vehicles)
    flags = [level for r in ref for level, _ in r.first_vehicles]
    assert True in flags and False in flags  # both values occurred
    assert sum(len(r.first_vehicles) for r in ref) < sum(len(r.outcomes) for r in ref)  # and unflagged vehicles
