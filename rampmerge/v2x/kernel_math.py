"""Scalar physics and counter-based random numbers of the sidelink, compiled (numba).

The one implementation of: the keyed hash (splitmix64 finaliser) and the uniforms and normals drawn from it
(:mod:`rampmerge.v2x.rng` explains why), WINNER+ B1 path loss with its free-space floor, the link distance on an
optionally wrapped road, correlated shadowing, and BLER lookup. :mod:`rampmerge.v2x.channel` and
:mod:`rampmerge.v2x.rng` expose them on arrays; the engine's kernels call them per (transmission, receiver).

Each formula keeps the operation order of the numpy code it replaced (``a * b + c`` is never fused: no fastmath),
and the constants of a config (``20 log10 f_c`` ...) are computed once outside and passed in
(:func:`rampmerge.v2x.channel.channel_params`). Transcendental functions (log10, 10**x, log, cos) are
:mod:`rampmerge.detmath`'s, compiled here (``dm_*``): the same bits as that module's numpy functions on every x86-64
CPU, where the C library's would pick FMA or SSE2 code by CPU (``tests/test_cpu_variants.py``).
"""

from __future__ import annotations

import math

import numpy as np

from rampmerge import detmath
from rampmerge.jit import kernel

_DM = detmath.compiled_scalar()
dm_cos = _DM.cos
dm_log = _DM.log
dm_log10 = _DM.log10
dm_exp10 = _DM.exp10
dm_hypot = _DM.hypot

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_MASK32 = np.uint64(0xFFFFFFFF)
_TWO_POW_M53 = 2.0**-53
_TWO_POW_M32 = 2.0**-32
_TWO_PI = 2.0 * np.pi

# Indices into the float64 parameter vector of rampmerge.v2x.channel.channel_params (one argument, any config).
P_TX_POWER_DBM = 0
P_MIN_DISTANCE_M = 1
P_BREAKPOINT_M = 2
P_NEAR_FC_DB = 3  # 20 log10(f_c): near-field and free-space term
P_FAR_H_DB = 4  # 2 * 17.3 log10(h') of the far branch
P_FAR_FC_DB = 5  # 2.7 log10(f_c) of the far branch
P_WRAP_X_M = 6  # ring length, 0: no wrap
P_SIGMA_DB = 7
P_DECORRELATION_M = 8
P_NOISE_MW = 9
P_NOISE_DBM = 10
P_RSRP_OFFSET_DB = 11  # 10 log10(12 N_RB): total power -> per resource element
P_FLOOR_DBM = 12
P_SCI_SINR_DB = 13
N_PARAMS = 14


# ---------------------------------------------------------------------------------------------------- hashing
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


# ---------------------------------------------------------------------------------------------------- channel
@kernel(inline=True)
def link_distance_m(xa: float, ya: float, xb: float, yb: float, wrap_x_m: float) -> float:
    """Euclidean distance, x wrapped on a ring road of length wrap_x_m (0: no wrap)."""
    dx = abs(xa - xb)
    if wrap_x_m > 0.0:
        if dx >= wrap_x_m:  # fmod, as np.mod for dx >= 0 (below the ring length it is dx itself)
            dx = dx % wrap_x_m
        dx = min(dx, wrap_x_m - dx)
    return dm_hypot(dx, ya - yb)


@kernel(inline=True)
def path_loss_db(
    distance_m: float, min_distance_m: float, breakpoint_m: float, near_fc_db: float, far_h_db: float, far_fc_db: float
) -> float:
    """WINNER+ B1 LOS with a free-space floor; distance clamped at the minimum (constants: channel_params)."""
    d = max(distance_m, min_distance_m)
    log_d = dm_log10(d)
    pl = 22.7 * log_d + 27.0 + near_fc_db if d < breakpoint_m else 40.0 * log_d + 7.56 - far_h_db + far_fc_db
    free_space = 20.0 * log_d + near_fc_db + 32.45
    return max(pl, free_space)


@kernel(inline=True)
def link_key(shadow_key: np.uint64, uid_a: np.int64, uid_b: np.int64) -> np.uint64:
    """The symmetric hash of link (a, b)."""
    lo = min(uid_a, uid_b)
    hi = max(uid_a, uid_b)
    return hash2(shadow_key, (lo << 32) | hi)


@kernel(inline=True)
def knot_normal(link: np.uint64, knot: np.int64) -> float:
    """hash_normal(link, knot)."""
    return to_normal(hash2(link, knot))


@kernel(inline=True)
def shadowing_from_knots(z0: float, z1: float, w: float, sigma_db: float) -> float:
    """Variance-preserving linear interpolation between two knot values [dB]."""
    a = 1.0 - w
    norm = math.sqrt(a * a + w * w)
    return sigma_db * (a * z0 + w * z1) / norm


@kernel(inline=True)
def knot_of(travelled_m: float, decorrelation_m: float) -> tuple[np.int64, float]:
    pos = travelled_m / decorrelation_m
    knot = math.floor(pos)
    return np.int64(knot), pos - knot


@kernel
def path_loss_db_many(distance_m: np.ndarray, p: np.ndarray) -> np.ndarray:
    """path_loss_db over a flat array (rampmerge.v2x.channel.path_loss_db's body)."""
    out = np.empty(distance_m.size)
    for i in range(distance_m.size):
        out[i] = path_loss_db(distance_m[i], p[P_MIN_DISTANCE_M], p[P_BREAKPOINT_M], p[P_NEAR_FC_DB], p[P_FAR_H_DB],
                              p[P_FAR_FC_DB])  # fmt: skip
    return out


@kernel
def shadowing_db_many(
    shadow_key: np.uint64, uid_a: np.ndarray, uid_b: np.ndarray, travelled_m: np.ndarray, p: np.ndarray
) -> np.ndarray:
    """Link shadowing over flat arrays (rampmerge.v2x.channel.shadowing_db's body): the engine's formula without its
    knot cache."""
    out = np.empty(travelled_m.size)
    for i in range(travelled_m.size):
        knot, w = knot_of(travelled_m[i], p[P_DECORRELATION_M])
        link = link_key(shadow_key, uid_a[i], uid_b[i])
        out[i] = shadowing_from_knots(knot_normal(link, knot), knot_normal(link, knot + 1), w, p[P_SIGMA_DB])
    return out


# ---------------------------------------------------------------------------------------------------- reception
@kernel(inline=True)
def interp(x: float, xp: np.ndarray, fp: np.ndarray) -> float:
    """numpy.interp for one point, same arithmetic (slope = dy / dx, then slope * (x - x_j) + y_j)."""
    n = xp.size
    if x < xp[0]:
        return fp[0]
    if x > xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1  # largest j with xp[j] <= x
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    j = hi if xp[hi] <= x else lo
    if j == n - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    out = slope * (x - xp[j]) + fp[j]
    if math.isnan(out):
        out = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(out) and fp[j] == fp[j + 1]:
            out = fp[j]
    return out


@kernel(inline=True)
def bler_at(sinr_db: float, table_sinr_db: np.ndarray, table_log10_bler: np.ndarray) -> float:
    """BLER: log-linear interpolation, 1 below the table, 0 above it (BlerTable.at)."""
    if sinr_db < table_sinr_db[0]:
        return 1.0
    if sinr_db > table_sinr_db[table_sinr_db.size - 1]:
        return 0.0
    return dm_exp10(interp(sinr_db, table_sinr_db, table_log10_bler))


# ---------------------------------------------------------------------------------------------------- sums
@kernel
def _pairwise_leaf(a: np.ndarray, start: int, n: int) -> float:
    """numpy's pairwise_sum for n <= 128: sequential below 8, else 8 accumulators then the rest."""
    if n < 8:
        res = 0.0
        for i in range(start, start + n):
            res += a[i]
        return res
    r0, r1, r2, r3 = a[start], a[start + 1], a[start + 2], a[start + 3]
    r4, r5, r6, r7 = a[start + 4], a[start + 5], a[start + 6], a[start + 7]
    i = 8
    stop = n - (n % 8)
    while i < stop:
        k = start + i
        r0 += a[k]
        r1 += a[k + 1]
        r2 += a[k + 2]
        r3 += a[k + 3]
        r4 += a[k + 4]
        r5 += a[k + 5]
        r6 += a[k + 6]
        r7 += a[k + 7]
        i += 8
    res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < n:
        res += a[start + i]
        i += 1
    return res


@kernel
def pairwise_sum(a: np.ndarray, start: int, n: int) -> float:
    """numpy's float64 sum of a[start:start + n], bit for bit: halves (cut at a multiple of 8) summed recursively
    down to blocks of <= 128. The recursion runs on an explicit stack (numba's cache cannot hold a recursive
    function)."""
    if n <= 128:
        return _pairwise_leaf(a, start, n)
    task_start = np.empty(128, dtype=np.int64)
    task_n = np.empty(128, dtype=np.int64)
    task_combine = np.zeros(128, dtype=np.bool_)
    results = np.empty(128)
    top, n_res = 1, 0
    task_start[0], task_n[0], task_combine[0] = start, n, False
    while top > 0:
        top -= 1
        s, m, combine = task_start[top], task_n[top], task_combine[top]
        if combine:
            n_res -= 1
            results[n_res - 1] = results[n_res - 1] + results[n_res]
        elif m <= 128:
            results[n_res] = _pairwise_leaf(a, s, m)
            n_res += 1
        else:
            half = m // 2
            half -= half % 8
            # left is popped (and summed) first, then right, then the two are combined
            task_start[top], task_n[top], task_combine[top] = s, m, True
            task_start[top + 1], task_n[top + 1], task_combine[top + 1] = s + half, m - half, False
            task_start[top + 2], task_n[top + 2], task_combine[top + 2] = s, half, False
            top += 3
    return results[0]
