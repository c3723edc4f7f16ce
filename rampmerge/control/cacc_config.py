"""The configs of CACC on beliefs: SUMO's CACC gains as the paper's table reads, and whom CACC follows.

The follow logic itself is :mod:`rampmerge.control.cacc` (follow requests) and :mod:`rampmerge.control.leaders`
(SUMO's leader rule); the vehicle type that carries the gains is :class:`rampmerge.traffic_config.VehicleConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from rampmerge.config_io import require

CaccGainReading = Literal["sumo-defaults", "paper-literal"]
LeaderRule = Literal["projected", "sumo"]
VirtualLeaderBraking = Literal["emergency", "comfort"]
YieldToMerging = Literal["none", "change-lane", "open-gap"]


@dataclass(frozen=True)
class CaccGains:
    """Gains of SUMO's CACC model (``carFollowModel="CACC"``), resolved from the paper.

    The paper's table lists (k2, k3) per mode as gap-closing 0.45/0.125, gap 0.45/0.05, collision
    avoidance 0.005/0.05. SUMO's defaults are gap-closing 0.005/0.05, gap 0.45/0.0125, collision avoidance
    0.45/0.05: the paper's six numbers are SUMO's six defaults with the modes permuted and 0.0125 misprinted
    as 0.125 (the paper says it uses SUMO's CACC). ``sumo-defaults`` (our default) uses SUMO's assignment;
    ``paper-literal`` applies the table as printed. Both set the speed-control gain from the paper's
    k1 = 1.0; SUMO writes the same law as a = speedControlGain * (v - v_d), hence the sign.
    """

    speed_control_gain: float
    gap_closing_gain_gap: float
    gap_closing_gain_gap_dot: float
    gap_gain_gap: float
    gap_gain_gap_dot: float
    collision_avoidance_gain_gap: float
    collision_avoidance_gain_gap_dot: float

    def sumo_attributes(self) -> dict[str, str]:
        return {
            "speedControlGain": repr(self.speed_control_gain),
            "gapClosingControlGainGap": repr(self.gap_closing_gain_gap),
            "gapClosingControlGainGapDot": repr(self.gap_closing_gain_gap_dot),
            "gapControlGainGap": repr(self.gap_gain_gap),
            "gapControlGainGapDot": repr(self.gap_gain_gap_dot),
            "collisionAvoidanceGainGap": repr(self.collision_avoidance_gain_gap),
            "collisionAvoidanceGainGapDot": repr(self.collision_avoidance_gain_gap_dot),
        }


def cacc_gains(reading: CaccGainReading, speed_gain_k1: float) -> CaccGains:
    """The CACC gains for one reading of the paper's table (see :class:`CaccGains`)."""
    if reading == "sumo-defaults":
        return CaccGains(-speed_gain_k1, 0.005, 0.05, 0.45, 0.0125, 0.45, 0.05)
    return CaccGains(-speed_gain_k1, 0.45, 0.125, 0.45, 0.05, 0.005, 0.05)


@dataclass(frozen=True)
class CaccConfig:
    """How CACC on beliefs picks whom to follow (docs/reference.md, "Leader rules")."""

    leaders: LeaderRule = "projected"
    """``"projected"``: the nearest believed vehicle ahead in the projected coordinate, whichever road it drives on
    (the paper's rule: a ramp vehicle can lead a main-road vehicle, virtual platooning). ``"sumo"``: the leaders
    native SUMO would react to (own lane per sublane, the lane it partly occupies, the lanes ahead across junctions
    within SUMO's look-ahead, the end of a lane that does not continue), chosen from the beliefs; CACC is asked about
    each and the minimum applies (:mod:`rampmerge.control.leaders`). With perfect beliefs and ``sim.safety_net =
    false`` it reproduces native SUMO (``tests/test_native_parity.py``)."""
    virtual_leader_braking: VirtualLeaderBraking = "emergency"
    """How hard a vehicle may brake for a *virtual* leader (one on the other road) while both are before P, where
    they cannot collide. ``"emergency"`` (default, the paper as written): CACC's full authority, so a new virtual
    leader at a short or negative projected gap (the platoon start draws the two roads independently) is answered
    at the emergency deceleration. ``"comfort"``: the command decelerates at most ``vehicle.decel_mps2``, and the
    virtual gap closes within comfort limits before P; a physical leader keeps the full braking authority. The
    paper leaves the formation open; docs/reference.md, "Forming the virtual platoon"."""
    yield_to_merging: YieldToMerging = "none"
    """Cooperative yielding of a main-road vehicle on the merge lane (lane 0) that believes a merging vehicle (on the
    ramp or the acceleration lane) at most ``yield_distance_m`` ahead in the projected coordinate:
    ``"change-lane"``: it asks SUMO to change to lane 1, which SL2015 does where it finds a safe gap (several main
    lanes only); ``"open-gap"``: it also follows that merging vehicle as a virtual leader, with ``leaders = "sumo"``
    (the projected rule's virtual platoon already does). ``"none"`` (default): neither
    (:func:`rampmerge.control.lane_platoons.merging_ahead`; docs/reference.md, "Cooperative yielding")."""
    yield_distance_m: float = 100.0
    """How far ahead (m, projected) a merging vehicle makes a main-road vehicle yield."""

    def __post_init__(self) -> None:
        require(0.0 < self.yield_distance_m <= 1000.0, "cacc.yield_distance_m", self.yield_distance_m, "0 < m <= 1000")
