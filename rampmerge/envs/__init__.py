"""The merge task as environments (torch-free): the slot env core, its worker processes and the public faces.

The slot protocol and its implementations, which PPO drives (:mod:`rampmerge.rl`):

* :mod:`.protocol`: the slot protocol (:class:`~rampmerge.envs.protocol.SlotEnv`, ``StepResult``, outcomes);
* :mod:`.sumo_env`: :class:`~rampmerge.envs.sumo_env.SumoMergeEnv`, one SUMO episode per ``reset(seed)``, with
  :mod:`.level_start` (level starts) and :mod:`.belief_mixture` (per-episode belief conditions);
* :mod:`.kinematic_env`: a SUMO-free test bed on the same protocol;
* :mod:`.workers`: N slot envs in spawned worker processes; :mod:`.ray_workers`: the same on Ray actors;
* :mod:`.cursor`: the episode-seed cursor that a rollout walks.

The faces, for other libraries (need the ``envs`` extra: gymnasium, pettingzoo; see docs/rl.md):

* :class:`~rampmerge.envs.gym_env.MergeEnv`: single agent, registered on import under one id per road family
  (:data:`ENV_IDS`: ``rampmerge/Merge-v0``, the paper's road, and the multi-lane, taper and lane-drop ids;
  ``import rampmerge.envs; gymnasium.make("rampmerge/Merge-v0")``), as highway-env registers its ids;
* :class:`~rampmerge.envs.parallel.MergeParallelEnv`: every merging vehicle under takeover is an agent;
  :func:`parallel_env` makes it from the same ids (PettingZoo has no registry);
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

from rampmerge.families import ENV_NAMES, FAMILIES

ENV_IDS: dict[str, dict[str, Any]] = {ENV_NAMES[name]: tables for name, tables in FAMILIES.items()}
"""One Gymnasium (and PettingZoo, :func:`parallel_env`) id per road family of :data:`rampmerge.families.FAMILIES`,
each with the config tables it sets over the embedded defaults (the constructors' ``family``).
``gymnasium.make(id, config={...})`` puts the caller's tables over the family's."""

ENV_ID = ENV_NAMES["paper"]
"""The Gymnasium id of :class:`MergeEnv` on the paper's road, ``rampmerge/Merge-v0``."""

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


def parallel_env(env_id: str = ENV_ID, **kwargs: Any) -> Any:
    """The PettingZoo face on a family's road: ``parallel_env("rampmerge/MergeTaper-v0", config={...})``, with
    :class:`MergeParallelEnv`'s keyword arguments; ``config``'s tables go over the family's."""
    from rampmerge.config_io import require

    require(env_id in ENV_IDS, "env_id", env_id, ", ".join(ENV_IDS))
    from rampmerge.envs.parallel import MergeParallelEnv as Face

    return Face(family=ENV_IDS[env_id], **kwargs)


def __getattr__(name: str) -> Any:
    if name in _FACES:  # without the envs extra: the face's own ImportError names the missing package
        return getattr(importlib.import_module(_FACES[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["ENV_ID", "ENV_IDS", "MergeEnv", "MergeParallelEnv", "parallel_env"]
