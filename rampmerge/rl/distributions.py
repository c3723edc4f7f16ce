"""The policy distribution: independent Beta distributions scaled to the action box, one per action entry.

TorchRL ships no Beta distribution, so this is a thin wrapper over :class:`torch.distributions.Beta`: the
unit sample u in (0, 1) is clamped to [eps, 1 - eps] (log-probabilities stay finite at the boundary) and
mapped to low + (high - low) u. ``log_prob`` and ``entropy`` sum over the action entries (the event), as
:class:`~torchrl.objectives.ClipPPOLoss` expects one log-probability per sample. The deterministic
action (``deterministic_sample``, used under ``ExplorationType.DETERMINISTIC``) is the mean.
"""

from __future__ import annotations

from typing import ClassVar

import torch
from torch import distributions as dist
from torch.distributions import constraints

#: Unit samples are kept inside [EPS, 1 - EPS].
EPS = 1e-6


class ScaledBeta(dist.Distribution):
    """Beta(concentration1, concentration0) per entry of the last axis, scaled to [low, high]."""

    arg_constraints: ClassVar[dict[str, constraints.Constraint]] = {
        "concentration1": constraints.positive,
        "concentration0": constraints.positive,
    }
    has_rsample = True

    def __init__(
        self,
        concentration1: torch.Tensor,
        concentration0: torch.Tensor,
        low: torch.Tensor | float,
        high: torch.Tensor | float,
        eps: float = EPS,
    ) -> None:
        self.base = dist.Beta(concentration1, concentration0, validate_args=False)
        self.low = torch.as_tensor(low, dtype=concentration1.dtype, device=concentration1.device)
        self.high = torch.as_tensor(high, dtype=concentration1.dtype, device=concentration1.device)
        self.eps = eps
        shape = concentration1.shape
        super().__init__(batch_shape=shape[:-1], event_shape=shape[-1:], validate_args=False)

    @property
    def support(self) -> constraints.Constraint:
        return constraints.independent(constraints.interval(self.low, self.high), 1)

    @property
    def _scale(self) -> torch.Tensor:
        return self.high - self.low

    def _to_action(self, unit: torch.Tensor) -> torch.Tensor:
        return self.low + self._scale * unit

    def rsample(self, sample_shape: torch.Size | tuple[int, ...] = ()) -> torch.Tensor:
        unit = self.base.rsample(torch.Size(sample_shape)).clamp(self.eps, 1.0 - self.eps)
        return self._to_action(unit)

    def sample(self, sample_shape: torch.Size | tuple[int, ...] = ()) -> torch.Tensor:
        with torch.no_grad():
            return self.rsample(sample_shape)

    def log_prob(self, value: torch.Tensor) -> torch.Tensor:
        unit = ((value - self.low) / self._scale).clamp(self.eps, 1.0 - self.eps)
        return (self.base.log_prob(unit) - torch.log(self._scale)).sum(-1)

    def entropy(self) -> torch.Tensor:
        return (self.base.entropy() + torch.log(self._scale)).sum(-1)

    @property
    def mean(self) -> torch.Tensor:
        return self._to_action(self.base.mean)

    @property
    def mode(self) -> torch.Tensor:
        # Both concentrations exceed 1 (softplus + 1), so the Beta mode (a - 1) / (a + b - 2) is defined.
        return self._to_action(self.base.mode)

    @property
    def deterministic_sample(self) -> torch.Tensor:
        return self.mean
