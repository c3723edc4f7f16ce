"""Packets, delivered batches and the per-receiver latest-packet buffer.

A belief is an immutable :class:`Packet`: it carries its generation time (the AoI timestamp TS) and its delivery
time, so staleness is explicit. The engine hands out columnar :class:`DeliveryBatch` objects (numpy arrays, one row
per delivered packet and receiver); :class:`BeliefBuffer` keeps the newest packet per (receiver, sender).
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


@dataclass(frozen=True)
class Packet:
    """One received CAM-like packet {ID, x, y, v, theta, ROAD, TS} plus its delivery time."""

    sender: Hashable
    x_m: float
    y_m: float
    speed_mps: float
    heading_rad: float
    road: str
    generation_ms: int
    delivery_ms: int

    def aoi_ms(self, now_ms: float) -> float:
        return now_ms - self.generation_ms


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


class BeliefBuffer:
    """Latest delivered packet per (receiver, sender): dense arrays indexed by engine uids."""

    _FIELDS = ("generation_ms", "delivery_ms", "x_m", "y_m", "speed_mps", "heading_rad", "road")

    def __init__(self) -> None:
        self._cap = 0
        self._arrays: dict[str, np.ndarray] = {}
        self._uid_of: Mapping[Hashable, int] = {}
        self._ids: Sequence[Hashable] = ()
        self._grow(16)

    def _grow(self, need: int) -> None:
        cap = max(need, 2 * self._cap)
        new: dict[str, np.ndarray] = {}
        for f in self._FIELDS:
            dtype = np.int64 if f in ("generation_ms", "delivery_ms", "road") else np.float64
            arr = np.full((cap, cap), -1 if dtype == np.int64 else np.nan, dtype=dtype)
            if self._cap:
                arr[: self._cap, : self._cap] = self._arrays[f]
            new[f] = arr
        self._arrays = new
        self._cap = cap

    def ingest(self, batch: DeliveryBatch) -> None:
        """Keep, per (receiver, sender), the packet with the newest generation time."""
        self._uid_of, self._ids = batch.uid_of, batch.ids
        if len(batch) == 0:
            return
        top = int(max(batch.receiver_uid.max(), batch.sender_uid.max())) + 1
        if top > self._cap:
            self._grow(top)
        r, s, g = batch.receiver_uid, batch.sender_uid, batch.generation_ms
        # Newest per pair within the batch: sort by (pair, generation) and take the last of each pair.
        pair = r * self._cap + s
        order = np.lexsort((g, pair))
        last = np.ones(order.size, dtype=bool)
        last[:-1] = pair[order][1:] != pair[order][:-1]
        sel = order[last]
        r, s = r[sel], s[sel]
        newer = g[sel] > self._arrays["generation_ms"][r, s]
        sel, r, s = sel[newer], r[newer], s[newer]
        for f in self._FIELDS:
            self._arrays[f][r, s] = getattr(batch, f)[sel]

    def latest(self, receiver: Hashable, sender: Hashable) -> Packet | None:
        """Newest packet ``receiver`` got from ``sender``, or None."""
        ru, su = self._uid_of.get(receiver), self._uid_of.get(sender)
        if ru is None or su is None or ru >= self._cap or su >= self._cap:
            return None
        a = self._arrays
        g = int(a["generation_ms"][ru, su])
        if g < 0:
            return None
        return Packet(
            sender=sender,
            x_m=float(a["x_m"][ru, su]),
            y_m=float(a["y_m"][ru, su]),
            speed_mps=float(a["speed_mps"][ru, su]),
            heading_rad=float(a["heading_rad"][ru, su]),
            road=ROAD_NAMES[int(a["road"][ru, su])],
            generation_ms=g,
            delivery_ms=int(a["delivery_ms"][ru, su]),
        )

    def generation_ms(self, receiver_uid: np.ndarray, sender_uid: np.ndarray) -> np.ndarray:
        """Vectorised: generation time of the latest packet per pair (-1 where none)."""
        out = np.full(np.broadcast_shapes(np.shape(receiver_uid), np.shape(sender_uid)), -1, dtype=np.int64)
        ok = (np.asarray(receiver_uid) < self._cap) & (np.asarray(sender_uid) < self._cap)
        rr, ss = np.broadcast_arrays(receiver_uid, sender_uid)
        out[ok] = self._arrays["generation_ms"][rr[ok], ss[ok]]
        return out
