"""Scripted kinematic mobility of the paper's merge scenario, for the AOR/PEOR experiment.

Paper frame: x along the main road, O (end of the acceleration lane) at x = 0, P at x = -L_m, the adjusting area is
x in [-L_m - L_a, -L_m]. Main lane centre y = 0. The merge road crosses the adjusting area as a straight ramp at
``ramp_angle_deg`` and reaches y = -lane_width at P. L_a, L_m, R_w and the angle come from the config's
:class:`~rampmerge.nets.geometry.RampGeometry`, the one description of the ramp; its other fields (main lanes,
upstream and downstream lengths, speed limit) do not enter this scripted scenario. Scenario vehicles arrive as a
spatial Poisson process (density U(rho_min, rho_max) per road and seed), keep a constant speed U(v - dv, v + dv),
transmit from ``lead_in_m`` before the area until they leave it at P, and are observed (as observers and targets)
inside it. Interference vehicles move by a random-direction model in a box around the area, reflecting at its edges.
Positions are frozen during the MAC warm-up ("vehicles communicate for a certain duration before the movement").

The scripted scenario's reading of L_a: the adjusting area spans L_a *in x* on both roads, so the ramp is
L_a / cos(angle) long along itself (203.1 m at 10 degrees). The SUMO net reads L_a along each road (its ramp is
L_a long, :meth:`RampGeometry.ramp_start_xy`). The recorded V2X regression digests pin this reading.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rampmerge.config_io import require
from rampmerge.nets.geometry import RampGeometry
from rampmerge.v2x.beliefs import VehicleStates
from rampmerge.v2x.mobility import RandomDirection


@dataclass(frozen=True)
class MergeScenarioConfig:
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: L_a, L_m, R_w and the merge road's angle (read as in the module docstring)."""
    density_min_veh_per_km: float = 28.0
    density_max_veh_per_km: float = 35.0
    speed_mean_mps: float = 15.0
    speed_spread_mps: float = 3.0
    lead_in_m: float = 50.0
    """Vehicles already transmit this far before entering the adjusting area [m]."""
    interferers: int = 0
    interferer_speed_min_mps: float = 10.0
    interferer_speed_max_mps: float = 20.0
    interferer_turn_mean_s: float = 5.0
    """Mean time between direction changes of an interferer [s]."""
    box_margin_m: float = 5.0
    """Interferer box: the adjusting area's x span and the roads' y span, widened by this [m]."""
    warmup_s: float = 2.0
    duration_s: float = 40.0

    def __post_init__(self) -> None:
        require(
            0 < self.density_min_veh_per_km <= self.density_max_veh_per_km <= 200,
            "density_min_veh_per_km",
            self.density_min_veh_per_km,
            "0 < min <= max <= 200 veh/km",
        )
        require(
            0 < self.speed_spread_mps < self.speed_mean_mps,
            "speed_spread_mps",
            self.speed_spread_mps,
            "in (0, speed_mean_mps)",
        )
        require(0 <= self.interferers <= 500, "interferers", self.interferers, "an integer in [0, 500]")
        require(0 <= self.warmup_s <= 60, "warmup_s", self.warmup_s, "seconds in [0, 60]")
        require(0 < self.duration_s <= 3600, "duration_s", self.duration_s, "seconds in (0, 3600]")

    @property
    def area_start_x_m(self) -> float:
        """x where the adjusting area begins on both roads: L_a before P."""
        return -self.geometry.merging_length_m - self.geometry.adjusting_length_m


class MergeScenario:
    """Scenario vehicles (ids 's<road><k>') and interferers (ids 'i<k>'), positions at any ms."""

    def __init__(self, cfg: MergeScenarioConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        g = cfg.geometry
        th = np.deg2rad(g.ramp_angle_deg)
        self._ramp_len = g.adjusting_length_m / np.cos(th)  # the ramp spans L_a in x (module docstring)
        self._cos, self._sin = np.cos(th), np.sin(th)
        total_s = cfg.duration_s
        road, sigma0, speed = [], [], []
        v_max = cfg.speed_mean_mps + cfg.speed_spread_mps
        for r, length in ((0, g.adjusting_length_m), (1, self._ramp_len)):
            rho = rng.uniform(cfg.density_min_veh_per_km, cfg.density_max_veh_per_km) / 1000.0
            lo = -cfg.lead_in_m - v_max * total_s - 10.0
            n = rng.poisson(rho * (length - lo))
            road.append(np.full(n, r))
            sigma0.append(np.sort(rng.uniform(lo, length, n)))
            speed.append(rng.uniform(cfg.speed_mean_mps - cfg.speed_spread_mps, v_max, n))
        self.road = np.concatenate(road)
        self.sigma0_m = np.concatenate(sigma0)
        self.speed_mps = np.concatenate(speed)
        self.length_m = np.where(self.road == 0, g.adjusting_length_m, self._ramp_len)
        self.ids = tuple(f"s{r}_{k}" for k, r in enumerate(self.road))
        self.n_scenario = len(self.ids)
        self._init_interferers(rng)
        self.interferer_ids = tuple(f"i{k}" for k in range(cfg.interferers))
        self.index = {vid: i for i, vid in enumerate(self.ids + self.interferer_ids)}

    def _init_interferers(self, rng: np.random.Generator) -> None:
        cfg, g = self.cfg, self.cfg.geometry
        x0, x1 = cfg.area_start_x_m - cfg.box_margin_m, -g.merging_length_m + cfg.box_margin_m
        y0 = -g.lane_width_m - self._ramp_len * self._sin - cfg.box_margin_m
        y1 = cfg.box_margin_m
        self.box = (x0, x1, y0, y1)
        self._interferers = RandomDirection(
            cfg.interferers,
            self.box,
            (cfg.interferer_speed_min_mps, cfg.interferer_speed_max_mps),
            cfg.interferer_turn_mean_s,
            cfg.duration_s + 1.0,
            rng,
        )

    def scenario_time_s(self, ms: np.ndarray) -> np.ndarray:
        return np.maximum(np.asarray(ms, dtype=np.float64) - self.cfg.warmup_s * 1000.0, 0.0) / 1000.0

    def sigma_m(self, ms: np.ndarray) -> np.ndarray:
        """Road coordinate of every scenario vehicle, shape (len(ms), n_scenario); 0 = entry of the area."""
        return self.sigma0_m[None, :] + self.speed_mps[None, :] * self.scenario_time_s(ms)[:, None]

    def _road_xy(self, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        x_main = self.cfg.area_start_x_m + sigma
        x_ramp = self.cfg.area_start_x_m + sigma * self._cos
        y_ramp = -self.cfg.geometry.lane_width_m - (self._ramp_len - sigma) * self._sin
        main = self.road[None, :] == 0
        return np.where(main, x_main, x_ramp), np.where(main, 0.0, y_ramp)

    def transmitting(self, ms: int) -> np.ndarray:
        """Mask of scenario vehicles that are on the air at ``ms``."""
        s = self.sigma_m(np.array([ms]))[0]
        return (s >= -self.cfg.lead_in_m) & (s < self.length_m)

    def observed(self, ms: np.ndarray) -> np.ndarray:
        """Mask (len(ms), n_scenario) of vehicles inside the adjusting area."""
        s = self.sigma_m(ms)
        return (s >= 0) & (s < self.length_m[None, :])

    def scenario_xy(self, ms: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self._road_xy(self.sigma_m(ms))

    def interferer_xy(self, ms: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions and heading (len(ms), n_interferers), reflecting at the box edges."""
        x, y, heading, _speed = self._interferers.states(self.scenario_time_s(ms))
        return x, y, heading

    def state_fn(self, active_ids: tuple) -> callable:
        """Engine state function for the given active ids (in engine column order)."""
        idx = np.array([self.index[v] for v in active_ids], dtype=np.int64)
        is_scn = idx < self.n_scenario
        scn, itf = idx[is_scn], idx[~is_scn] - self.n_scenario

        def states(subframes: np.ndarray) -> VehicleStates:
            k = len(subframes)
            x = np.zeros((k, idx.size))
            y = np.zeros((k, idx.size))
            v = np.zeros((k, idx.size))
            h = np.zeros((k, idx.size))
            road = np.zeros((k, idx.size), dtype=np.int64)
            if scn.size:
                sx, sy = self.scenario_xy(subframes)
                x[:, is_scn], y[:, is_scn] = sx[:, scn], sy[:, scn]
                moving = (self.scenario_time_s(subframes) > 0)[:, None]
                v[:, is_scn] = np.where(moving, self.speed_mps[scn][None, :], 0.0)
                h[:, is_scn] = np.where(self.road[scn] == 0, 0.0, np.deg2rad(self.cfg.geometry.ramp_angle_deg))[None, :]
                road[:, is_scn] = self.road[scn][None, :]
            if itf.size:
                ix, iy, ih = self.interferer_xy(subframes)
                x[:, ~is_scn], y[:, ~is_scn], h[:, ~is_scn] = ix[:, itf], iy[:, itf], ih[:, itf]
                v[:, ~is_scn] = 0.0  # unknown to nobody: interferers are not observed
            return VehicleStates(x, y, v, h, road)

        return states
