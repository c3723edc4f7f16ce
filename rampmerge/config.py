"""The typed experiment configuration: one frozen dataclass per component, composed into one config.

Every field carries its unit in its name or docstring and the paper's default. Values are validated on
construction (``__post_init__``); TOML loading rejects unknown keys (:func:`load_config`). The resolved
config is saved next to every run's results (``config.toml``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rampmerge.beliefs.provider import is_provider, provider_names
from rampmerge.config_io import from_mapping, load_toml, require, to_mapping
from rampmerge.control.merge_config import MergeConfig
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import RampGeometry
from rampmerge.sumo_tools import SUMO_OUTPUT_FILES, parse_sumo_option
from rampmerge.v2x.config import SCHEMES, SidelinkConfig
from rampmerge.v2x.profiles import study_switches

__all__ = ["ExperimentConfig", "MergeConfig", "config_from_dict", "load_config"]

CaccGainReading = Literal["sumo-defaults", "paper-literal"]
SumoOutput = Literal["fcd", "tripinfo", "emission", "summary"]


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
class VehicleConfig:
    """One vehicle type for every vehicle (paper Table 'Simulation Parameters of V2X')."""

    length_m: float = 4.5
    """Vehicle length (paper: 4.5 m)."""
    width_m: float = 2.0
    """Vehicle width (paper: 2.0 m)."""
    min_gap_m: float = 2.5
    """SUMO's standstill gap; gaps are reported net of it, as ``vehicle.getLeader`` does (SUMO default 2.5 m)."""
    accel_mps2: float = 3.0
    """Maximum acceleration a_max (paper: 3.0 m/s^2)."""
    decel_mps2: float = 3.0
    """Comfortable deceleration |a_min| (paper: 3.0 m/s^2); braking beyond it counts as an emergency brake."""
    emergency_decel_mps2: float = 9.0
    """Physical braking limit SUMO may use to avoid a collision (SUMO default for passenger cars: 9 m/s^2)."""
    max_speed_mps: float = 25.0
    """v_max (paper: 25 m/s)."""
    desired_speed_mps: float = 20.0
    """v_d, the CACC cruise speed (paper: 20 m/s); realised as speedFactor = v_d / lane speed limit, speedDev 0."""
    headway_s: float = 1.0
    """CACC time headway T_h, SUMO's ``tau`` (paper: 1.0 s)."""
    speed_gain_k1: float = 1.0
    """Speed-control gain k1 (paper: 1.0 1/s)."""
    cacc_gain_reading: CaccGainReading = "sumo-defaults"
    """How to map the paper's CACC gain table onto SUMO's modes: "sumo-defaults" or "paper-literal"."""
    emission_class: str = "HBEFA4/PC_petrol_Euro-4"
    """SUMO emission class, for fuel/CO2 reporting beside the paper's a^2 proxy."""

    def __post_init__(self) -> None:
        # Upper bounds are physical: what any road vehicle can be or do, no tighter (a study may go to the edge).
        for name, high, why in (
            ("length_m", 30.0, "the longest road trains are 25.25 m"),
            ("width_m", 3.0, "road vehicles are at most 2.55-2.6 m wide"),
            # Tyre-road friction mu <= ~1.2 caps any car's longitudinal acceleration and braking near 12 m/s^2.
            ("accel_mps2", 12.0, "tyre friction caps acceleration near 12 m/s^2"),
            ("decel_mps2", 12.0, "tyre friction caps braking near 12 m/s^2"),
            ("max_speed_mps", 70.0, "252 km/h, the bound of geometry.speed_limit_mps"),
            ("desired_speed_mps", 70.0, "252 km/h, the bound of geometry.speed_limit_mps"),
            ("headway_s", 5.0, "ACC/CACC time gaps are 0.3-2.5 s"),
        ):
            value = getattr(self, name)
            require(0 < value <= high, f"vehicle.{name}", value, f"0 < value <= {high:g} ({why})")
        # A standstill gap beyond ~2 car lengths is not a gap a driver or CACC keeps in a queue.
        require(0 <= self.min_gap_m <= 10.0, "vehicle.min_gap_m", self.min_gap_m, "0 .. 10")
        require(
            self.emergency_decel_mps2 <= 12.0,
            "vehicle.emergency_decel_mps2",
            self.emergency_decel_mps2,
            "<= 12 (tyre friction caps braking near 12 m/s^2)",
        )
        require(
            self.emergency_decel_mps2 >= self.decel_mps2,
            "vehicle.emergency_decel_mps2",
            self.emergency_decel_mps2,
            f">= vehicle.decel_mps2 ({self.decel_mps2})",
        )
        require(
            self.desired_speed_mps <= self.max_speed_mps,
            "vehicle.desired_speed_mps",
            self.desired_speed_mps,
            f"<= vehicle.max_speed_mps ({self.max_speed_mps})",
        )
        # k1 is an inverse time constant: above 10 1/s (a 0.1 s response) it is faster than the actuator and
        # than one 0.1 s step, and the speed loop oscillates.
        require(0 < self.speed_gain_k1 <= 10.0, "vehicle.speed_gain_k1", self.speed_gain_k1, "0 < k1 <= 10 (1/s)")

    @property
    def gains(self) -> CaccGains:
        return cacc_gains(self.cacc_gain_reading, self.speed_gain_k1)


TrafficMode = Literal["platoon", "inflow"]
LeaderRule = Literal["projected", "sumo"]


@dataclass(frozen=True)
class TrafficConfig:
    """How vehicles enter an episode.

    ``platoon`` (the paper): at t = 0, each road's adjusting area holds round(rho * L_a) vehicles,
    rho ~ U(density_min, density_max), with speeds ~ U(initial_speed_min, initial_speed_max) and positions
    uniform subject to a gap that SUMO's insertion check accepts. ``inflow`` (beyond the paper): vehicles
    enter at the start of each road as a Poisson stream; statistics start after ``warmup_s``.
    """

    mode: TrafficMode = "platoon"
    """"platoon" (paper) or "inflow"."""
    density_min_veh_per_km: float = 28.0
    """rho_min per road over the adjusting area (paper: 28 veh/km)."""
    density_max_veh_per_km: float = 35.0
    """rho_max per road over the adjusting area (paper: 35 veh/km)."""
    initial_speed_min_mps: float = 12.0
    """Lower bound of the initial speed draw. The paper says U(v_min, v_max) = U(0, 25); its authors' code
    draws 15 +- 3 m/s, which we follow (a standing start at 0 m/s next to 25 m/s is not a merge scenario)."""
    initial_speed_max_mps: float = 18.0
    """Upper bound of the initial speed draw (authors' code: 18 m/s)."""
    main_road: bool = True
    """Place vehicles on the main road."""
    merge_road: bool = True
    """Place vehicles on the merge road (ramp)."""
    insertion_margin_m: float = 0.5
    """Extra gap beyond the minimum SUMO's insertion check needs (m)."""
    insertion_speed_margin_mps: float = 1.0
    """The insertion gap is computed as if the follower were this much faster (m/s): SUMO's CACC insertion
    check is stepwise and needs up to ~3.4 m more than the smooth formula (see rampmerge.traffic)."""
    inflow_veh_per_h: float = 900.0
    """Inflow mode only: mean arrivals per hour and road."""
    warmup_s: float = 60.0
    """Inflow mode only: time before statistics (summary, objective terms) are collected."""

    def __post_init__(self) -> None:
        require(self.density_min_veh_per_km > 0, "traffic.density_min_veh_per_km", self.density_min_veh_per_km, "> 0")
        require(
            self.density_max_veh_per_km >= self.density_min_veh_per_km,
            "traffic.density_max_veh_per_km",
            self.density_max_veh_per_km,
            f">= traffic.density_min_veh_per_km ({self.density_min_veh_per_km})",
        )
        # Jam density: bumper to bumper at the default 4.5 m length + 2.5 m minGap is 1000 / 7 = 143 veh/km.
        require(
            self.density_max_veh_per_km <= 140.0,
            "traffic.density_max_veh_per_km",
            self.density_max_veh_per_km,
            "<= 140 (jam density)",
        )
        require(
            0 <= self.initial_speed_min_mps <= 70.0,
            "traffic.initial_speed_min_mps",
            self.initial_speed_min_mps,
            "0 .. 70",
        )
        # 70 m/s (252 km/h) is the bound of geometry.speed_limit_mps and vehicle.max_speed_mps.
        require(
            self.initial_speed_min_mps <= self.initial_speed_max_mps <= 70.0,
            "traffic.initial_speed_max_mps",
            self.initial_speed_max_mps,
            f"traffic.initial_speed_min_mps ({self.initial_speed_min_mps}) .. 70",
        )
        require(
            self.main_road or self.merge_road, "traffic.merge_road", self.merge_road, "true when main_road is false"
        )
        # Extra insertion gap: 100 m (about the gap at 25 m/s with a 4 s headway) already thins a platoon to a
        # few vehicles per road; more only makes the placement fail.
        require(
            0 <= self.insertion_margin_m <= 100.0, "traffic.insertion_margin_m", self.insertion_margin_m, "0 .. 100"
        )
        # The margin is added to a follower's speed (<= 70 m/s); 10 m/s covers the ~1 m/s SUMO's stepwise
        # insertion check needs many times over.
        require(
            0 <= self.insertion_speed_margin_mps <= 10.0,
            "traffic.insertion_speed_margin_mps",
            self.insertion_speed_margin_mps,
            "0 .. 10",
        )
        # Arrivals enter one lane per road. A lane carries at most ~2400-2800 veh/h at 20-25 m/s with a 1 s
        # headway (v / (v T_h + length + minGap)), and never more than 3600 veh/h (one vehicle per second) at
        # T_h >= 1 s; a higher rate only grows SUMO's insertion queue (and, unbounded, exhausted memory).
        require(
            0 < self.inflow_veh_per_h <= 3600.0,
            "traffic.inflow_veh_per_h",
            self.inflow_veh_per_h,
            "0 < rate <= 3600 veh/h per road (one lane's capacity is ~2400 veh/h)",
        )
        # The ramp net is < 1 km long: it fills in about a minute at 15 m/s; an hour of warm-up is generous.
        require(0 <= self.warmup_s <= 3600.0, "traffic.warmup_s", self.warmup_s, "0 .. 3600")


#: Most vehicles one run may create. Two roads at a saturated lane's ~2400 veh/h for two hours make 9600; every
#: vehicle costs ~0.25 MB of trajectory rows (0.1 s steps, ~40 s in the net, held until the run ends), so
#: this bound keeps a run within ~2.5 GB. The platoon start reaches it only with a ~36 km adjusting area.
MAX_VEHICLES_PER_RUN = 10_000

#: With V2X beliefs the sidelink engine and the V2X provider keep state per pair of the vehicles that ever joined
#: (interferers included), so memory grows with the square of the count: ``rampmerge v2x pdr`` measured 0.55 GB
#: at 2000 vehicles and 2.4 GB at 4000. The paper's scenario has ~15 vehicles and 0-40 interferers.
MAX_V2X_VEHICLES_PER_RUN = 2_000

#: The most scripted interferers of a run (``beliefs.interferers``), well within :data:`MAX_V2X_VEHICLES_PER_RUN`.
MAX_INTERFERERS = 500


def check_inflow_count(traffic: TrafficConfig, duration_s: float, limit: int = MAX_VEHICLES_PER_RUN) -> None:
    """Refuse an inflow run whose expected arrivals exceed ``limit`` (the rate is bounded by lane capacity
    already, so the duration is what makes the count too large)."""
    roads = int(traffic.main_road) + int(traffic.merge_road)
    longest_s = limit * 3600.0 / (roads * traffic.inflow_veh_per_h)
    require(
        duration_s <= longest_s,
        "sim.duration_s",
        duration_s,
        f"<= {longest_s:.0f} s at traffic.inflow_veh_per_h = {traffic.inflow_veh_per_h:g} on {roads} road(s) "
        f"(a run creates at most {limit} vehicles)",
    )


def check_platoon_count(traffic: TrafficConfig, adjusting_length_m: float, limit: int = MAX_VEHICLES_PER_RUN) -> None:
    """Refuse a platoon start with more than ``limit`` vehicles at the densest draw (the density is bounded by
    jam density already, so the adjusting area is what makes the count too large)."""
    roads = int(traffic.main_road) + int(traffic.merge_road)
    n = roads * round(traffic.density_max_veh_per_km * adjusting_length_m / 1000.0)
    longest_m = limit * 1000.0 / (roads * traffic.density_max_veh_per_km)
    require(
        n <= limit,
        "geometry.adjusting_length_m",
        adjusting_length_m,
        f"<= {longest_m:.0f} m at traffic.density_max_veh_per_km = {traffic.density_max_veh_per_km:g} on "
        f"{roads} road(s) (a run creates at most {limit} vehicles)",
    )


CollisionAction = Literal["warn", "remove"]

#: SUMO speed modes: 31 = all checks (safe speed, max accel, max decel, right of way, red light);
#: 24 = right of way and red light only (no conflicts exist on the ramp net), the loop bounds the rest.
SPEED_MODE_SAFETY_NET = 31
SPEED_MODE_BELIEF_ONLY = 24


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


@dataclass(frozen=True)
class SimConfig:
    """Simulation control."""

    step_length_s: float = 0.1
    """Traffic step dT (paper: 100 ms)."""
    duration_s: float = 40.0
    """Simulated time per episode (paper's V2X runs: 40 s)."""
    lateral_resolution_m: float = 0.25
    """SUMO sublane width (``--lateral-resolution``); the sublane model is always on."""
    collision_action: CollisionAction = "warn"
    """SUMO ``--collision.action``: "warn" keeps colliders driving, "remove" takes them out (never the default
    teleport, which distorts trajectories)."""
    safety_net: bool = False
    """``false`` (the default): speed mode 24, no safe-speed, acceleration or deceleration checks by SUMO (the loop
    itself bounds commands by a_max, the emergency deceleration and the lane's speed): beliefs alone decide, and
    stale beliefs can cause collisions. ``true``, an explicit option: keep SUMO's own safe-speed check on commanded
    speeds (speed mode 31): SUMO then caps every command at the speed that is safe towards the vehicle's *true*
    leaders and the lane end, so ground truth corrects any belief that is too optimistic."""
    gui: bool = False
    """Watch the run in sumo-gui, driven through TraCI (same API as libsumo; needs a display and ``traci``)."""
    gui_delay_ms: float = 0.0
    """sumo-gui's ``--delay`` between steps (ms), 0 .. 60000; only with ``gui``."""
    gui_start: bool = False
    """sumo-gui's ``--start``: run at once instead of waiting for the play button; only with ``gui``."""
    sumo_outputs: tuple[SumoOutput, ...] = ()
    """SUMO's own outputs written by SUMO into the run folder: any of "fcd", "tripinfo", "emission", "summary"
    (files ``sumo-fcd.xml``, ...; only ``rampmerge run`` and the sweep's ``episode`` runner write them)."""
    sumo_options: tuple[str, ...] = ()
    """Further ``sumo`` options as ``"KEY=VALUE"`` strings (``"time-to-teleport=-1"``), passed as ``--KEY VALUE``;
    keys must be options of the installed sumo that the toolkit does not set itself (seed, step length, net,
    routes, lateral resolution, collision action, outputs, ports: ``sumo_tools.TOOLKIT_SUMO_OPTIONS``)."""

    def __post_init__(self) -> None:
        outputs = ", ".join(SUMO_OUTPUT_FILES)
        for name in self.sumo_outputs:
            require(name in SUMO_OUTPUT_FILES, "sim.sumo_outputs", name, f"any of {outputs}")
        require(
            len(set(self.sumo_outputs)) == len(self.sumo_outputs), "sim.sumo_outputs", list(self.sumo_outputs),
            f"each of {outputs} at most once",
        )  # fmt: skip
        for option in self.sumo_options:
            parse_sumo_option(option, "sim.sumo_options")
        require(0.0 <= self.gui_delay_ms <= 60000.0, "sim.gui_delay_ms", self.gui_delay_ms, "0 .. 60000")
        require(self.gui or self.gui_delay_ms == 0.0, "sim.gui_delay_ms", self.gui_delay_ms, "0 unless sim.gui")
        require(self.gui or not self.gui_start, "sim.gui_start", self.gui_start, "false unless sim.gui")
        # SUMO steps below 10 ms resolve nothing the 100 ms control period acts on; above 1 s CACC is unstable.
        require(0.01 <= self.step_length_s <= 1.0, "sim.step_length_s", self.step_length_s, "0.01 .. 1.0")
        # A day of simulated time; in inflow mode the vehicle count bounds it further (MAX_VEHICLES_PER_RUN).
        require(
            self.step_length_s <= self.duration_s <= 86400.0,
            "sim.duration_s",
            self.duration_s,
            "step_length_s .. 86400",
        )
        require(
            0.05 <= self.lateral_resolution_m <= 2.0,
            "sim.lateral_resolution_m",
            self.lateral_resolution_m,
            "0.05 .. 2.0",
        )

    @property
    def speed_mode(self) -> int:
        """SUMO speed-mode bitset applied to every vehicle (see ``safety_net``)."""
        return SPEED_MODE_SAFETY_NET if self.safety_net else SPEED_MODE_BELIEF_ONLY


Correction = Literal["dead-reckoning", "none"]
Region = Literal["road", "adjusting-area"]


def check_belief_mode(mode: str) -> None:
    """``beliefs.mode`` names a provider; the values that once also named a MAC scheme say where it went."""
    if mode.startswith("v2x-") and mode[len("v2x-") :] in SCHEMES:
        raise ConfigError(
            "beliefs.mode",
            mode,
            f'a provider name; the MAC scheme moved to its own key: beliefs.mode = "v2x" and '
            f'v2x.mac.scheme = "{mode[len("v2x-") :]}"',
        )
    if not is_provider(mode):
        raise ConfigError("beliefs.mode", mode, "one of " + ", ".join(provider_names()) + ", or 'module:function'")


@dataclass(frozen=True)
class SensorConfig:
    """On-board range sensor as a fallback (beyond the paper; what real CACC does). Off by default."""

    enabled: bool = False
    """Use the sensor when V2X information about the leader is missing or too old."""
    range_m: float = 100.0
    """Radar range: it sees the same-lane leader within this bumper-to-bumper distance, without delay (m)."""
    staleness_threshold_ms: float = 300.0
    """Above this age of the believed leader's information (or with no believed leader, or when the radar sees
    a same-lane vehicle more than 1 m nearer than the believed leader: one V2X does not know of), the vehicle
    degrades from CACC on V2X beliefs to ACC on its sensor (ms)."""

    def __post_init__(self) -> None:
        # Automotive long-range radars see 200-300 m; 500 m is beyond any of them.
        require(0 < self.range_m <= 500.0, "beliefs.sensor.range_m", self.range_m, "0 < range <= 500")
        # Beliefs older than 10 s (200 m at 20 m/s) are no information; a larger threshold never triggers.
        require(
            0 < self.staleness_threshold_ms <= 10_000.0,
            "beliefs.sensor.staleness_threshold_ms",
            self.staleness_threshold_ms,
            "0 < threshold <= 10000",
        )


@dataclass(frozen=True)
class BeliefConfig:
    """What vehicles know about each other (the belief provider of the loop)."""

    mode: str = "perfect"
    """The belief provider (:mod:`rampmerge.beliefs.provider`): "perfect" (ground truth, age 0), "v2x" (what
    C-V2X Mode 4 delivered, with the MAC scheme of ``v2x.mac.scheme``), a registered name, or "module:function"."""
    correction: Correction = "dead-reckoning"
    """Position correction of a received packet at the control instant: "dead-reckoning" (the paper: AoI x speed
    along the reported heading) or "none"."""
    control_period_ms: int = 100
    """Each vehicle samples its beliefs every this many ms at its own random phase (paper: 100 ms)."""
    warmup_s: float = 2.0
    """V2X runs this long with vehicles frozen at their t = 0 positions before traffic starts (the paper lets
    vehicles "communicate for a certain duration before the movement"), so SPS reservations are settled."""
    talk_region: Region = "road"
    """Where a scenario vehicle takes part in the sidelink (transmits and receives): "road" (everywhere on the net,
    the default) or "adjusting-area" (the paper's: until it passes P; it then leaves the sidelink for good and drives
    on its last beliefs, dead-reckoned when correction is on). Interferers always transmit."""
    metric_region: Region = "adjusting-area"
    """Where AOR and PEOR are measured: only samples whose observer and target are both (true position at the
    instant) in this region count. "adjusting-area" (the default, where the paper measures: before P on either
    road) or "road"."""
    interferers: int = 0
    """Pure-interference transmitters moving by a random-direction model over the adjusting area (paper: 0, 20, 40)."""
    interferer_speed_min_mps: float = 10.0
    """Random-direction model: slowest leg speed (m/s)."""
    interferer_speed_max_mps: float = 20.0
    """Random-direction model: fastest leg speed (m/s)."""
    interferer_turn_mean_s: float = 5.0
    """Random-direction model: mean leg duration (s)."""
    aoi_thresholds_ms: tuple[float, ...] = (40.0, 60.0, 80.0, 100.0, 120.0)
    """AoI_th of the AOR metric (paper: 40 .. 120 ms)."""
    error_thresholds_m: tuple[float, ...] = (1.0, 2.0, 3.0, 4.0, 5.0)
    """e_th of the PEOR metric (paper: 1 .. 5 m)."""
    distances_m: tuple[float, ...] = (50.0, 100.0, 150.0, 200.0)
    """d of AOR/PEOR: only other vehicles within this true distance count (paper: 50 .. 200 m)."""
    drop_sender: str = ""
    """Test and sensitivity hook: every packet of this vehicle id is lost (it becomes invisible)."""
    sensor: SensorConfig = field(default_factory=SensorConfig)

    def __post_init__(self) -> None:
        check_belief_mode(self.mode)
        require(1 <= self.control_period_ms <= 1000, "beliefs.control_period_ms", self.control_period_ms, "1 .. 1000")
        require(0 <= self.warmup_s <= 60, "beliefs.warmup_s", self.warmup_s, "0 .. 60")
        require(
            0 <= self.interferers <= MAX_INTERFERERS, "beliefs.interferers", self.interferers, f"0 .. {MAX_INTERFERERS}"
        )
        # Interferers are road vehicles: 70 m/s (252 km/h) is the bound of every speed in the config.
        require(
            self.interferer_speed_max_mps <= 70.0,
            "beliefs.interferer_speed_max_mps",
            self.interferer_speed_max_mps,
            "<= 70",
        )
        require(
            0 < self.interferer_speed_min_mps <= self.interferer_speed_max_mps,
            "beliefs.interferer_speed_min_mps",
            self.interferer_speed_min_mps,
            f"0 < min <= interferer_speed_max_mps ({self.interferer_speed_max_mps})",
        )
        # A leg of 10 min at >= 10 m/s crosses the adjusting area many times over; longer legs change nothing.
        require(
            0 < self.interferer_turn_mean_s <= 600.0,
            "beliefs.interferer_turn_mean_s",
            self.interferer_turn_mean_s,
            "0 < mean <= 600",
        )
        # Metric thresholds: information older than 10 s (200 m at 20 m/s), a position error beyond 1 km, or a
        # distance beyond C-V2X Mode 4's ~1 km range (2 km with margin) measures nothing a merge depends on.
        # At most 100 values each: every value adds a column per pair of vehicles and control instant.
        for name, high in (("aoi_thresholds_ms", 10_000.0), ("error_thresholds_m", 1000.0), ("distances_m", 2000.0)):
            values = getattr(self, name)
            require(
                0 < len(values) <= 100 and all(0 < v <= high for v in values),
                f"beliefs.{name}",
                values,
                f"1 .. 100 numbers in (0, {high:g}]",
            )


FILE_FIELDS = ("net_file", "merge.policy", "v2x.reception.bler_table")
"""Config fields that may name a file a run reads (the BLER table names a built-in table unless it is a file)."""


@dataclass(frozen=True)
class ExperimentConfig:
    """Everything one run needs except the seed and output folder."""

    geometry: RampGeometry = field(default_factory=RampGeometry)
    traffic: TrafficConfig = field(default_factory=TrafficConfig)
    vehicle: VehicleConfig = field(default_factory=VehicleConfig)
    cacc: CaccConfig = field(default_factory=CaccConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    beliefs: BeliefConfig = field(default_factory=BeliefConfig)
    v2x: SidelinkConfig = field(default_factory=SidelinkConfig)
    """The C-V2X Mode 4 layer (docs/v2x.md), MAC scheme included; used when ``beliefs.mode = "v2x"``."""
    merge: MergeConfig = field(default_factory=MergeConfig)
    """Who drives merging vehicles from P to O (SUMO's lane changing, CACC-TP or the RL policy)."""
    net_file: str | None = None
    """Use this ``.net.xml`` instead of building one from ``geometry``: it must be a net of that geometry (same edge
    ids, lanes, lengths, width and merge point; checked when a run resolves it, :mod:`rampmerge.nets.check`)."""

    def __post_init__(self) -> None:
        # the scenario and metric switches of the authors' platform belong to the scripted v2x-merge study
        require(
            not study_switches(self.v2x.switches),
            "v2x.switches",
            list(study_switches(self.v2x.switches)),
            "sidelink switches only in a SUMO run (scenario and metric switches act in the v2x-merge study)",
        )
        # the count bounds the run's memory; the V2X provider's is quadratic in it (MAX_V2X_VEHICLES_PER_RUN)
        limit = MAX_VEHICLES_PER_RUN
        if self.beliefs.mode == "v2x":
            limit = MAX_V2X_VEHICLES_PER_RUN - self.beliefs.interferers
        if self.traffic.mode == "inflow":
            check_inflow_count(self.traffic, self.sim.duration_s, limit)
        else:
            check_platoon_count(self.traffic, self.geometry.adjusting_length_m, limit)
        require(
            self.vehicle.desired_speed_mps <= self.geometry.speed_limit_mps,
            "vehicle.desired_speed_mps",
            self.vehicle.desired_speed_mps,
            f"<= geometry.speed_limit_mps ({self.geometry.speed_limit_mps})",
        )
        # the takeover controllers merge into the gaps the virtual platoon opens before P; SUMO's rule has no
        # virtual platoon (main-road vehicles only see a ramp vehicle once it is in their lane)
        require(
            self.cacc.leaders == "projected" or not self.merge.takes_over,
            "cacc.leaders",
            self.cacc.leaders,
            f'"projected" with merge.controller "{self.merge.controller}" (SUMO\'s rule goes with "sumo-lc")',
        )
        require(
            self.merge.wheelbase_m <= self.vehicle.length_m,
            "merge.wheelbase_m",
            self.merge.wheelbase_m,
            f"<= vehicle.length_m ({self.vehicle.length_m})",
        )
        # the backup shield brakes on the bicycle model, which SUMO does not bound: keep it within the vehicle's own
        require(
            self.merge.shield_backup_decel_mps2 <= self.vehicle.emergency_decel_mps2,
            "merge.shield_backup_decel_mps2",
            self.merge.shield_backup_decel_mps2,
            f"<= vehicle.emergency_decel_mps2 ({self.vehicle.emergency_decel_mps2})",
        )
        # a leader that brakes harder than any vehicle can is no prediction (the same cap, one source)
        require(
            self.merge.shield_leader_decel_mps2 <= self.vehicle.emergency_decel_mps2,
            "merge.shield_leader_decel_mps2",
            self.merge.shield_leader_decel_mps2,
            f"0 .. vehicle.emergency_decel_mps2 ({self.vehicle.emergency_decel_mps2})",
        )
        if self.net_file is not None and not Path(self.net_file).is_file():
            raise ConfigError("net_file", self.net_file, "an existing .net.xml file")

    def to_dict(self) -> dict[str, Any]:
        return to_mapping(self)

    def digest(self) -> str:
        """Short hash of the resolved config (the same config always gives the same hash). A file the config names
        (:data:`FILE_FIELDS`) counts by its content, not its path: a copy of it elsewhere (a cluster node's, another
        checkout's) gives the same hash, an edited file another one."""
        import tomli_w

        data = self.to_dict()
        for dotted in FILE_FIELDS:
            *parents, leaf = dotted.split(".")
            node = data
            for part in parents:
                node = node.get(part, {})
            value = node.get(leaf) if isinstance(node, dict) else None
            if isinstance(value, str) and value and Path(value).is_file():
                node[leaf] = "sha256:" + hashlib.sha256(Path(value).read_bytes()).hexdigest()
        return hashlib.sha256(tomli_w.dumps(data).encode()).hexdigest()[:12]


def config_from_dict(data: dict[str, Any]) -> ExperimentConfig:
    return from_mapping(ExperimentConfig, data)


def experiment_config_of(source: ExperimentConfig | Mapping[str, Any] | None, field: str = "") -> ExperimentConfig:
    """``source`` as a config: itself, built from its mapping (the TOML's tables; errors name the keys under
    ``field``), or the embedded default for None. What the RL environments take as their scenario."""
    if source is None:
        return ExperimentConfig()
    if isinstance(source, ExperimentConfig):
        return source
    return from_mapping(ExperimentConfig, source, field)


def load_config(path: str | Path | None) -> ExperimentConfig:
    """Load a TOML config; ``None`` gives the embedded default (the paper's scenario)."""
    if path is None:
        return ExperimentConfig()
    return config_from_dict(load_toml(path))
