"""The PPO rollout through a TorchRL ``Collector`` over the public env :class:`~rampmerge.rl.torchrl_env.MergeTorchEnv`.

:func:`collect_with_collector` drives a :class:`~rampmerge.rl.torchrl_env.MergeTorchEnv` over the trainer's
:class:`~rampmerge.rl.cursor.EnvCursor` (the env plus its episode stream; batch = the agent slots) with a
:class:`~torchrl.collectors.Collector` (TorchRL 0.15's name for the former ``SyncDataCollector``) and returns
the same :class:`~rampmerge.rl.cursor.Rollout` as :func:`~rampmerge.rl.ppo.collect`, bit for bit. Why the env
is as it is (decision input vs transition, ``done`` only where a vehicle finished, float64 entries, the
episode stream) is in :mod:`rampmerge.rl.torchrl_env`.

The collector part: a batch ends through the collector's interruptor, right after the step that completes the
frame count or at a decision state with no valid slot; :func:`collect_with_collector` then calls
``Collector.reset()`` if more frames are needed (the env's full reset skips such states). So the collector
never steps beyond the step that completes the frame count, the cursor is left where ``collect`` leaves it
and the next call continues identically. (A batch per step gave the same rollout, at ~0.8 ms more per step in
TorchRL's per-batch work.) ``Collector.reset()`` gives every slot a new ``traj_id`` (all are empty then).
Only ``wall_s`` differs.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector
from torchrl.envs.utils import ExplorationType

from rampmerge.rl.cursor import EnvCursor, Rollout
from rampmerge.rl.models import ACTION_KEY, LOG_PROB_KEY, NetworkConfig
from rampmerge.rl.protocol import OUTCOMES
from rampmerge.rl.torchrl_env import OBS_F64_KEY, OUTCOME_KEY, RETURN_KEY, START_LEVEL_KEY, VALID_KEY, MergeTorchEnv

__all__ = ["MergeTorchEnv", "SlotEnv", "collect_with_collector", "rollout_from_data", "run_collector"]


class SlotEnv(MergeTorchEnv):
    """The name this env had before it was public: :class:`MergeTorchEnv` over a given cursor."""

    def __init__(self, cursor: EnvCursor, network: NetworkConfig | None = None) -> None:
        super().__init__(cursor=cursor, network=network)


class _FrameBudget:
    """The collector's interruptor: a batch ends once ``frames`` valid transitions are stepped, or at a decision
    state with no valid slot (which only a full reset may skip, and only if frames are still needed)."""

    def __init__(self, env: MergeTorchEnv, frames: int) -> None:
        self.env = env
        self.stop_at = env.transitions + frames

    def collection_stopped(self) -> bool:
        return self.env.transitions >= self.stop_at or not self.env.cursor.valid.any()


def run_collector(
    actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig | None = None
) -> TensorDictBase:
    """The collector's batches until ``frames`` valid transitions, concatenated: a TensorDict [S, T]."""
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    env = MergeTorchEnv(cursor=cursor, network=network, action_mode=(network or NetworkConfig()).action_mode)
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


def collect_with_collector(
    actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig | None = None
) -> Rollout:
    """:func:`~rampmerge.rl.ppo.collect` through a TorchRL collector: the same Rollout and cursor state."""
    start = time.perf_counter()
    data = run_collector(actor, cursor, frames, network)
    return rollout_from_data(data, time.perf_counter() - start)
