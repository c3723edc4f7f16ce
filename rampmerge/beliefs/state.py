"""The seam's records: a vehicle's state as the simulation reports it, and what an observer believes."""

from __future__ import annotations

import bisect
from dataclasses import dataclass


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


@dataclass(frozen=True, slots=True)
class Belief:
    """What an observer believes about one other vehicle."""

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


@dataclass(frozen=True, slots=True)
class SensedLeader:
    """What the observer's own range sensor sees ahead on its lane (no delay, no V2X)."""

    vehicle_id: str
    gap_m: float
    """Gap in SUMO's convention: leader rear minus own front minus own minGap."""
    speed_mps: float


@dataclass(frozen=True)
class BeliefSet:
    """Beliefs of one observer (or shared by all observers), sorted by projected coordinate."""

    beliefs: tuple[Belief, ...]
    projected: tuple[float, ...]
    at_s: float = float("nan")
    """When these beliefs were sampled (the observer's control instant); AoI of a belief = at_s - generated_s."""
    sensed: SensedLeader | None = None
    """The same-lane leader the observer's radar sees, when a radar provider wraps the beliefs (else None)."""

    @classmethod
    def of(cls, beliefs: list[Belief], at_s: float = float("nan")) -> BeliefSet:
        ordered = tuple(sorted(beliefs, key=lambda b: (b.projected_m, b.vehicle_id)))
        return cls(ordered, tuple(b.projected_m for b in ordered), at_s)

    def nearest_ahead(self, projected_m: float, exclude_id: str) -> Belief | None:
        """The believed vehicle with the smallest projected coordinate strictly ahead of ``projected_m``."""
        i = bisect.bisect_right(self.projected, projected_m)
        while i < len(self.beliefs):
            b = self.beliefs[i]
            if b.vehicle_id != exclude_id:
                return b
            i += 1
        return None

    def age_s(self, vehicle_id: str) -> float:
        """Age of the belief about ``vehicle_id`` at ``at_s`` (infinite when the observer never heard of it)."""
        for b in self.beliefs:
            if b.vehicle_id == vehicle_id:
                return self.at_s - b.generated_s
        return float("inf")


EMPTY = BeliefSet((), ())
"""The beliefs of an observer that knows of nobody."""
