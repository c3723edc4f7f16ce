"""A toy observation set: the paper's 9 entries plus the leader's lateral offset dy_prev (divided by R_w).

It is the example of docs/architecture.md ("how to add an observation set"): this file and no library change,
since an :class:`rampmerge.control.mdp.ObservationType` owns its entries, their divisors and its columns, and
:func:`rampmerge.control.mdp.register_observation` makes its name a valid ``observation_set`` (and
``env.observation``) everywhere: the envs, the policy files, the exporter.
"""

from __future__ import annotations

from rampmerge.control.mdp import PAPER, FloatArray, Neighbourhood, ObservationType

NAME = "toy_paper_dy"


def toy_columns(h: Neighbourhood) -> list[FloatArray]:
    """The paper's columns, then the nearest leader's dy = y_other - y_ego (0 without one)."""
    dy_prev, _vy, _lane = h.lateral(h.nb.leader)
    return [*PAPER.columns(h), dy_prev]


TOY_OBSERVATION = ObservationType(NAME, (*PAPER.entries, ("dy_prev", "y_scale_m")), toy_columns)
