"""``rampmerge evaluate``: a merge controller over N held-out seeds (numpy policy, no torch).

Seeds are ``first_seed + i`` (default first seed 1_000_000); training episodes use root seeds >= 2**40
(:mod:`rampmerge.envs.workers`), so the two sets are disjoint. Every episode is the loop as
``rampmerge run`` runs it (``merge.on_violation = "continue"``: a violating vehicle keeps driving and counts
as a failure). Per merging vehicle the outcome is the first of: a Hard-C violation (``collision`` by SAT,
``road_edge``), ``success`` (rear axle reached O without a violation), or ``timeout`` (still before O at the
episode's end). Rates are over all merging vehicles of all seeds, with Wilson 95% intervals; the paper's
objective (sum a^2 + sum |da/dt| + sum |dPhi/dt| over ramp vehicles in the merging area) is reported per
merging vehicle with a t-based 95% interval over seeds. SUMO's own collisions are counted beside.

An evaluation episode lasts until every merging vehicle has finished (reached O, or, under SUMO's own lane
changing, merged or collided) plus ``AFTER_LAST_S`` (the heading change after the last handover), or until
``EPISODE_LIMIT_S`` = 300 s of simulated time: about 12 times the free-flow travel time of the last ramp vehicle
of a full platoon (375 m from the start of its adjusting area to O at 15 m/s: 25 s), so a ``timeout`` means a
vehicle that could not merge, not an episode that was too short (``sim.duration_s`` of 40 s cut off the last
ramp vehicles at 7-8 vehicles per road before). ``sim.duration_s`` above the limit is kept.

Under ``merge.controller = "sumo-lc"`` no vehicle is taken over and the Hard-C check does not run; a ramp
vehicle's outcome is then ``collision`` if SUMO reports a collision involving it before it is on the main road,
else ``success`` once it is on the main road, else ``timeout``; on a taper, ``road_edge`` when its body leaves the
drivable area in the merge zone (SUMO keeps vehicles on lanes, but a taper narrows in the drivable area only).

At O (the first trajectory row whose rear axle has x >= 0) every vehicle that got there gives its lateral offset
from the nearest lane centre (rear axle), its heading, and the heading change over the next step, right after
the handover (SUMO then drives it again: the jump falls outside the objective's merging-area window).

The seeds run on the sweep executor (:mod:`rampmerge.sweep.evaluate`) as the ``evaluate`` runner below: one
run per seed, whose summary is the row of :func:`evaluate_seed`.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from rampmerge.config import ExperimentConfig

FIRST_EVAL_SEED = 1_000_000
EPISODE_LIMIT_S = 300.0
"""An evaluation episode's simulated-time limit (s): far beyond the free-flow travel time (module docstring)."""
AFTER_LAST_S = 1.0
"""Simulated time after the last merging vehicle finished (s): its heading change after the handover."""


def evaluation_config(
    config: ExperimentConfig, controller: str, policy: str, beliefs: str | None, shield: str | None = None
) -> ExperimentConfig:
    merge = dataclasses.replace(config.merge, controller=controller, policy=policy, on_violation="continue")
    if shield is not None:
        merge = dataclasses.replace(merge, shield=shield)
    sim = dataclasses.replace(config.sim, duration_s=max(config.sim.duration_s, EPISODE_LIMIT_S))
    cfg = dataclasses.replace(config, merge=merge, sim=sim)
    if beliefs is not None:
        cfg = dataclasses.replace(cfg, beliefs=dataclasses.replace(cfg.beliefs, mode=beliefs))
    return cfg


def _ramp_finished(ep) -> bool:
    """Every inserted ramp vehicle has an outcome: taken over and finished, or (sumo-lc) merged or collided."""
    n_ramp = sum(spec.origin == "ramp" for spec in ep.specs) - ep.result.not_inserted
    if ep.referee is not None:
        return len(ep.referee.outcomes) >= n_ramp
    done = set(_lane_change_outcomes(ep.result.events, ep.origin_of, final=False))
    return len(done) >= n_ramp


def _lane_change_outcomes(events: list[tuple], origin_of: dict[str, str], final: bool = True) -> dict[str, str]:
    """Per ramp vehicle under SUMO's own lane changing: "collision" (a SUMO collision involving it before it
    was on the main road), "success" (on the main road), "timeout" (neither, ``final`` only)."""
    outcomes: dict[str, str] = {}
    for _, event, vid, other, _detail in events:
        if event == "collision":
            for v in (vid, other):
                if origin_of.get(v) == "ramp" and not outcomes.get(v):
                    outcomes[v] = "collision"
        elif event == "merge" and not outcomes.get(vid):
            outcomes[vid] = "success"
        elif final and event == "insertion" and origin_of.get(vid) == "ramp":
            outcomes.setdefault(vid, "")
    return {v: (o or "timeout") for v, o in outcomes.items()}


def _off_the_taper(config: ExperimentConfig, rows: list[tuple], outcomes: dict[str, str]) -> dict[str, str]:
    """SUMO's own lane changing judged on the drivable area: a ramp vehicle whose body leaves it while it drives
    the merge zone is a ``road_edge`` (unless it collided). SUMO keeps a vehicle inside its lane, and its lanes have
    one width, so this can only happen on a taper (``geometry.layout = "taper"``), whose lane narrows in the
    drivable area and not in SUMO: a vehicle that is still in the taper where it has become too narrow for it."""
    from rampmerge.control import collision
    from rampmerge.nets.geometry import MERGE_ZONE
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS

    if config.geometry.layout != "taper":
        return outcomes
    col = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}
    zone = f"{MERGE_ZONE}_"
    mine = [r for r in rows if r[col["origin"]] == "ramp" and str(r[col["lane_id"]]).startswith(zone)]
    if not mine:
        return outcomes
    x, y, phi = (np.array([r[col[k]] for r in mine], dtype=float) for k in ("x_m", "y_m", "heading_rad"))
    corners = collision.boxes_from_front_bumper(x, y, phi, config.vehicle.length_m, config.vehicle.width_m)
    road = collision.RoadArea(config.geometry, config.merge.ramp_tail_m)
    off = collision.road_edge_violation(corners, road, config.merge.road_edge_check)
    judged = dict(outcomes)
    for row, violated in zip(mine, off, strict=True):
        vid = row[col["vehicle_id"]]
        if violated and judged.get(vid) != "collision":
            judged[vid] = "road_edge"
    return judged


def run_until_merged(config: ExperimentConfig, seed: int):
    """The loop of :func:`rampmerge.sim.loop.run_episode`, ended ``AFTER_LAST_S`` after every merging vehicle has
    finished, or at ``sim.duration_s`` (see the module docstring)."""
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import Episode, resolve_net

    tail_steps = round(AFTER_LAST_S / config.sim.step_length_s)
    stop_at = None
    with Episode(config, split_seed(seed), resolve_net(config)) as ep:
        while ep.advance():
            ep.actuate()
            if stop_at is None and _ramp_finished(ep):
                stop_at = ep.k + tail_steps
            if stop_at is not None and ep.k >= stop_at:
                break
    return ep, ep.finish()


def at_o(config: ExperimentConfig, rows: list[tuple]) -> list[tuple[float, float, float]]:
    """Per ramp vehicle that reached O: (|offset from the nearest lane centre| m, |heading| deg, |heading change
    over the next step| deg), from the trajectory rows (front bumpers in the paper frame; the rear axle is used)."""
    from rampmerge.control.bicycle import rear_axle_from_front_bumper
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS

    col = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}
    lane_w = config.geometry.lane_width_m
    by_vehicle: dict[str, list[tuple]] = {}
    for row in rows:
        if row[col["origin"]] == "ramp":
            by_vehicle.setdefault(row[col["vehicle_id"]], []).append(row)
    out = []
    for track in by_vehicle.values():
        x, y, phi = (np.array([r[col[k]] for r in track], dtype=float) for k in ("x_m", "y_m", "heading_rad"))
        xr, yr = rear_axle_from_front_bumper(x, y, phi, config.vehicle.length_m, config.merge.wheelbase_m)
        reached = np.nonzero(xr >= 0.0)[0]
        if reached.size == 0:
            continue
        k = int(reached[0])
        offset = abs(yr[k] - lane_w * round(yr[k] / lane_w))
        jump = abs(phi[k + 1] - phi[k]) if k + 1 < len(phi) else math.nan
        out.append((float(offset), math.degrees(abs(phi[k])), math.degrees(jump)))
    return out


def _joined(values: list[float]) -> str:
    return ";".join(f"{v:.5g}" for v in values if not math.isnan(v))


def evaluate_seed(config: ExperimentConfig, seed: int) -> dict[str, object]:
    """One episode (:func:`run_until_merged`): its summary row (see rampmerge.sim.runner) plus per-vehicle
    outcome counts and what happened at O (``o_*``: ";"-joined values per vehicle that reached O)."""
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS
    from rampmerge.sim.outputs import table
    from rampmerge.sim.referee import outcome_counts
    from rampmerge.sim.runner import summary_of

    ep, result = run_until_merged(config, seed)
    traj = table(result.trajectory_rows, TRAJECTORY_COLUMNS)
    summary = summary_of(config, seed, result, traj)
    if ep.referee is not None:
        outcomes = result.merge_outcomes
    else:
        outcomes = _lane_change_outcomes(result.events, ep.origin_of)
        outcomes = _off_the_taper(config, result.trajectory_rows, outcomes)
    counts = outcome_counts(outcomes)
    o = at_o(config, result.trajectory_rows)
    return {
        "seed": seed,
        "merging_vehicles": len(outcomes),
        **counts,
        "sumo_collisions": summary["collisions"],
        "objective_total": summary["objective_total"],
        "objective_sum_accel_sq": summary["objective_sum_accel_sq"],
        "objective_sum_abs_jerk": summary["objective_sum_abs_jerk"],
        "objective_sum_abs_yaw_rate": summary["objective_sum_abs_yaw_rate"],
        "fuel_g": summary["fuel_g"],
        "co2_g": summary["co2_g"],
        "max_abs_lateral_accel_mps2": result.max_abs_lateral_accel_mps2,
        "max_abs_lateral_jerk_mps3": result.max_abs_lateral_jerk_mps3,
        "shielded_vehicles": sum(n > 0 for n in result.merge_shielded_steps.values()),
        "shielded_steps": sum(result.merge_shielded_steps.values()),
        "backup_unsafe_steps": sum(result.merge_backup_unsafe_steps.values()),
        "episode_s": round((ep.k + 1) * config.sim.step_length_s, 6),
        "o_abs_offset_m": _joined([v[0] for v in o]),
        "o_abs_heading_deg": _joined([v[1] for v in o]),
        "o_heading_jump_deg": _joined([v[2] for v in o]),
    }


# -- the ``evaluate`` sweep runner: one seed per run, so ``rampmerge evaluate`` runs on the sweep executor
# (crash isolation, per-run timeout, resume, progress); rampmerge.sweep.evaluate expands the seeds.
RUN_KEYS = ("experiment", "policy_sha256")


def policy_digest(path: str) -> str | None:
    """sha256 over the arrays of an exported policy (names, dtypes, shapes, bytes), or None without one (``""``).

    The file is found as the episode finds it and checked as it loads it: a missing or unusable one is a
    :class:`ConfigError` here, at planning in the parent, not one failed run per seed.

    Part of every run's identity, so a re-exported or retrained policy at the same path is not taken for
    finished results. The arrays, not the file bytes: ``np.savez`` stamps the zip entries with the export
    time, and a checkpoint exported again must resume.
    """
    import hashlib

    import numpy as np

    from rampmerge.control.policy_numpy import EXPORTED, NumpyPolicy
    from rampmerge.errors import ConfigError
    from rampmerge.sim.wiring import resolve_policy_path

    if not path:
        return None
    found = resolve_policy_path(path)  # where the episode will look for it
    if not found.is_file():
        raise ConfigError("merge.policy", path, f"{EXPORTED} (no such file)")
    NumpyPolicy.load(found)  # foreign, damaged or malformed: one line, in the parent, before any worker
    digest = hashlib.sha256()
    with np.load(found, allow_pickle=False) as data:
        for name in sorted(data.files):
            array = data[name]
            digest.update(f"{name}:{array.dtype.str}:{array.shape}:".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def validate_run(config: dict[str, object]) -> dict[str, object]:
    """``{"experiment": ExperimentConfig mapping}`` -> resolved, with the policy's digest added."""
    from rampmerge.config import config_from_dict
    from rampmerge.config_io import known_fields
    from rampmerge.errors import ConfigError

    for key in config:
        if key not in RUN_KEYS:
            raise ConfigError(key, config[key], known_fields(key, RUN_KEYS))
    experiment = config.get("experiment", {})
    if not isinstance(experiment, dict):
        raise ConfigError("experiment", experiment, "a table (an ExperimentConfig)")
    resolved = config_from_dict(dict(experiment))
    digest = policy_digest(resolved.merge.policy)
    if "policy_sha256" in config and config["policy_sha256"] != digest:
        raise ConfigError("policy_sha256", config["policy_sha256"], f"the digest of merge.policy ({digest})")
    return {"experiment": resolved.to_dict(), "policy_sha256": digest}


def prepare_runs(configs: list[dict[str, object]]) -> None:
    """Build every distinct network once, in the parent, before parallel workers look for it."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.loop import resolve_nets

    resolve_nets(config_from_dict(dict(config["experiment"])) for config in configs)  # type: ignore[arg-type]


def run(config: dict[str, object], seed: int, out_dir: Path) -> dict[str, object]:
    """The runner: :func:`evaluate_seed` of one seed (writes no files of its own)."""
    from rampmerge.config import config_from_dict

    return evaluate_seed(config_from_dict(dict(config["experiment"])), seed)  # type: ignore[arg-type]


def aggregate(rows: list[dict[str, object]]) -> dict[str, float]:
    """Rates with Wilson 95% CIs over all merging vehicles; objective per vehicle with a t-based 95% CI, its shares
    and the total per episode; the offset, heading and heading change at O over the vehicles that reached it
    (mean, 95th percentile)."""
    from rampmerge.stats import describe, wilson

    n = int(sum(r["merging_vehicles"] for r in rows))
    out: dict[str, float] = {"episodes": float(len(rows)), "merging_vehicles": float(n)}
    for key in ("success", "collision", "road_edge", "timeout"):
        k = int(sum(r[key] for r in rows))
        lo, hi = wilson(k, n)
        out[f"{key}_rate"] = k / n if n else float("nan")
        out[f"{key}_ci_low"], out[f"{key}_ci_high"] = lo, hi
    out["sumo_collisions"] = float(sum(r["sumo_collisions"] for r in rows))
    out["shielded_vehicles"] = float(sum(r["shielded_vehicles"] for r in rows))
    out["shielded_steps"] = float(sum(r.get("shielded_steps", 0) for r in rows))
    out["backup_unsafe_steps"] = float(sum(r.get("backup_unsafe_steps", 0) for r in rows))
    with_vehicles = [r for r in rows if r["merging_vehicles"]]
    per_vehicle = np.array([r["objective_total"] / r["merging_vehicles"] for r in with_vehicles])
    out["objective_per_vehicle"] = float(per_vehicle.mean()) if per_vehicle.size else float("nan")
    out["objective_per_vehicle_ci_half"] = describe(per_vehicle.tolist())["ci95_half_width"]
    for share in ("accel_sq", "abs_jerk", "abs_yaw_rate"):
        values = [r[f"objective_sum_{share}"] / r["merging_vehicles"] for r in with_vehicles]
        out[f"objective_{share}_per_vehicle"] = float(np.mean(values)) if values else float("nan")
    totals = np.array([r["objective_total"] for r in rows], dtype=float)
    out["objective_total_per_episode"] = float(totals.mean()) if totals.size else float("nan")
    for key, name in (
        ("o_abs_offset_m", "offset_at_o"),
        ("o_abs_heading_deg", "heading_at_o"),
        ("o_heading_jump_deg", "heading_jump_at_o"),
    ):
        values = np.array([float(v) for r in rows for v in str(r.get(key, "") or "").split(";") if v != ""])
        unit = "m" if key.endswith("_m") else "deg"
        out[f"{name}_mean_{unit}"] = float(values.mean()) if values.size else float("nan")
        out[f"{name}_p95_{unit}"] = float(np.percentile(values, 95)) if values.size else float("nan")
    out["episode_s_max"] = float(max((r.get("episode_s", math.nan) for r in rows), default=math.nan))
    for key in ("max_abs_lateral_accel_mps2", "max_abs_lateral_jerk_mps3"):
        peaks = [r[key] for r in rows if not math.isnan(r[key])]
        out[key] = float(max(peaks)) if peaks else float("nan")
    out["fuel_g_per_episode"] = float(np.mean([r["fuel_g"] for r in rows]))
    out["co2_g_per_episode"] = float(np.mean([r["co2_g"] for r in rows]))
    return out


def write_evaluation(out_dir: Path, rows: list[dict[str, object]], agg: dict[str, float], meta: dict) -> None:
    """Each table atomically; ``evaluation.csv`` (the marker of a finished evaluation) is removed first and
    written last, so a kill in between leaves the episodes without it (incomplete), never beside an old one."""
    import pandas as pd

    from rampmerge.sim.outputs import write_csv

    (out_dir / "evaluation.csv").unlink(missing_ok=True)
    write_csv(out_dir / "evaluation_episodes.csv", pd.DataFrame(rows))
    write_csv(out_dir / "evaluation.csv", pd.DataFrame([{**meta, **agg}]))
