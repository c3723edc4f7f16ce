"""The on-board radar fallback as a provider: any provider's beliefs plus what the vehicle's own sensor sees.

Real CACC degrades to ACC on its radar when V2X goes quiet. The radar is a sensor of the vehicle, so it may
look at the world (the step's truth) — but only through this provider, within its range and on its own lane,
so that what a controller knows still comes from one place. Which of the two a vehicle follows is the
controller's choice (:func:`rampmerge.control.cacc.prefers_sensor`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import replace

from rampmerge.beliefs.provider import BeliefProvider
from rampmerge.beliefs.state import BeliefSet, SensedLeader, VehicleState


def sensed_leaders(
    truth: Mapping[str, VehicleState], length_m: float, min_gap_m: float, range_m: float
) -> dict[str, SensedLeader]:
    """Radar: per vehicle, the same-lane vehicle ahead within ``range_m`` (gap in SUMO's convention).

    Ground truth without delay; a leader on the next lane (across a junction) is not seen.
    """
    by_lane: dict[str, list[VehicleState]] = {}
    for s in truth.values():
        by_lane.setdefault(s.lane_id, []).append(s)
    out = {}
    for states in by_lane.values():
        states.sort(key=lambda s: s.lane_pos_m)
        for follower, leader in itertools.pairwise(states):
            bumper_gap = leader.lane_pos_m - length_m - follower.lane_pos_m
            if bumper_gap <= range_m:
                out[follower.vehicle_id] = SensedLeader(leader.vehicle_id, bumper_gap - min_gap_m, leader.speed_mps)
    return out


class RadarFallbackBeliefs:
    """Wrap a provider; every belief set also carries the observer's radar reading (``BeliefSet.sensed``)."""

    def __init__(self, inner: BeliefProvider, length_m: float, min_gap_m: float, range_m: float) -> None:
        self._inner = inner
        self._length_m = length_m
        self._min_gap_m = min_gap_m
        self._range_m = range_m
        self._sensed: dict[str, SensedLeader] = {}
        self.samples = inner.samples

    def update(self, time_s: float, truth: Mapping[str, VehicleState]) -> None:
        self._inner.update(time_s, truth)
        self._sensed = sensed_leaders(truth, self._length_m, self._min_gap_m, self._range_m)

    def beliefs_of(self, observer_id: str) -> BeliefSet:
        inner = self._inner.beliefs_of(observer_id)
        sensed = self._sensed.get(observer_id)
        return inner if sensed is None else replace(inner, sensed=sensed)
