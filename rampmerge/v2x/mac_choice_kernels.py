"""Compiled step 8 of a sensing-based selection and the draw (numba): the S-RSSI metric of each remaining candidate,
the set S_B of the lowest, and the pick inside it (the rules: :mod:`rampmerge.v2x.mac`).

The linear mean over a candidate's past positions is summed in numpy's pairwise order (``pairwise_sum``), the order
numpy's ``sum`` uses, so it equals the array reference bit for bit.
"""

from __future__ import annotations

import numpy as np

from rampmerge import detmath
from rampmerge.jit import kernel
from rampmerge.v2x.config import SENSING_WINDOW_MS
from rampmerge.v2x.mac_kernels import EMPTY_DBM, O_DELAY_MS, O_LAST_PERIOD, O_RSSI_DB, O_RSSI_SPACING_MS, O_SB_EARLIEST

dm_log10 = detmath.compiled_scalar().log10


@kernel
def average_rssi_mw(
    now: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    own_tx: np.ndarray,
    rssi_mw: np.ndarray,
    spacing: int,
    delay: int,
) -> np.ndarray:
    """Step 8 metric E_x,y: linear mean S-RSSI over monitored subframes y - j spacing (j >= 1) in the window (the
    last ``delay`` subframes before now count as unmonitored: sensing_delay_ms).

    The sum runs over every j up to the latest candidate's, with 0 where a subframe is out of the window or
    unmonitored, in numpy's pairwise order (the order of numpy's ``sum(axis=1)`` over those values)."""
    start = now - SENSING_WINDOW_MS
    m = cand_y.size
    n_j = (cand_y.max() - start) // spacing + 1 if m else 1
    unmonitored = np.zeros(SENSING_WINDOW_MS, dtype=np.bool_)
    for k in range(own_tx.size):
        t = own_tx[k] - start
        if 0 <= t < SENSING_WINDOW_MS:
            unmonitored[t] = True
    for t in range(max(SENSING_WINDOW_MS - delay, 0), SENSING_WINDOW_MS):
        unmonitored[t] = True
    out = np.zeros(m)
    vals = np.empty(n_j)
    for i in range(m):
        count = 0
        for jj in range(n_j):
            past = cand_y[i] - (jj + 1) * spacing
            row = min(max(past - start, 0), SENSING_WINDOW_MS - 1)
            if start <= past < now and not unmonitored[row]:
                vals[jj] = rssi_mw[row, cand_x[i]]
                count += 1
            else:
                vals[jj] = 0.0
        total = pairwise_sum(vals, 0, n_j)
        out[i] = total / count if count > 0 else 0.0
    return out


@kernel
def average_rssi_db(
    now: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    rssi_mw: np.ndarray,
    spacing: int,
    delay: int,
    sci_sub: np.ndarray,
    sci_ch: np.ndarray,
) -> np.ndarray:
    """rssi_average "db" (the authors' step 8): the mean in dB of the S-RSSI over every position y - j spacing
    (j >= 1) of the window, a position counting as -200 dBm unless an SCI the MAC knows of (before now - delay) was
    sensed there on the candidate's subchannel and the subchannel carried power (own-transmission subframes have no
    SCI, so they count as -200 too)."""
    start = now - SENSING_WINDOW_MS
    n_ch = rssi_mw.shape[1]
    sensed = np.zeros((SENSING_WINDOW_MS, n_ch), dtype=np.bool_)
    for k in range(sci_sub.size):
        row = sci_sub[k] - start
        if 0 <= row < SENSING_WINDOW_MS and sci_sub[k] < now - delay and 0 <= sci_ch[k] < n_ch:
            sensed[row, sci_ch[k]] = True
    m = cand_y.size
    out = np.empty(m)
    for i in range(m):
        total = 0.0
        n_pos = 0
        past = cand_y[i] - spacing
        while past >= start:
            if past < now:
                row = past - start
                n_pos += 1
                p = rssi_mw[row, cand_x[i]]
                total += 10.0 * dm_log10(p) if sensed[row, cand_x[i]] and p > 0.0 else EMPTY_DBM
            past -= spacing
        out[i] = total / n_pos if n_pos > 0 else EMPTY_DBM
    return out


@kernel
def choose(
    senses: bool,
    now: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    remaining: np.ndarray,
    need: int,
    own_tx: np.ndarray,
    rssi_mw: np.ndarray,
    p_tx: int,
    tie: np.ndarray,
    pick: float,
    opts: np.ndarray,
    sci_sub: np.ndarray,
    sci_ch: np.ndarray,
    occupied: np.ndarray,
) -> int:
    """Step 8 and the draw: S_B = the ``need`` remaining candidates of lowest E (ties by ``tie``, or by candidate
    order under sb_ties "earliest"), then the candidate at ``pick`` in S_B. Returns its index in the candidate
    arrays. ``sci_sub``/``sci_ch`` (the sensed SCIs) serve rssi_average "db", ``occupied`` (exclusion's) sensing
    "last-period" (an unoccupied candidate's E is the empty value); ``p_tx`` is the RRI."""
    idx = np.flatnonzero(remaining)
    if senses:
        spacing, delay = opts[O_RSSI_SPACING_MS], opts[O_DELAY_MS]
        if opts[O_RSSI_DB]:
            e = average_rssi_db(now, cand_y[idx], cand_x[idx], rssi_mw, spacing, delay, sci_sub, sci_ch)
        else:
            e = average_rssi_mw(now, cand_y[idx], cand_x[idx], own_tx, rssi_mw, spacing, delay)
        if opts[O_LAST_PERIOD]:
            empty = EMPTY_DBM if opts[O_RSSI_DB] else 0.0
            for i in range(idx.size):
                if not occupied[idx[i]]:
                    e[i] = empty
        if opts[O_SB_EARLIEST]:
            # a stable sort of S_A in candidate order (the selection window's, subframe-major), no shuffle
            order = np.argsort(e, kind="mergesort")
        else:
            # lexsort((tie, e)) as two stable sorts: by tie, then by e
            by_tie = np.argsort(tie[idx], kind="mergesort")
            order = by_tie[np.argsort(e[by_tie], kind="mergesort")]
        s_b = idx[order[:need]]
    else:
        s_b = idx
    return s_b[min(int(pick * s_b.size), s_b.size - 1)]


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
