"""The merge task as environments (torch-free): the slot env core, its worker processes and the public faces.

The slot protocol and its implementations, which PPO drives (:mod:`rampmerge.rl`):

* :mod:`.protocol`: the slot protocol (:class:`~rampmerge.envs.protocol.SlotEnv`, ``StepResult``, outcomes);
* :mod:`.sumo_env`: :class:`~rampmerge.envs.sumo_env.SumoMergeEnv`, one SUMO episode per ``reset(seed)``, with
  :mod:`.level_start` (level starts) and :mod:`.belief_mixture` (per-episode belief conditions);
* :mod:`.kinematic_env`: a SUMO-free test bed on the same protocol;
* :mod:`.workers`: N slot envs in spawned worker processes; :mod:`.ray_workers`: the same on Ray actors;
* :mod:`.cursor`: the episode-seed cursor that a rollout walks.

The faces, for other libraries (need the ``envs`` extra: gymnasium, pettingzoo; see docs/rl.md):

* :class:`~rampmerge.envs.gym_env.MergeEnv`: single agent, registered as ``rampmerge/Merge-v0`` (the paper's road)
  and ``rampmerge/MergeMultiLane-v0`` (three main lanes) on import (``import rampmerge.envs;
  gymnasium.make("rampmerge/Merge-v0")``), as highway-env registers its ids;
* :class:`~rampmerge.envs.parallel.MergeParallelEnv`: every merging vehicle under takeover is an agent;
* :class:`~rampmerge.envs.core.MergeCore`: one ``SumoMergeEnv`` in its own spawned process (libsumo runs one
  simulation per process).

With gymnasium and pettingzoo installed, importing this package registers the Gymnasium id and loads both faces;
without them it loads neither (``rampmerge train`` needs only the slot env), and naming a face raises the
ImportError of its missing package.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

ENV_ID = "rampmerge/Merge-v0"
"""The Gymnasium id of :class:`MergeEnv` on the paper's road."""

ENV_IDS: dict[str, dict[str, Any]] = {
    ENV_ID: {},
    "rampmerge/MergeMultiLane-v0": {"geometry": {"main_lanes": 3}},
}
"""One Gymnasium id per road family, each with the config tables it sets over the embedded defaults (the
constructor's ``family``): the paper's road, and three main lanes (per-lane leaders, docs/reference.md "Several main
lanes"). ``gymnasium.make(id, config={...})`` puts the caller's tables over the family's."""

_FACES = {"MergeEnv": "rampmerge.envs.gym_env", "MergeParallelEnv": "rampmerge.envs.parallel"}

if all(importlib.util.find_spec(name) is not None for name in ("gymnasium", "pettingzoo")):
    import gymnasium

    # The faces load here, before any env exists, so that their modules outlive every env at interpreter exit
    # (MergeCore.__del__ closes its worker then).
    from rampmerge.envs.gym_env import MergeEnv
    from rampmerge.envs.parallel import MergeParallelEnv

    for _id, _tables in ENV_IDS.items():
        if _id not in gymnasium.registry:
            kwargs = {"family": _tables} if _tables else {}
            gymnasium.register(id=_id, entry_point="rampmerge.envs.gym_env:MergeEnv", kwargs=kwargs)


def __getattr__(name: str) -> Any:
    if name in _FACES:  # without the envs extra: the face's own ImportError names the missing package
        return getattr(importlib.import_module(_FACES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ENV_ID", "ENV_IDS", "MergeEnv", "MergeParallelEnv"]
