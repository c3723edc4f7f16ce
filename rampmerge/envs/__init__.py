"""Gymnasium and PettingZoo faces of the merge task over one process-isolated SUMO core (torch-free).

* :class:`~rampmerge.envs.gym_env.MergeEnv`: single agent, registered as ``rampmerge/Merge-v0`` on import
  (``import rampmerge.envs; gymnasium.make("rampmerge/Merge-v0")``), as highway-env registers its ids;
* :class:`~rampmerge.envs.parallel.MergeParallelEnv`: every merging vehicle under takeover is an agent;
* :class:`~rampmerge.envs.core.MergeCore`: one :class:`~rampmerge.rl.sumo_env.SumoMergeEnv` in its own spawned
  process (libsumo runs one simulation per process).

Needs the ``envs`` extra (gymnasium, pettingzoo). See docs/rl.md.
"""

from __future__ import annotations

import gymnasium

from rampmerge.envs.gym_env import MergeEnv
from rampmerge.envs.parallel import MergeParallelEnv

ENV_ID = "rampmerge/Merge-v0"
"""The Gymnasium id of :class:`MergeEnv`."""

if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="rampmerge.envs.gym_env:MergeEnv")

__all__ = ["ENV_ID", "MergeEnv", "MergeParallelEnv"]
