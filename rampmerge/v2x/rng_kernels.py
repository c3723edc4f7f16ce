"""Counter-based random numbers of the channel, compiled (numba): the keyed hash (splitmix64 finaliser) and the
uniforms and normals drawn from it. :mod:`rampmerge.v2x.rng` explains why a hash and keeps the keys.

``to_normal``'s log and cos are :mod:`rampmerge.detmath`'s compiled functions: the same bits on every x86-64 CPU.
"""

from __future__ import annotations

import math

import numpy as np

from rampmerge import detmath
from rampmerge.jit import kernel

dm_cos = detmath.compiled_scalar().cos
dm_log = detmath.compiled_scalar().log

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_MASK32 = np.uint64(0xFFFFFFFF)
_TWO_POW_M53 = 2.0**-53
_TWO_POW_M32 = 2.0**-32
_TWO_PI = 2.0 * np.pi


@kernel(inline=True)
def mix(x: np.uint64) -> np.uint64:
    """splitmix64 finaliser (wrapping uint64 arithmetic)."""
    x = x + _GOLDEN
    x = (x ^ (x >> np.uint64(30))) * _M1
    x = (x ^ (x >> np.uint64(27))) * _M2
    return x ^ (x >> np.uint64(31))


@kernel(inline=True)
def hash2(key: np.uint64, word: np.int64) -> np.uint64:
    """hash_words(key, word): the key mixed, then chained with one word (int64 words wrap to uint64)."""
    return mix(mix(key) ^ np.uint64(word))


@kernel(inline=True)
def hash3(key: np.uint64, word0: np.int64, word1: np.int64) -> np.uint64:
    return mix(mix(mix(key) ^ np.uint64(word0)) ^ np.uint64(word1))


@kernel(inline=True)
def chain(h: np.uint64, word: np.int64) -> np.uint64:
    """Continue a hash with one more word (hash_words(key, a, b) == chain(hash2(key, a), b))."""
    return mix(h ^ np.uint64(word))


@kernel(inline=True)
def to_uniform(h: np.uint64) -> float:
    """Uniform in [0, 1) from the top 53 bits."""
    return float(h >> np.uint64(11)) * _TWO_POW_M53


@kernel(inline=True)
def to_normal(h: np.uint64) -> float:
    """Standard normal from one hash: Box-Muller on its two 32-bit halves."""
    u1 = (float(h >> np.uint64(32)) + 0.5) * _TWO_POW_M32
    u2 = float(h & _MASK32) * _TWO_POW_M32
    return math.sqrt(-2.0 * dm_log(u1)) * dm_cos(_TWO_PI * u2)
