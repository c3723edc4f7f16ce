"""Export the actor's weights to a plain ``.npz`` that :mod:`rampmerge.control.policy_numpy` evaluates without torch."""

from __future__ import annotations

import io
import math
import pickle
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from rampmerge.atomic import write_bytes_atomic
from rampmerge.control.policy_numpy import FORMAT_VERSION, LEGACY_GAP_SCALE_M
from rampmerge.errors import ConfigError
from rampmerge.rl.models import BetaHead, NetworkConfig, build_actor


def _beta_head(actor: nn.Module) -> BetaHead:
    for module in actor.modules():
        if isinstance(module, BetaHead):
            return module
    raise TypeError("the actor contains no BetaHead")


def npz_path(path: str | Path) -> Path:
    """The file ``numpy.savez`` writes for ``path``: ``.npz`` is appended unless the name ends with it."""
    p = Path(path)
    return p if p.name.endswith(".npz") else p.with_name(p.name + ".npz")


def export_actor_npz(
    actor: nn.Module, cfg: NetworkConfig, path: str | Path, observation_gap_scale_m: float = LEGACY_GAP_SCALE_M
) -> Path:
    """Write ``W{i}``, ``b{i}`` (float32, [out, in] / [out]) of every Linear layer, the action bounds and metadata
    (``observation_gap_scale_m``: the dx divisor of the observations the actor was trained on).

    The file is written atomically (a reader, e.g. an evaluation of a run still training, sees the old
    policy or the new one, never part of one); the parent folders are created."""
    head = _beta_head(actor)
    linears = [m for m in head.net if isinstance(m, nn.Linear)]
    arrays: dict[str, np.ndarray] = {}
    for i, layer in enumerate(linears):
        arrays[f"W{i}"] = layer.weight.detach().cpu().numpy().astype(np.float32)
        arrays[f"b{i}"] = layer.bias.detach().cpu().numpy().astype(np.float32)
    buffer = io.BytesIO()
    np.savez(
        buffer,
        **arrays,
        n_layers=np.array(len(linears)),
        action_low=np.array(cfg.action_low, dtype=np.float64),
        action_high=np.array(cfg.action_high, dtype=np.float64),
        activation=np.array("tanh"),
        observation_gap_scale_m=np.array(float(observation_gap_scale_m)),
        format_version=np.array(FORMAT_VERSION),
    )
    p = npz_path(path)
    write_bytes_atomic(p, buffer.getvalue())
    return p


def _load_failure(exc: BaseException) -> str:
    """What was wrong with a file ``torch.load(weights_only=True)`` refused, in one line."""
    text = str(exc)
    if isinstance(exc, pickle.UnpicklingError) and "Weights only load failed" in text:
        found = re.search(r"GLOBAL (\S+)", text)
        what = f"it pickles {found.group(1)}" if found else "it pickles objects other than tensors"
        return f"a checkpoint of tensors and plain values only (weights_only=True refused it: {what})"
    if isinstance(exc, (KeyError, pickle.UnpicklingError)) or not text:  # KeyError: torch's magic-number lookup
        reason = "it is not a torch.save file"
    else:  # torch's messages run on for lines; the first sentence says what failed
        reason = " ".join(text.split()).split(". ")[0][:160]
    return f"an intact checkpoint.pt written by rampmerge train ({reason})"


def load_checkpoint(checkpoint: str | Path, field: str = "checkpoint") -> dict[str, Any]:
    """The state dict of a training checkpoint, loaded with ``weights_only=True``; a missing, truncated,
    foreign or refused file is a :class:`ConfigError` naming ``field``."""
    p = Path(checkpoint)
    if not p.is_file():
        raise ConfigError(field, str(p), "an existing checkpoint.pt written by rampmerge train")
    try:
        state = torch.load(p, weights_only=True, map_location="cpu")
    except Exception as exc:  # torch.load's errors on foreign bytes are an open set: KeyError
        # (text), EOFError (empty), RuntimeError (truncated zip), UnpicklingError (a payload weights_only refuses)
        raise ConfigError(field, str(p), _load_failure(exc)) from None
    if not isinstance(state, dict) or not isinstance(state.get("actor"), dict):
        raise ConfigError(field, str(p), "a checkpoint.pt written by rampmerge train (it has no 'actor' state)")
    return state


def export_checkpoint_npz(
    checkpoint: str | Path,
    path: str | Path,
    cfg: NetworkConfig | None = None,
    field: str = "checkpoint",
    out_field: str = "out",
) -> Path:
    """Load a training checkpoint (``weights_only=True``) and export its actor (with the observation gap
    scale the checkpoint recorded; checkpoints from before it was recorded used 100 m).

    Every way the checkpoint can be unusable (missing, not a checkpoint, truncated, refused by
    ``weights_only``, an actor of another shape, non-finite weights) is a :class:`ConfigError` naming
    ``field`` (the command's argument); an unwritable ``path`` names ``out_field``. Nothing is written then."""
    cfg = cfg or NetworkConfig()
    state = load_checkpoint(checkpoint, field)
    actor = build_actor(cfg)
    try:
        actor.load_state_dict(state["actor"])
    except (RuntimeError, KeyError, TypeError, ValueError) as exc:
        reason = " ".join(str(exc).split())[:160]
        raise ConfigError(
            field, str(checkpoint), f"a checkpoint of an actor with hidden layers {cfg.hidden} ({reason})"
        ) from None
    if not all(bool(torch.isfinite(p).all()) for p in actor.parameters()):
        raise ConfigError(field, str(checkpoint), "a checkpoint whose actor weights are finite (it holds nan or inf)")
    try:
        gap_scale = float(state.get("observation_gap_scale_m", LEGACY_GAP_SCALE_M))
    except (TypeError, ValueError, RuntimeError):  # RuntimeError: a tensor of several elements
        gap_scale = math.nan
    if not (math.isfinite(gap_scale) and gap_scale > 0):
        raise ConfigError(field, str(checkpoint), "a checkpoint whose observation_gap_scale_m is a positive number")
    try:
        return export_actor_npz(actor, cfg, path, gap_scale)
    except OSError as exc:
        raise ConfigError(out_field, str(path), f"a writable .npz path ({exc.strerror or exc})") from None
