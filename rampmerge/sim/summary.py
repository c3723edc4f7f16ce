"""Per-run summary metrics computed from an episode's trajectories (pure: pandas in, dict out).

Definitions (documented in docs/reference.md too):
- emergency brake: a step whose deceleration exceeds the vehicle's comfortable ``decel`` (libsumo
  exposes no emergency-braking flag); counted as onsets per vehicle (a run of consecutive such steps is one).
- the paper's objective terms, over merging (ramp-origin) vehicles while they are in the merging area
  (P <= x <= O): sum of a^2 (m^2/s^4), sum of |da/dt| (m/s^3), sum of |dPhi/dt| (rad/s), each over steps;
  the paper writes signed differences, which would reward oscillation sign flips cancelling out, so we
  take absolute values as its stated intent (comfort) requires.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from rampmerge import detmath
from rampmerge.traffic_config import braking_hard

SUMMARY_COLUMNS = (
    "seed",
    "config_hash",
    "n_vehicles",
    "n_merging_vehicles",
    "merges",
    "collisions",
    "emergency_brakes",
    "mean_speed_mps",
    "mainline_mean_speed_mps",
    "throughput_veh_per_h",
    "min_time_gap_s",
    "min_ttc_s",
    "objective_sum_accel_sq",
    "objective_sum_abs_jerk",
    "objective_sum_abs_yaw_rate",
    "objective_total",
    "fuel_g",
    "co2_g",
    "vehicle_steps",
    "commanded_vehicle_steps",
    "not_inserted",
)


def emergency_brake_onsets(traj: pd.DataFrame, decel_mps2: float) -> pd.DataFrame:
    """Rows where a vehicle starts braking harder than ``decel_mps2`` (the previous step did not)."""
    hard = braking_hard(traj["accel_mps2"], decel_mps2)
    previous = hard.groupby(traj["vehicle_id"], sort=False).shift(1, fill_value=False)
    return traj[hard & ~previous]


def objective_terms(traj: pd.DataFrame, x_p_m: float, step_s: float) -> dict[str, float]:
    """The paper's objective terms over ramp-origin vehicles inside the merging area."""
    merging = traj[_in_merging_area(traj, x_p_m)]
    sum_a2 = float((merging["accel_mps2"] ** 2).sum())
    grouped = merging.groupby("vehicle_id", sort=False)
    jerk = grouped["accel_mps2"].diff().abs() / step_s
    heading = grouped["heading_rad"].diff()
    yaw_rate = np.abs(detmath.atan2(detmath.sin(heading), detmath.cos(heading))) / step_s
    terms = {
        "objective_sum_accel_sq": sum_a2,
        "objective_sum_abs_jerk": float(jerk.sum()),
        "objective_sum_abs_yaw_rate": float(np.nansum(yaw_rate)),
    }
    terms["objective_total"] = sum(terms.values())
    return terms


def throughput_veh_per_h(traj: pd.DataFrame, step_s: float) -> float:
    """Vehicles passing point O (x = 0, the end of the merging area) per hour of the observed window."""
    if traj.empty:
        return float("nan")
    ordered = traj.sort_values(["vehicle_id", "time_s"], kind="stable")
    before = ordered.groupby("vehicle_id", sort=False)["x_m"].shift(1)
    crossings = int(((before < 0.0) & (ordered["x_m"] >= 0.0)).sum())
    span_s = traj["time_s"].max() - traj["time_s"].min() + step_s
    return crossings / span_s * 3600.0


def same_lane_gaps(traj: pd.DataFrame, length_m: float) -> pd.DataFrame:
    """Per vehicle-step: the true bumper-to-bumper gap (m) to the next vehicle ahead on the same lane, and
    that leader's speed. Ground truth, unlike the believed ``gap_m`` column (which may point to a virtual
    leader on the other road); rows without a same-lane leader are dropped."""
    ordered = traj.sort_values(["time_s", "lane_id", "projected_m"], kind="stable")
    grouped = ordered.groupby(["time_s", "lane_id"], sort=False)
    ahead_pos = grouped["projected_m"].shift(-1)
    ahead_speed = grouped["speed_mps"].shift(-1)
    out = pd.DataFrame(
        {
            "speed_mps": ordered["speed_mps"],
            "true_gap_m": ahead_pos - length_m - ordered["projected_m"],
            "leader_speed_mps": ahead_speed,
        }
    )
    return out.dropna()


def min_time_gap_s(gaps: pd.DataFrame) -> float:
    """Smallest true time gap (gap / own speed) to a same-lane leader, over steps with speed > 1 m/s."""
    moving = gaps[gaps["speed_mps"] > 1.0]
    return float((moving["true_gap_m"] / moving["speed_mps"]).min()) if len(moving) else float("nan")


def min_time_to_collision_s(gaps: pd.DataFrame) -> float:
    """Smallest time-to-collision gap / (v - v_leader) over steps closing in on a same-lane leader."""
    closing = gaps[gaps["speed_mps"] > gaps["leader_speed_mps"] + 1e-9]
    if closing.empty:
        return float("nan")
    return float((closing["true_gap_m"].clip(lower=0.0) / (closing["speed_mps"] - closing["leader_speed_mps"])).min())


class TrajectoryStats:
    """What :func:`summarize` needs of a trajectory table, taken chunk by chunk (:meth:`add`), so a long run's
    summary needs no table in memory and has the same bits as one made from the whole table.

    Chunks are consecutive row ranges of the table that end at a step's end (a step's rows in one chunk). Counts,
    minima and maxima decompose over chunks; the first row of a vehicle in a chunk takes the state its previous
    row left (harsh braking, the x before a crossing). Sums and means depend on numpy's summation order, so the
    few columns they read are kept as float64 arrays (the windowed speeds, fuel and CO2: 25 bytes per vehicle-step)
    and the objective's rows (ramp vehicles inside the merging area) as a small table; both are summed once.
    """

    def __init__(self, *, decel_mps2: float, length_m: float, x_p_m: float, step_s: float, since_s: float = 0.0):
        self._decel_mps2, self._length_m, self._x_p_m, self._step_s = decel_mps2, length_m, x_p_m, step_s
        self._since_s = since_s
        self.vehicle_steps = 0
        self._ids: set[str] = set()
        self._merging_ids: set[str] = set()
        self._merged: set[str] = set()
        self._last_hard: dict[str, bool] = {}  # per vehicle: its last windowed step braked harder than decel
        self._last_x_m: dict[str, float] = {}  # per vehicle: its last windowed x
        self._brake_onsets = 0
        self._crossings = 0
        self._t_min_s = self._t_max_s = float("nan")
        self._min_time_gap_s = self._min_ttc_s = float("nan")
        self._speeds: list[np.ndarray] = []
        self._main: list[np.ndarray] = []
        self._fuel: list[np.ndarray] = []
        self._co2: list[np.ndarray] = []
        self._merging: list[pd.DataFrame] = []

    def add(self, chunk: pd.DataFrame) -> TrajectoryStats:
        """Take the next rows of the table (TRAJECTORY_COLUMNS); returns self."""
        self.vehicle_steps += len(chunk)
        ramp = chunk["origin"] == "ramp"
        self._ids.update(chunk["vehicle_id"].unique())
        self._merging_ids.update(chunk.loc[ramp, "vehicle_id"].unique())
        self._merged.update(chunk.loc[ramp & (chunk["road"] == "MAIN"), "vehicle_id"].unique())
        window = chunk[chunk["time_s"] >= self._since_s - 1e-9]
        if window.empty:
            return self
        vid = window["vehicle_id"]
        first = (~vid.duplicated()).to_numpy()
        last = (~vid.duplicated(keep="last")).to_numpy()
        first_ids, last_ids = vid.to_numpy()[first], vid.to_numpy()[last]
        hard = braking_hard(window["accel_mps2"], self._decel_mps2).to_numpy()
        previous = (
            pd.Series(hard, index=window.index)
            .groupby(vid, sort=False)
            .shift(1, fill_value=False)
            .to_numpy(dtype=bool, copy=True)
        )
        previous[first] = [self._last_hard.get(v, False) for v in first_ids]
        self._brake_onsets += int((hard & ~previous).sum())
        self._last_hard.update(zip(last_ids, hard[last], strict=True))
        x = window["x_m"]
        before = x.groupby(vid, sort=False).shift(1).to_numpy(dtype=np.float64, copy=True)
        before[first] = [self._last_x_m.get(v, float("nan")) for v in first_ids]
        self._crossings += int(((before < 0.0) & (x.to_numpy() >= 0.0)).sum())
        self._last_x_m.update(zip(last_ids, x.to_numpy()[last], strict=True))
        times = window["time_s"]
        self._t_min_s = _nanmin(self._t_min_s, float(times.min()))
        self._t_max_s = _nanmax(self._t_max_s, float(times.max()))
        gaps = same_lane_gaps(window, self._length_m)
        self._min_time_gap_s = _nanmin(self._min_time_gap_s, min_time_gap_s(gaps))
        self._min_ttc_s = _nanmin(self._min_ttc_s, min_time_to_collision_s(gaps))
        # copies: a chunk's table is dropped after this, its few needed columns stay
        self._speeds.append(window["speed_mps"].to_numpy(dtype=np.float64, copy=True))
        self._main.append((window["origin"] == "main").to_numpy())
        self._fuel.append(window["fuel_mg_per_s"].to_numpy(dtype=np.float64, copy=True))
        self._co2.append(window["co2_mg_per_s"].to_numpy(dtype=np.float64, copy=True))
        columns = ["vehicle_id", "origin", "x_m", "accel_mps2", "heading_rad"]
        self._merging.append(window.loc[_in_merging_area(window, self._x_p_m), columns])
        return self

    def row(
        self, *, seed: int, config_hash: str, n_collisions: int, commanded_vehicle_steps: int, not_inserted: int
    ) -> dict[str, object]:
        """The summary row (SUMMARY_COLUMNS) of every row added."""
        speed = pd.Series(_cat(self._speeds), dtype=np.float64)
        main = _cat(self._main).astype(bool)
        span_s = self._t_max_s - self._t_min_s + self._step_s
        row: dict[str, object] = {
            "seed": seed,
            "config_hash": config_hash,
            "n_vehicles": len(self._ids),
            "n_merging_vehicles": len(self._merging_ids),
            "merges": len(self._merged),
            "collisions": int(n_collisions),
            "emergency_brakes": self._brake_onsets,
            "mean_speed_mps": float(speed.mean()) if len(speed) else float("nan"),
            "mainline_mean_speed_mps": float(speed[main].mean()) if main.any() else float("nan"),
            "throughput_veh_per_h": self._crossings / span_s * 3600.0 if len(speed) else float("nan"),
            "min_time_gap_s": self._min_time_gap_s,
            "min_ttc_s": self._min_ttc_s,
        }
        merging = pd.concat(self._merging, ignore_index=True) if self._merging else _no_merging_rows()
        row.update(objective_terms(merging, self._x_p_m, self._step_s))
        # SUMO reports mg/s per step; integrate over the step and convert to grams.
        row["fuel_g"] = float(pd.Series(_cat(self._fuel), dtype=np.float64).sum() * self._step_s / 1000.0)
        row["co2_g"] = float(pd.Series(_cat(self._co2), dtype=np.float64).sum() * self._step_s / 1000.0)
        row["vehicle_steps"] = self.vehicle_steps
        row["commanded_vehicle_steps"] = int(commanded_vehicle_steps)
        row["not_inserted"] = int(not_inserted)
        return row


def _no_merging_rows() -> pd.DataFrame:
    text, number = pd.Series(dtype=object), pd.Series(dtype=np.float64)
    return pd.DataFrame(
        {"vehicle_id": text, "origin": text, "x_m": number, "accel_mps2": number, "heading_rad": number}
    )


def _in_merging_area(traj: pd.DataFrame, x_p_m: float) -> pd.Series:
    return (traj["origin"] == "ramp") & (traj["x_m"] >= x_p_m) & (traj["x_m"] <= 0.0)


def _nanmin(a: float, b: float) -> float:
    """The smaller of two values, NaN meaning none (as pandas' min skips NaN)."""
    if np.isnan(a):
        return b
    return a if np.isnan(b) or a <= b else b


def _nanmax(a: float, b: float) -> float:
    return -_nanmin(-a, -b)


def _cat(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts) if parts else np.zeros(0)


def summarize(
    traj: pd.DataFrame,
    *,
    seed: int,
    config_hash: str,
    n_collisions: int,
    decel_mps2: float,
    length_m: float,
    x_p_m: float,
    step_s: float,
    commanded_vehicle_steps: int,
    not_inserted: int,
    since_s: float = 0.0,
) -> dict[str, object]:
    """One summary row. ``since_s`` drops a warm-up (inflow mode) from every statistic but the counts of vehicles."""
    stats = TrajectoryStats(decel_mps2=decel_mps2, length_m=length_m, x_p_m=x_p_m, step_s=step_s, since_s=since_s)
    return stats.add(traj).row(
        seed=seed,
        config_hash=config_hash,
        n_collisions=n_collisions,
        commanded_vehicle_steps=commanded_vehicle_steps,
        not_inserted=not_inserted,
    )
