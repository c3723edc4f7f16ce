"""One root seed per run, split into independent streams with numpy's SeedSequence.

Each stream has a fixed spawn index, so adding a consumer later never changes the draws of the others,
and two runs that differ only in, say, the MAC scheme see the same traffic (common random numbers).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STREAMS = ("sumo", "traffic", "v2x", "policy")


@dataclass(frozen=True)
class RunSeeds:
    root: int
    sumo_seed: int
    """SUMO's ``--seed`` (SUMO takes a 31-bit integer)."""
    traffic: np.random.SeedSequence
    v2x: np.random.SeedSequence
    policy: np.random.SeedSequence

    def traffic_rng(self) -> np.random.Generator:
        return np.random.default_rng(self.traffic)


def split_seed(root: int) -> RunSeeds:
    """Split ``root`` into the run's streams (same root, same streams)."""
    children = np.random.SeedSequence(root).spawn(len(STREAMS))
    sumo_seed = int(children[0].generate_state(1, dtype=np.uint32)[0] >> 1)
    return RunSeeds(root, sumo_seed, children[1], children[2], children[3])
