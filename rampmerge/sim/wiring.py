"""Wiring: build the seam's and the controllers' parts from one experiment config.

The controllers (``control/``) and the belief providers (``beliefs/``) take only their own configs; this
module, above them, is where the experiment config is taken apart for them, and where the merge policy file is
found and loaded (a controller receives the loaded policy, never a path). Nothing here steps SUMO.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from rampmerge.beliefs.perfect import ShiftedBeliefs
from rampmerge.beliefs.provider import BeliefProvider, ProviderContext, make_provider
from rampmerge.beliefs.radar import RadarFallbackBeliefs
from rampmerge.config import ExperimentConfig
from rampmerge.control import bicycle, collision, two_point
from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.control.takeover import MergeControl, TakeoverSetup, admit_every_vehicle
from rampmerge.errors import ConfigError
from rampmerge.nets.frame import NetFrame
from rampmerge.seeding import RunSeeds
from rampmerge.sim.referee import Referee

__all__ = [
    "ShiftedBeliefs",
    "bicycle_config",
    "load_merge_policy",
    "make_beliefs",
    "make_referee",
    "make_takeover",
    "resolve_policy_path",
    "takeover_setup",
    "two_point_config",
]

REPO_ROOT = Path(__file__).resolve().parents[2]


def resolve_policy_path(path: str) -> Path:
    """``merge.policy`` as given, else relative to the repository root (so shipped ``models/`` work anywhere)."""
    p = Path(path)
    if p.is_file() or p.is_absolute():
        return p
    return REPO_ROOT / p


def load_merge_policy(config: ExperimentConfig) -> NumpyPolicy | None:
    """The policy ``merge.policy`` names, for ``merge.controller = "rl"`` (None for every other controller)."""
    if config.merge.controller != "rl":
        return None
    path = resolve_policy_path(config.merge.policy)
    if not path.is_file():
        raise ConfigError("merge.policy", config.merge.policy, "an existing .npz exported by rampmerge.rl")
    return NumpyPolicy.load(path)


def make_beliefs(config: ExperimentConfig, seeds: RunSeeds, frame: NetFrame, log: bool = False) -> BeliefProvider:
    """The provider ``beliefs.mode`` names, wrapped by the radar fallback when ``beliefs.sensor.enabled``."""
    provider = make_provider(config.beliefs.mode, ProviderContext(config, seeds.v2x, frame, log))
    sensor = config.beliefs.sensor
    if sensor.enabled:
        v = config.vehicle
        provider = RadarFallbackBeliefs(provider, v.length_m, v.min_gap_m, sensor.range_m)
    return provider


def bicycle_config(config: ExperimentConfig) -> bicycle.BicycleConfig:
    m, v = config.merge, config.vehicle
    return bicycle.BicycleConfig(
        wheelbase_m=m.wheelbase_m,
        length_m=v.length_m,
        width_m=v.width_m,
        step_s=config.sim.step_length_s,
        max_speed_mps=v.max_speed_mps,
        min_accel_mps2=-v.decel_mps2,
        max_accel_mps2=v.accel_mps2,
        max_steer_deg=m.max_steer_deg,
        max_steer_rate_deg_per_s=m.max_steer_rate_deg_per_s or None,
        steering_law=m.steering_law,
    )


def two_point_config(config: ExperimentConfig) -> two_point.TwoPointConfig:
    m, g = config.merge, config.geometry
    return two_point.TwoPointConfig(
        near_distance_m=m.near_distance_m,
        far_distance_m=m.far_distance_m,
        k_far=m.k_far,
        k_near=m.k_near,
        k_integral=m.k_integral,
        step_s=config.sim.step_length_s,
        max_steer_deg=m.max_steer_deg,
        lane_change_length_m=m.lane_change_length_m,
        geometry=g,
    )


def takeover_setup(config: ExperimentConfig) -> TakeoverSetup:
    return TakeoverSetup(
        merge=config.merge,
        bicycle=bicycle_config(config),
        two_point=two_point_config(config),
        road=collision.RoadArea(config.geometry, config.merge.ramp_tail_m),
    )


def make_takeover(
    config: ExperimentConfig,
    policy: NumpyPolicy | None = None,
    load_policy: bool = True,
    gap_scale_m: float | None = None,
    admit_rl: Callable[[str], bool] = admit_every_vehicle,
) -> MergeControl:
    """The merge controllers of ``config`` (:class:`rampmerge.control.takeover.MergeControl`), with ``policy``,
    else (``load_policy``) the one ``merge.policy`` names; ``load_policy = False`` with no policy: the caller
    supplies every RL action (the RL environment)."""
    if policy is None and load_policy:
        policy = load_merge_policy(config)
    return MergeControl(takeover_setup(config), policy, gap_scale_m, admit_rl)


def make_referee(control: MergeControl) -> Referee:
    """The referee of an episode whose merging vehicles ``control`` drives (the same setup)."""
    return Referee(control.setup)
