"""Evaluate an exported actor (``.npz`` from :mod:`rampmerge.rl.export`) with numpy only: no torch at run time.

The network is Linear -> tanh -> ... -> Linear (4 outputs); concentrations c = softplus(out) + 1 with
concentration1 = c[:2], concentration0 = c[2:] per action entry (a, delta). The deterministic action is
the Beta mean c1 / (c1 + c0) scaled to [low, high]; :meth:`NumpyPolicy.sample` draws from the Betas with
a caller-owned generator (unit samples clipped to [1e-6, 1 - 1e-6] as in training).

File format 2 adds ``observation_gap_scale_m``, the dx divisor of the observation the actor was trained on
(:class:`rampmerge.control.mdp.ObservationConfig`); format 1 files predate it and used 100 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge.errors import ConfigError

FORMAT_VERSION = 2
LEGACY_GAP_SCALE_M = 100.0
"""The dx divisor of format-1 files."""
_EPS = 1e-6


@dataclass(frozen=True)
class NumpyPolicy:
    """Weights and action bounds of an exported actor."""

    weights: tuple[NDArray[np.float64], ...]
    biases: tuple[NDArray[np.float64], ...]
    action_low: NDArray[np.float64]
    action_high: NDArray[np.float64]
    observation_gap_scale_m: float = LEGACY_GAP_SCALE_M
    """dx divisor of the observation this actor expects (m)."""

    @classmethod
    def load(cls, path: str | Path) -> NumpyPolicy:
        p = Path(path)
        if not p.is_file():
            raise ConfigError("policy", str(p), "an existing .npz exported by rampmerge.rl.export")
        with np.load(p, allow_pickle=False) as data:
            version = int(data["format_version"])
            if version not in (1, FORMAT_VERSION):
                raise ConfigError("policy", str(p), f"format_version 1 or {FORMAT_VERSION} (file has {version})")
            n = int(data["n_layers"])
            weights = tuple(data[f"W{i}"].astype(np.float64) for i in range(n))
            biases = tuple(data[f"b{i}"].astype(np.float64) for i in range(n))
            gap_scale = float(data["observation_gap_scale_m"]) if version >= 2 else LEGACY_GAP_SCALE_M
            low, high = data["action_low"].astype(np.float64), data["action_high"].astype(np.float64)
            return cls(weights, biases, low, high, gap_scale)

    def concentrations(self, obs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(concentration1, concentration0), each [..., 2], for observations [..., obs_dim]."""
        h = np.asarray(obs, dtype=np.float64)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w.T + b
            if i < last:
                h = np.tanh(h)
        c = np.logaddexp(0.0, h) + 1.0  # softplus, overflow-safe
        return c[..., :2], c[..., 2:]

    def act(self, obs: ArrayLike) -> NDArray[np.float64]:
        """Deterministic actions [..., 2] (a in m/s^2, delta in rad): the scaled Beta means."""
        c1, c0 = self.concentrations(obs)
        return self.action_low + (self.action_high - self.action_low) * (c1 / (c1 + c0))

    def sample(self, obs: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """Stochastic actions [..., 2] drawn with ``rng``."""
        c1, c0 = self.concentrations(obs)
        unit = np.clip(rng.beta(c1, c0), _EPS, 1.0 - _EPS)
        return self.action_low + (self.action_high - self.action_low) * unit
