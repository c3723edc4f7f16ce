"""The road families: each a named set of config tables over the embedded defaults, the one list every part reads.

A scenario is a family plus its parameters: the family's tables (here), under whatever the user sets on top. Its
road is then one :class:`~rampmerge.nets.geometry.RampGeometry` (the description that the net builder, the net
check, the paper frame, the observation, the road area, the reward, the two-point target, the scripted V2X
scenario, the kinematic env, ``render`` and ``plot`` read). The Gymnasium and PettingZoo ids
(:data:`rampmerge.envs.ENV_IDS`) and ``make eval-scenarios`` (:mod:`rampmerge.campaigns.eval_scenarios`) are made
from this list. Pure: imports nothing.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

FAMILIES: dict[str, dict[str, Any]] = {
    "paper": {},
    "multilane": {"geometry": {"main_lanes": 3}},
    "taper": {"geometry": {"layout": "taper"}},
    "lane-drop": {"geometry": {"layout": "lane-drop"}},
}
"""Family name -> config tables: the paper's parallel acceleration lane with one main lane; three main lanes
(per-lane leaders, SL2015 lane changes); a taper (direct) merge, the merge lane narrowing from P to O; a lane drop,
a second main lane on the right that ends at O (``geometry.layout``, docs/reference.md "Layouts")."""

ENV_NAMES: dict[str, str] = {
    "paper": "rampmerge/Merge-v0",
    "multilane": "rampmerge/MergeMultiLane-v0",
    "taper": "rampmerge/MergeTaper-v0",
    "lane-drop": "rampmerge/MergeLaneDrop-v0",
}
"""Family name -> its Gymnasium (and PettingZoo) id."""


def tables_over(base: Mapping[str, Any], over: Mapping[str, Any]) -> dict[str, Any]:
    """``over``'s tables and keys over ``base``'s, table by table (a nested mapping merges, a value replaces)."""
    out = dict(base)
    for key, value in over.items():
        below = out.get(key)
        out[key] = tables_over(below, value) if isinstance(below, Mapping) and isinstance(value, Mapping) else value
    return out
