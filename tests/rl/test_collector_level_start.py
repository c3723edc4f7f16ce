"""Both rollout paths carry the level start's flags: the same first_vehicles, so the same progress columns.

The SUMO env flags the first ramp vehicle's last transition (``start_first``, ``start_level`` in its terms); the
slot loop reads them, and the TorchRL path must too (``MergeTorchEnv``'s next-only ``start_level``), or
``level_start_share`` / ``level_start_collision_rate`` are nan on one path and numbers on the other (issue 27:
bench_train's two trainings differed in these two columns only). A flagging wrapper of the kinematic test bed
stands in for SUMO.
"""

from __future__ import annotations

import numpy as np
import torch

from rampmerge.rl import ppo
from rampmerge.rl.collector import collect_with_collector
from rampmerge.rl.cursor import EnvCursor
from rampmerge.rl.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.rl.models import NetworkConfig, build_actor
from rampmerge.rl.protocol import StepResult
from rampmerge.rl.sumo_env import START_FIRST, START_LEVEL

CFG = KinematicMergeConfig(n_slots=2, merging_vehicles=3, main_vehicles=2)
NET = NetworkConfig()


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


def rollouts(collect_fn, calls: int = 2, frames: int = 300):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    policy = build_actor(NET)
    torch.manual_seed(1)
    cursor = EnvCursor(FlaggingEnv(), 3)
    return [collect_fn(policy, cursor, frames) for _ in range(calls)]


def test_both_paths_give_the_same_first_vehicles_and_progress_columns():
    ref = rollouts(ppo.collect)
    got = rollouts(lambda policy, cursor, frames: collect_with_collector(policy, cursor, frames, NET))
    for a, b in zip(ref, got, strict=True):
        assert a.outcomes == b.outcomes
        assert a.first_vehicles == b.first_vehicles
        assert ppo.level_start_columns(a.first_vehicles) == ppo.level_start_columns(b.first_vehicles)
    flags = [level for r in ref for level, _ in r.first_vehicles]
    assert True in flags and False in flags  # both values occurred
    assert sum(len(r.first_vehicles) for r in ref) < sum(len(r.outcomes) for r in ref)  # and unflagged vehicles
