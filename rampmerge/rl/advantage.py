"""Slot-major rollouts to per-agent trajectories, and GAE on them (:class:`torchrl.objectives.value.GAE`).

A rollout holds arrays of shape [T, S] (T decision steps, S agent slots) plus a validity mask. Only valid
entries are transitions; a slot is reused by a new vehicle after its ``done``. :func:`flatten_valid` keeps
the valid entries, orders them slot by slot and in time within a slot, and marks ``done`` at the end of
every vehicle's trajectory and at the last entry of each slot (the rollout cut: ``terminated`` stays
False there, so GAE bootstraps with V(next observation)). One GAE call over the flat sequence then equals
per-agent GAE, because GAE's recursion stops at every ``done`` and bootstraps only where ``terminated`` is
False. Invalid entries never reach GAE or the loss (ClipPPOLoss does not mask).
"""

from __future__ import annotations

import numpy as np
import torch
from numpy.typing import NDArray
from tensordict import TensorDict
from torchrl.objectives.value import GAE

from rampmerge.rl.models import OBS_KEY


def flatten_order(valid: NDArray[np.bool_]) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """(t, s) indices of the valid entries of a [T, S] mask, slot-major, time-ascending within a slot."""
    t_idx, s_idx = np.nonzero(valid)
    order = np.lexsort((t_idx, s_idx))
    return t_idx[order], s_idx[order]


def flatten_valid(rollout: dict[str, NDArray], valid: NDArray[np.bool_]) -> TensorDict:
    """Flat TensorDict [N] of the valid transitions of a rollout (keys: see :func:`Rollout.arrays`).

    ``rollout`` holds ``observation`` [T, S, D], ``action`` [T, S, A], ``sample_log_prob`` [T, S],
    ``reward`` [T, S], ``next_observation`` [T, S, D], ``terminated`` [T, S], ``truncated`` [T, S].
    """
    t, s = flatten_order(valid)
    n = t.size
    terminated = rollout["terminated"][t, s].astype(bool)
    done = terminated | rollout["truncated"][t, s].astype(bool)
    if n:
        slot_end = np.ones(n, dtype=bool)
        slot_end[:-1] = s[1:] != s[:-1]
        done |= slot_end

    def f32(a: NDArray) -> torch.Tensor:
        return torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32)

    return TensorDict(
        {
            OBS_KEY: f32(rollout["observation"][t, s]),
            "action": f32(rollout["action"][t, s]),
            "sample_log_prob": f32(rollout["sample_log_prob"][t, s]),
            "slot": torch.as_tensor(s, dtype=torch.int64),
            "step": torch.as_tensor(t, dtype=torch.int64),
            "next": {
                OBS_KEY: f32(rollout["next_observation"][t, s]),
                "reward": f32(rollout["reward"][t, s])[:, None],
                "done": torch.as_tensor(done)[:, None],
                "terminated": torch.as_tensor(terminated)[:, None],
            },
        },
        batch_size=[n],
    )


def make_gae(critic: torch.nn.Module, gamma: float, lmbda: float) -> GAE:
    """TorchRL GAE with explicit keys; ``average_gae`` off (normalisation, if any, happens in the loss)."""
    gae = GAE(gamma=gamma, lmbda=lmbda, value_network=critic, average_gae=False)
    gae.set_keys(
        advantage="advantage",
        value_target="value_target",
        value="state_value",
        reward="reward",
        done="done",
        terminated="terminated",
    )
    return gae


@torch.no_grad()
def compute_advantages(flat: TensorDict, gae: GAE) -> TensorDict:
    """Adds ``advantage``, ``value_target`` and ``state_value`` to a flat [N] TensorDict (time is its only dim)."""
    if flat.batch_size[0] == 0:
        return flat
    return gae(flat)
