"""What a rollout runs on and what it hands back (torch-free).

:class:`EnvCursor` is the environment plus where its episode stream stands; :class:`Rollout` is one collection.
:func:`rampmerge.rl.ppo.collect` (the slot loop) drives a cursor and returns a rollout;
:class:`rampmerge.rl.torchrl_env.MergeTorchEnv` steps over a cursor too, so a TorchRL collector continues the same
episode stream.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rampmerge.envs.protocol import SlotEnv
from rampmerge.seeding import cursor_episode_seed


@dataclass
class Rollout:
    """Slot-major arrays of one collection ([T, S, ...]) and the per-vehicle outcomes that finished in it."""

    arrays: dict[str, np.ndarray]
    valid: np.ndarray
    episode_returns: list[float]
    outcomes: list[str]
    env_steps: int
    wall_s: float
    first_vehicles: list[tuple[bool, str]] = field(default_factory=list)
    """(started level, outcome) of every first ramp vehicle of an episode that finished in the collection (from
    the env's ``start_first`` / ``start_level`` flags, through either rollout path; empty when the env has none)."""


class EnvCursor:
    """The environment plus where its episode stream stands (so a run can resume from the episode counter)."""

    def __init__(self, env: SlotEnv, seed: int, episode: int = 0) -> None:
        self.env = env
        self.seed = seed
        self.episode = episode
        self.obs, self.valid = env.reset(self.episode_seed())
        self.returns = np.zeros(env.n_slots)

    def episode_seed(self) -> int:
        """The reset seed of the current episode (:func:`rampmerge.seeding.cursor_episode_seed`)."""
        return cursor_episode_seed(self.seed, self.episode)

    def restart(self, seed: int) -> None:
        """Start the episode stream of ``seed`` over at episode 0 (a TorchRL env's ``set_seed``)."""
        self.seed = seed
        self.episode = 0
        self.obs, self.valid = self.env.reset(self.episode_seed())
        self.returns[:] = 0.0

    def next_episode(self) -> None:
        self.episode += 1
        self.obs, self.valid = self.env.reset(self.episode_seed())
        self.returns[:] = 0.0
