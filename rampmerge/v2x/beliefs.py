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


class DeliveryQueue:
    """Packets decoded but not yet delivered (the app lag can reach past the block that decoded them).

    Each pack is the (int64 rows receiver uid, sender uid, generation, transmission subframe, delivery, road;
    float64 rows x, y, speed, heading) matrices of ``sidelink_kernels.gather_deliveries``, so a step is a few array
    calls, not one per column."""

    def __init__(self, uid_of: Mapping[Hashable, int], ids: Sequence[Hashable]) -> None:
        self._uid_of, self._ids = uid_of, ids
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []

    def push(self, pack: tuple[np.ndarray, np.ndarray]) -> None:
        self._pending.append(pack)

    def take(self, until: int) -> DeliveryBatch:
        """The pending deliveries due before ``until``, by delivery time (stable)."""
        if not self._pending:
            return self._batch(np.zeros((6, 0), dtype=np.int64), np.zeros((4, 0)))
        if len(self._pending) == 1:
            ints, floats = self._pending[0]
        else:
            ints = np.concatenate([p[0] for p in self._pending], axis=1)
            floats = np.concatenate([p[1] for p in self._pending], axis=1)
        due = ints[4] < until
        idx = np.flatnonzero(due)
        idx = idx[np.argsort(ints[4, idx], kind="stable")]
        out = self._batch(ints[:, idx], floats[:, idx])
        rest = np.flatnonzero(~due)
        self._pending = [(ints[:, rest], floats[:, rest])] if rest.size else []
        return out

    def _batch(self, ints: np.ndarray, floats: np.ndarray) -> DeliveryBatch:
        return DeliveryBatch(
            receiver_uid=ints[0],
            sender_uid=ints[1],
            generation_ms=ints[2],
            transmission_subframe=ints[3],
            delivery_ms=ints[4],
            x_m=floats[0],
            y_m=floats[1],
            speed_mps=floats[2],
            heading_rad=floats[3],
            road=ints[5],
            uid_of=self._uid_of,
            ids=self._ids,
        )
