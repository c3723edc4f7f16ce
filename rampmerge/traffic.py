"""Seeded traffic generation: which vehicles enter, where, when and how fast. Pure (no SUMO).

Insertion safety: SUMO's insertion check for a CACC follower behind a leader needs a net gap (after
minGap) of roughly ``v_f * tau + max(0, v_f^2 - v_l^2) / (2 b)`` (b = the follower's decel), but in steps:
probed with libsumo 1.28, 16/16 m/s needs 16.0 m and 18/12 m/s 47.7 m (formula: 16.0, 48.0), while
19/18 m/s needs 28.5 m (formula: 25.2) and 13.7/13.1 m/s 19.7 m (16.4): CACC's insertion speed is a
fixed-point iteration with discrete outcomes. Evaluating the formula at ``v_f + insertion_speed_margin_mps``
(1 m/s) covered all 300 random pairs we probed (10..20 m/s), plus ``insertion_margin_m``; a SUMO test checks
that every drawn vehicle is in the network at t = 0 exactly as drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import MAIN_ADJUST, MAIN_OUT, MERGE_ZONE, RAMP, RampGeometry
from rampmerge.traffic_config import TrafficConfig, VehicleConfig, check_inflow_count, check_platoon_count

Origin = Literal["main", "ramp"]

ROUTES: dict[str, tuple[str, ...]] = {
    "main": (MAIN_ADJUST, MERGE_ZONE, MAIN_OUT),
    "ramp": (RAMP, MERGE_ZONE, MAIN_OUT),
}

MAX_PLACEMENT_ATTEMPTS = 1000


@dataclass(frozen=True)
class VehicleSpec:
    """One vehicle to insert."""

    vehicle_id: str
    origin: Origin
    depart_s: float
    depart_pos_m: float
    """Front-bumper position on the route's first lane."""
    depart_speed_mps: float
    depart_lane: int = 0


def insertion_gap_m(
    v_follower_mps: np.ndarray, v_leader_mps: np.ndarray, vehicle: VehicleConfig, speed_margin_mps: float = 0.0
) -> np.ndarray:
    """Net gap (after minGap) for a follower at ``v_follower_mps + speed_margin_mps`` behind its leader:
    headway plus the difference of braking distances at the comfortable decel."""
    v_f = v_follower_mps + speed_margin_mps
    closing = np.maximum(0.0, v_f * v_f - v_leader_mps * v_leader_mps) / (2.0 * vehicle.decel_mps2)
    return v_f * vehicle.headway_s + closing


def draw_road_platoon(
    rng: np.random.Generator,
    n_vehicles: int,
    start_m: float,
    end_m: float,
    traffic: TrafficConfig,
    vehicle: VehicleConfig,
) -> tuple[np.ndarray, np.ndarray]:
    """Front positions (ascending) and speeds of ``n_vehicles`` on [start_m, end_m] of one lane.

    Speeds are i.i.d. uniform; positions are uniform given that every gap is insertion-safe
    (rejection on the speeds, then the free length split by a flat Dirichlet).
    """
    if n_vehicles == 0:
        return np.zeros(0), np.zeros(0)
    usable_m = end_m - start_m - vehicle.length_m
    for _ in range(MAX_PLACEMENT_ATTEMPTS):
        speeds = rng.uniform(traffic.initial_speed_min_mps, traffic.initial_speed_max_mps, n_vehicles)
        spacing = (
            vehicle.length_m
            + vehicle.min_gap_m
            + traffic.insertion_margin_m
            + insertion_gap_m(speeds[:-1], speeds[1:], vehicle, traffic.insertion_speed_margin_mps)
        )
        slack = usable_m - spacing.sum()
        if slack < 0:
            continue
        pieces = rng.dirichlet(np.ones(n_vehicles + 1)) * slack
        fronts = start_m + vehicle.length_m + pieces[0] + np.concatenate(([0.0], np.cumsum(spacing + pieces[1:-1])))
        return fronts, speeds
    raise ConfigError(
        "traffic.density_max_veh_per_km",
        traffic.density_max_veh_per_km,
        f"a density at which {n_vehicles} vehicles fit insertion-safely in {end_m - start_m:.0f} m at "
        f"{traffic.initial_speed_min_mps}-{traffic.initial_speed_max_mps} m/s with headway {vehicle.headway_s} s",
    )


def lane_draws(traffic: TrafficConfig, main_lanes: int) -> list[tuple[Origin, int, str]]:
    """The lanes that get vehicles, in draw order, as (route, departure lane, id prefix): main lane 0 and the
    ramp first, then the further main lanes, so that a one-lane road's draws are a multi-lane road's first ones."""
    draws: list[tuple[Origin, int, str]] = [("main", 0, "main")] if traffic.main_road else []
    draws += [("ramp", 0, "ramp")] if traffic.merge_road else []
    draws += [("main", k, f"main.lane{k}") for k in range(1, main_lanes) if traffic.main_road]
    return draws


def lane_count(rng: np.random.Generator, traffic: TrafficConfig, adjusting_m: float) -> int:
    """How many vehicles one lane's adjusting area holds at the start: round(rho L_a), rho drawn per lane."""
    density = rng.uniform(traffic.density_min_veh_per_km, traffic.density_max_veh_per_km)
    return round(density * adjusting_m / 1000.0)


def platoon_vehicles(
    rng: np.random.Generator,
    geometry: RampGeometry,
    first_lane_length_m: dict[Origin, float],
    traffic: TrafficConfig,
    vehicle: VehicleConfig,
) -> list[VehicleSpec]:
    """The paper's start: each lane of each road's adjusting area filled at a drawn density, all departing at
    t = 0.

    ``first_lane_length_m`` gives the built length of each route's first lane (netconvert trims edges at
    junctions, so the adjusting area ends where that lane ends). Ids count from the front: ``main.0`` leads main
    lane 0 (the merge lane), ``ramp.0`` the ramp. With ``geometry.main_lanes`` > 1 each further main lane k gets a
    draw of its own (the density is per lane, traffic engineering's unit), ids ``main.lane<k>.<rank>``, drawn after
    the ramp's, so that lane 0 and the ramp hold the same vehicles as the one-lane road of the same seed.
    """
    check_platoon_count(traffic, geometry.adjusting_length_m, geometry.main_lanes)  # the count bounds memory
    draws = lane_draws(traffic, geometry.main_lanes)
    specs: list[VehicleSpec] = []
    if traffic.platoon_start != "independent" and traffic.main_road and traffic.merge_road:
        specs = interleaved_start(rng, geometry.adjusting_length_m, first_lane_length_m, traffic, vehicle)
        draws = draws[2:]  # main lane 0 and the ramp are drawn; the further main lanes follow as usual
    for origin, lane, prefix in draws:
        n = lane_count(rng, traffic, geometry.adjusting_length_m)
        end = first_lane_length_m[origin]
        start = max(0.0, end - geometry.adjusting_length_m)
        fronts, speeds = draw_road_platoon(rng, n, start, end, traffic, vehicle)
        for rank, i in enumerate(range(n - 1, -1, -1)):
            specs.append(VehicleSpec(f"{prefix}.{rank}", origin, 0.0, float(fronts[i]), float(speeds[i]), lane))
    return specs


def max_insertion_speed_mps(gap_m: float, leader_speed_mps: float, vehicle: VehicleConfig, margin_mps: float) -> float:
    """The fastest follower whose :func:`insertion_gap_m` (at its speed + ``margin_mps``) fits in the net gap
    ``gap_m`` behind a leader at ``leader_speed_mps``: the headway term alone while the follower is not faster,
    else the root of w T + (w^2 - v_l^2) / (2 b) = gap (b: the comfortable deceleration)."""
    b, tau = vehicle.decel_mps2, vehicle.headway_s
    gap = max(gap_m, 0.0)
    w = gap / tau
    if w > leader_speed_mps:
        w = -b * tau + math.sqrt(b * b * tau * tau + 2.0 * b * gap + leader_speed_mps * leader_speed_mps)
    return max(0.0, w - margin_mps)


def interleaved_start(
    rng: np.random.Generator,
    adjusting_m: float,
    first_lane_length_m: dict[Origin, float],
    traffic: TrafficConfig,
    vehicle: VehicleConfig,
) -> list[VehicleSpec]:
    """``traffic.platoon_start = "interleaved"``: main lane 0 and the ramp drawn as one virtual platoon.

    Each road's count is drawn as in the paper's start; the order of the roads along the projected coordinate is a
    random interleaving; every projected gap is at least the standstill gap plus ``traffic.insertion_margin_m``
    (the free length split by a flat Dirichlet); and each speed, drawn as usual, is lowered front to back until
    the gap to both its virtual leader (the vehicle ahead in projection) and its physical one (ahead on its own
    road) is insertion-safe (:func:`max_insertion_speed_mps`). So CACC meets no overlap and no gap it must brake
    hard to open; at the paper's densities the platoon starts slower than U(12, 18) m/s, because the two roads'
    vehicles share one platoon's length. Ids as in the paper's start (``main.0``, ``ramp.0`` lead their roads).

    ``"equilibrium"`` lowers each speed further, to at most both leaders' speeds and both net gaps (projected gap
    less length and standstill gap, SUMO's convention) over ``vehicle.headway_s``: the CACC's equilibrium, where
    it neither closes in nor has to open a gap by braking. Slower still; the same positions as ``"interleaved"``."""
    counts = {origin: lane_count(rng, traffic, adjusting_m) for origin in ("main", "ramp")}
    n = counts["main"] + counts["ramp"]
    if n == 0:
        return []
    roads = rng.permutation(np.array(["main"] * counts["main"] + ["ramp"] * counts["ramp"]))
    spacing = vehicle.length_m + vehicle.min_gap_m + traffic.insertion_margin_m
    area_m = min(adjusting_m, first_lane_length_m["main"], first_lane_length_m["ramp"])  # within both first lanes
    slack = area_m - vehicle.length_m - spacing * (n - 1)
    if slack < 0:
        raise ConfigError(
            "traffic.density_max_veh_per_km",
            traffic.density_max_veh_per_km,
            f"a density at which both roads' {n} vehicles fit in one virtual platoon of {adjusting_m:.0f} m",
        )
    pieces = rng.dirichlet(np.ones(n + 1)) * slack
    # distance of each front before P, front vehicle first
    before_p = np.cumsum(np.concatenate(([pieces[0]], spacing + pieces[1:-1])))
    speeds = rng.uniform(traffic.initial_speed_min_mps, traffic.initial_speed_max_mps, n)
    margin = traffic.insertion_speed_margin_mps
    last_of: dict[str, int] = {}
    for i in range(n):
        for lead in (i - 1, last_of.get(str(roads[i]), -1)):
            if lead >= 0:
                gap = before_p[i] - before_p[lead] - spacing
                speeds[i] = min(speeds[i], max_insertion_speed_mps(gap, float(speeds[lead]), vehicle, margin))
                if traffic.platoon_start == "equilibrium":
                    net_gap = gap + traffic.insertion_margin_m  # projected gap - length - min gap
                    speeds[i] = min(speeds[i], float(speeds[lead]), max(net_gap, 0.0) / vehicle.headway_s)
        last_of[str(roads[i])] = i
    specs: list[VehicleSpec] = []
    rank = {"main": 0, "ramp": 0}
    for i in range(n):
        origin: Origin = "main" if roads[i] == "main" else "ramp"
        pos = first_lane_length_m[origin] - float(before_p[i])
        specs.append(VehicleSpec(f"{origin}.{rank[origin]}", origin, 0.0, pos, float(speeds[i])))
        rank[origin] += 1
    return specs


def inflow_vehicles(
    rng: np.random.Generator, duration_s: float, step_length_s: float, traffic: TrafficConfig, main_lanes: int = 1
) -> list[VehicleSpec]:
    """Beyond the paper: Poisson arrivals at the start of each lane of each road over the whole run.

    Vehicles depart at position 0 with a drawn speed; SUMO delays an arrival that would be unsafe. Main lane k > 0
    has a stream of its own (ids ``main.lane<k>.<i>``), drawn after the ramp's, so that lane 0 and the ramp carry
    the same arrivals as the one-lane road of the same seed. A duration whose expected arrivals exceed
    ``MAX_VEHICLES_PER_RUN`` is refused before any is drawn.
    """
    check_inflow_count(traffic, duration_s, main_lanes=main_lanes)
    draws = lane_draws(traffic, main_lanes)
    specs: list[VehicleSpec] = []
    rate_per_s = traffic.inflow_veh_per_h / 3600.0
    for origin, lane, prefix in draws:
        t, k = 0.0, 0
        while True:
            t += rng.exponential(1.0 / rate_per_s)
            if t >= duration_s:
                break
            speed = rng.uniform(traffic.initial_speed_min_mps, traffic.initial_speed_max_mps)
            depart_s = round(round(t / step_length_s) * step_length_s, 6)  # departures happen on step boundaries
            specs.append(VehicleSpec(f"{prefix}.{k}", origin, depart_s, 0.0, float(speed), lane))
            k += 1
    specs.sort(key=lambda s: (s.depart_s, s.vehicle_id))
    return specs
