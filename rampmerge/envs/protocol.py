"""The slot protocol (:class:`SlotEnv`) the PPO trainer drives: a fixed number of agent slots with a validity mask.

Every merging vehicle under RL control occupies one slot while it is controlled; when it finishes (success,
failure, timeout) its slot's transition is flagged done and the slot may host a new vehicle from the next
decision on. Arrays only (numpy), so the SUMO env (:mod:`rampmerge.envs.sumo_env`) and the kinematic test bed
(:mod:`rampmerge.envs.kinematic_env`) are interchangeable.

Per decision step, with S slots and D observation entries (9 for the paper's set):

* ``reset(seed) -> (obs [S, D], valid [S])``
* ``step(actions [S, 2]) -> StepResult``; ``actions[:, 0]`` is a (m/s^2), ``actions[:, 1]`` delta (rad); rows
  of invalid slots are ignored.

``StepResult`` separates the transition of the vehicle that acted (``next_obs``, ``reward``, ``terminated``,
``truncated``, ``outcome``) from the decision input of the next step (``obs``, ``valid``), because a slot
can be refilled in the same step (gymnasium's autoreset has the same split).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

#: Outcome labels of a finished vehicle ("" while it is still driving or for an empty slot).
OUTCOMES: tuple[str, ...] = ("success", "collision", "road_edge", "timeout")


@dataclass(frozen=True)
class StepResult:
    """What one decision step returns (see the module docstring)."""

    next_obs: NDArray[np.float64]
    """[S, D] observation of each acting vehicle after the step (also for vehicles that just finished)."""
    reward: NDArray[np.float64]
    """[S] reward of the step's transition (0 for slots that were invalid)."""
    terminated: NDArray[np.bool_]
    """[S] the vehicle ended in a terminal state (success or Hard-C failure): no bootstrap."""
    truncated: NDArray[np.bool_]
    """[S] the vehicle left RL control without a terminal state (time limit, episode end): bootstrap."""
    outcome: tuple[str, ...]
    """[S] one of :data:`OUTCOMES` for vehicles that finished this step, else ""."""
    obs: NDArray[np.float64]
    """[S, D] observations for the next decision (slots may hold new vehicles)."""
    valid: NDArray[np.bool_]
    """[S] slots that hold a controlled vehicle at the next decision."""
    episode_over: bool
    """The episode (scenario) has ended; the caller resets with a new seed."""
    terms: tuple[dict[str, float], ...] = field(default=())
    """[S] the reward's named terms per slot (empty dicts for invalid slots), for logging."""


class SlotEnv(Protocol):
    """A multi-agent merge environment with ``n_slots`` agent slots (see the module docstring)."""

    n_slots: int
    obs_dim: int

    def reset(self, seed: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]: ...

    def step(self, actions: NDArray[np.float64]) -> StepResult: ...
