"""What the sidelink engine reads and hands out: vehicle states in, delivered packets out.

The engine reads the vehicles' kinematics as :class:`VehicleStates` and hands out columnar :class:`DeliveryBatch`
objects (numpy arrays, one row per delivered packet and receiver). Each row carries the packet's generation time
(the AoI timestamp TS) and its delivery time, so staleness is explicit; the belief providers
(:mod:`rampmerge.sim.v2x_beliefs`) keep the newest packet per (receiver, sender).
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

ROAD_NAMES: tuple[str, ...] = ("MAIN", "MERGE", "MERGING")
"""Road codes of the packet's ROAD field (paper): main road, merge road, past the merging point."""


@dataclass(frozen=True)
class VehicleStates:
    """Kinematic state of the engine's active vehicles at some subframes; arrays (n_subframes, n_vehicles)."""

    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    road: np.ndarray
    """Integer road code, index into ROAD_NAMES."""


#: The per-row columns of a :class:`DeliveryBatch`, in order.
DELIVERY_COLUMNS: tuple[str, ...] = (
    "receiver_uid",
    "sender_uid",
    "generation_ms",
    "transmission_subframe",
    "delivery_ms",
    "x_m",
    "y_m",
    "speed_mps",
    "heading_rad",
    "road",
)


@dataclass(frozen=True)
class DeliveryBatch:
    """Packets delivered to applications, one row per (packet, receiver), sorted by delivery time."""

    receiver_uid: np.ndarray
    sender_uid: np.ndarray
    generation_ms: np.ndarray
    transmission_subframe: np.ndarray
    delivery_ms: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    road: np.ndarray
    uid_of: Mapping[Hashable, int]
    """Vehicle id -> uid, shared with the engine (read only)."""
    ids: Sequence[Hashable]
    """uid -> vehicle id."""

    def __len__(self) -> int:
        return int(self.receiver_uid.size)

    @staticmethod
    def concat(batches: Sequence[DeliveryBatch]) -> DeliveryBatch:
        cols = DELIVERY_COLUMNS
        if not batches:
            raise ValueError("concat needs at least one batch")
        merged = {c: np.concatenate([getattr(b, c) for b in batches]) for c in cols}
        return DeliveryBatch(**merged, uid_of=batches[-1].uid_of, ids=batches[-1].ids)
