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
Three options reproduce the authors' ns-3 script (docs/v2x.md "The authors' platform"): a fixed count of
vehicles per road in a column before the area (``vehicles_per_road``), an explicit interferer box
(``interferer_box_m``) and pauses between interferer legs (``interferer_pause_s``); their defaults are the above.

The scripted scenario's reading of L_a: the adjusting area spans L_a *in x* on both roads, so the ramp is
L_a / cos(angle) long along itself (203.1 m at 10 degrees). The SUMO net reads L_a along each road (its ramp is
L_a long, :meth:`RampGeometry.ramp_start_xy`). The recorded V2X regression digests pin this reading.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rampmerge.config_io import require
from rampmerge.detmath import scalar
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
    interferer_box_m: tuple[float, float, float, float] | None = None
    """Interferer box (x_min, x_max, y_min, y_max) in the paper frame [m]; none: the box around the adjusting area
    (``box_margin_m``). The authors' ns-3 script: (-575, -175, -55, 5), the adjusting area and the 200 m before it
    (their P is at x = -175 and their ramp starts at -375, as here with the default geometry)."""
    interferer_pause_s: float = 0.0
    """Interferers stand still this long after every leg of the random-direction model [s]. The authors' platform
    (ns-3 RandomDirection2dMobilityModel defaults): 2 s, with leg speeds U(1, 2) m/s."""
    vehicles_per_road: tuple[int, int] | None = None
    """None: each road's vehicles arrive as a Poisson process at density U(density_min, density_max). (lo, hi): each
    road gets a count U{lo..hi} instead, placed as the authors' ns-3 script places them (authors: (6, 7)): a column
    ending U(0, 5) m before the adjusting area, spaced L_a / (count - 1) + U(-3, 3) m, the main road's column
    shifted back so both are equally far from P (see :meth:`MergeScenario._column`). Speeds: as by default.
    The column reaches about L_a + 25 m upstream; the authors' vehicles all transmit from the start, so pair it with
    ``lead_in_m`` >= 250 (with the default 50 m the rear of the column is silent until it comes that close)."""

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
        box = self.interferer_box_m
        require(
            box is None
            or (len(box) == 4 and all(math.isfinite(v) for v in box) and box[0] < box[1] and box[2] < box[3]),
            "interferer_box_m",
            None if box is None else list(box),
            "none or [x_min, x_max, y_min, y_max] in m with x_min < x_max and y_min < y_max",
        )
        require(
            0.0 <= self.interferer_pause_s <= 600.0,
            "interferer_pause_s",
            self.interferer_pause_s,
            "seconds in [0, 600]",
        )
        per_road = self.vehicles_per_road
        require(
            per_road is None
            or (
                len(per_road) == 2
                and all(isinstance(k, int) and not isinstance(k, bool) for k in per_road)
                and 1 <= per_road[0] <= per_road[1] <= 200
            ),
            "vehicles_per_road",
            None if per_road is None else list(per_road),
            "none or [lo, hi] with 1 <= lo <= hi <= 200 vehicles",
        )

    @property
    def area_start_x_m(self) -> float:
        """x where the adjusting area begins on both roads: L_a before P."""
        return -self.geometry.merging_length_m - self.geometry.adjusting_length_m


class MergeScenario:
    """Scenario vehicles (ids 's<road><k>') and interferers (ids 'i<k>'), positions at any ms."""

    def __init__(self, cfg: MergeScenarioConfig, rng: np.random.Generator) -> None:
        self.cfg = cfg
        g = cfg.geometry
        th = np.deg2rad(g.ramp_heading_deg)
        self._ramp_len = g.adjusting_length_m / scalar.cos(th)  # the ramp spans L_a in x (module docstring)
        self._cos, self._sin = scalar.cos(th), scalar.sin(th)
        self._ramp_heading_rad = th
        total_s = cfg.duration_s
        road, sigma0, speed = [], [], []
        v_max = cfg.speed_mean_mps + cfg.speed_spread_mps
        for r, length in ((0, g.adjusting_length_m), (1, self._ramp_len)):
            if cfg.vehicles_per_road is None:
                rho = rng.uniform(cfg.density_min_veh_per_km, cfg.density_max_veh_per_km) / 1000.0
                lo = -cfg.lead_in_m - v_max * total_s - 10.0
                n = rng.poisson(rho * (length - lo))
                road.append(np.full(n, r))
                sigma0.append(np.sort(rng.uniform(lo, length, n)))
            else:
                column = self._column(length, rng)
                n = column.size
                road.append(np.full(n, r))
                sigma0.append(column)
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

    def _column(self, length_m: float, rng: np.random.Generator) -> np.ndarray:
        """Start road coordinates of one road's fixed count of vehicles (``vehicles_per_road``), increasing.

        The authors' ns-3 script (``CutInMobilityModel::GetInitPosition``): count U{lo..hi}; the front vehicle
        U(0, 5) m before the adjusting area, each next one L_a / (count - 1) + U(-3, 3) m behind the previous, so the
        column spans about L_a upstream of the area; the main road's column starts L_ramp - L_a further back (their
        ``200 (1 / cos 15 deg - 1)``), so that both columns are equally far from P. Draws, per road: the count, the
        front offset, count jitters (the last unused, as in their loop), then the speeds as in the Poisson case."""
        lo, hi = self.cfg.vehicles_per_road
        n = int(rng.integers(lo, hi + 1))
        front_m = rng.uniform(0.0, 5.0) + (self._ramp_len - length_m)
        jitter_m = rng.uniform(-3.0, 3.0, n)
        spacing_m = self.cfg.geometry.adjusting_length_m / (n - 1) if n > 1 else 0.0
        behind_m = front_m + np.concatenate([[0.0], np.cumsum(spacing_m + jitter_m[:-1])])
        return np.sort(-behind_m)

    def _init_interferers(self, rng: np.random.Generator) -> None:
        cfg, g = self.cfg, self.cfg.geometry
        if cfg.interferer_box_m is None:
            x0, x1 = cfg.area_start_x_m - cfg.box_margin_m, -g.merging_length_m + cfg.box_margin_m
            y0 = -g.lane_width_m - self._ramp_len * self._sin - cfg.box_margin_m
            y1 = cfg.box_margin_m
            self.box = (x0, x1, y0, y1)
        else:
            self.box = tuple(float(v) for v in cfg.interferer_box_m)
        self._interferers = RandomDirection(
            cfg.interferers,
            self.box,
            (cfg.interferer_speed_min_mps, cfg.interferer_speed_max_mps),
            cfg.interferer_turn_mean_s,
            cfg.duration_s + 1.0,
            rng,
            pause_s=cfg.interferer_pause_s,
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

    def on_air(self, ms: np.ndarray) -> np.ndarray:
        """Mask (len(ms), n_scenario) of vehicles on the air: from ``lead_in_m`` before the area until P."""
        s = self.sigma_m(ms)
        return (s >= -self.cfg.lead_in_m) & (s < self.length_m[None, :])

    def transmitting(self, ms: int) -> np.ndarray:
        """Mask of scenario vehicles that are on the air at ``ms``."""
        return self.on_air(np.array([ms]))[0]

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
                h[:, is_scn] = np.where(self.road[scn] == 0, 0.0, self._ramp_heading_rad)[None, :]
                road[:, is_scn] = self.road[scn][None, :]
            if itf.size:
                ix, iy, ih = self.interferer_xy(subframes)
                x[:, ~is_scn], y[:, ~is_scn], h[:, ~is_scn] = ix[:, itf], iy[:, itf], ih[:, itf]
                v[:, ~is_scn] = 0.0  # unknown to nobody: interferers are not observed
            return VehicleStates(x, y, v, h, road)

        return states
