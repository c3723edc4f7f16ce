"""The seam's records: a vehicle's state as the simulation reports it, and what an observer believes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import MISSING, dataclass, fields, replace
from typing import Any

import numpy as np


@dataclass(frozen=True, slots=True)
class VehicleState:
    """Ground truth of one vehicle at one step (paper frame; SUMO's front-bumper reference point).

    The simulation fills it; providers turn it into beliefs. Controllers never receive it for other vehicles.
    """

    vehicle_id: str
    lane_id: str
    lane_index: int
    lane_pos_m: float
    projected_m: float
    x_m: float
    y_m: float
    speed_mps: float
    accel_mps2: float
    heading_rad: float
    road: str
    fuel_mg_per_s: float
    co2_mg_per_s: float


#: What a belief came from (``BeliefSet.source`` holds the index): the step's ground truth, a V2X packet, or the
#: observer's own on-board sensor.
SOURCES: tuple[str, ...] = ("truth", "v2x", "sensor")
SOURCE_TRUTH, SOURCE_V2X, SOURCE_SENSOR = range(len(SOURCES))


@dataclass(frozen=True, slots=True)
class Belief:
    """What an observer believes about one other vehicle: one row of a :class:`BeliefSet`, for readability
    (tests, examples, a single leader); the hot path reads the set's columns."""

    vehicle_id: str
    projected_m: float
    x_m: float
    y_m: float
    speed_mps: float
    heading_rad: float
    road: str
    length_m: float
    generated_s: float
    """When the reported state was sampled at the sender."""
    received_s: float
    """When it reached the observer's application."""
    accel_mps2: float = float("nan")
    """NaN: not reported (a V2X packet carries no acceleration)."""
    lane_index: int = -1
    """-1: not reported (a V2X packet carries the road, not the lane)."""
    vehicle_type: str = ""
    """"": not reported."""
    connected: bool = True
    """Whether the vehicle talks V2X (a sensed human-driven vehicle does not)."""
    source: int = SOURCE_TRUTH
    """Index into :data:`SOURCES`."""


@dataclass(frozen=True, slots=True)
class SensedLeader:
    """What the observer's own range sensor sees ahead on its lane (no delay, no V2X)."""

    vehicle_id: str
    gap_m: float
    """Gap in SUMO's convention: leader rear minus own front minus own minGap."""
    speed_mps: float


#: The columns of a :class:`BeliefSet`, in :class:`Belief`'s field order, with their dtypes.
COLUMNS: dict[str, type] = {
    "vehicle_id": np.str_,
    "projected_m": np.float64,
    "x_m": np.float64,
    "y_m": np.float64,
    "speed_mps": np.float64,
    "heading_rad": np.float64,
    "road": np.str_,
    "length_m": np.float64,
    "generated_s": np.float64,
    "received_s": np.float64,
    "accel_mps2": np.float64,
    "lane_index": np.int64,
    "vehicle_type": np.str_,
    "connected": np.bool_,
    "source": np.int8,
}
_DEFAULTS = {f.name: f.default for f in fields(Belief) if f.default is not MISSING}


def sorted_order(projected_m: np.ndarray, vehicle_id: np.ndarray) -> np.ndarray:
    """The order of a belief set: by projected coordinate, ties by vehicle id (code-point order, as ``str``)."""
    return np.lexsort((vehicle_id, projected_m))


@dataclass(frozen=True, eq=False)
class BeliefSet:
    """Beliefs of one observer (or shared by all observers) as columns, one row per believed vehicle, sorted by
    projected coordinate (ties by id). Positions are front bumpers in the paper frame, as :class:`VehicleState`'s.

    Build one with :meth:`from_columns` (arrays, already sorted or not) or :meth:`of` (rows); read the columns
    directly. Arrays are shared, never written: treat them as read-only."""

    vehicle_id: np.ndarray
    projected_m: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    speed_mps: np.ndarray
    heading_rad: np.ndarray
    road: np.ndarray
    length_m: np.ndarray
    generated_s: np.ndarray
    received_s: np.ndarray
    accel_mps2: np.ndarray
    lane_index: np.ndarray
    vehicle_type: np.ndarray
    connected: np.ndarray
    source: np.ndarray
    at_s: float = float("nan")
    """When these beliefs were sampled (the observer's control instant); AoI of a belief = at_s - generated_s."""
    sensed: SensedLeader | None = None
    """The same-lane leader the observer's radar sees, when a radar provider wraps the beliefs (else None)."""

    @classmethod
    def from_columns(cls, at_s: float = float("nan"), presorted: bool = False, **columns: Any) -> BeliefSet:
        """A set from column arrays (``vehicle_id`` and ``projected_m`` required; a column left out takes
        :class:`Belief`'s default, a scalar is broadcast). ``presorted``: the rows already are in set order."""
        n = len(columns["vehicle_id"])
        unknown = set(columns) - set(COLUMNS)
        if unknown:
            raise TypeError(f"unknown belief columns {sorted(unknown)}")
        cols = {}
        for name, dtype in COLUMNS.items():
            value = columns.get(name, _DEFAULTS.get(name))
            arr = np.asarray(value, dtype=dtype) if dtype is not np.str_ else np.asarray(value, dtype=str)
            cols[name] = np.broadcast_to(arr, (n,)) if arr.ndim == 0 else arr
        if not presorted and n > 1:
            order = sorted_order(cols["projected_m"], cols["vehicle_id"])
            cols = {k: v[order] for k, v in cols.items()}
        return cls(**cols, at_s=at_s)

    @classmethod
    def of(cls, beliefs: Sequence[Belief], at_s: float = float("nan")) -> BeliefSet:
        """A set from rows (tests, examples, providers that think per vehicle)."""
        if not beliefs:
            return cls.from_columns(at_s, vehicle_id=np.zeros(0, dtype=str), projected_m=np.zeros(0))
        return cls.from_columns(at_s, **{name: [getattr(b, name) for b in beliefs] for name in COLUMNS})

    def __len__(self) -> int:
        return int(self.vehicle_id.size)

    def row(self, i: int) -> Belief:
        """Row ``i`` as a :class:`Belief` (Python scalars)."""
        return Belief(**{name: getattr(self, name)[i].item() for name in COLUMNS})

    def rows(self) -> list[Belief]:
        """Every row as a :class:`Belief`, in set order (for reading and tests, not for the control loop)."""
        return [self.row(i) for i in range(len(self))]

    def index_ahead(self, projected_m: float, exclude_id: str, among: np.ndarray | None = None) -> int:
        """The row with the smallest projected coordinate strictly ahead of ``projected_m`` (not ``exclude_id``;
        only rows where the mask ``among`` is true, when given), or -1."""
        i = int(np.searchsorted(self.projected_m, projected_m, side="right"))
        n = len(self)
        while i < n and (self.vehicle_id[i] == exclude_id or (among is not None and not among[i])):
            i += 1
        return i if i < n else -1

    def nearest_ahead(self, projected_m: float, exclude_id: str) -> Belief | None:
        """:meth:`index_ahead` as a row (None: nobody believed ahead)."""
        i = self.index_ahead(projected_m, exclude_id)
        return None if i < 0 else self.row(i)

    def where(self, mask: np.ndarray) -> BeliefSet:
        """The rows where ``mask`` is true, in set order, with the same instant and sensed leader."""
        return replace(self, **{name: getattr(self, name)[mask] for name in COLUMNS})

    def others(self, vehicle_id: str) -> np.ndarray:
        """Mask of the rows that are not ``vehicle_id``."""
        return self.vehicle_id != vehicle_id

    def age_s(self, vehicle_id: str) -> float:
        """Age of the belief about ``vehicle_id`` at ``at_s`` (infinite when the observer never heard of it)."""
        hit = np.flatnonzero(self.vehicle_id == vehicle_id)
        return float(self.at_s - self.generated_s[hit[0]]) if hit.size else float("inf")

    def shifted(self, shift_m: float) -> BeliefSet:
        """Every believed vehicle ``shift_m`` further along the projected coordinate (re-sorted)."""
        cols = {name: getattr(self, name) for name in COLUMNS}
        cols["projected_m"] = cols["projected_m"] + shift_m
        return replace(BeliefSet.from_columns(self.at_s, **cols), sensed=self.sensed)


EMPTY = BeliefSet.from_columns(vehicle_id=np.zeros(0, dtype=str), projected_m=np.zeros(0))
"""The beliefs of an observer that knows of nobody."""
