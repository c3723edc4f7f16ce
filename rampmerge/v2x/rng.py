"""Counter-based random numbers for the channel.

Why not one ``numpy.random.Generator`` per vehicle: the channel needs one uniform per (packet, receiver) and one
shadowing value per (link, position), thousands per block; a Generator call per transmission costs more than the
physics. A keyed hash (splitmix64 finaliser, the mixing step of the SplitMix and xoshiro generators) maps
(key, words...) to a uniform in [0, 1) in one vectorised pass. The key comes from a ``SeedSequence`` per vehicle and
purpose, the words are the vehicle's own transmission count and the receiver's id, so a draw depends only on *which*
event it belongs to, never on how many draws other vehicles made: common random numbers across MAC schemes.
"""

from __future__ import annotations

import numpy as np

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_POW_M53 = 2.0**-53


def _mix(x: np.ndarray) -> np.ndarray:
    x = x + _GOLDEN
    x = (x ^ (x >> _S30)) * _M1
    x = (x ^ (x >> _S27)) * _M2
    return x ^ (x >> _S31)


def hash_words(key: np.ndarray | int, *words: np.ndarray | int) -> np.ndarray:
    """64-bit hash of ``key`` chained with ``words`` (broadcast together)."""
    h = np.asarray(key, dtype=np.uint64)
    with np.errstate(over="ignore"):
        h = _mix(h)
        for w in words:
            h = _mix(h ^ np.asarray(w).astype(np.uint64))
    return h


def hash_uniform(key: np.ndarray | int, *words: np.ndarray | int) -> np.ndarray:
    """Uniform in [0, 1) determined by ``key`` and ``words`` (53-bit resolution)."""
    return (hash_words(key, *words) >> _S11).astype(np.float64) * _TWO_POW_M53


_MASK32 = np.uint64(0xFFFFFFFF)
_S32 = np.uint64(32)


def hash_normal(key: np.ndarray | int, *words: np.ndarray | int) -> np.ndarray:
    """Standard normal determined by ``key`` and ``words``.

    Box-Muller on the two 32-bit halves of one hash: one hash per normal keeps the shadowing cheap, and 32-bit
    resolution is ample for a dB-scale quantity.
    """
    h = hash_words(key, *words)
    u1 = ((h >> _S32).astype(np.float64) + 0.5) * 2.0**-32
    u2 = (h & _MASK32).astype(np.float64) * 2.0**-32
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def key_from(seed_sequence: np.random.SeedSequence) -> int:
    """One 64-bit key from a seed sequence."""
    return int(seed_sequence.generate_state(1, dtype=np.uint64)[0])
