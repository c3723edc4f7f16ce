"""Compiled block kernels of the sidelink engine (numba): the channel of (transmission, receiver) pairs, reception
outcomes, and one vehicle's sensing history and selection inside a block.

Rows are the block's transmissions, an int64 matrix ``rows[field, i]`` (fields ``R_*``) in creation order; they are
evaluated in the canonical (uid, subframe) order, so the interference of each (subframe, subchannel) resource is
summed transmitter by transmitter in uid order, whoever asked and however the block was cut (the bit-for-bit
contract of ``tests/v2x/test_regression.py``). The channel of a pair is a pure function of the pair (positions,
odometers, link keys), so a receiver column computed early for a selection equals the same column computed with the
whole block at its end.
"""

from __future__ import annotations

import numpy as np

from rampmerge.jit import kernel
from rampmerge.v2x.config import SENSING_WINDOW_MS
from rampmerge.v2x.kernel_mac import O_SUBFRAME_MEAN, SCHEME_RANDOM, choose, exclusion
from rampmerge.v2x.kernel_math import (
    P_BREAKPOINT_M,
    P_DECORRELATION_M,
    P_FAR_FC_DB,
    P_FAR_H_DB,
    P_FLOOR_DBM,
    P_MIN_DISTANCE_M,
    P_NEAR_FC_DB,
    P_NOISE_DBM,
    P_NOISE_MW,
    P_RSRP_OFFSET_DB,
    P_SCI_SINR_DB,
    P_SIGMA_DB,
    P_TX_POWER_DBM,
    P_WRAP_X_M,
    bler_at,
    dm_exp10,
    dm_log10,
    hash2,
    knot_normal,
    knot_of,
    link_distance_m,
    link_key,
    path_loss_db,
    shadowing_from_knots,
    to_uniform,
)

R_UID, R_SUBFRAME, R_SUBCHANNEL, R_COUNTER, R_GENERATION, R_INDEX, R_PENDING = range(7)
N_ROW_FIELDS = 7
RING_MS = 1024

CAUSE_SELF = -1
CAUSE_DELIVERED = 0
CAUSE_HALF_DUPLEX = 1
CAUSE_BELOW_FLOOR = 2
CAUSE_PROPAGATION = 3
CAUSE_COLLISION = 4
NEG_INF = -np.inf


@kernel
def canonical_order(rows: np.ndarray, n: int, before: int) -> np.ndarray:
    """Indices of the rows with subframe < before, sorted by (uid, subframe)."""
    keep = np.empty(n, dtype=np.int64)
    k = 0
    for i in range(n):
        if rows[R_SUBFRAME, i] < before:
            keep[k] = i
            k += 1
    keep = keep[:k]
    by_s = keep[np.argsort(rows[R_SUBFRAME, keep], kind="mergesort")]
    return by_s[np.argsort(rows[R_UID, by_s], kind="mergesort")]


@kernel
def received_dbm(
    rows: np.ndarray,
    order: np.ndarray,
    cols: np.ndarray,
    b0: int,
    col_of: np.ndarray,
    act: np.ndarray,
    xy: np.ndarray,
    odo_at: np.ndarray,
    cache_knot: np.ndarray,
    cache_z0: np.ndarray,
    cache_z1: np.ndarray,
    shadow_key: np.uint64,
    p: np.ndarray,
    cut_m: float,
    nbr_ptr: np.ndarray,
    nbr_idx: np.ndarray,
    use_nbr: bool,
    dist: np.ndarray,
    prx: np.ndarray,
) -> None:
    """Distance [m] and interference-free received power [dBm] of transmissions ``order`` at receiver columns
    ``cols`` into ``dist[k, j]`` and ``prx[k, j]`` (the transmitter's own column: distance 0, power untouched).

    One loop over the pairs with no call that takes an array (such calls cost more than the physics). Shadowing
    knot normals are cached per (transmitter, receiver) column pair: a link moves to its next knot only every
    decorrelation distance of combined travel, so most pairs reuse them (the values are a pure function of the link
    and the knot, so the cache never changes a result).

    Spatial cut-off: a pair farther apart than ``cut_m`` (inf: the exact engine) gets power -inf and no physics.
    With ``use_nbr`` the receivers of a transmitter are only its x-neighbour columns (CSR lists ``nbr_ptr``,
    ``nbr_idx``, a superset of those within ``cut_m``; ``cols`` must then be every column): the other pairs are not
    touched at all (the caller pre-fills them)."""
    tx_power, wrap, sigma, decorrelation = p[P_TX_POWER_DBM], p[P_WRAP_X_M], p[P_SIGMA_DB], p[P_DECORRELATION_M]
    min_d, bp, near_fc = p[P_MIN_DISTANCE_M], p[P_BREAKPOINT_M], p[P_NEAR_FC_DB]
    far_h, far_fc = p[P_FAR_H_DB], p[P_FAR_FC_DB]
    for k in range(order.size):
        row = order[k]
        uid = rows[R_UID, row]
        u = rows[R_SUBFRAME, row] - b0
        col_tx = col_of[uid]
        x_tx, y_tx, odo_tx = xy[u, col_tx, 0], xy[u, col_tx, 1], odo_at[u, col_tx]
        lo, hi = (nbr_ptr[col_tx], nbr_ptr[col_tx + 1]) if use_nbr else (0, cols.size)
        for q in range(lo, hi):
            if use_nbr:
                c = nbr_idx[q]
                j = c
            else:
                c = cols[q]
                j = q
            if c == col_tx:
                dist[k, j] = 0.0
                continue
            d = link_distance_m(x_tx, y_tx, xy[u, c, 0], xy[u, c, 1], wrap)
            dist[k, j] = d
            if d > cut_m:
                prx[k, j] = NEG_INF
                continue
            pr = tx_power - path_loss_db(d, min_d, bp, near_fc, far_h, far_fc)
            if sigma != 0.0:
                knot, w = knot_of(odo_tx + odo_at[u, c], decorrelation)
                if cache_knot[col_tx, c] != knot:
                    link = link_key(shadow_key, uid, act[c])
                    cache_knot[col_tx, c] = knot
                    cache_z0[col_tx, c] = knot_normal(link, knot)
                    cache_z1[col_tx, c] = knot_normal(link, knot + 1)
                pr -= shadowing_from_knots(cache_z0[col_tx, c], cache_z1[col_tx, c], w, sigma)
            prx[k, j] = pr


@kernel(inline=True)
def decode(
    prx: float,
    p_mw: float,
    resource_sum_mw: float,
    per_packet: np.uint64,
    rx_uid: int,
    need_cause: bool,
    sci_by_sinr: bool,
    noise_mw: float,
    noise_dbm: float,
    sci_sinr_db: float,
    rsrp_offset_db: float,
    bler_sinr_db: np.ndarray,
    bler_log10: np.ndarray,
) -> tuple[int, float]:
    """(loss cause, SCI RSRP per RE or -inf) of a packet above the floor and not half-duplex.

    The uniform and the BLERs are only evaluated where they decide something (``need_cause``)."""
    interference = max(resource_sum_mw - p_mw, 0.0)
    sinr_db = 10.0 * dm_log10(max(p_mw, 1e-300) / (noise_mw + interference))
    cause = CAUSE_DELIVERED
    if need_cause:
        u = to_uniform(hash2(per_packet, rx_uid))
        if u < bler_at(prx - noise_dbm, bler_sinr_db, bler_log10):
            cause = CAUSE_PROPAGATION
        elif u < bler_at(sinr_db, bler_sinr_db, bler_log10):
            cause = CAUSE_COLLISION
    ok = sinr_db >= sci_sinr_db if sci_by_sinr else cause == CAUSE_DELIVERED
    return cause, (prx - rsrp_offset_db) if ok else NEG_INF


@kernel
def block_outcomes(
    rows: np.ndarray,
    order: np.ndarray,
    b0: int,
    b1: int,
    subchannels: int,
    col_of: np.ndarray,
    act: np.ndarray,
    xy: np.ndarray,
    odo_at: np.ndarray,
    cache_knot: np.ndarray,
    cache_z0: np.ndarray,
    cache_z1: np.ndarray,
    shadow_key: np.uint64,
    channel_key: np.ndarray,
    p: np.ndarray,
    bler_sinr_db: np.ndarray,
    bler_log10: np.ndarray,
    sci_by_sinr: bool,
    cut_m: float,
    nbr_ptr: np.ndarray,
    nbr_idx: np.ndarray,
    use_nbr: bool,
    want_far_distance: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every (transmission, active receiver) outcome of the block, rows in ``order`` (canonical).

    Returns distance [m], cause (CAUSE_*, -1 for the transmitter itself), decoded-SCI RSRP per RE [dBm] (-inf: not
    decoded) per (ordered row, receiver column), and the received power sum per (subframe - b0) * SC + subchannel
    and receiver column [mW] (the S-RSSI of the block).

    Cut-off (``cut_m`` finite): pairs beyond it have power -inf, so they are below the floor (or half-duplex) and add
    nothing to any sum; with ``use_nbr`` only x-neighbour pairs are evaluated (see :func:`received_dbm`), and the
    distance of the others is filled in only when ``want_far_distance`` (a reception observer bins it), else NaN."""
    n_rows, n_act = order.size, act.size
    if use_nbr:
        dist = np.full((n_rows, n_act), np.nan)
        prx = np.full((n_rows, n_act), NEG_INF)
    else:
        dist = np.empty((n_rows, n_act))
        prx = np.empty((n_rows, n_act))
    p_mw = np.zeros((n_rows, n_act))
    cause = np.empty((n_rows, n_act), dtype=np.int8)
    rsrp = np.full((n_rows, n_act), NEG_INF)
    gsum = np.zeros(((b1 - b0) * subchannels, n_act))
    busy = np.zeros((b1 - b0, n_act), dtype=np.bool_)
    floor = p[P_FLOOR_DBM]
    noise_mw, noise_dbm, sci_sinr_db, rsrp_offset_db = (
        p[P_NOISE_MW],
        p[P_NOISE_DBM],
        p[P_SCI_SINR_DB],
        p[P_RSRP_OFFSET_DB],
    )
    all_cols = np.arange(n_act)
    received_dbm(
        rows, order, all_cols, b0, col_of, act, xy, odo_at, cache_knot, cache_z0, cache_z1, shadow_key, p,
        cut_m, nbr_ptr, nbr_idx, use_nbr, dist, prx,
    )  # fmt: skip
    for k in range(n_rows):
        row = order[k]
        col_tx = col_of[rows[R_UID, row]]
        key = (rows[R_SUBFRAME, row] - b0) * subchannels + rows[R_SUBCHANNEL, row]
        busy[rows[R_SUBFRAME, row] - b0, col_tx] = True
        lo, hi = (nbr_ptr[col_tx], nbr_ptr[col_tx + 1]) if use_nbr else (0, n_act)
        for q in range(lo, hi):
            c = nbr_idx[q] if use_nbr else q
            if c != col_tx and prx[k, c] != NEG_INF:  # -inf: beyond the cut-off (never in the exact engine)
                p_mw[k, c] = dm_exp10(prx[k, c] / 10.0)
                gsum[key, c] += p_mw[k, c]  # rows in canonical order: uid order within the resource
    if use_nbr and want_far_distance:
        wrap = p[P_WRAP_X_M]
        for k in range(n_rows):
            row = order[k]
            u = rows[R_SUBFRAME, row] - b0
            col_tx = col_of[rows[R_UID, row]]
            for c in range(n_act):
                if c != col_tx and np.isnan(dist[k, c]):
                    dist[k, c] = link_distance_m(xy[u, col_tx, 0], xy[u, col_tx, 1], xy[u, c, 0], xy[u, c, 1], wrap)
    for k in range(n_rows):
        row = order[k]
        uid = rows[R_UID, row]
        col_tx = col_of[uid]
        s = rows[R_SUBFRAME, row] - b0
        key = s * subchannels + rows[R_SUBCHANNEL, row]
        per_packet = hash2(channel_key[uid], rows[R_INDEX, row])
        for c in range(n_act):
            if c == col_tx:
                cause[k, c] = CAUSE_SELF
            elif busy[s, c]:
                cause[k, c] = CAUSE_HALF_DUPLEX
            elif prx[k, c] < floor:
                cause[k, c] = CAUSE_BELOW_FLOOR
            else:
                cause[k, c], rsrp[k, c] = decode(
                    prx[k, c],
                    p_mw[k, c],
                    gsum[key, c],
                    per_packet,
                    act[c],
                    True,
                    sci_by_sinr,
                    noise_mw,
                    noise_dbm,
                    sci_sinr_db,
                    rsrp_offset_db,
                    bler_sinr_db,
                    bler_log10,
                )
    return dist, cause, rsrp, gsum


@kernel
def select_in_block(
    uid: int,
    g: int,
    counter: int,
    scheme: int,
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    need: int,
    rri_ms: int,
    threshold_dbm: float,
    step_db: float,
    tie: np.ndarray,
    pick: float,
    rec: np.ndarray,
    rec_len: int,
    rec_rsrp: np.ndarray,
    rssi_ring: np.ndarray,
    own_ring: np.ndarray,
    rows: np.ndarray,
    n_rows: int,
    b0: int,
    subchannels: int,
    col_of: np.ndarray,
    act: np.ndarray,
    xy: np.ndarray,
    odo_at: np.ndarray,
    cache_knot: np.ndarray,
    cache_z0: np.ndarray,
    cache_z1: np.ndarray,
    shadow_key: np.uint64,
    channel_key: np.ndarray,
    p: np.ndarray,
    bler_sinr_db: np.ndarray,
    bler_log10: np.ndarray,
    sci_by_tb: bool,
    cut_m: float,
    opts: np.ndarray,
) -> tuple[int, float, int]:
    """One selection at generation instant ``g`` by ``uid``: its sensing history of [g - 1000, g), then steps 4-8.

    The history is the stored records of earlier blocks that ``uid`` decoded (``rec`` rows subframe, subchannel,
    counter; ``rec_rsrp`` its RSRP row, -inf: not decoded) plus the block's transmissions before g evaluated for this
    one receiver (all of them are known: later selections only add uses at >= their own g + T1 > g), and its S-RSSI
    ring with the block's part recomputed. ``opts``: the MAC switches (kernel_mac.O_*; under rsrp_measure
    "subframe-mean" the transmissions of each subframe of the window are counted too). Returns (chosen candidate
    index, final threshold, candidates left).
    """
    if scheme == SCHEME_RANDOM:  # no sensing: no history
        remaining = np.ones(cand_y.size, dtype=np.bool_)
        silent = np.zeros((SENSING_WINDOW_MS, subchannels))
        none = np.zeros(0, dtype=np.int64)
        chosen = choose(
            False, g, cand_y, cand_x, remaining, need, none, silent, rri_ms, tie, pick, opts, none, none, remaining
        )
        return chosen, threshold_dbm, cand_y.size
    start = g - SENSING_WINDOW_MS
    c = col_of[uid]
    noise_mw, noise_dbm, sci_sinr_db, rsrp_offset_db = (
        p[P_NOISE_MW],
        p[P_NOISE_DBM],
        p[P_SCI_SINR_DB],
        p[P_RSRP_OFFSET_DB],
    )
    # stored records in the window (time-sorted)
    lo, hi = 0, rec_len
    while lo < hi:
        mid = (lo + hi) // 2
        if rec[0, mid] < start:
            lo = mid + 1
        else:
            hi = mid
    order = canonical_order(rows, n_rows, g)
    n_sci = 0
    for i in range(lo, rec_len):
        if rec_rsrp[i] > NEG_INF:
            n_sci += 1
    cap = n_sci + order.size
    sci_sub = np.empty(cap, dtype=np.int64)
    sci_ch = np.empty(cap, dtype=np.int64)
    sci_counter = np.empty(cap, dtype=np.int64)
    sci_rsrp = np.empty(cap)
    k = 0
    for i in range(lo, rec_len):
        if rec_rsrp[i] > NEG_INF:
            sci_sub[k], sci_ch[k], sci_counter[k] = rec[0, i], rec[1, i], rec[2, i]
            sci_rsrp[k] = np.float64(rec_rsrp[i])
            k += 1
    rssi = np.empty((SENSING_WINDOW_MS, subchannels))
    own = np.empty(SENSING_WINDOW_MS + order.size, dtype=np.int64)
    n_own = 0
    for i in range(SENSING_WINDOW_MS):
        sf = start + i
        slot = sf % RING_MS
        if sf >= b0:
            for ch in range(subchannels):
                rssi[i, ch] = 0.0
        else:
            for ch in range(subchannels):
                rssi[i, ch] = rssi_ring[slot, ch]
            if sf >= 0 and own_ring[slot]:
                own[n_own] = sf
                n_own += 1
    if g > b0 and order.size:
        n_res = (g - b0) * subchannels
        gsum = np.zeros(n_res)
        busy = np.zeros(g - b0, dtype=np.bool_)
        dist = np.empty((order.size, 1))
        prx2 = np.zeros((order.size, 1))
        received_dbm(
            rows,
            order,
            np.array([c]),
            b0,
            col_of,
            act,
            xy,
            odo_at,
            cache_knot,
            cache_z0,
            cache_z1,
            shadow_key,
            p,
            cut_m,
            np.zeros(1, dtype=np.int64),
            np.zeros(1, dtype=np.int64),
            False,
            dist,
            prx2,
        )
        prx = prx2[:, 0]
        p_mw = np.zeros(order.size)
        for j in range(order.size):
            row = order[j]
            if rows[R_UID, row] == uid:
                busy[rows[R_SUBFRAME, row] - b0] = True
                own[n_own] = rows[R_SUBFRAME, row]
                n_own += 1
                continue
            if prx[j] == NEG_INF:  # beyond the cut-off (never in the exact engine)
                continue
            p_mw[j] = dm_exp10(prx[j] / 10.0)
            key = (rows[R_SUBFRAME, row] - b0) * subchannels + rows[R_SUBCHANNEL, row]
            gsum[key] += p_mw[j]
        for j in range(order.size):
            row = order[j]
            tx = rows[R_UID, row]
            s = rows[R_SUBFRAME, row] - b0
            if tx == uid or busy[s] or prx[j] < p[P_FLOOR_DBM]:
                continue
            key = s * subchannels + rows[R_SUBCHANNEL, row]
            _cause, r = decode(
                prx[j],
                p_mw[j],
                gsum[key],
                hash2(channel_key[tx], rows[R_INDEX, row]),
                uid,
                sci_by_tb,
                not sci_by_tb,
                noise_mw,
                noise_dbm,
                sci_sinr_db,
                rsrp_offset_db,
                bler_sinr_db,
                bler_log10,
            )
            if r > NEG_INF:
                sci_sub[k], sci_ch[k], sci_counter[k] = (
                    rows[R_SUBFRAME, row],
                    rows[R_SUBCHANNEL, row],
                    rows[R_COUNTER, row],
                )
                sci_rsrp[k] = np.float64(np.float32(r))
                k += 1
        for i in range(g - b0):
            for ch in range(subchannels):
                rssi[b0 - start + i, ch] = gsum[i * subchannels + ch]
    own_tx = own[:n_own]
    sci_rri = np.full(k, rri_ms, dtype=np.int64)
    tx_count = np.zeros(SENSING_WINDOW_MS, dtype=np.int64)
    if opts[O_SUBFRAME_MEAN]:  # K of each subframe: every transmission in it (records and the block's before g)
        for i in range(lo, rec_len):
            tx_count[rec[0, i] - start] += 1
        for j in range(order.size):
            tx_count[rows[R_SUBFRAME, order[j]] - start] += 1
    remaining, threshold, occupied = exclusion(
        scheme,
        g,
        counter,
        cand_y,
        cand_x,
        need,
        rri_ms,
        threshold_dbm,
        step_db,
        sci_sub[:k],
        sci_ch[:k],
        sci_rri,
        sci_counter[:k],
        sci_rsrp[:k],
        own_tx,
        opts,
        rssi,
        tx_count,
        rsrp_offset_db,
    )
    chosen = choose(
        True, g, cand_y, cand_x, remaining, need, own_tx, rssi, rri_ms, tie, pick, opts, sci_sub[:k], sci_ch[:k],
        occupied,
    )  # fmt: skip
    n_left = 0
    for i in range(remaining.size):
        if remaining[i]:
            n_left += 1
    return chosen, threshold, n_left


@kernel
def neighbour_lists(x_m: np.ndarray, reach_m: float, wrap_x_m: float) -> tuple[np.ndarray, np.ndarray]:
    """For each column i, the columns j != i with |x_i - x_j| <= reach_m (on the ring when wrap_x_m > 0) as CSR lists
    (ptr[i]:ptr[i + 1] into idx), in x order outward from i: O(N log N + pairs kept). Their order is free: every
    sum over pairs runs over transmissions in the outer loop, so each (resource, receiver) sum keeps its order.
    The caller makes ``reach_m`` cover the cut-off distance plus any movement inside the block and ensures
    2 reach_m < wrap_x_m, so no column is found from both sides."""
    n = x_m.size
    xs = np.empty(n)
    for i in range(n):
        xs[i] = x_m[i] % wrap_x_m if wrap_x_m > 0.0 else x_m[i]
    order = np.argsort(xs)
    sx = xs[order]
    ptr = np.zeros(n + 1, dtype=np.int64)
    idx = np.empty(0, dtype=np.int64)
    for fill in range(2):
        for pos in range(n):
            i = order[pos]
            m = ptr[i] if fill else 0
            for side in (1, -1):
                q, steps = pos + side, 0
                while steps < n - 1:
                    if q == n or q < 0:
                        if wrap_x_m <= 0.0:
                            break
                        q = 0 if q == n else n - 1
                    dx = (sx[q] - sx[pos]) * side
                    if dx < 0.0:
                        dx += wrap_x_m
                    if dx > reach_m:
                        break
                    if fill:
                        idx[m] = order[q]
                    m += 1
                    q += side
                    steps += 1
            if not fill:
                ptr[i + 1] = m  # the count in this pass; prefix sums follow
        if not fill:
            for i in range(n):
                ptr[i + 1] += ptr[i]
            idx = np.empty(ptr[n], dtype=np.int64)
    return ptr, idx


@kernel
def store_block(
    rec: np.ndarray,
    rec_rsrp: np.ndarray,
    rec_len: int,
    act: np.ndarray,
    tx_uid: np.ndarray,
    tx_s: np.ndarray,
    tx_ch: np.ndarray,
    tx_counter: np.ndarray,
    rsrp: np.ndarray,
    gsum: np.ndarray,
    b0: int,
    n_subframes: int,
    subchannels: int,
    rssi_ring: np.ndarray,
    own_ring: np.ndarray,
) -> None:
    """The block's sensing results: its SCIs appended to the records from ``rec_len`` in (subframe, canonical row)
    order with the RSRP each vehicle decoded them at (float32, -inf for every vehicle not active: it decoded
    nothing), the S-RSSI ring of the block's slots for the active vehicles (``gsum``, see block_outcomes; the caller
    cleared those slots) and the transmitters' own subframes."""
    order = np.argsort(tx_s, kind="mergesort")  # stable, as numpy's "stable"
    k = tx_s.size
    for i in range(k):
        j = order[i]
        rec[0, rec_len + i] = tx_s[j]
        rec[1, rec_len + i] = tx_ch[j]
        rec[2, rec_len + i] = tx_counter[j]
    # vehicle-major, so each vehicle's row of the record matrix is written as one contiguous run
    for u in range(rec_rsrp.shape[0]):
        rec_rsrp[u, rec_len : rec_len + k] = NEG_INF
    tile = 32  # a transpose in tiles: rsrp is (record, column), the record matrix (vehicle, record)
    for c0 in range(0, act.size, tile):
        for i0 in range(0, k, tile):
            for c in range(c0, min(c0 + tile, act.size)):
                row = rec_rsrp[act[c]]
                for i in range(i0, min(i0 + tile, k)):
                    row[rec_len + i] = np.float32(rsrp[order[i], c])
    for s in range(n_subframes):
        slot = (b0 + s) % RING_MS
        for ch in range(subchannels):
            for c in range(act.size):
                rssi_ring[act[c], slot, ch] = gsum[s * subchannels + ch, c]
    for i in range(tx_s.size):
        own_ring[tx_uid[i], tx_s[i] % RING_MS] = True


@kernel
def gather_deliveries(
    cause: np.ndarray,
    act: np.ndarray,
    tx_uid: np.ndarray,
    tx_s: np.ndarray,
    generation: np.ndarray,
    road: np.ndarray,
    x_m: np.ndarray,
    y_m: np.ndarray,
    speed_mps: np.ndarray,
    heading_rad: np.ndarray,
    app_lag_ms: int,
) -> tuple[np.ndarray, np.ndarray]:
    """The delivered (row, receiver) pairs in row-major order as two packed matrices: int64 rows receiver uid,
    sender uid, generation, transmission subframe, delivery, road; float64 rows x, y, speed, heading."""
    n_rows, n_act = cause.shape
    m = 0
    for k in range(n_rows):
        for c in range(n_act):
            if cause[k, c] == CAUSE_DELIVERED:
                m += 1
    ints = np.empty((6, m), dtype=np.int64)
    floats = np.empty((4, m))
    i = 0
    for k in range(n_rows):
        for c in range(n_act):
            if cause[k, c] == CAUSE_DELIVERED:
                ints[0, i] = act[c]
                ints[1, i] = tx_uid[k]
                ints[2, i] = generation[k]
                ints[3, i] = tx_s[k]
                ints[4, i] = tx_s[k] + app_lag_ms
                ints[5, i] = road[k]
                floats[0, i] = x_m[k]
                floats[1, i] = y_m[k]
                floats[2, i] = speed_mps[k]
                floats[3, i] = heading_rad[k]
                i += 1
    return ints, floats
