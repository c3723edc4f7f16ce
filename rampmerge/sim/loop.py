"""One episode: the single place that states the order of a step.

Each 0.1 s step:
1. SUMO step (moves vehicles with last step's commands, inserts departures, detects collisions);
2. read ground truth (subscriptions);
3. beliefs: the provider takes the truth and decides what each vehicle knows (perfect: everything);
4. control: every vehicle picks its believed leader and asks SUMO's CACC for the follow speed,
   or applies SUMO's free-flow rule when it believes no one is ahead;
5. actuation: ``setSpeed`` for every vehicle, every step. There is one code path in every belief mode;
   no vehicle is ever handed back to SUMO's own leader search.
Lane changes stay with SUMO's sublane model (SL2015) unless ``merge.controller`` takes merging vehicles
over from P to O: in step 2 the referee (:mod:`rampmerge.sim.referee`) runs their Hard-C checks on the new
poses, they hand back at O and new ones are taken over at P; in steps 4-5 their controller
(:mod:`rampmerge.control.takeover`: CACC-TP, the RL policy, ...) drives the bicycle model and the pose goes to
SUMO with ``moveToXY`` instead of ``setSpeed``.

:class:`Episode` is the steppable form (``advance`` = steps 1-3, ``actuate`` = steps 4-5), used by the RL
environment; :func:`run_episode` drives it and gives the records.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from rampmerge.beliefs.provider import BeliefProvider
from rampmerge.beliefs.samples import BeliefSamples
from rampmerge.beliefs.state import BeliefSet, VehicleState
from rampmerge.config import ExperimentConfig
from rampmerge.control.bicycle import lateral_jerk_mps3
from rampmerge.control.cacc import (
    comfort_bounded,
    follow_request,
    free_flow_speed_mps,
    prefers_sensor,
)
from rampmerge.control.lane_platoons import on_other_roads
from rampmerge.control.takeover import MergeControl, MergeVehicle
from rampmerge.nets.build import net_for
from rampmerge.nets.check import check_net_matches
from rampmerge.nets.frame import NetFrame, load_frame
from rampmerge.nets.geometry import MAIN_ADJUST, RAMP
from rampmerge.seeding import RunSeeds
from rampmerge.sim.following import change_lane_to_yield, lane_mates, merge_view, open_gap, sumo_rule_speed, sumo_view
from rampmerge.sim.referee import Referee
from rampmerge.sim.session import NO_LANE_CHANGE_MODE, SUMO_DEFAULT_LANE_CHANGE_MODE, CollisionRecord, SumoSession
from rampmerge.sim.wiring import make_beliefs, make_referee, make_takeover
from rampmerge.traffic import VehicleSpec, inflow_vehicles, platoon_vehicles
from rampmerge.traffic_config import braking_hard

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
    merge_outcomes: dict[str, str] = field(default_factory=dict)
    """Per taken-over vehicle: "success", "collision", "road_edge" or "timeout" (empty for sumo-lc)."""
    max_abs_lateral_accel_mps2: float = float("nan")
    """Largest |v^2 tan(delta) / L| over taken-over vehicle-steps (a comfort metric; nan for sumo-lc)."""
    merge_shielded_steps: dict[str, int] = field(default_factory=dict)
    """Per taken-over vehicle: steps in which the safety shield replaced the policy's action."""
    merge_backup_unsafe_steps: dict[str, int] = field(default_factory=dict)
    """Per taken-over vehicle: replaced steps in which even the backup shield's backup was predicted to collide."""
    max_abs_lateral_jerk_mps3: float = float("nan")
    """Largest |d/dt of that lateral acceleration| (finite difference over one step) of a taken-over vehicle."""


def resolve_net(config: ExperimentConfig) -> Path:
    """The network of a config: its ``net_file`` if given, else the geometry's net (built if missing).

    A ``net_file`` must match ``config.geometry`` (lanes, widths, lengths, the merge point; see
    :mod:`rampmerge.nets.check`), else a :class:`~rampmerge.errors.ConfigError` on ``net_file``: the metrics and
    the controllers read the geometry, SUMO drives on the net."""
    if config.net_file is not None:
        path = Path(config.net_file)
        check_net_matches(load_frame(path), config.geometry, path)
        return path
    return net_for(config.geometry)


def resolve_nets(configs: Iterable[ExperimentConfig]) -> None:
    """:func:`resolve_net` once per distinct (geometry, net_file): a sweep's parent builds and checks each net
    before its parallel workers look for it (so they never race on the same cache file)."""
    seen: set[str] = set()
    for config in configs:
        key = repr((config.geometry, config.net_file))
        if key not in seen:
            seen.add(key)
            resolve_net(config)


def draw_traffic(config: ExperimentConfig, seeds: RunSeeds, frame: NetFrame) -> list[VehicleSpec]:
    rng = seeds.traffic_rng()
    if config.traffic.mode == "inflow":
        return inflow_vehicles(
            rng, config.sim.duration_s, config.sim.step_length_s, config.traffic, config.geometry.main_lanes
        )
    lengths = {"main": frame.first_lane_length_m(MAIN_ADJUST), "ramp": frame.first_lane_length_m(RAMP)}
    return platoon_vehicles(rng, config.geometry, lengths, config.traffic, config.vehicle)


class Episode:
    """One episode, steppable: ``with Episode(...) as ep: while ep.advance(): ep.actuate()``.

    ``advance`` runs steps 1-3 (SUMO step, truth, Hard-C and handovers, beliefs) and returns False once the
    episode's duration is over; ``actuate`` runs steps 4-5 for every vehicle. ``actuate(actions)`` takes
    external (a, delta) per RL vehicle id (the RL environment); vehicles without one use the policy.
    """

    def __init__(
        self,
        config: ExperimentConfig,
        seeds: RunSeeds,
        net_path: Path,
        beliefs: BeliefProvider | None = None,
        specs: list[VehicleSpec] | None = None,
        log_beliefs: bool = False,
        takeover: MergeControl | None = None,
        output_dir: Path | None = None,
    ) -> None:
        self.config = config
        self.frame = frame = load_frame(net_path)
        self.specs = specs if specs is not None else draw_traffic(config, seeds, frame)
        vehicle = config.vehicle
        self.dt = config.sim.step_length_s
        self.n_steps = round(config.sim.duration_s / self.dt)
        speed_factor = vehicle.desired_speed_mps / config.geometry.speed_limit_mps
        # SUMO's getAllowedSpeed: lane limit x speedFactor, capped by the type's maxSpeed (no libsumo call needed)
        self.allowed_mps = {
            lane_id: min(info.speed_limit_mps * speed_factor, vehicle.max_speed_mps)
            for lane_id, info in frame.lanes.items()
        }
        self.provider = beliefs if beliefs is not None else make_beliefs(config, seeds, frame, log=log_beliefs)
        self.takeover = takeover
        if takeover is None and config.merge.takes_over:
            self.takeover = make_takeover(config)
        self.referee: Referee | None = None if self.takeover is None else make_referee(self.takeover)
        self.origin_of = {s.vehicle_id: s.origin for s in self.specs}
        self.result = EpisodeResult(self.specs)
        self.session = SumoSession(config, net_path, frame, seeds.sumo_seed, output_dir=output_dir)
        self.k = -1
        self.time_s = float("nan")
        self.truth: dict[str, VehicleState] = {}
        self._on_sensor: set[str] = set()
        self._touching_before: set[tuple[str, str]] = set()
        self._last_mode: dict[str, str] = {}
        self._merged: set[str] = set()
        self._removed: set[str] = set()
        self._braking_hard: set[str] = set()
        self._yielding: dict[str, str] = {}  # cacc.yield_to_merging = "change-lane": whom each vehicle yields to
        # per vehicle, the leader its last command followed and whether it was virtual (on the other road)
        self._commanded_leader: dict[str, tuple[str, bool]] = {}

    def __enter__(self) -> Episode:
        self.session.__enter__()
        for spec in self.specs:
            self.session.add_vehicle(spec)
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.session.__exit__(*exc_info)

    def allowed(self, lane_id: str) -> float:
        """SUMO's allowed speed on a lane (v_max off every lane, after a moveToXY off the road)."""
        return self.allowed_mps.get(lane_id, self.config.vehicle.max_speed_mps)

    @property
    def over(self) -> bool:
        return self.k >= self.n_steps

    # -- steps 1-3 ------------------------------------------------------------------------------------------
    def advance(self) -> bool:
        """SUMO step, truth, Hard-C checks and handovers, beliefs. False when the duration was already over."""
        if self.over:
            return False
        self.k += 1
        session, result = self.session, self.result
        session.step()
        t = self.time_s = session.time_s
        truth = session.states()
        # SUMO reports a collision in every step the two vehicles overlap (collision.action warn): count onsets
        touching = set()
        for c in session.collisions():
            pair = (c.collider, c.victim)
            touching.add(pair)
            if pair not in self._touching_before:
                result.collisions.append(c)
                result.events.append((t, "collision", c.collider, c.victim, c.kind))
        self._touching_before = touching
        for vid in session.arrived_ids():
            result.events.append((t, "arrival", vid, "", ""))
        if self.takeover is not None:
            self._own_dynamics(truth)
            for vid in self._merge_checks(t, truth):
                del truth[vid]
        self.truth = truth
        self.provider.update(t, truth)
        if self.k == 0 and self.config.traffic.mode == "platoon":
            result.not_inserted = session.pending_count()
        if self.over and self.referee is not None:
            for vid in list(self.referee.active):
                mv = self.referee.finish(vid, self.referee.active[vid].violation or "timeout")
                self._record_merge_vehicle(mv)
        return True

    def _own_dynamics(self, truth: dict[str, VehicleState]) -> None:
        """A taken-over vehicle's speed and acceleration are its bicycle model's: SUMO sees only the poses of
        ``moveToXY`` and keeps reporting the speed the vehicle had when it was taken over, with zero acceleration.
        Without this, everything that
        reads the truth of a merging vehicle (its followers' CACC, the beliefs of others, trajectories, the
        objective's a^2 and jerk terms) would see that frozen speed."""
        for vid, mv in self.referee.active.items():
            s = truth.get(vid)
            if s is not None:
                truth[vid] = replace(s, speed_mps=float(mv.state.speed_mps[0]), accel_mps2=mv.last_accel_mps2)

    def _merge_checks(self, t: float, truth: dict[str, VehicleState]) -> list[str]:
        """Hard-C on the taken-over vehicles' new poses, handback at O, takeover at P; returns removed ids."""
        referee, result = self.referee, self.result
        findings = referee.hard_checks(truth)
        removed = []
        for vid in list(referee.active):
            mv = referee.active[vid]
            if vid not in truth:  # left the net (cannot happen before O, but never crash on it)
                self._record_merge_vehicle(referee.finish(vid, mv.violation or "timeout"))
                continue
            kind = findings[vid]
            if kind and not mv.violation:
                mv.violation = kind
                result.events.append((t, "hard_violation", vid, "", kind))
            if kind and referee.merge.on_violation == "remove":
                self._record_merge_vehicle(referee.finish(vid, kind))
                self.session.remove_vehicle(vid)
                self._removed.add(vid)
                removed.append(vid)
                result.events.append((t, "removal", vid, "", kind))
            elif referee.reached_o(mv):
                self._record_merge_vehicle(referee.finish(vid, mv.violation or "success"))
                self.session.set_lane_change_mode(vid, SUMO_DEFAULT_LANE_CHANGE_MODE)
                result.events.append((t, "handover", vid, "", f"{mv.mode}->cacc"))
        for vid, s in truth.items():
            if referee.due_at_p(vid, s, self.origin_of.get(vid), self.frame.acceleration_lane_id):
                mv = referee.take_over(self.takeover.start(vid, t, s.x_m, s.y_m, s.speed_mps, s.heading_rad))
                self.session.set_lane_change_mode(vid, NO_LANE_CHANGE_MODE)
                result.events.append((t, "handover", vid, "", f"cacc->{mv.mode}"))
        return removed

    def _record_merge_vehicle(self, mv: MergeVehicle) -> None:
        self.result.merge_outcomes[mv.vehicle_id] = self.referee.outcomes[mv.vehicle_id]
        self.result.merge_shielded_steps[mv.vehicle_id] = mv.shielded_steps
        self.result.merge_backup_unsafe_steps[mv.vehicle_id] = mv.backup_unsafe_steps
        if mv.lateral_accels:
            peak = max(abs(a) for a in mv.lateral_accels)
            prev = self.result.max_abs_lateral_accel_mps2
            self.result.max_abs_lateral_accel_mps2 = peak if math.isnan(prev) else max(prev, peak)
        if len(mv.lateral_accels) > 1:
            jerk = float(np.abs(lateral_jerk_mps3(np.array(mv.lateral_accels), self.dt)).max())
            prev = self.result.max_abs_lateral_jerk_mps3
            self.result.max_abs_lateral_jerk_mps3 = jerk if math.isnan(prev) else max(prev, jerk)

    # -- steps 4-5 ------------------------------------------------------------------------------------------
    def _cacc_speed(self, vid: str, s: VehicleState, believed: BeliefSet) -> tuple:
        """(mode, leader id, believed gap, next speed) of SUMO's CACC on the vehicle's beliefs (step 4).

        With the radar provider a belief set also carries the radar's leader; the controller's rule decides
        whether the vehicle degrades to ACC on it (SUMO's ACC model then answers the follow request)."""
        vehicle, sensor, session = self.config.vehicle, self.config.beliefs.sensor, self.session
        if self.config.cacc.leaders == "sumo" and s.lane_id in self.frame.lanes:
            views = sumo_view(self.config, self.frame, vid, s, believed)
            request = next((r for lv in views for r in lv.requests), None)
        else:
            views = None
            mates = lane_mates(self.config, s, believed)
            request = follow_request(vid, s.projected_m, vehicle.min_gap_m, believed, mates)
        use_sensor = prefers_sensor(request, believed, sensor.staleness_threshold_ms)
        if use_sensor != (vid in self._on_sensor):
            session.set_acc_fallback(vid, use_sensor)
            (self._on_sensor.add if use_sensor else self._on_sensor.discard)(vid)
        if use_sensor:
            sensed = believed.sensed
            v_next = session.follow_speed(
                vid, s.speed_mps, sensed.gap_m, sensed.speed_mps, vehicle.decel_mps2, sensed.vehicle_id
            )
            return "acc-sensor", sensed.vehicle_id, sensed.gap_m, v_next
        if views is not None:
            taken_over = self.referee is not None and vid in self.referee.active
            answer = sumo_rule_speed(vehicle, session, self.dt, self.allowed(s.lane_id), taken_over, vid, s, views)
            return answer if taken_over else open_gap(self.config, session, self.dt, vid, s, believed, answer)
        if request is None:
            v_next = free_flow_speed_mps(
                s.speed_mps, vehicle.accel_mps2, self.dt, self.allowed(s.lane_id), vehicle.max_speed_mps
            )
            return "free", "", float("nan"), v_next
        v_next = session.follow_speed(
            vid, s.speed_mps, request.gap_m, request.leader_speed_mps, vehicle.decel_mps2, request.leader_id
        )
        if self.config.cacc.virtual_leader_braking == "comfort" and comfort_bounded(
            request, s.road, s.projected_m, self.config.geometry.x_p_m
        ):
            v_next = max(v_next, s.speed_mps - vehicle.decel_mps2 * self.dt)
        return "cacc", request.leader_id, request.gap_m, v_next

    def merge_beliefs(self, believed: BeliefSet) -> BeliefSet:
        """What a merging vehicle's takeover controller works on (:func:`rampmerge.sim.following.merge_view`)."""
        return merge_view(self.config, believed)

    def actuate(self, actions: Mapping[str, tuple[float, float]] | None = None) -> None:
        """Control and actuation of every vehicle for the current step (steps 4-5)."""
        config, vehicle, session, result = self.config, self.config.vehicle, self.session, self.result
        t, truth, dt = self.time_s, self.truth, self.dt
        emergency_dv = vehicle.emergency_decel_mps2 * dt
        accel_dv = vehicle.accel_mps2 * dt
        active = self.referee.active if self.referee is not None else {}
        rows = result.trajectory_rows
        nan = float("nan")
        for vid, s in truth.items():
            if vid not in self._last_mode:
                session.set_speed_mode(vid, config.sim.speed_mode)
                result.events.append((t, "insertion", vid, "", s.lane_id))
            believed = self.provider.beliefs_of(vid)
            mode, leader_id, gap, v_next = self._cacc_speed(vid, s, believed)
            # the limits SUMO's finalizeSpeed applies natively (and no longer enforces once the safety net is
            # off): emergency deceleration, a_max, and the lane's allowed speed
            v_next = min(max(v_next, s.speed_mps - emergency_dv, 0.0), s.speed_mps + accel_dv, self.allowed(s.lane_id))
            steer = nan
            mv = active.get(vid)
            if mv is None:
                session.set_speed(vid, v_next)
                if yielded_to := change_lane_to_yield(config, self.frame, session, vid, s, believed, self._yielding):
                    result.events.append((t, "yield", vid, yielded_to, "change-lane"))
            else:
                action = None if actions is None else actions.get(vid)
                self.takeover.command(mv, self.merge_beliefs(believed), v_next, action)
                session.move_to_xy(vid, *self.takeover.front_bumper(mv))
                mode, steer = mv.mode, mv.steers[-1]
            result.commanded_vehicle_steps += 1
            self._log_emergency_brake(vid, s)
            leader = truth.get(leader_id) if leader_id else None
            virtual = leader is not None and on_other_roads(leader.road, s.road)
            self._commanded_leader[vid] = (leader_id, virtual)
            if self._last_mode.get(vid, mode) != mode:
                result.events.append((t, "mode_switch", vid, leader_id, f"{self._last_mode[vid]}->{mode}"))
            self._last_mode[vid] = mode
            origin = self.origin_of[vid]
            if origin == "ramp" and s.road == "MAIN" and vid not in self._merged:
                self._merged.add(vid)
                result.events.append((t, "merge", vid, "", s.lane_id))
            rows.append(
                (
                    t, vid, origin, s.road, s.lane_id, s.projected_m, s.x_m, s.y_m, s.speed_mps, s.accel_mps2,
                    s.heading_rad, steer, mode, leader_id, gap, s.fuel_mg_per_s, s.co2_mg_per_s,
                )
            )  # fmt: skip
        result.vehicle_steps += len(truth)

    def _log_emergency_brake(self, vid: str, s: VehicleState) -> None:
        """An ``emergency_brake`` event where the step just realised starts braking harder than the comfortable
        deceleration (the onsets ``summary.csv`` counts from the trajectories), with the leader the command that
        caused it followed and whether that leader was virtual (on the other road: no physical conflict yet)."""
        hard = braking_hard(s.accel_mps2, self.config.vehicle.decel_mps2)
        if hard and vid not in self._braking_hard:
            leader_id, virtual = self._commanded_leader.get(vid, ("", False))
            kind = "virtual leader" if virtual else "physical leader" if leader_id else "no leader"
            detail = f"{-s.accel_mps2:.2f} m/s^2, {kind}"
            self.result.events.append((self.time_s, "emergency_brake", vid, leader_id, detail))
        (self._braking_hard.add if hard else self._braking_hard.discard)(vid)

    def release(self, vehicle_id: str, outcome: str) -> MergeVehicle:
        """End a taken-over vehicle's control and take it out of SUMO (the RL environment's time limit)."""
        mv = self.referee.finish(vehicle_id, outcome)
        self._record_merge_vehicle(mv)
        self.session.remove_vehicle(vehicle_id)
        self._removed.add(vehicle_id)
        self.truth.pop(vehicle_id, None)
        self.result.events.append((self.time_s, "removal", vehicle_id, "", outcome))
        return mv

    def finish(self) -> EpisodeResult:
        self.result.belief_samples = self.provider.samples
        return self.result


def run_episode(
    config: ExperimentConfig,
    seeds: RunSeeds,
    net_path: Path,
    beliefs: BeliefProvider | None = None,
    on_step: Callable[[SumoSession, float], None] | None = None,
    specs: list[VehicleSpec] | None = None,
    log_beliefs: bool = False,
    output_dir: Path | None = None,
    sink: Callable[[Episode], None] | None = None,
) -> EpisodeResult:
    """Run one episode through the belief seam and return its records.

    ``beliefs`` defaults to the provider ``config.beliefs`` asks for. ``specs`` replaces the seeded traffic
    draw with a scripted set of vehicles. ``on_step(session, time_s)`` is called after each step's
    actuation (for tests and instrumentation; it must not command vehicles). ``log_beliefs`` keeps one
    sample per (control instant, observer, target) for ``beliefs.csv``. ``output_dir`` is the folder SUMO
    writes its own outputs into (``sim.sumo_outputs``; required when any are asked for). ``sink(episode)``, after
    each step, may take the records so far out of ``episode.result`` and its provider (:mod:`rampmerge.sim.stream`).
    """
    with Episode(
        config, seeds, net_path, beliefs=beliefs, specs=specs, log_beliefs=log_beliefs, output_dir=output_dir
    ) as ep:
        while ep.advance():
            ep.actuate()
            if on_step is not None:
                on_step(ep.session, ep.time_s)
            if sink is not None:
                sink(ep)
    return ep.finish()
