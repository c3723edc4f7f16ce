"""What enters an episode: the one vehicle type every vehicle has, how vehicles enter, and the vehicle cap.

Pure configuration (frozen dataclasses checked on construction); :mod:`rampmerge.traffic` draws the vehicles
from it and :mod:`rampmerge.sim.vtypes` writes the vehicle type for SUMO.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from rampmerge.config_io import require
from rampmerge.control.cacc_config import CaccGainReading, CaccGains, cacc_gains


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
    # SUMO's SL2015 sublane lane changing, which moves the vehicles SUMO drives (the main road's, and a ramp
    # vehicle's after its hand-back at O) between main lanes. The defaults are SUMO's own (1.28), written out so
    # that a run's vehicle type says what it used and a study can vary them; the paper has one main lane.
    lc_strategic: float = 1.0
    """SUMO's ``lcStrategic``: eagerness to change lanes to follow the route (0 .. 100; -1: never strategically)."""
    lc_cooperative: float = 1.0
    """SUMO's ``lcCooperative``: willingness to change lanes to let another vehicle in (0 .. 1)."""
    lc_speed_gain: float = 1.0
    """SUMO's ``lcSpeedGain``: eagerness to change lanes to drive faster (0 .. 100)."""
    lc_keep_right: float = 1.0
    """SUMO's ``lcKeepRight``: eagerness to return to the right lane (0 .. 100)."""
    lc_assertive: float = 1.0
    """SUMO's ``lcAssertive``: > 1 accepts smaller gaps when changing lanes (1 .. 10)."""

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
        require(
            self.lc_strategic == -1.0 or 0 <= self.lc_strategic <= 100.0,
            "vehicle.lc_strategic",
            self.lc_strategic,
            "-1 (never) or 0 .. 100",
        )
        require(0 <= self.lc_cooperative <= 1.0, "vehicle.lc_cooperative", self.lc_cooperative, "0 .. 1")
        for name in ("lc_speed_gain", "lc_keep_right"):
            value = getattr(self, name)
            require(0 <= value <= 100.0, f"vehicle.{name}", value, "0 .. 100")
        require(1.0 <= self.lc_assertive <= 10.0, "vehicle.lc_assertive", self.lc_assertive, "1 .. 10")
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


#: An emergency brake is a step that decelerates harder than ``vehicle.decel_mps2`` by more than this (m/s^2): the
#: tolerance keeps a CACC answer exactly at the comfortable limit, rounded in SUMO's arithmetic, from counting.
EMERGENCY_BRAKE_TOLERANCE_MPS2 = 1e-6


def braking_hard(accel_mps2: Any, decel_mps2: float) -> Any:
    """Whether a step's acceleration (a scalar, an array or a column) brakes harder than the comfortable
    ``decel_mps2``: the emergency-brake rule of ``summary.csv`` and ``events.csv``."""
    return accel_mps2 < -(decel_mps2 + EMERGENCY_BRAKE_TOLERANCE_MPS2)


TrafficMode = Literal["platoon", "inflow"]
PlatoonStart = Literal["independent", "interleaved", "equilibrium"]


@dataclass(frozen=True)
class TrafficConfig:
    """How vehicles enter an episode.

    ``platoon`` (the paper): at t = 0, each lane of each road's adjusting area holds round(rho * L_a) vehicles,
    rho ~ U(density_min, density_max), with speeds ~ U(initial_speed_min, initial_speed_max) and positions
    uniform subject to a gap that SUMO's insertion check accepts. ``inflow`` (beyond the paper): vehicles
    enter at the start of each road as a Poisson stream; statistics start after ``warmup_s``.
    """

    mode: TrafficMode = "platoon"
    """"platoon" (paper) or "inflow"."""
    density_min_veh_per_km: float = 28.0
    """rho_min per lane over the adjusting area (paper: 28 veh/km; each main lane and the ramp draw their own)."""
    density_max_veh_per_km: float = 35.0
    """rho_max per lane over the adjusting area (paper: 35 veh/km)."""
    initial_speed_min_mps: float = 12.0
    """Lower bound of the initial speed draw. The paper says U(v_min, v_max) = U(0, 25); its authors' code
    draws 15 +- 3 m/s, which we follow (a standing start at 0 m/s next to 25 m/s is not a merge scenario)."""
    initial_speed_max_mps: float = 18.0
    """Upper bound of the initial speed draw (authors' code: 18 m/s)."""
    platoon_start: PlatoonStart = "independent"
    """Platoon mode: ``"independent"`` (the paper's: each road drawn on its own, so the virtual platoon may start
    with overlapping members) or ``"interleaved"`` (main lane 0 and the ramp drawn as one virtual platoon with
    insertion-safe projected gaps and speeds; :func:`rampmerge.traffic.interleaved_start`) or ``"equilibrium"``
    (interleaved, and each speed at most its leaders' and at most its net gaps over ``vehicle.headway_s``: CACC's
    equilibrium, so no member starts closing in on another)."""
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
    """Inflow mode only: mean arrivals per hour and lane (the ramp's and each main lane's)."""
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


def check_inflow_count(
    traffic: TrafficConfig, duration_s: float, limit: int = MAX_VEHICLES_PER_RUN, main_lanes: int = 1
) -> None:
    """Refuse an inflow run whose expected arrivals exceed ``limit`` (the rate is bounded by lane capacity
    already, so the duration is what makes the count too large). Each main lane and the ramp has a stream."""
    lanes = main_lanes * int(traffic.main_road) + int(traffic.merge_road)
    longest_s = limit * 3600.0 / (lanes * traffic.inflow_veh_per_h)
    require(
        duration_s <= longest_s,
        "sim.duration_s",
        duration_s,
        f"<= {longest_s:.0f} s at traffic.inflow_veh_per_h = {traffic.inflow_veh_per_h:g} on {lanes} lane(s) "
        f"(a run creates at most {limit} vehicles)",
    )


def check_platoon_count(
    traffic: TrafficConfig, adjusting_length_m: float, main_lanes: int = 1, limit: int = MAX_VEHICLES_PER_RUN
) -> None:
    """Refuse a platoon start with more than ``limit`` vehicles at the densest draw (the density is bounded by
    jam density already, so the adjusting area is what makes the count too large). The density is per lane:
    ``main_lanes`` main lanes and the ramp's one."""
    lanes = main_lanes * int(traffic.main_road) + int(traffic.merge_road)
    n = lanes * round(traffic.density_max_veh_per_km * adjusting_length_m / 1000.0)
    longest_m = limit * 1000.0 / (lanes * traffic.density_max_veh_per_km)
    require(
        n <= limit,
        "geometry.adjusting_length_m",
        adjusting_length_m,
        f"<= {longest_m:.0f} m at traffic.density_max_veh_per_km = {traffic.density_max_veh_per_km:g} on "
        f"{lanes} lane(s) (a run creates at most {limit} vehicles)",
    )
