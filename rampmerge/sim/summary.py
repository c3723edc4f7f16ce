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
    hard = traj["accel_mps2"] < -(decel_mps2 + 1e-6)
    previous = hard.groupby(traj["vehicle_id"], sort=False).shift(1, fill_value=False)
    return traj[hard & ~previous]


def objective_terms(traj: pd.DataFrame, x_p_m: float, step_s: float) -> dict[str, float]:
    """The paper's objective terms over ramp-origin vehicles inside the merging area."""
    merging = traj[(traj["origin"] == "ramp") & (traj["x_m"] >= x_p_m) & (traj["x_m"] <= 0.0)]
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
    window = traj[traj["time_s"] >= since_s - 1e-9]
    ids = traj["vehicle_id"].unique()
    merging_ids = traj.loc[traj["origin"] == "ramp", "vehicle_id"].unique()
    merged = traj[(traj["origin"] == "ramp") & (traj["road"] == "MAIN")]["vehicle_id"].nunique()
    row: dict[str, object] = {
        "seed": seed,
        "config_hash": config_hash,
        "n_vehicles": len(ids),
        "n_merging_vehicles": len(merging_ids),
        "merges": int(merged),
        "collisions": int(n_collisions),
        "emergency_brakes": len(emergency_brake_onsets(window, decel_mps2)),
        "mean_speed_mps": float(window["speed_mps"].mean()) if len(window) else float("nan"),
        "mainline_mean_speed_mps": float(window.loc[window["origin"] == "main", "speed_mps"].mean())
        if (window["origin"] == "main").any()
        else float("nan"),
        "throughput_veh_per_h": throughput_veh_per_h(window, step_s),
    }
    gaps = same_lane_gaps(window, length_m)
    row["min_time_gap_s"] = min_time_gap_s(gaps)
    row["min_ttc_s"] = min_time_to_collision_s(gaps)
    row.update(objective_terms(window, x_p_m, step_s))
    # SUMO reports mg/s per step; integrate over the step and convert to grams.
    row["fuel_g"] = float(window["fuel_mg_per_s"].sum() * step_s / 1000.0)
    row["co2_g"] = float(window["co2_mg_per_s"].sum() * step_s / 1000.0)
    row["vehicle_steps"] = len(traj)
    row["commanded_vehicle_steps"] = int(commanded_vehicle_steps)
    row["not_inserted"] = int(not_inserted)
    return row
