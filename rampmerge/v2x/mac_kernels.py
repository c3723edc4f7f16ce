"""Compiled steps 4-7 of a sensing-based selection (TS 36.213 14.1.1.6) for every scheme (numba): projection of
the sensed reservations, exclusion with threshold raising; the scheme codes and the MAC's option vector.

:mod:`rampmerge.v2x.mac` states the schemes and their rules; this module and :mod:`rampmerge.v2x.mac_choice_kernels`
(step 8 and the draw) are their one implementation. A selection is a few hundred scalar decisions over ~50-300
candidates, which numpy could only do through ~100 small array calls (Python-overhead bound); here it is one call.
Candidates are any arrays (cand_y, cand_x); the engine passes the selection window, subframe-major.
"""

from __future__ import annotations

import numpy as np

from rampmerge import detmath
from rampmerge.jit import kernel
from rampmerge.v2x.config import SENSING_WINDOW_MS

SCHEME_STANDARD = 0
SCHEME_ENHANCED = 1  # exact projection, subframe overlap excludes
SCHEME_ENHANCED_RESOURCE = 2  # exact projection, (subframe, subchannel) overlap excludes
SCHEME_RANDOM = 3
NEG_INF = -np.inf
dm_log10 = detmath.compiled_scalar().log10

# Indices into the int64 option vector of rampmerge.v2x.mac.mac_options (all 0 and the spacing = the RRI: TS 36.213).
O_NO_HALF_DUPLEX = 0  # 1: no step 5
O_LAST_PERIOD = 1  # 1: sensing "last-period"
O_DELAY_MS = 2  # sensing_delay_ms
O_SUBFRAME_MEAN = 3  # 1: rsrp_measure "subframe-mean"
O_RSSI_DB = 4  # 1: rssi_average "db"
O_RSSI_SPACING_MS = 5  # spacing of the step-8 positions [ms]
O_SB_EARLIEST = 6  # 1: sb_ties "earliest"
N_OPTIONS = 7
EMPTY_DBM = -200.0  # the authors' value of an unsensed position / unoccupied candidate


@kernel
def standard_q(now: int, subframe: int, rri_ms: int) -> int:
    """Q of step 6: 100/P for P < 100 ms if the SCI is from the last P ms, else 1."""
    if rri_ms < 100 and now - subframe <= rri_ms:
        return 100 // max(rri_ms, 1)
    return 1


@kernel
def own_uses(scheme: int, counter: int) -> int:
    """Number of the candidate's future uses that must avoid sensed reservations."""
    return 10 * counter if scheme == SCHEME_STANDARD else counter


@kernel
def _mark(out_sub, out_ch, out_rsrp, k, sub, ch, rsrp):
    out_sub[k] = sub
    out_ch[k] = ch
    out_rsrp[k] = rsrp
    return k + 1


@kernel
def project(
    scheme: int,
    now: int,
    y_min: int,
    y_max: int,
    p_tx: int,
    sci_sub: np.ndarray,
    sci_ch: np.ndarray,
    sci_rri: np.ndarray,
    sci_counter: np.ndarray,
    sci_rsrp: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(subframe, subchannel, rsrp) of the sensed vehicles' assumed future uses at or after ``y_min``.

    standard: t_m + q P_rx, q = 1..Q. enhanced: the exact uses left, t_m + i P_rx while the counter lasts. Of the
    exact uses of one SCI with P_rx = p_tx, all fall on the same candidate subframe modulo p_tx; when the candidates
    span less than p_tx (always, for a selection window: T2 - T1 < RRI) that is one candidate subframe, and only the
    earliest use at or after y_min can be the one closest to its own uses: the others add nothing to the maxima.
    """
    n = sci_sub.size
    one_period = y_max - y_min < p_tx
    size = 0
    for i in range(n):
        rri = sci_rri[i]
        if scheme == SCHEME_STANDARD:
            size += standard_q(now, sci_sub[i], rri)
        elif scheme != SCHEME_RANDOM:
            last = sci_sub[i] + (sci_counter[i] - 1) * rri
            if last >= y_min:
                size += 1 if rri == p_tx and one_period else (last - y_min) // rri + 1
    out_sub = np.empty(size, dtype=np.int64)
    out_ch = np.empty(size, dtype=np.int64)
    out_rsrp = np.empty(size)
    k = 0
    for i in range(n):
        rri = sci_rri[i]
        if scheme == SCHEME_STANDARD:
            for q in range(1, standard_q(now, sci_sub[i], rri) + 1):
                use = sci_sub[i] + q * rri
                if use >= y_min:
                    k = _mark(out_sub, out_ch, out_rsrp, k, use, sci_ch[i], sci_rsrp[i])
        elif scheme != SCHEME_RANDOM:
            last = sci_sub[i] + (sci_counter[i] - 1) * rri
            if last < y_min:
                continue
            if rri == p_tx and one_period:
                k = _mark(out_sub, out_ch, out_rsrp, k, last - ((last - y_min) // rri) * rri, sci_ch[i], sci_rsrp[i])
            else:
                use = last
                while use >= y_min:
                    k = _mark(out_sub, out_ch, out_rsrp, k, use, sci_ch[i], sci_rsrp[i])
                    use -= rri
    return out_sub[:k], out_ch[:k], out_rsrp[:k]


@kernel
def blocking_rsrp(
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    proj_sub: np.ndarray,
    proj_ch: np.ndarray,
    proj_rsrp: np.ndarray,
    p_tx: int,
    n_own: int,
    match_subchannel: bool,
) -> np.ndarray:
    """Max RSRP of projected uses that coincide with some own use y + j p_tx (0 <= j < n_own); -inf if none."""
    m = cand_y.size
    out = np.full(m, NEG_INF)
    if proj_sub.size == 0 or m == 0:
        return out
    y_min, y_max = cand_y.min(), cand_y.max()
    if y_max - y_min < p_tx:
        # Candidate subframes span less than one period: a projected use can only coincide with the one candidate
        # subframe congruent to it mod p_tx, so scatter it there (O(projections)).
        n_ch = max(cand_x.max(), proj_ch.max()) + 1 if match_subchannel else 1
        per = np.full((y_max - y_min + 1, n_ch), NEG_INF)
        for k in range(proj_sub.size):
            y = y_min + (proj_sub[k] - y_min) % p_tx
            d = proj_sub[k] - y
            if d >= 0 and y <= y_max and d < n_own * p_tx:
                c = proj_ch[k] if match_subchannel else 0
                if proj_rsrp[k] > per[y - y_min, c]:
                    per[y - y_min, c] = proj_rsrp[k]
        for i in range(m):
            out[i] = per[cand_y[i] - y_min, cand_x[i] if match_subchannel else 0]
        return out
    for i in range(m):
        for k in range(proj_sub.size):
            d = proj_sub[k] - cand_y[i]
            hit = d >= 0 and d % p_tx == 0 and d < n_own * p_tx and (not match_subchannel or proj_ch[k] == cand_x[i])
            if hit and proj_rsrp[k] > out[i]:
                out[i] = proj_rsrp[k]
    return out


@kernel
def half_duplex_excluded(
    now: int, cand_y: np.ndarray, n_own: int, own_tx: np.ndarray, rri_ms: int, p_tx: int
) -> np.ndarray:
    """Step 5: candidates whose own uses fall where an SCI sent in an unmonitored subframe could have reserved."""
    m = cand_y.size
    if own_tx.size == 0:
        return np.zeros(m, dtype=np.bool_)
    size = 0
    for i in range(own_tx.size):
        size += standard_q(now, own_tx[i], rri_ms)
    sub = np.empty(size, dtype=np.int64)
    k = 0
    for i in range(own_tx.size):
        for q in range(1, standard_q(now, own_tx[i], rri_ms) + 1):
            sub[k] = own_tx[i] + q * rri_ms
            k += 1
    zeros_i = np.zeros(size, dtype=np.int64)
    blocked = blocking_rsrp(cand_y, np.zeros(m, dtype=np.int64), sub, zeros_i, np.zeros(size), p_tx, n_own, False)
    return blocked > NEG_INF


@kernel
def visible_mask(sci_sub: np.ndarray, now: int, delay: int) -> np.ndarray:
    """SCIs the MAC knows of at a selection at ``now``: all, or those before now - delay (sensing_delay_ms)."""
    keep = np.ones(sci_sub.size, dtype=np.bool_)
    if delay > 0:
        for k in range(sci_sub.size):
            keep[k] = sci_sub[k] < now - delay
    return keep


@kernel
def subframe_mean_rsrp(
    now: int, sci_sub: np.ndarray, own_rsrp: np.ndarray, rssi_mw: np.ndarray, tx_count: np.ndarray, offset_db: float
) -> np.ndarray:
    """rsrp_measure "subframe-mean": per SCI, 10 log10(S / K) - offset_db with S the received power of its subframe
    summed over every subchannel (the S-RSSI row) and K the transmissions in that subframe (``tx_count``; 0: not
    recorded, K = the subchannels that carried power); an SCI outside the rows keeps its own value."""
    start = now - SENSING_WINDOW_MS
    out = own_rsrp.copy()
    for k in range(sci_sub.size):
        row = sci_sub[k] - start
        if row < 0 or row >= rssi_mw.shape[0]:
            continue
        total = 0.0
        occupied = 0
        for ch in range(rssi_mw.shape[1]):
            total += rssi_mw[row, ch]
            if rssi_mw[row, ch] > 0.0:
                occupied += 1
        n_tx = tx_count[row] if tx_count[row] > 0 else occupied
        out[k] = 10.0 * dm_log10(total / n_tx) - offset_db if total > 0.0 and n_tx > 0 else EMPTY_DBM
    return out


@kernel
def position_mean_db(sci_sub: np.ndarray, sci_ch: np.ndarray, rsrp: np.ndarray, period: int) -> np.ndarray:
    """Per SCI, the dB mean of ``rsrp`` over the SCIs at its position (subframe mod period, subchannel)."""
    n = sci_sub.size
    out = np.empty(n)
    if n == 0:
        return out
    n_ch = sci_ch.max() + 1
    total = np.zeros((period, n_ch))
    count = np.zeros((period, n_ch), dtype=np.int64)
    for k in range(n):
        total[sci_sub[k] % period, sci_ch[k]] += rsrp[k]
        count[sci_sub[k] % period, sci_ch[k]] += 1
    for k in range(n):
        pos, ch = sci_sub[k] % period, sci_ch[k]
        out[k] = total[pos, ch] / count[pos, ch]
    return out


@kernel
def last_period_blocking(
    now: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    period: int,
    match_subchannel: bool,
    sci_sub: np.ndarray,
    sci_ch: np.ndarray,
    sci_rsrp: np.ndarray,
) -> np.ndarray:
    """sensing "last-period" (the authors' selection): per candidate, -inf unless an SCI was seen at a subframe
    t = y mod period with t >= now - period (on its subchannel when ``match_subchannel``); then the dB mean RSRP of
    every given SCI at that position. The SCIs are those the MAC knows of (after the sensing delay)."""
    m = cand_y.size
    out = np.full(m, NEG_INF)
    if m == 0 or sci_sub.size == 0:
        return out
    n_ch = max(cand_x.max(), sci_ch.max()) + 1 if match_subchannel else 1
    total = np.zeros((period, n_ch))
    count = np.zeros((period, n_ch), dtype=np.int64)
    occupied = np.zeros((period, n_ch), dtype=np.bool_)
    for k in range(sci_sub.size):
        pos, ch = sci_sub[k] % period, sci_ch[k] if match_subchannel else 0
        total[pos, ch] += sci_rsrp[k]
        count[pos, ch] += 1
        if sci_sub[k] >= now - period:
            occupied[pos, ch] = True
    for i in range(m):
        pos, ch = cand_y[i] % period, cand_x[i] if match_subchannel else 0
        if occupied[pos, ch]:
            out[i] = total[pos, ch] / count[pos, ch]
    return out


@kernel
def exclusion(
    scheme: int,
    now: int,
    counter: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    need: int,
    rri_ms: int,
    threshold_dbm: float,
    step_db: float,
    sci_sub: np.ndarray,
    sci_ch: np.ndarray,
    sci_rri: np.ndarray,
    sci_counter: np.ndarray,
    sci_rsrp: np.ndarray,
    own_tx: np.ndarray,
    opts: np.ndarray,
    rssi_mw: np.ndarray,
    tx_count: np.ndarray,
    rsrp_offset_db: float,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Steps 4-7: (remaining mask, final threshold dBm, occupied mask: some sensed reservation is on the candidate).

    ``opts`` (O_*) selects the switches; ``rssi_mw`` (the window's S-RSSI rows), ``tx_count`` (transmissions per
    row) and ``rsrp_offset_db`` only serve rsrp_measure "subframe-mean"."""
    m = cand_y.size
    if scheme == SCHEME_RANDOM:
        return np.ones(m, dtype=np.bool_), threshold_dbm, np.zeros(m, dtype=np.bool_)
    keep = visible_mask(sci_sub, now, opts[O_DELAY_MS])
    v_sub, v_ch, v_rri, v_counter = sci_sub[keep], sci_ch[keep], sci_rri[keep], sci_counter[keep]
    v_rsrp = sci_rsrp[keep]
    if opts[O_SUBFRAME_MEAN]:
        v_rsrp = subframe_mean_rsrp(now, v_sub, v_rsrp, rssi_mw, tx_count, rsrp_offset_db)
        if not opts[O_LAST_PERIOD]:  # last-period averages per position itself
            v_rsrp = position_mean_db(v_sub, v_ch, v_rsrp, rri_ms)
    n_own = own_uses(scheme, counter)
    if opts[O_LAST_PERIOD]:
        blocking = last_period_blocking(now, cand_y, cand_x, rri_ms, scheme != SCHEME_ENHANCED, v_sub, v_ch, v_rsrp)
    else:
        y_min = cand_y.min() if m else now
        y_max = cand_y.max() if m else now
        ps, pc, pr = project(scheme, now, y_min, y_max, rri_ms, v_sub, v_ch, v_rri, v_counter, v_rsrp)
        blocking = blocking_rsrp(cand_y, cand_x, ps, pc, pr, rri_ms, n_own, scheme != SCHEME_ENHANCED)
    if opts[O_NO_HALF_DUPLEX]:
        hd = np.zeros(m, dtype=np.bool_)
    else:
        hd = half_duplex_excluded(now, cand_y, n_own, own_tx, rri_ms, rri_ms)
    top = blocking.max() if m else NEG_INF
    remaining = np.empty(m, dtype=np.bool_)
    while True:
        count = 0
        for i in range(m):
            remaining[i] = (not hd[i]) and blocking[i] <= threshold_dbm
            if remaining[i]:
                count += 1
        if count >= need:
            break
        if threshold_dbm > top:
            # Raising the threshold cannot help any more: only step 5 still excludes. The standard would loop
            # forever; we drop the half-duplex exclusions (documented in docs/v2x.md).
            for i in range(m):
                remaining[i] = blocking[i] <= threshold_dbm
            break
        threshold_dbm += step_db
    return remaining, threshold_dbm, blocking > NEG_INF
