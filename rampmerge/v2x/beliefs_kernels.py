"""Compiled bookkeeping of the V2X belief provider (numba): the newest delivered packet per (receiver, sender).

A loop over the delivered rows instead of numpy's ``maximum.at`` plus the fancy-indexed copies it needed (a few
dozen array calls per step, each costing more than the rows they moved).
"""

from __future__ import annotations

import numpy as np

from rampmerge.jit import kernel


@kernel
def keep_latest(
    generation_ms: np.ndarray,
    delivery_ms: np.ndarray,
    x_m: np.ndarray,
    y_m: np.ndarray,
    speed_mps: np.ndarray,
    heading_rad: np.ndarray,
    road: np.ndarray,
    rows: np.ndarray,
    receiver_uid: np.ndarray,
    sender_uid: np.ndarray,
    batch_generation_ms: np.ndarray,
    batch_delivery_ms: np.ndarray,
    batch_x_m: np.ndarray,
    batch_y_m: np.ndarray,
    batch_speed_mps: np.ndarray,
    batch_heading_rad: np.ndarray,
    batch_road: np.ndarray,
) -> None:
    """For each batch row in ``rows``, store it in the (receiver, sender) matrices if its packet is newer than the
    stored one (generation -1: none). Rows of one pair may come in any order: the newest one stays."""
    for q in range(rows.size):
        i = rows[q]
        r, s, g = receiver_uid[i], sender_uid[i], batch_generation_ms[i]
        if g > generation_ms[r, s]:
            generation_ms[r, s] = g
            delivery_ms[r, s] = batch_delivery_ms[i]
            x_m[r, s] = batch_x_m[i]
            y_m[r, s] = batch_y_m[i]
            speed_mps[r, s] = batch_speed_mps[i]
            heading_rad[r, s] = batch_heading_rad[i]
            road[r, s] = batch_road[i]
