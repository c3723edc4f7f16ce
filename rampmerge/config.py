"""The typed experiment configuration: the components' frozen dataclasses, composed into one config.

Each component's config lives beside the component when the component sits below this module: the CACC
gains and leader rule in :mod:`rampmerge.control.cacc_config`, the merge takeover's in
:mod:`rampmerge.control.merge_config`, the vehicle type and traffic in :mod:`rampmerge.traffic_config`, the
radar's in :mod:`rampmerge.beliefs.config`, the sidelink's in :mod:`rampmerge.v2x.config`, the geometry in
:mod:`rampmerge.nets.geometry`. Here live the configs whose readers sit above (``sim``, the belief providers
chosen by name) and the checks that span components. Every field carries its unit in its name or docstring and
the paper's default. Values are validated on construction (``__post_init__``); TOML loading rejects unknown keys
(:func:`load_config`). The resolved config is saved next to every run's results (``config.toml``).
"""

from __future__ import annotations

import dataclasses
import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rampmerge.beliefs.config import SensorConfig
from rampmerge.beliefs.provider import is_provider, provider_names
from rampmerge.config_io import from_mapping, load_toml, require, to_mapping
from rampmerge.control.cacc_config import CaccConfig
from rampmerge.control.merge_config import MergeConfig
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import RampGeometry
from rampmerge.sumo_tools import SUMO_OUTPUT_FILES, parse_sumo_option
from rampmerge.traffic_config import (
    MAX_VEHICLES_PER_RUN,
    TrafficConfig,
    VehicleConfig,
    check_inflow_count,
    check_platoon_count,
)
from rampmerge.v2x.config import SCHEMES, SidelinkConfig
from rampmerge.v2x.profiles import study_switches

__all__ = ["ExperimentConfig", "MergeConfig", "config_from_dict", "load_config"]

SumoOutput = Literal["fcd", "tripinfo", "emission", "summary"]
CollisionAction = Literal["warn", "remove"]

#: SUMO speed modes: 31 = all checks (safe speed, max accel, max decel, right of way, red light);
#: 24 = right of way and red light only (no conflicts exist on the ramp net), the loop bounds the rest.
SPEED_MODE_SAFETY_NET = 31
SPEED_MODE_BELIEF_ONLY = 24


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

#: With V2X beliefs the sidelink engine and the V2X provider keep state per pair of the vehicles that ever joined
#: (interferers included), so memory grows with the square of the count: ``rampmerge v2x pdr`` measured 0.55 GB
#: at 2000 vehicles and 2.4 GB at 4000. The paper's scenario has ~15 vehicles and 0-40 interferers.
MAX_V2X_VEHICLES_PER_RUN = 2_000

#: The most scripted interferers of a run (``beliefs.interferers``), well within :data:`MAX_V2X_VEHICLES_PER_RUN`.
MAX_INTERFERERS = 500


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
    interferers_listen: bool = False
    """Whether interferers receive application packets. False (the default): they only load the channel (they
    transmit and sense as any vehicle, so every scenario vehicle's results are the same bit for bit) and the engine
    builds no deliveries for them; True: they get deliveries as any vehicle, which nothing reads."""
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
        require(
            isinstance(self.interferers_listen, bool),
            "beliefs.interferers_listen",
            self.interferers_listen,
            "true or false",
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
            check_inflow_count(self.traffic, self.sim.duration_s, limit, self.geometry.main_lanes)
        else:
            check_platoon_count(self.traffic, self.geometry.adjusting_length_m, self.geometry.main_lanes, limit)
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
            self.cacc.virtual_leader_braking == "emergency" or self.cacc.leaders == "projected",
            "cacc.virtual_leader_braking",
            self.cacc.virtual_leader_braking,
            '"emergency" with cacc.leaders "sumo" (SUMO\'s rule has no virtual leaders to bound)',
        )
        yielding = self.cacc.yield_to_merging
        require(
            yielding != "open-gap" or self.cacc.leaders == "sumo",
            "cacc.yield_to_merging",
            yielding,
            'none or change-lane with cacc.leaders "projected" (its virtual platoon already opens the gap)',
        )
        require(
            yielding != "change-lane" or self.geometry.main_lanes > 1,
            "cacc.yield_to_merging",
            yielding,
            "none with geometry.main_lanes = 1 (no lane to change to)",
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


def with_scheme(config: ExperimentConfig, scheme: str) -> ExperimentConfig:
    """``config`` with ``v2x.mac.scheme = scheme`` (the one place a MAC scheme is chosen: the V2X config)."""
    mac = dataclasses.replace(config.v2x.mac, scheme=scheme)
    return dataclasses.replace(config, v2x=dataclasses.replace(config.v2x, mac=mac))
