"""The belief seam: what each vehicle believes about the others when it controls itself.

A belief provider turns the ground truth of a step into, for each observer, a :class:`BeliefSet`: the
other vehicles it knows of, with their reported state and how old that report is. Controllers see only
beliefs, never SUMO's ground truth. ``perfect`` (this module) is ground truth with age 0; the V2X layer
provides stale, lossy beliefs through the same protocol.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Protocol

import numpy as np

from rampmerge.sim.belief_metrics import BeliefSamples
from rampmerge.sim.session import VehicleState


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


@dataclass(frozen=True)
class BeliefSet:
    """Beliefs of one observer (or shared by all observers), sorted by projected coordinate."""

    beliefs: tuple[Belief, ...]
    projected: tuple[float, ...]
    at_s: float = float("nan")
    """When these beliefs were sampled (the observer's control instant); AoI of a belief = at_s - generated_s."""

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


class BeliefProvider(Protocol):
    samples: BeliefSamples
    """Control-instant samples (AoI, position error, true distance) for the AOR/PEOR metrics."""

    def update(self, time_s: float, truth: Mapping[str, VehicleState]) -> None:
        """Take the ground truth of the step (the provider decides what of it reaches whom)."""

    def beliefs_of(self, observer_id: str) -> BeliefSet:
        """What ``observer_id`` believes now."""


class PerfectBeliefs:
    """Every vehicle knows every other vehicle's true state instantly (age 0)."""

    def __init__(self, length_m: float, log: bool = False) -> None:
        self._length_m = length_m
        self._log = log
        self._shared = BeliefSet((), ())
        self.samples = BeliefSamples()

    def update(self, time_s: float, truth: Mapping[str, VehicleState]) -> None:
        ids = list(truth)
        xy = np.array([(s.x_m, s.y_m) for s in truth.values()]).reshape(-1, 2)
        distance = np.hypot(xy[:, None, 0] - xy[None, :, 0], xy[:, None, 1] - xy[None, :, 1])
        zeros = np.zeros_like(distance)
        pair = ~np.eye(len(ids), dtype=bool)
        self.samples.add(ids, np.full(len(ids), time_s), pair, distance, zeros, zeros, zeros, self._log)
        self._shared = BeliefSet.of(
            [
                Belief(
                    s.vehicle_id,
                    s.projected_m,
                    s.x_m,
                    s.y_m,
                    s.speed_mps,
                    s.heading_rad,
                    s.road,
                    self._length_m,
                    time_s,
                    time_s,
                )
                for s in truth.values()
            ],
            at_s=time_s,
        )

    def beliefs_of(self, observer_id: str) -> BeliefSet:
        return self._shared


class ShiftedBeliefs:
    """Wrap a provider and move every believed vehicle ``shift_m`` forward along the projected coordinate.

    A sensitivity probe (every believed gap grows by ``shift_m``); the seam test uses it to prove that
    controllers really act on beliefs.
    """

    def __init__(self, inner: BeliefProvider, shift_m: float) -> None:
        self._inner = inner
        self._shift_m = shift_m
        self.samples = inner.samples

    def update(self, time_s: float, truth: Mapping[str, VehicleState]) -> None:
        self._inner.update(time_s, truth)

    def beliefs_of(self, observer_id: str) -> BeliefSet:
        inner = self._inner.beliefs_of(observer_id)
        return BeliefSet.of([replace(b, projected_m=b.projected_m + self._shift_m) for b in inner.beliefs], inner.at_s)
