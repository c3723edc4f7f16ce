"""The spatial cut-off of the sidelink engine: the distance beyond which a pair cannot matter, and the x-neighbour
lists that let the block kernels skip the pairs beyond it.

Off by default (``channel.cutoff_margin_db = None``: every pair is evaluated, the exact engine). With a margin, a pair
farther apart than the distance where the median received power falls that margin below the power floor gets no
physics; the lists hold a superset of the pairs within it, so the exact distance test still decides each pair.
"""

from __future__ import annotations

import numpy as np

from rampmerge.v2x.channel import path_loss_db
from rampmerge.v2x.config import ChannelConfig, SidelinkConfig


def cutoff_distance_m(config: SidelinkConfig) -> float:
    """Distance beyond which the cut-off skips a pair: where the median received power (transmit power minus path
    loss, no shadowing) falls ``channel.cutoff_margin_db`` below ``reception.power_floor_dbm``; inf without a
    cut-off (the exact engine) or when the path loss never gets there within 100 km."""
    margin = config.channel.cutoff_margin_db
    if margin is None:
        return float("inf")
    target_db = config.channel.tx_power_dbm - (config.reception.power_floor_dbm - margin)  # path loss to reach

    def loss(d: float) -> float:
        return float(path_loss_db(np.array([d]), config.channel)[0])

    lo, hi = 0.0, 100_000.0
    if loss(hi) <= target_db:
        return float("inf")
    for _ in range(80):  # path loss increases with distance: bisect to well below a millimetre
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if loss(mid) <= target_db else (lo, mid)
    return lo


def block_neighbours(xy: np.ndarray, cut_m: float, channel: ChannelConfig) -> tuple[np.ndarray, np.ndarray, bool]:
    """x-neighbour lists of a block's columns (``xy``: positions per subframe and column [m]) as CSR (ptr, idx),
    and whether to use them (False: every pair is evaluated).

    The lists hold every pair within ``cut_m`` at any subframe of the block: the reach is the cut-off plus twice the
    largest x movement of any vehicle since the block's first subframe, plus 1 m for rounding."""
    none = np.zeros(1, dtype=np.int64)
    if not np.isfinite(cut_m) or xy.shape[1] < 2:
        return none, none, False
    wrap = channel.wrap_x_m or 0.0
    moved = np.abs(xy[:, :, 0] - xy[0, :, 0])
    if wrap:
        moved = np.mod(moved, wrap)
        moved = np.minimum(moved, wrap - moved)
    reach = cut_m + 2.0 * float(moved.max()) + 1.0
    if wrap and 2.0 * reach >= wrap:
        return none, none, False
    from rampmerge.v2x.sidelink_kernels import neighbour_lists  # numba loads with the engine, not on import

    ptr, idx = neighbour_lists(np.ascontiguousarray(xy[0, :, 0]), reach, float(wrap))
    return ptr, idx, True
