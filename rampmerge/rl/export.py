"""Export the actor's weights to a plain ``.npz`` that :mod:`rampmerge.control.policy_numpy` evaluates without torch."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch import nn

from rampmerge.control.policy_numpy import FORMAT_VERSION, LEGACY_GAP_SCALE_M
from rampmerge.rl.models import BetaHead, NetworkConfig, build_actor


def _beta_head(actor: nn.Module) -> BetaHead:
    for module in actor.modules():
        if isinstance(module, BetaHead):
            return module
    raise TypeError("the actor contains no BetaHead")


def export_actor_npz(
    actor: nn.Module, cfg: NetworkConfig, path: str | Path, observation_gap_scale_m: float = LEGACY_GAP_SCALE_M
) -> Path:
    """Write ``W{i}``, ``b{i}`` (float32, [out, in] / [out]) of every Linear layer, the action bounds and metadata
    (``observation_gap_scale_m``: the dx divisor of the observations the actor was trained on)."""
    head = _beta_head(actor)
    linears = [m for m in head.net if isinstance(m, nn.Linear)]
    arrays: dict[str, np.ndarray] = {}
    for i, layer in enumerate(linears):
        arrays[f"W{i}"] = layer.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{i}"] = layer.bias.detach().cpu().numpy().astype(np.float32)
    p = Path(path)
    np.savez(
        p,
        **arrays,
        n_layers=np.array(len(linears)),
        action_low=np.array(cfg.action_low, dtype=np.float64),
        action_high=np.array(cfg.action_high, dtype=np.float64),
        activation=np.array("tanh"),
        observation_gap_scale_m=np.array(float(observation_gap_scale_m)),
        format_version=np.array(FORMAT_VERSION),
    )
    return p if p.suffix == ".npz" else p.with_suffix(p.suffix + ".npz")


def export_checkpoint_npz(checkpoint: str | Path, path: str | Path, cfg: NetworkConfig | None = None) -> Path:
    """Load a training checkpoint (``weights_only=True``) and export its actor (with the observation gap
    scale the checkpoint recorded; checkpoints from before it was recorded used 100 m)."""
    cfg = cfg or NetworkConfig()
    actor = build_actor(cfg)
    state = torch.load(Path(checkpoint), weights_only=True)
    actor.load_state_dict(state["actor"])
    gap_scale = float(state.get("observation_gap_scale_m", LEGACY_GAP_SCALE_M))
    return export_actor_npz(actor, cfg, path, gap_scale)
