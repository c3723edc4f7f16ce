"""Who drives a merging vehicle between P and O: the takeover's own config (a leaf of the control layer).

It lives beside the controllers rather than in :mod:`rampmerge.config` so that ``control/`` depends on nothing
above it; the experiment config composes it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from rampmerge.config_io import require
from rampmerge.control.controller_registry import controller_names, is_controller

OnViolation = Literal["continue", "remove"]
ShieldName = Literal["none", "predictive", "backup"]
SHIELDS: tuple[str, ...] = ("none", "predictive", "backup")
RoadEdgeCheckName = Literal["footprint", "corners"]
SteeringLawName = Literal["tan", "linear"]


@dataclass(frozen=True)
class MergeConfig:
    """Who drives a merging vehicle between P and O (docs/rl.md, "Merge takeover in the loop").

    With ``controller = "sumo-lc"`` (the default) nothing changes: SUMO's SL2015 lane-change model merges
    and CACC drives longitudinally. Otherwise a ramp vehicle is taken over at P, the first step it is on the
    acceleration lane proper (netconvert's junction at P ends at front-bumper x = -173.3 m), and handed back
    to CACC at O, the first step its rear axle has x >= 0. In between its lane changing is off, the kinematic
    bicycle model integrates (a, delta) and the pose goes to SUMO with ``moveToXY(keepRoute=2)``.
    """

    controller: str = "sumo-lc"
    """"sumo-lc" (SUMO's lane changing, no takeover), "cacc-tp" (CACC + two-point steering baseline), "rl"
    (the exported PPO policy ``policy``), another name of :mod:`rampmerge.control.controller_registry`, or a
    ``"module:function"`` controller factory."""
    policy: str = ""
    """Path of the exported actor (``.npz``, :mod:`rampmerge.control.policy_numpy`) for ``controller = "rl"``;
    relative paths are resolved from the working directory, then from the repository root."""
    lateral_only: bool = False
    """RL controls only the steering; the longitudinal command is SUMO's CACC follow speed (as for CACC-TP)."""
    shield: ShieldName = "none"
    """Safety shield on the RL policy's actions (not in the paper; :mod:`rampmerge.control.shield`): "none",
    "predictive" (an action predicted to collide within ``shield_horizon_s`` is replaced by CACC's
    acceleration and lane-keeping steering) or "backup" (an action after which the backup controller, hardest
    braking with lane keeping, can no longer keep clear of the others and on the road for
    ``shield_backup_horizon_s`` is replaced by the backup's step)."""
    shield_horizon_s: float = 1.0
    """Prediction horizon of the predictive shield (s)."""
    shield_heading_time_s: float = 0.5
    """The shield's fallback (either shield's) steers the heading back to zero over this time (s)."""
    shield_backup_horizon_s: float = 3.0
    """Backup shield: the policy's step plus the backup's cover this long (s, 1 .. 10)."""
    shield_backup_decel_mps2: float = 4.5
    """Backup shield: the backup's braking (m/s^2, 0 < .. <= vehicle.emergency_decel_mps2): firmer than the
    comfortable 3.0 the policy may command, half the emergency deceleration 9.0."""
    shield_aoi_inflation: bool = False
    """Backup shield: lengthen each other vehicle's predicted box, along its heading, by its age of information x
    ``shield_speed_uncertainty_mps`` at each end."""
    shield_speed_uncertainty_mps: float = 2.0
    """Backup shield: the others' speed uncertainty for ``shield_aoi_inflation`` (m/s, >= 0)."""
    shield_leader_decel_mps2: float = 0.0
    """Backup shield: predict the vehicles ahead of the ego (body centre ahead in x) braking at this rate until
    they stop, instead of at constant velocity (RSS's braking leader; m/s^2, 0 .. vehicle.emergency_decel_mps2).
    0: constant velocity."""
    wheelbase_m: float = 4.5
    """Bicycle-model wheelbase L (m; paper: the vehicle length 4.5 m); must be <= vehicle.length_m."""
    steering_law: SteeringLawName = "tan"
    """Heading update: "tan" (v tan(delta) / L) or "linear" (v delta / L, as printed)."""
    max_steer_deg: float = 15.0
    """|delta| limit (degrees; paper: 15)."""
    max_steer_rate_deg_per_s: float = 0.0
    """Steering-rate limit |d delta / dt| (deg/s); 0 (the paper) applies the commanded angle at once."""
    road_edge_check: RoadEdgeCheckName = "footprint"
    """Road-edge test: "footprint" (SAT of the body against the off-road area) or "corners" (any corner off)."""
    ramp_tail_m: float = 5.0
    """The acceleration lane counts as drivable this far before P (m): the taken-over vehicle's rear is there."""
    on_violation: OnViolation = "continue"
    """After a Hard-C violation (SAT collision or road edge): "continue" records a ``hard_violation`` event and
    keeps the controller driving (evaluation runs), "remove" takes the vehicle out of SUMO (RL training:
    failure termination)."""
    collision_range_m: float = 15.0
    """Vehicles whose reference points lie within this distance (m) are tested by SAT each step."""
    near_distance_m: float = 5.0
    """CACC-TP: near-point look-ahead from the front axle (m)."""
    far_distance_m: float = 20.0
    """CACC-TP: far-point look-ahead from the front axle (m)."""
    k_far: float = 1.0
    """CACC-TP: gain on the far-point angle rate (road-wheel rad per rad)."""
    k_near: float = 0.6
    """CACC-TP: gain on the near-point angle rate."""
    k_integral: float = 0.5
    """CACC-TP: gain on the near-point angle (1/s)."""
    lane_change_length_m: float = 60.0
    """CACC-TP: the target line blends from the acceleration-lane centre into the main lane over this length
    after P (m; half cosine)."""

    def __post_init__(self) -> None:
        require(
            is_controller(self.controller),
            "merge.controller",
            self.controller,
            "one of " + ", ".join(controller_names()) + ", or 'module:function'",
        )
        require(self.wheelbase_m > 0, "merge.wheelbase_m", self.wheelbase_m, "> 0")
        require(0 < self.max_steer_deg < 60, "merge.max_steer_deg", self.max_steer_deg, "0 < deg < 60")
        require(
            self.max_steer_rate_deg_per_s >= 0, "merge.max_steer_rate_deg_per_s", self.max_steer_rate_deg_per_s, ">= 0"
        )
        require(self.ramp_tail_m >= 0, "merge.ramp_tail_m", self.ramp_tail_m, ">= 0")
        require(self.collision_range_m > 0, "merge.collision_range_m", self.collision_range_m, "> 0")
        require(self.shield_horizon_s > 0, "merge.shield_horizon_s", self.shield_horizon_s, "> 0")
        require(self.shield_heading_time_s > 0, "merge.shield_heading_time_s", self.shield_heading_time_s, "> 0")
        require(self.shield in SHIELDS, "merge.shield", self.shield, " | ".join(SHIELDS))
        require(
            1.0 <= self.shield_backup_horizon_s <= 10.0,
            "merge.shield_backup_horizon_s",
            self.shield_backup_horizon_s,
            "1.0 .. 10.0",
        )
        require(
            0 < self.shield_backup_decel_mps2 <= 12.0,
            "merge.shield_backup_decel_mps2",
            self.shield_backup_decel_mps2,
            "0 < decel <= 12.0 (tyre friction)",
        )
        require(
            self.shield_speed_uncertainty_mps >= 0,
            "merge.shield_speed_uncertainty_mps",
            self.shield_speed_uncertainty_mps,
            ">= 0",
        )
        require(
            0.0 <= self.shield_leader_decel_mps2 <= 12.0,
            "merge.shield_leader_decel_mps2",
            self.shield_leader_decel_mps2,
            "0 .. 12.0 (tyre friction)",
        )
        require(self.controller != "rl" or self.policy != "", "merge.policy", self.policy, "a .npz path for rl")
        require(self.near_distance_m > 0, "merge.near_distance_m", self.near_distance_m, "> 0")
        require(
            self.far_distance_m > self.near_distance_m,
            "merge.far_distance_m",
            self.far_distance_m,
            f"> merge.near_distance_m ({self.near_distance_m})",
        )
        for name in ("k_far", "k_near", "k_integral", "lane_change_length_m"):
            require(getattr(self, name) >= 0, f"merge.{name}", getattr(self, name), ">= 0")

    @property
    def takes_over(self) -> bool:
        return self.controller != "sumo-lc"
