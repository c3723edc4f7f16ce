"""Straight-highway mobility for the PDR validation experiment (ring road: x wraps at ``length_m``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampmerge.config_io import require
from rampmerge.v2x.beliefs import VehicleStates


@dataclass(frozen=True)
class HighwayConfig:
    """Vehicles uniformly spaced with jitter on parallel lanes of a ring road."""

    density_veh_per_m: float = 0.1
    """Vehicles per metre of road, all lanes together."""
    lanes: int = 3
    """Number of lanes; odd lanes drive in -x."""
    length_m: float = 2000.0
    """Road length [m]; x wraps, so no edge effects."""
    lane_width_m: float = 4.0
    """Distance between lane centres [m]."""
    speed_mps: float = 19.44
    """Speed of every vehicle [m/s] (70 km/h)."""
    jitter_m: float = 1.0
    """Uniform position jitter around the regular spacing [m] (must stay below half the spacing)."""

    def __post_init__(self) -> None:
        require(0 < self.density_veh_per_m <= 1.0, "density", self.density_veh_per_m, "a density in (0, 1] veh/m")
        require(1 <= self.lanes <= 12, "lanes", self.lanes, "an integer in [1, 12]")
        require(100 <= self.length_m <= 100_000, "length_m", self.length_m, "a length in [100, 100000] m")
        require(self.lane_width_m > 0, "lane_width_m", self.lane_width_m, "a positive number")
        require(0 <= self.speed_mps <= 70, "speed_mps", self.speed_mps, "a speed in [0, 70] m/s")
        spacing = self.lanes / self.density_veh_per_m
        require(0 <= self.jitter_m < spacing / 2, "jitter_m", self.jitter_m, f"a number in [0, {spacing / 2:g}) m")

    @property
    def vehicles(self) -> int:
        return max(1, round(self.density_veh_per_m * self.length_m))


class Highway:
    """Positions of ``cfg.vehicles`` vehicles at any subframe; usable directly as the engine's state_fn."""

    def __init__(self, cfg: HighwayConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        n = cfg.vehicles
        lane = np.arange(n) % cfg.lanes
        per_lane = np.bincount(lane, minlength=cfg.lanes)
        slot = np.arange(n) // cfg.lanes
        spacing = cfg.length_m / per_lane[lane]
        offset = rng.uniform(0, cfg.length_m, cfg.lanes)[lane]
        self.x0_m = np.mod(offset + slot * spacing + rng.uniform(-cfg.jitter_m, cfg.jitter_m, n), cfg.length_m)
        self.y_m = lane * cfg.lane_width_m
        self.direction = np.where(lane % 2 == 0, 1.0, -1.0)
        self.ids = tuple(range(n))

    def __call__(self, subframes: np.ndarray) -> VehicleStates:
        t_s = np.asarray(subframes, dtype=np.float64)[:, None] / 1000.0
        x = np.mod(self.x0_m[None, :] + self.direction * self.cfg.speed_mps * t_s, self.cfg.length_m)
        shape = x.shape
        return VehicleStates(
            x_m=x,
            y_m=np.broadcast_to(self.y_m, shape),
            speed_mps=np.full(shape, self.cfg.speed_mps),
            heading_rad=np.broadcast_to(np.where(self.direction > 0, 0.0, np.pi), shape),
            road=np.zeros(shape, dtype=np.int64),
        )
