"""Per-agent GAE on a small multi-agent trajectory with slot reuse equals a hand computation."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn
from torchrl.modules import ValueOperator

from rampmerge.rl.advantage import compute_advantages, flatten_valid, make_gae

GAMMA, LAMBDA = 0.9, 0.8


def linear_critic() -> tuple[ValueOperator, np.ndarray, float]:
    net = nn.Linear(3, 1)
    w = np.array([0.5, -1.0, 2.0])
    with torch.no_grad():
        net.weight.copy_(torch.tensor(w[None, :], dtype=torch.float32))
        net.bias.fill_(0.25)
    return ValueOperator(net, in_keys=["observation"]), w, 0.25


def hand_gae(traj, value):
    """One vehicle's transitions [(obs, reward, next_obs, terminated, cut)], in time order."""
    adv = np.zeros(len(traj))
    running = 0.0
    for i in reversed(range(len(traj))):
        obs, rew, nxt, term, end = traj[i]
        delta = rew + GAMMA * (0.0 if term else value(nxt)) - value(obs)
        running = delta + (0.0 if end else GAMMA * LAMBDA * running)
        adv[i] = running
    return adv


def test_flat_gae_equals_per_agent_gae_with_slot_reuse():
    rng = np.random.default_rng(3)
    t_len, slots, dim = 6, 2, 3
    # slot 0: vehicle A for t=0..2 (terminates at 2), vehicle B for t=3..5 (still driving: cut by the rollout end)
    # slot 1: empty at t=0, vehicle C for t=1..3 (truncated at 3: bootstrap), empty t=4, vehicle D at t=5 (cut)
    valid = np.array([[1, 0], [1, 1], [1, 1], [1, 1], [1, 0], [1, 1]], dtype=bool)
    terminated = np.zeros((t_len, slots), dtype=bool)
    truncated = np.zeros((t_len, slots), dtype=bool)
    terminated[2, 0] = True
    truncated[3, 1] = True
    rollout = {
        "observation": rng.normal(size=(t_len, slots, dim)),
        "action": rng.normal(size=(t_len, slots, 2)),
        "sample_log_prob": rng.normal(size=(t_len, slots)),
        "reward": rng.normal(size=(t_len, slots)),
        "next_observation": rng.normal(size=(t_len, slots, dim)),
        "terminated": terminated,
        "truncated": truncated,
    }
    # garbage in the invalid entries must not matter
    rollout["reward"][~valid] = 1e6
    rollout["observation"][~valid] = 1e6
    critic, w, b = linear_critic()
    flat = compute_advantages(flatten_valid(rollout, valid), make_gae(critic, GAMMA, LAMBDA))

    def value(o):
        return float(np.asarray(o, dtype=np.float32) @ w + b)

    def traj(slot, steps, term_at=None, trunc_at=None):
        out = []
        for k, t in enumerate(steps):
            last = k == len(steps) - 1
            out.append(
                (
                    rollout["observation"][t, slot],
                    rollout["reward"][t, slot],
                    rollout["next_observation"][t, slot],
                    t == term_at,
                    last,
                )
            )
        return out

    vehicles = [
        (0, [0, 1, 2], 2, None),
        (0, [3, 4, 5], None, None),
        (1, [1, 2, 3], None, 3),
        (1, [5], None, None),
    ]
    expected = {}
    for slot, steps, term_at, trunc_at in vehicles:
        for t, a in zip(steps, hand_gae(traj(slot, steps, term_at, trunc_at), value), strict=True):
            expected[(slot, t)] = a
    got = {
        (int(s), int(t)): float(a)
        for s, t, a in zip(flat["slot"], flat["step"], flat["advantage"].squeeze(-1), strict=True)
    }
    assert set(got) == set(expected)  # exactly the valid entries
    for key, value_ in expected.items():
        assert got[key] == pytest.approx(value_, rel=1e-5, abs=1e-5), key
    # value targets are advantage + V(s)
    np.testing.assert_allclose(
        flat["value_target"].numpy(), (flat["advantage"] + flat["state_value"]).numpy(), rtol=1e-6, atol=1e-6
    )
