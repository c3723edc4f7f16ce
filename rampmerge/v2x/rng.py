"""Counter-based random numbers for the channel.

Why not one ``numpy.random.Generator`` per vehicle: the channel needs one uniform per (packet, receiver) and one
shadowing value per (link, position), thousands per block; a Generator call per transmission costs more than the
physics. A keyed hash (splitmix64 finaliser, the mixing step of the SplitMix and xoshiro generators) maps
(key, words...) to a uniform in [0, 1) in one vectorised pass. The key comes from a ``SeedSequence`` per vehicle and
purpose, the words are the vehicle's own transmission count and the receiver's id, so a draw depends only on *which*
event it belongs to, never on how many draws other vehicles made: common random numbers across MAC schemes.

The hash and the uniforms and normals drawn from it are compiled with the engine's kernels
(:mod:`rampmerge.v2x.rng_kernels`: ``hash2``, ``to_uniform``, ``to_normal``); this module keeps the keys.
"""

from __future__ import annotations

import numpy as np


def key_from(seed_sequence: np.random.SeedSequence) -> int:
    """One 64-bit key from a seed sequence."""
    return int(seed_sequence.generate_state(1, dtype=np.uint64)[0])
