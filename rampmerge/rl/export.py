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
from rampmerge.control.mdp import SPEC_FIELDS, ObservationSpec, observation_sets
from rampmerge.control.policy_numpy import ACTION_MODES, FORMAT_VERSION, LEGACY_GAP_SCALE_M, spec_arrays
from rampmerge.errors import ConfigError
from rampmerge.rl.models import BetaHead, NetworkConfig, build_actor

MAX_OBS_DIM = 1024
"""Largest observation a checkpoint may record (the paper's has 9 entries, the extended one 26)."""


def _beta_head(actor: nn.Module) -> BetaHead:
    for module in actor.modules():
        if isinstance(module, BetaHead):
            return module
    raise TypeError("the actor contains no BetaHead")


def npz_path(path: str | Path) -> Path:
    """The file ``numpy.savez`` writes for ``path``: ``.npz`` is appended unless the name ends with it."""
    p = Path(path)
    return p if p.name.endswith(".npz") else p.with_name(p.name + ".npz")


def policy_metadata(
    cfg: NetworkConfig, observation: ObservationSpec, steer_rate_limit_deg_per_s: float = 0.0
) -> dict[str, object]:
    """What a checkpoint records besides the weights so that its export carries everything needed to run it:
    the action mode, the observation set and every divisor, the steering-rate limit of training (plain values:
    ``weights_only=True`` loads them)."""
    return {
        "action_mode": cfg.action_mode,
        "steer_rate_limit_deg_per_s": float(steer_rate_limit_deg_per_s),
        "obs_dim": cfg.obs_dim,
        "observation_set": observation.observation_set,
        **{f"observation_{name}": float(getattr(observation, name)) for name in SPEC_FIELDS},
    }


def observation_of_checkpoint(state: dict[str, Any]) -> ObservationSpec:
    """The observation a checkpoint's actor was trained on; a checkpoint from before format 3 recorded only the
    gap scale (or nothing: 100 m), with the paper's other divisors."""
    if "observation_set" not in state:
        return ObservationSpec(gap_scale_m=float(state.get("observation_gap_scale_m", LEGACY_GAP_SCALE_M)))
    values = {name: float(state[f"observation_{name}"]) for name in SPEC_FIELDS}
    return ObservationSpec(observation_set=str(state["observation_set"]), **values)


def export_actor_npz(
    actor: nn.Module,
    cfg: NetworkConfig,
    path: str | Path,
    observation: ObservationSpec | float = LEGACY_GAP_SCALE_M,
    steer_rate_limit_deg_per_s: float = 0.0,
) -> Path:
    """Write ``W{i}``, ``b{i}`` (float32, [out, in] / [out]) of every Linear layer, the action bounds and
    what running the actor needs (file format 3): ``action_mode`` (``cfg``'s), the observation set and every
    divisor of ``observation`` (a number is the dx divisor of a paper observation on the paper's ramp), and the
    steering-rate limit the actor was trained under (deg/s, 0 = none).

    The file is written atomically (a reader, e.g. an evaluation of a run still training, sees the old
    policy or the new one, never part of one); the parent folders are created."""
    if not isinstance(observation, ObservationSpec):
        observation = ObservationSpec(gap_scale_m=float(observation))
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
        action_mode=np.array(cfg.action_mode),
        **spec_arrays(observation),
        steer_rate_limit_deg_per_s=np.array(float(steer_rate_limit_deg_per_s)),
        format_version=np.array(FORMAT_VERSION),
    )
    p = npz_path(path)
    write_bytes_atomic(p, buffer.getvalue())
    return p


def check_init_policy(
    path: str | Path, cfg: NetworkConfig, observation: ObservationSpec, field: str = "ppo.init_policy"
) -> None:
    """Refuse, naming ``field``, an exported policy that cannot start an actor of ``cfg`` trained on
    ``observation``: another action mode, observation set or divisor, or layer shapes (read without torch,
    before any env starts)."""
    from rampmerge.control.policy_numpy import NumpyPolicy

    policy = NumpyPolicy.load(path, obs_dim=None, field=field)
    if policy.action_mode != cfg.action_mode:
        allowed = f"a policy with action_mode {cfg.action_mode} (it has {policy.action_mode})"
        raise ConfigError(field, str(path), allowed)
    if policy.observation != observation:
        raise ConfigError(
            field, str(path), f"a policy trained on this run's observation ({observation}; it has {policy.observation})"
        )
    want = [cfg.obs_dim, *cfg.hidden, 2 * cfg.action_dim]
    have = [int(policy.weights[0].shape[1]), *(int(w.shape[0]) for w in policy.weights)]
    if have != want:
        raise ConfigError(field, str(path), f"a policy with layer widths {want} (it has {have})")


def load_actor_npz(actor: nn.Module, path: str | Path, field: str = "ppo.init_policy") -> None:
    """Set the actor's weights to an exported policy's (the inverse of :func:`export_actor_npz`; float32 both
    ways, so the export of the loaded actor is the file's arrays bit for bit). Shapes are checked."""
    from rampmerge.control.policy_numpy import NumpyPolicy

    policy = NumpyPolicy.load(path, obs_dim=None, field=field)
    linears = [m for m in _beta_head(actor).net if isinstance(m, nn.Linear)]
    shapes = [tuple(layer.weight.shape) for layer in linears]
    if shapes != [tuple(w.shape) for w in policy.weights]:
        raise ConfigError(field, str(path), f"a policy with layers {shapes}")
    with torch.no_grad():
        for layer, w, b in zip(linears, policy.weights, policy.biases, strict=True):
            layer.weight.copy_(torch.as_tensor(w, dtype=layer.weight.dtype))
            layer.bias.copy_(torch.as_tensor(b, dtype=layer.bias.dtype))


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
    """Load a training checkpoint (``weights_only=True``) and export its actor, with the action mode, observation
    set and divisors the checkpoint recorded (checkpoints from before format 3 recorded only the gap scale, or
    nothing: 100 m; their actors are full-action, paper-observation ones).

    Every way the checkpoint can be unusable (missing, not a checkpoint, truncated, refused by
    ``weights_only``, an actor of another shape, non-finite weights) is a :class:`ConfigError` naming
    ``field`` (the command's argument); an unwritable ``path`` names ``out_field``. Nothing is written then."""
    state = load_checkpoint(checkpoint, field)
    if cfg is None:
        mode = str(state.get("action_mode", "full"))
        if mode not in ACTION_MODES:
            raise ConfigError(field, str(checkpoint), f"a checkpoint whose action_mode is {' or '.join(ACTION_MODES)}")
        obs_dim = state.get("obs_dim", NetworkConfig.obs_dim)
        if isinstance(obs_dim, bool) or not isinstance(obs_dim, int) or not 1 <= obs_dim <= MAX_OBS_DIM:
            # a damaged value would build a wrong actor, or one too large to allocate
            raise ConfigError(field, str(checkpoint), f"a checkpoint whose obs_dim is an integer 1 .. {MAX_OBS_DIM}")
        cfg = NetworkConfig(obs_dim=obs_dim, action_mode=mode)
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
        observation = observation_of_checkpoint(state)
        divisors = [float(getattr(observation, name)) for name in SPEC_FIELDS]
    except (TypeError, ValueError, RuntimeError, KeyError):  # RuntimeError: a tensor of several elements
        observation, divisors = None, [math.nan]
    if observation is None or not all(math.isfinite(v) and v > 0 for v in divisors):
        raise ConfigError(field, str(checkpoint), "a checkpoint whose observation divisors are positive numbers")
    if observation.observation_set not in observation_sets():
        raise ConfigError(
            field, str(checkpoint), f"a checkpoint whose observation_set is {' or '.join(observation_sets())}"
        )
    try:
        rate_limit = float(state.get("steer_rate_limit_deg_per_s", 0.0))
    except (TypeError, ValueError, RuntimeError):
        rate_limit = math.nan
    if not (math.isfinite(rate_limit) and rate_limit >= 0):
        raise ConfigError(field, str(checkpoint), "a checkpoint whose steer_rate_limit_deg_per_s is a number >= 0")
    try:
        return export_actor_npz(actor, cfg, path, observation, rate_limit)
    except OSError as exc:
        raise ConfigError(out_field, str(path), f"a writable .npz path ({exc.strerror or exc})") from None
