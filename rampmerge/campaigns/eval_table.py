"""The evaluation table: every merge controller on the same held-out seeds, under one or more belief conditions.

Each row is one :func:`~rampmerge.campaigns.evaluation.evaluate` into ``OUT/<controller>/`` (ground truth) or
``OUT/<beliefs>/<controller>/`` (a V2X condition), on the same seeds for every controller (common random numbers:
the same traffic). The table (``eval_table.csv``, ``eval_table.md``) holds per row: the rates with Wilson
intervals, the objective per vehicle and its shares, the objective per vehicle and per episode against CACC-TP
paired over the seeds, the peak lateral acceleration and jerk (largest, p95 of the per-episode peaks), what
happened at O, the shield's interventions, under V2X the paired cost against the same controller under ground
truth (success share, objective per vehicle), and the wall time.
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from rampmerge.campaigns.conditions import BELIEFS, TRUTH, belief_config
from rampmerge.campaigns.evaluation import Evaluation, EvaluationInterrupted, evaluate
from rampmerge.figures import FigureError, distinct_names
from rampmerge.sweep.paired import paired_difference

if TYPE_CHECKING:
    from rampmerge.config import ExperimentConfig

FIRST_SEED = 7_000_000
"""The report's held-out seeds start here (tuning seeds start at 2 000 000)."""
FULL_SEEDS = 1000
QUICK_SEEDS = 5
FULL_POLICY = "models/ppo_merge.npz"
LATERAL_POLICY = "models/ppo_merge_lateral.npz"
LEADER_DECEL_MPS2 = 4.5
"""The backup shield's braking-leader prediction of the ``+backup-brake`` rows (merge.shield_leader_decel_mps2): as
hard as the backup itself brakes. Tuned on seeds 2 000 000 .. 059 with the full policy on ground truth (docs/rl.md)."""


@dataclass(frozen=True)
class Controller:
    """One row of the table: a merge controller, its policy file and its shield."""

    name: str
    controller: str
    """merge.controller"""
    policy: str = ""
    shield: str = "none"
    leader_decel_mps2: float = 0.0
    """merge.shield_leader_decel_mps2 (0: the shield's default prediction)."""


CONTROLLERS = (
    Controller("cacc-tp", "cacc-tp"),
    Controller("sumo-lc", "sumo-lc"),
    Controller("rl-full", "rl", FULL_POLICY),
    Controller("rl-full+shield", "rl", FULL_POLICY, "predictive"),
    Controller("rl-lateral", "rl", LATERAL_POLICY),
    Controller("rl-lateral+shield", "rl", LATERAL_POLICY, "predictive"),
    Controller("rl-full+backup", "rl", FULL_POLICY, "backup"),
    Controller("rl-lateral+backup", "rl", LATERAL_POLICY, "backup"),
    Controller("rl-full+backup-brake", "rl", FULL_POLICY, "backup", LEADER_DECEL_MPS2),
    Controller("rl-lateral+backup-brake", "rl", LATERAL_POLICY, "backup", LEADER_DECEL_MPS2),
)
NAMES = tuple(c.name for c in CONTROLLERS)
BASELINE = "cacc-tp"
"""Every row's objective is paired against this controller's under the same beliefs."""

WALL_NAME = "wall_s.txt"
"""Per controller folder: the wall time its seeds took, summed over the invocations that ran some (a rerun that
only resumes finished seeds reports the time they took, not the ~0 s of the rerun)."""


class TableInterrupted(KeyboardInterrupt):
    """Ctrl-C in one row's evaluation; its message names the row and the folder a rerun resumes."""


@dataclass(frozen=True)
class EvalTable:
    """The table of one invocation, written."""

    table: pd.DataFrame
    paths: tuple[Path, ...]
    failed: int
    """Seeds that failed, over every row (left out of the rows' tables)."""


def check_seed_arguments(seeds: int, first_seed: int, jobs: int) -> None:
    """A table's seeds and jobs, checked before anything is written (held-out seeds stay below the training seeds,
    2**40); a bad one is a :class:`FigureError` whose line names its flag."""
    if seeds < 1:
        raise FigureError(f"--seeds: {seeds} is invalid; allowed: >= 1")
    if jobs < 1:
        raise FigureError(f"--jobs: {jobs} is invalid; allowed: >= 1")
    if not 0 <= first_seed < 2**40 - seeds:
        raise FigureError(f"--first-seed: {first_seed} is invalid; allowed: 0 .. 2**40 - seeds (training seeds)")


def add_seed_arguments(parser: Any, out: str, quick: int, full: int, first_seed: int, per: str = "") -> None:
    """A table script's ``--out``, ``--quick``, ``--seeds``, ``--first-seed`` and ``--jobs`` (``per``: e.g. " per
    family")."""
    parser.add_argument("--out", default=out, help="output folder")
    parser.add_argument("--quick", action="store_true", help=f"{quick} seeds{per} (CI)")
    parser.add_argument("--seeds", type=int, help=f"number of seeds{per} (default {full}; quick {quick})")
    parser.add_argument("--first-seed", type=int, default=first_seed, help=f"first seed (default {first_seed})")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")


def check_arguments(seeds: int, first_seed: int, jobs: int, only: Sequence[str], lateral_policy: str) -> None:
    """The table's arguments, checked before anything is written; a bad one is a :class:`FigureError` whose line
    names its flag."""
    from rampmerge.errors import RampmergeError
    from rampmerge.sim.evaluate import policy_digest

    check_seed_arguments(seeds, first_seed, jobs)
    unknown = [name for name in only if name not in NAMES]
    if unknown:
        raise FigureError(f"--only: {','.join(unknown)} is invalid; allowed: {', '.join(NAMES)}")
    try:  # a missing file has no digest, an unreadable one raises
        readable = policy_digest(lateral_policy) is not None
    except RampmergeError:
        readable = False
    if not readable:
        raise FigureError(
            f"--lateral-policy: {lateral_policy} is invalid; allowed: a .npz policy exported by rampmerge"
        )


def conditions(text: str) -> list[str]:
    """The comma-separated belief conditions of ``--beliefs``, each of :data:`BELIEFS` once."""
    return distinct_names("--beliefs", text, BELIEFS)


def accumulated_wall_s(folder: Path, this_run_s: float, skipped: int, total: int) -> float:
    """The wall time of a row's seeds over every invocation (:data:`WALL_NAME`), this one's added and recorded."""
    path = folder / WALL_NAME
    before = float(path.read_text()) if path.is_file() and skipped else 0.0
    if skipped == total and path.is_file():
        return before
    wall_s = before + this_run_s
    path.write_text(f"{wall_s:.1f}\n")
    return wall_s


def evaluate_cell(
    config: ExperimentConfig,
    seeds: Sequence[int],
    folder: Path,
    meta: dict,
    jobs: int,
    quiet: bool,
    cell: str,
    out: Path,
) -> tuple[Evaluation, float]:
    """One cell of a table: its evaluation into ``folder`` (resumable) and its wall time over every invocation
    (:func:`accumulated_wall_s`); Ctrl-C is a :class:`TableInterrupted` naming the ``cell`` and the table's ``out``."""
    try:
        done = evaluate(config, seeds, folder, meta=meta, jobs=jobs, show_progress=not quiet)
    except EvaluationInterrupted as stop:
        accumulated_wall_s(folder, stop.wall_s, stop.run.n_skipped, stop.run.n_seeds)
        raise TableInterrupted(f"interrupted in {cell}; rerun to resume ({out})") from None
    return done, accumulated_wall_s(folder, done.wall_s, done.n_skipped, done.n_seeds)


def script_exit(make_table: Callable[[], Any], wrote: str) -> int:
    """A table script's end: run ``make_table``, print ``wrote`` and exit 0 (1 when some seeds failed); Ctrl-C is
    130 with the line that names where to resume, a bad input the one ``error:`` line and exit 2."""
    from rampmerge.errors import RampmergeError
    from rampmerge.figures import fail

    try:
        done = make_table()
    except TableInterrupted as stop:
        print(stop, file=sys.stderr)
        return 130
    except RampmergeError as exc:
        return fail(str(exc))
    print(wrote)
    return 1 if done.failed else 0


def run_table(
    out: Path,
    seeds: Sequence[int],
    only: Sequence[str],
    beliefs: Sequence[str],
    lateral_policy: str = LATERAL_POLICY,
    jobs: int = 2,
    quiet: bool = False,
    report: Callable[[str], None] = lambda line: None,
) -> EvalTable:
    """Every controller of ``only`` under every condition of ``beliefs`` on ``seeds``, into ``out``; the table
    written. ``lateral_policy`` replaces the rl-lateral rows' policy file; ``report`` gets one line per row."""
    from rampmerge.sim.evaluate import evaluation_config
    from rampmerge.sim.outputs import write_csv

    out.mkdir(parents=True, exist_ok=True)
    first = seeds[0]
    results: dict[tuple[str, str], tuple[dict, pd.DataFrame, float]] = {}
    failed = 0
    for condition in beliefs:
        # ground truth keeps the folders it always had (OUT/<controller>), a V2X condition gets its own level
        where = out if condition == TRUTH else out / condition
        for row in CONTROLLERS:
            if row.name not in only:
                continue
            policy = lateral_policy if row.policy == LATERAL_POLICY else row.policy
            config = evaluation_config(belief_config(condition), row.controller, policy, None, row.shield)
            if row.leader_decel_mps2:
                merge = dataclasses.replace(config.merge, shield_leader_decel_mps2=row.leader_decel_mps2)
                config = dataclasses.replace(config, merge=merge)
            folder = where / row.name
            meta = {"controller": row.controller, "policy": policy, "shield": row.shield, "first_seed": first,
                    "beliefs": condition, "shield_leader_decel_mps2": row.leader_decel_mps2}  # fmt: skip
            done, wall_s = evaluate_cell(config, seeds, folder, meta, jobs, quiet, f"{condition}/{row.name}", out)
            failed += len(done.failures)
            agg = done.aggregate
            results[(condition, row.name)] = (agg, done.episodes, wall_s)
            report(f"{condition} {row.name}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f} "
                   f"({wall_s:.0f} s)")  # fmt: skip
    rows = []
    for (condition, name), (agg, seeds_df, wall_s) in results.items():
        base = results.get((condition, BASELINE), (None, None, 0.0))[1]
        truth = results.get((TRUTH, name), (None, None, 0.0))[1]
        rows.append(table_row(name, agg, seeds_df, base, wall_s, condition, truth))
    table = pd.DataFrame(rows)
    write_csv(out / "eval_table.csv", table)
    what = ", ".join(c if c == TRUTH else f"{c} ({BELIEFS[c][2]} interferers)" for c in beliefs)
    n = len(seeds)
    (out / "eval_table.md").write_text(
        f"Seeds {first} .. {first + n - 1} ({n}); beliefs: {what}; safety net off.\n\n" + markdown(table)
    )
    return EvalTable(table, (out / "eval_table.csv", out / "eval_table.md"), failed)


def table_row(
    name: str,
    agg: dict[str, float],
    seeds: pd.DataFrame,
    base: pd.DataFrame | None,
    wall_s: float,
    beliefs: str = TRUTH,
    truth: pd.DataFrame | None = None,
) -> dict:
    """One row of the table from a controller's aggregate and per-seed table
    (:func:`~rampmerge.campaigns.evaluation.per_seed`), paired against the baseline's (``base``) and, under V2X,
    its own under ground truth (``truth``)."""
    row = {"controller": name, "beliefs": beliefs, **{k: agg[k] for k in agg}}
    peaks = seeds["max_abs_lateral_accel_mps2"].astype(float).dropna()
    jerks = seeds["max_abs_lateral_jerk_mps3"].astype(float).dropna()
    row["lateral_accel_peak_p95_mps2"] = float(np.percentile(peaks, 95)) if len(peaks) else math.nan
    row["lateral_jerk_peak_p95_mps3"] = float(np.percentile(jerks, 95)) if len(jerks) else math.nan
    for key in ("objective_per_vehicle", "objective_total"):
        mean, half, n = (math.nan, math.nan, 0) if base is None else paired_difference(seeds[key], base[key])
        row[f"{key}_diff_vs_cacc_tp"], row[f"{key}_diff_ci_half"], row["paired_seeds"] = mean, half, n
    # what stale beliefs cost this controller: against itself under ground truth, paired over the seeds
    for key in ("success_share", "objective_per_vehicle"):
        if truth is None or beliefs == TRUTH:
            mean, half, n = math.nan, math.nan, 0
        else:
            mean, half, n = paired_difference(seeds[key], truth[key])
        row[f"{key}_diff_vs_truth"], row[f"{key}_diff_vs_truth_ci_half"], row["paired_seeds_vs_truth"] = mean, half, n
    row["wall_s"] = wall_s
    return row


def markdown(table: pd.DataFrame) -> str:
    """The table as markdown, one line per row."""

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
