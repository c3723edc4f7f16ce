"""One episode: the single place that states the order of a step.

Each 0.1 s step:
1. SUMO step (moves vehicles with last step's commands, inserts departures, detects collisions);
2. read ground truth (subscriptions);
3. beliefs: the provider takes the truth and decides what each vehicle knows (perfect: everything);
4. control: every vehicle picks its believed leader and asks SUMO's CACC for the follow speed,
   or applies SUMO's free-flow rule when it believes no one is ahead;
5. actuation: ``setSpeed`` for every vehicle, every step. There is one code path in every belief mode;
   no vehicle is ever handed back to SUMO's own leader search.
Lane changes stay with SUMO's sublane model (SL2015) until the RL controller takes over laterally.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from rampmerge.config import ExperimentConfig
from rampmerge.control.cacc import follow_request, free_flow_speed_mps
from rampmerge.nets.build import net_for
from rampmerge.nets.frame import NetFrame, load_frame
from rampmerge.nets.geometry import MAIN_ADJUST, RAMP
from rampmerge.seeding import RunSeeds
from rampmerge.sim.belief_metrics import BeliefSamples
from rampmerge.sim.beliefs import BeliefProvider, BeliefSet, PerfectBeliefs
from rampmerge.sim.session import CollisionRecord, SumoSession
from rampmerge.traffic import VehicleSpec, inflow_vehicles, platoon_vehicles

log = logging.getLogger(__name__)

TRAJECTORY_COLUMNS = (
    "time_s",
    "vehicle_id",
    "origin",
    "road",
    "lane_id",
    "projected_m",
    "x_m",
    "y_m",
    "speed_mps",
    "accel_mps2",
    "heading_rad",
    "steering_rad",
    "control_mode",
    "leader_id",
    "gap_m",
    "fuel_mg_per_s",
    "co2_mg_per_s",
)

#: The radar overrides V2X when it sees a same-lane vehicle this much nearer than the believed leader (m).
SENSOR_GAP_TOLERANCE_M = 1.0

EVENT_COLUMNS = ("time_s", "event", "vehicle_id", "other_id", "detail")


@dataclass
class EpisodeResult:
    """Everything an episode produced, in memory (writing it is :mod:`rampmerge.sim.outputs`' job)."""

    specs: list[VehicleSpec]
    trajectory_rows: list[tuple] = field(default_factory=list)
    events: list[tuple] = field(default_factory=list)
    collisions: list[CollisionRecord] = field(default_factory=list)
    vehicle_steps: int = 0
    commanded_vehicle_steps: int = 0
    not_inserted: int = 0
    belief_samples: BeliefSamples | None = None


def resolve_net(config: ExperimentConfig) -> Path:
    """The network of a config: its ``net_file`` if given, else the geometry's net (built if missing)."""
    if config.net_file is not None:
        return Path(config.net_file)
    return net_for(config.geometry)


def draw_traffic(config: ExperimentConfig, seeds: RunSeeds, frame: NetFrame) -> list[VehicleSpec]:
    rng = seeds.traffic_rng()
    if config.traffic.mode == "inflow":
        return inflow_vehicles(rng, config.sim.duration_s, config.sim.step_length_s, config.traffic)
    lengths = {"main": frame.first_lane_length_m(MAIN_ADJUST), "ramp": frame.first_lane_length_m(RAMP)}
    return platoon_vehicles(rng, config.geometry, lengths, config.traffic, config.vehicle)


def make_beliefs(config: ExperimentConfig, seeds: RunSeeds, frame: NetFrame, log: bool = False) -> BeliefProvider:
    """The belief provider ``config.beliefs.mode`` asks for (perfect, or V2X with its MAC scheme)."""
    if not config.beliefs.uses_v2x:
        return PerfectBeliefs(config.vehicle.length_m, log=log)
    from rampmerge.sim.v2x_beliefs import V2XBeliefs

    return V2XBeliefs(config, seeds.v2x, frame, log=log)


def sensed_leaders(
    truth: dict, length_m: float, min_gap_m: float, range_m: float
) -> dict[str, tuple[str, float, float]]:
    """Radar: per vehicle, the same-lane vehicle ahead within ``range_m`` as (id, gap in SUMO's convention, speed).

    Ground truth without delay; a leader on the next lane (across a junction) is not seen.
    """
    by_lane: dict[str, list] = {}
    for s in truth.values():
        by_lane.setdefault(s.lane_id, []).append(s)
    out = {}
    for states in by_lane.values():
        states.sort(key=lambda s: s.lane_pos_m)
        for follower, leader in itertools.pairwise(states):
            bumper_gap = leader.lane_pos_m - length_m - follower.lane_pos_m
            if bumper_gap <= range_m:
                out[follower.vehicle_id] = (leader.vehicle_id, bumper_gap - min_gap_m, leader.speed_mps)
    return out


def believed_leader_age_s(beliefs: BeliefSet, leader_id: str) -> float:
    for b in beliefs.beliefs:
        if b.vehicle_id == leader_id:
            return beliefs.at_s - b.generated_s
    return float("inf")


def run_episode(
    config: ExperimentConfig,
    seeds: RunSeeds,
    net_path: Path,
    beliefs: BeliefProvider | None = None,
    on_step: Callable[[SumoSession, float], None] | None = None,
    specs: list[VehicleSpec] | None = None,
    log_beliefs: bool = False,
) -> EpisodeResult:
    """Run one episode through the belief seam and return its records.

    ``beliefs`` defaults to the provider ``config.beliefs`` asks for. ``specs`` replaces the seeded traffic
    draw with a scripted set of vehicles. ``on_step(session, time_s)`` is called after each step's
    actuation (for tests and instrumentation; it must not command vehicles). ``log_beliefs`` keeps one
    sample per (control instant, observer, target) for ``beliefs.csv``.
    """
    frame = load_frame(net_path)
    if specs is None:
        specs = draw_traffic(config, seeds, frame)
    vehicle = config.vehicle
    dt = config.sim.step_length_s
    n_steps = round(config.sim.duration_s / dt)
    speed_factor = vehicle.desired_speed_mps / config.geometry.speed_limit_mps
    # SUMO's getAllowedSpeed: lane limit x speedFactor, capped by the type's maxSpeed (no libsumo call needed)
    allowed_mps = {
        lane_id: min(info.speed_limit_mps * speed_factor, vehicle.max_speed_mps)
        for lane_id, info in frame.lanes.items()
    }
    emergency_dv = vehicle.emergency_decel_mps2 * dt
    accel_dv = vehicle.accel_mps2 * dt
    provider = beliefs if beliefs is not None else make_beliefs(config, seeds, frame, log=log_beliefs)
    sensor = config.beliefs.sensor
    on_sensor: set[str] = set()
    touching_before: set[tuple[str, str]] = set()
    origin_of = {s.vehicle_id: s.origin for s in specs}
    result = EpisodeResult(specs)
    rows = result.trajectory_rows
    last_mode: dict[str, str] = {}
    merged: set[str] = set()
    nan = float("nan")

    with SumoSession(config, net_path, frame, seeds.sumo_seed) as session:
        for spec in specs:
            session.add_vehicle(spec)
        for k in range(n_steps + 1):
            session.step()
            t = session.time_s
            truth = session.states()
            # SUMO reports a collision in every step the two vehicles overlap (collision.action warn): count onsets
            touching = set()
            for c in session.collisions():
                pair = (c.collider, c.victim)
                touching.add(pair)
                if pair not in touching_before:
                    result.collisions.append(c)
                    result.events.append((t, "collision", c.collider, c.victim, c.kind))
            touching_before = touching
            for vid in session.arrived_ids():
                result.events.append((t, "arrival", vid, "", ""))
            provider.update(t, truth)
            radar = sensed_leaders(truth, vehicle.length_m, vehicle.min_gap_m, sensor.range_m) if sensor.enabled else {}
            for vid, s in truth.items():
                if vid not in last_mode:
                    session.set_speed_mode(vid, config.sim.speed_mode)
                    result.events.append((t, "insertion", vid, "", s.lane_id))
                believed = provider.beliefs_of(vid)
                request = follow_request(vid, s.projected_m, vehicle.min_gap_m, believed)
                use_sensor = (
                    sensor.enabled
                    and vid in radar
                    and (
                        request is None
                        or believed_leader_age_s(believed, request.leader_id) * 1000.0 > sensor.staleness_threshold_ms
                        or radar[vid][1] < request.gap_m - SENSOR_GAP_TOLERANCE_M
                    )
                )
                if use_sensor != (vid in on_sensor):
                    session.set_acc_fallback(vid, use_sensor)
                    (on_sensor.add if use_sensor else on_sensor.discard)(vid)
                if use_sensor:
                    leader_id, gap, leader_speed = radar[vid]
                    mode = "acc-sensor"
                    v_next = session.follow_speed(vid, s.speed_mps, gap, leader_speed, vehicle.decel_mps2, leader_id)
                elif request is None:
                    mode, leader_id, gap = "free", "", nan
                    v_next = free_flow_speed_mps(
                        s.speed_mps, vehicle.accel_mps2, dt, allowed_mps[s.lane_id], vehicle.max_speed_mps
                    )
                else:
                    mode, leader_id, gap = "cacc", request.leader_id, request.gap_m
                    v_next = session.follow_speed(
                        vid, s.speed_mps, request.gap_m, request.leader_speed_mps, vehicle.decel_mps2, request.leader_id
                    )
                # the limits SUMO's finalizeSpeed applies natively (and no longer enforces once the safety net is
                # off): emergency deceleration, a_max, and the lane's allowed speed
                v_next = min(
                    max(v_next, s.speed_mps - emergency_dv, 0.0), s.speed_mps + accel_dv, allowed_mps[s.lane_id]
                )
                session.set_speed(vid, v_next)
                result.commanded_vehicle_steps += 1
                if last_mode.get(vid, mode) != mode:
                    result.events.append((t, "mode_switch", vid, leader_id, f"{last_mode[vid]}->{mode}"))
                last_mode[vid] = mode
                origin = origin_of[vid]
                if origin == "ramp" and s.road == "MAIN" and vid not in merged:
                    merged.add(vid)
                    result.events.append((t, "merge", vid, "", s.lane_id))
                rows.append(
                    (
                        t, vid, origin, s.road, s.lane_id, s.projected_m, s.x_m, s.y_m, s.speed_mps, s.accel_mps2,
                        s.heading_rad, nan, mode, leader_id, gap, s.fuel_mg_per_s, s.co2_mg_per_s,
                    )
                )  # fmt: skip
            result.vehicle_steps += len(truth)
            if on_step is not None:
                on_step(session, t)
            if k == 0 and config.traffic.mode == "platoon":
                result.not_inserted = session.pending_count()
    result.belief_samples = provider.samples
    return result
