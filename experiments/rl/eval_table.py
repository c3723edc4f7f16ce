"""The evaluation table: every merge controller on the same held-out seeds, ground truth (issue 11).

CACC-TP, SUMO's own lane changing (sumo-lc), the full (a, delta) policy and the lateral policy, each alone,
behind the predictive shield and behind the backup-controller shield (issue 14; ``+backup-brake``: its prediction
lets the vehicles ahead brake at :data:`LEADER_DECEL_MPS2`), on the same seeds (common
random numbers: the same traffic for every controller).
Each controller is one ``rampmerge evaluate`` run on the shared sweep executor (crash isolation, resume,
progress; ``OUT/<controller>/``), with the evaluation's episode rule (an episode lasts until every merging
vehicle has finished, or 300 s: ``rampmerge.sim.evaluate``). The table (``eval_table.csv``, ``eval_table.md``):

* success / collision / road-edge / timeout rates over merging vehicles, Wilson 95% intervals;
* the objective per merging vehicle (t interval over seeds) and its shares (sum a^2, sum |jerk|, sum |yaw
  rate| per vehicle), the total per episode, and the paired difference of both against CACC-TP over the
  seeds (t interval of the per-seed differences);
* peak lateral acceleration and jerk (the largest over all episodes, and the 95th percentile of the
  per-episode peaks); the lateral offset from the lane centre and the heading at O, and the heading change
  right after the handover (mean, 95th percentile); shield interventions (vehicles, steps); wall time.

Full: seeds 7 000 000 .. 7 000 999 (``--seeds 1000``); quick (``--quick``): 5 seeds. Tune on seeds from
2 000 000, report on 7 000 000 (issue 11).

Under V2X (issue 14, ``--beliefs truth,v2x-enhanced,v2x-standard``): every controller also drives on what C-V2X
Mode 4 delivered (ESB-SPS subframe reading or SB-SPS, 20 interferers, ``sim.safety_net = false``, the default, so
that ground truth never caps a command), into ``OUT/<beliefs>/<controller>/``; the table gains a ``beliefs`` column
and, per controller, the paired difference of the success share and the objective per vehicle against the same
controller under ground truth on the same seeds (what stale beliefs cost it). ``make eval-table-v2x``: 300 seeds.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from rampmerge.errors import RampmergeError
from rampmerge.figures import distinct_names, fail, figure_parser

FIRST_SEED = 7_000_000
FULL_SEEDS = 1000
QUICK_SEEDS = 5
FULL_POLICY = "models/ppo_merge.npz"
LATERAL_POLICY = "models/ppo_merge_lateral.npz"
#: The backup shield's braking-leader prediction of the ``+backup-brake`` rows (merge.shield_leader_decel_mps2): as
#: hard as the backup itself brakes. Tuned on seeds 2 000 000 .. 059 with the full policy on ground truth (docs/rl.md).
LEADER_DECEL_MPS2 = 4.5
#: (name, merge.controller, policy, shield, merge.shield_leader_decel_mps2)
VARIANTS = (
    ("cacc-tp", "cacc-tp", "", "none", 0.0),
    ("sumo-lc", "sumo-lc", "", "none", 0.0),
    ("rl-full", "rl", FULL_POLICY, "none", 0.0),
    ("rl-full+shield", "rl", FULL_POLICY, "predictive", 0.0),
    ("rl-lateral", "rl", LATERAL_POLICY, "none", 0.0),
    ("rl-lateral+shield", "rl", LATERAL_POLICY, "predictive", 0.0),
    ("rl-full+backup", "rl", FULL_POLICY, "backup", 0.0),
    ("rl-lateral+backup", "rl", LATERAL_POLICY, "backup", 0.0),
    ("rl-full+backup-brake", "rl", FULL_POLICY, "backup", LEADER_DECEL_MPS2),
    ("rl-lateral+backup-brake", "rl", LATERAL_POLICY, "backup", LEADER_DECEL_MPS2),
)
BASELINE = "cacc-tp"
#: belief conditions: name -> (beliefs.mode, v2x.mac.scheme, beliefs.interferers); "truth" is the reference
BELIEFS = {
    "truth": ("perfect", None, 0),
    "v2x-enhanced": ("v2x", "enhanced", 20),
    "v2x-standard": ("v2x", "standard", 20),
}
TRUTH = "truth"


def belief_config(name: str):
    """The default experiment under one belief condition (:data:`BELIEFS`)."""
    from rampmerge.config import ExperimentConfig

    mode, scheme, interferers = BELIEFS[name]
    config = ExperimentConfig()
    beliefs = dataclasses.replace(config.beliefs, mode=mode, interferers=interferers)
    config = dataclasses.replace(config, beliefs=beliefs)
    if scheme is not None:
        v2x = dataclasses.replace(config.v2x, mac=dataclasses.replace(config.v2x.mac, scheme=scheme))
        config = dataclasses.replace(config, v2x=v2x)
    return config


WALL_NAME = "wall_s.txt"
"""Per controller folder: the wall time its seeds took, summed over the invocations that ran some (a rerun that
only resumes finished seeds reports the time they took, not the ~0 s of the rerun)."""


def accumulated_wall_s(folder: Path, this_run_s: float, skipped: int, total: int) -> float:
    path = folder / WALL_NAME
    before = float(path.read_text()) if path.is_file() and skipped else 0.0
    if skipped == total and path.is_file():
        return before
    wall_s = before + this_run_s
    path.write_text(f"{wall_s:.1f}\n")
    return wall_s


def per_seed(rows: list[dict]) -> pd.DataFrame:
    df = pd.DataFrame(rows).set_index("seed").sort_index()
    df["objective_per_vehicle"] = df["objective_total"] / df["merging_vehicles"].where(df["merging_vehicles"] > 0)
    df["success_share"] = df["success"] / df["merging_vehicles"].where(df["merging_vehicles"] > 0)
    return df


#: per-seed shares per merging vehicle: key -> the column of :func:`evaluate_seed`'s rows it divides
SHARE_COLUMNS = {"collision_share": "collision", "yaw_per_vehicle": "objective_sum_abs_yaw_rate"}


def share(seeds: pd.DataFrame, key: str) -> pd.Series:
    """A per-seed share of a :func:`per_seed` frame: its own ``success_share`` or ``objective_per_vehicle``, or a
    :data:`SHARE_COLUMNS` column per merging vehicle."""
    if key in ("success_share", "objective_per_vehicle"):
        return seeds[key]
    return seeds[SHARE_COLUMNS[key]] / seeds["merging_vehicles"].where(seeds["merging_vehicles"] > 0)


def evaluate_into(config, seeds: list[int], folder: Path, jobs: int, quiet: bool, meta: dict):
    """One ``rampmerge evaluate`` run on the shared executor into ``folder`` (resumable), its files written:
    ``(aggregate, per_seed frame)``; an interrupted run raises KeyboardInterrupt."""
    from rampmerge.sim.evaluate import aggregate, write_evaluation
    from rampmerge.sweep.evaluate import run_evaluation

    done = run_evaluation(config, seeds, folder, jobs=jobs, show_progress=not quiet)
    if done.interrupted:
        raise KeyboardInterrupt
    rows = list(done.rows)
    agg = aggregate(rows)
    write_evaluation(folder, rows, agg, meta)
    return agg, per_seed(rows)


def paired(a: pd.Series, b: pd.Series) -> tuple[float, float, int]:
    """Mean and 95% t half-width of a - b over the seeds both have (finite values)."""
    from rampmerge.stats import describe

    d = (a - b).dropna()
    if d.empty:
        return math.nan, math.nan, 0
    stats = describe(d.tolist())
    return float(stats["mean"]), float(stats["ci95_half_width"]), int(d.size)


def table_row(
    name: str,
    agg: dict[str, float],
    seeds: pd.DataFrame,
    base: pd.DataFrame | None,
    wall_s: float,
    beliefs: str = TRUTH,
    truth: pd.DataFrame | None = None,
) -> dict:
    row = {"controller": name, "beliefs": beliefs, **{k: agg[k] for k in agg}}
    peaks = seeds["max_abs_lateral_accel_mps2"].astype(float).dropna()
    jerks = seeds["max_abs_lateral_jerk_mps3"].astype(float).dropna()
    row["lateral_accel_peak_p95_mps2"] = float(np.percentile(peaks, 95)) if len(peaks) else math.nan
    row["lateral_jerk_peak_p95_mps3"] = float(np.percentile(jerks, 95)) if len(jerks) else math.nan
    for key, column in (("objective_per_vehicle", "objective_per_vehicle"), ("objective_total", "objective_total")):
        if base is None:
            mean, half, n = math.nan, math.nan, 0
        else:
            mean, half, n = paired(seeds[column], base[column])
        row[f"{key}_diff_vs_cacc_tp"], row[f"{key}_diff_ci_half"], row["paired_seeds"] = mean, half, n
    # what stale beliefs cost this controller: against itself under ground truth, paired over the seeds
    for key in ("success_share", "objective_per_vehicle"):
        if truth is None or beliefs == TRUTH:
            mean, half, n = math.nan, math.nan, 0
        else:
            mean, half, n = paired(seeds[key], truth[key])
        row[f"{key}_diff_vs_truth"], row[f"{key}_diff_vs_truth_ci_half"], row["paired_seeds_vs_truth"] = mean, half, n
    row["wall_s"] = wall_s
    return row


def markdown(table: pd.DataFrame) -> str:
    def rate(r: pd.Series, k: str) -> str:
        return f"{r[k + '_rate']:.4f} [{r[k + '_ci_low']:.4f}, {r[k + '_ci_high']:.4f}]"

    def pm(value: float, half: float, digits: int = 1) -> str:
        return f"{value:.{digits}f} +- {half:.{digits}f}" if not math.isnan(value) else "-"

    lines = [
        "| controller | beliefs | vehicles | success | collision | road edge | timeout | objective / vehicle | "
        "shares a^2 / jerk / yaw | vs CACC-TP / vehicle | total / episode | vs CACC-TP / episode | "
        "peak lat. accel (max, p95) | peak lat. jerk (max, p95) | \\|y\\| at O (mean, p95) | "
        "\\|Phi\\| at O p95 | heading jump after O (mean, p95) | shield vehicles / steps | "
        "success vs truth | objective / vehicle vs truth | wall |",
        "|" + "---|" * 21,
    ]
    for _, r in table.iterrows():
        lines.append(
            f"| {r['controller']} | {r['beliefs']} | {int(r['merging_vehicles'])} | {rate(r, 'success')} | "
            f"{rate(r, 'collision')} | "
            f"{rate(r, 'road_edge')} | {rate(r, 'timeout')} | "
            f"{pm(r['objective_per_vehicle'], r['objective_per_vehicle_ci_half'])} | "
            f"{r['objective_accel_sq_per_vehicle']:.1f} / {r['objective_abs_jerk_per_vehicle']:.1f} / "
            f"{r['objective_abs_yaw_rate_per_vehicle']:.2f} | "
            f"{pm(r['objective_per_vehicle_diff_vs_cacc_tp'], r['objective_per_vehicle_diff_ci_half'])} | "
            f"{r['objective_total_per_episode']:.0f} | "
            f"{pm(r['objective_total_diff_vs_cacc_tp'], r['objective_total_diff_ci_half'], 0)} | "
            f"{r['max_abs_lateral_accel_mps2']:.2f}, {r['lateral_accel_peak_p95_mps2']:.2f} m/s^2 | "
            f"{r['max_abs_lateral_jerk_mps3']:.1f}, {r['lateral_jerk_peak_p95_mps3']:.1f} m/s^3 | "
            f"{r['offset_at_o_mean_m']:.3f}, {r['offset_at_o_p95_m']:.3f} m | {r['heading_at_o_p95_deg']:.2f} deg | "
            f"{r['heading_jump_at_o_mean_deg']:.2f}, {r['heading_jump_at_o_p95_deg']:.2f} deg | "
            f"{int(r['shielded_vehicles'])} / {int(r['shielded_steps'])} | "
            f"{pm(r['success_share_diff_vs_truth'], r['success_share_diff_vs_truth_ci_half'], 4)} | "
            f"{pm(r['objective_per_vehicle_diff_vs_truth'], r['objective_per_vehicle_diff_vs_truth_ci_half'])} | "
            f"{r['wall_s']:.0f} s |"
        )
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", default="results/eval-table", help="output folder")
    parser.add_argument("--quick", action="store_true", help=f"{QUICK_SEEDS} seeds (CI)")
    parser.add_argument("--seeds", type=int, help=f"number of seeds (default {FULL_SEEDS}; quick {QUICK_SEEDS})")
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED, help=f"first seed (default {FIRST_SEED})")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--only", help="comma-separated controllers to run (default: all; the table holds those run)")
    parser.add_argument(
        "--lateral-policy",
        default=LATERAL_POLICY,
        help=f"policy file of the rl-lateral rows (default {LATERAL_POLICY}; e.g. "
        "models/ppo_merge_lateral_extended.npz, the extended-observation policy of the earlier tables)",
    )
    parser.add_argument(
        "--beliefs", default=TRUTH, help=f"comma-separated belief conditions (default {TRUTH}): {', '.join(BELIEFS)}"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    n = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else FULL_SEEDS)
    names = [v[0] for v in VARIANTS]
    only = names if not args.only else args.only.split(",")
    if n < 1:
        return fail(f"--seeds: {n} is invalid; allowed: >= 1")
    if args.jobs < 1:
        return fail(f"--jobs: {args.jobs} is invalid; allowed: >= 1")
    if not 0 <= args.first_seed < 2**40 - n:
        return fail(f"--first-seed: {args.first_seed} is invalid; allowed: 0 .. 2**40 - seeds (training seeds)")
    unknown = [name for name in only if name not in names]
    if unknown:
        return fail(f"--only: {','.join(unknown)} is invalid; allowed: {', '.join(names)}")
    from rampmerge.sim.evaluate import policy_digest

    try:  # before anything is written: a missing file has no digest, an unreadable one raises
        readable = policy_digest(args.lateral_policy) is not None
    except RampmergeError:
        readable = False
    if not readable:
        return fail(f"--lateral-policy: {args.lateral_policy} is invalid; allowed: a .npz policy exported by rampmerge")
    try:
        return run(args, n, only, distinct_names("--beliefs", args.beliefs, BELIEFS))
    except RampmergeError as exc:
        return fail(str(exc))


def run(args, n: int, only: list[str], conditions: list[str]) -> int:
    from rampmerge.sim.evaluate import aggregate, evaluation_config, write_evaluation
    from rampmerge.sweep.evaluate import run_evaluation

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    seeds = list(range(args.first_seed, args.first_seed + n))
    results: dict[tuple[str, str], tuple[dict, pd.DataFrame, float]] = {}
    failed = 0
    for beliefs in conditions:
        # ground truth keeps the folders it always had (OUT/<controller>), a V2X condition gets its own level
        where = out if beliefs == TRUTH else out / beliefs
        for name, controller, policy, shield, leader_decel in VARIANTS:
            if name not in only:
                continue
            policy = args.lateral_policy if policy == LATERAL_POLICY else policy
            config = evaluation_config(belief_config(beliefs), controller, policy, None, shield)
            if leader_decel:
                merge = dataclasses.replace(config.merge, shield_leader_decel_mps2=leader_decel)
                config = dataclasses.replace(config, merge=merge)
            start = time.perf_counter()
            done = run_evaluation(config, seeds, where / name, jobs=args.jobs, show_progress=not args.quiet)
            wall_s = accumulated_wall_s(where / name, time.perf_counter() - start, done.n_skipped, done.n_seeds)
            if done.interrupted:
                print(f"interrupted in {beliefs}/{name}; rerun to resume ({out})", file=sys.stderr)
                return 130
            failed += len(done.failures)
            rows = list(done.rows)
            agg = aggregate(rows)
            meta = {"controller": controller, "policy": policy, "shield": shield, "first_seed": args.first_seed,
                    "beliefs": beliefs, "shield_leader_decel_mps2": leader_decel}  # fmt: skip
            write_evaluation(where / name, rows, agg, meta)
            results[(beliefs, name)] = (agg, per_seed(rows), wall_s)
            print(f"{beliefs} {name}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f} "
                  f"({wall_s:.0f} s)")  # fmt: skip
    rows = []
    for (beliefs, name), (agg, seeds_df, wall_s) in results.items():
        base = results.get((beliefs, BASELINE), (None, None, 0.0))[1]
        truth = results.get((TRUTH, name), (None, None, 0.0))[1]
        rows.append(table_row(name, agg, seeds_df, base, wall_s, beliefs, truth))
    table = pd.DataFrame(rows)
    from rampmerge.sim.outputs import write_csv

    write_csv(out / "eval_table.csv", table)
    what = ", ".join(c if c == TRUTH else f"{c} ({BELIEFS[c][2]} interferers)" for c in conditions)
    (out / "eval_table.md").write_text(
        f"Seeds {args.first_seed} .. {args.first_seed + n - 1} ({n}); beliefs: {what}; safety net off.\n\n"
        + markdown(table)
    )
    print(f"wrote {out}/eval_table.csv, eval_table.md")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
