"""The scenario table: every merge controller on every road family, on the same held-out seeds.

Each cell is one :func:`~rampmerge.campaigns.evaluation.evaluate` into ``OUT/<family>/<controller>/``, ground truth,
safety net off, with the family's tables (:data:`rampmerge.families.FAMILIES`) over the embedded defaults. Within a
family every controller drives the same traffic (common random numbers), so the table pairs each controller with
CACC-TP seed by seed: the success share and the objective per vehicle. The shipped lateral policy was trained on the
paper's road only; its column ``success_vs_paper`` is its success rate on the family minus its own on the paper's
road (different roads and traffic, so a plain difference of rates, not a paired one): how far it carries over.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from rampmerge.campaigns.eval_table import LATERAL_POLICY, Controller, evaluate_cell
from rampmerge.families import FAMILIES
from rampmerge.figures import distinct_names
from rampmerge.sweep.paired import paired_difference

FIRST_SEED = 7_100_000
"""The families' held-out seeds start here (tuning seeds start at 2 000 000, the paper table's at 7 000 000)."""
FULL_SEEDS = 300
QUICK_SEEDS = 2

CONTROLLERS = (
    Controller("cacc-tp", "cacc-tp"),
    Controller("sumo-lc", "sumo-lc"),
    Controller("rl-lateral", "rl", LATERAL_POLICY),
)
NAMES = tuple(c.name for c in CONTROLLERS)
BASELINE = "cacc-tp"
"""Every row is paired against this controller on the same family and seeds."""
REFERENCE_FAMILY = "paper"
"""The family the shipped policy was trained on: ``success_vs_paper`` is against its rate here."""

TABLE_NAMES = ("eval_scenarios.csv", "eval_scenarios.md")


@dataclass(frozen=True)
class ScenarioTable:
    """The table of one invocation, written."""

    table: pd.DataFrame
    paths: tuple[Path, ...]
    failed: int
    """Seeds that failed, over every cell (left out of the cells' tables)."""


def families(text: str) -> list[str]:
    """The comma-separated families of ``--families``, each of :data:`FAMILIES` once."""
    return distinct_names("--families", text, tuple(FAMILIES))


def controllers(text: str) -> list[str]:
    """The comma-separated controllers of ``--only``, each of :data:`NAMES` once."""
    return distinct_names("--only", text, NAMES)


def family_config(family: str, row: Controller, policy: str):
    """The evaluation config of one cell: the family's tables over the defaults, the row's controller."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.evaluate import evaluation_config

    base = config_from_dict({name: dict(tables) for name, tables in FAMILIES[family].items()})
    return evaluation_config(base, row.controller, policy, None, row.shield)


def run_table(
    out: Path,
    seeds: Sequence[int],
    family_names: Sequence[str],
    only: Sequence[str] = NAMES,
    lateral_policy: str = LATERAL_POLICY,
    jobs: int = 2,
    quiet: bool = False,
    report: Callable[[str], None] = lambda line: None,
) -> ScenarioTable:
    """Every controller of ``only`` on every family of ``family_names`` on ``seeds``, into ``out``; the table
    written. ``report`` gets one line per cell."""
    from rampmerge.sim.outputs import write_csv

    out.mkdir(parents=True, exist_ok=True)
    results: dict[tuple[str, str], tuple[dict, pd.DataFrame, float]] = {}
    failed = 0
    for family in family_names:
        for row in CONTROLLERS:
            if row.name not in only:
                continue
            policy = lateral_policy if row.policy == LATERAL_POLICY else row.policy
            config = family_config(family, row, policy)
            folder = out / family / row.name
            meta = {"family": family, "controller": row.controller, "policy": policy, "first_seed": seeds[0]}
            done, wall_s = evaluate_cell(config, seeds, folder, meta, jobs, quiet, f"{family}/{row.name}", out)
            failed += len(done.failures)
            results[(family, row.name)] = (done.aggregate, done.episodes, wall_s)
            agg = done.aggregate
            report(f"{family} {row.name}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f} "
                   f"({wall_s:.0f} s)")  # fmt: skip
    table = pd.DataFrame([_row(family, name, results) for family, name in results])
    write_csv(out / TABLE_NAMES[0], table)
    n = len(seeds)
    head = f"Seeds {seeds[0]} .. {seeds[-1]} ({n}) on every family; ground truth, safety net off.\n\n"
    (out / TABLE_NAMES[1]).write_text(head + markdown(table))
    return ScenarioTable(table, tuple(out / name for name in TABLE_NAMES), failed)


def _row(family: str, name: str, results: dict[tuple[str, str], tuple[dict, pd.DataFrame, float]]) -> dict:
    """One cell's row: its rates with Wilson intervals, the objective, and its paired differences to the baseline
    on the same family and seeds."""
    agg, seeds, wall_s = results[(family, name)]
    row: dict[str, object] = {"family": family, "controller": name}
    for key in ("merging_vehicles", "objective_per_vehicle", "objective_per_vehicle_ci_half", "sumo_collisions"):
        row[key] = agg.get(key, math.nan)
    for outcome in ("success", "collision", "road_edge", "timeout"):
        for part in ("rate", "ci_low", "ci_high"):
            row[f"{outcome}_{part}"] = agg[f"{outcome}_{part}"]
    base = results.get((family, BASELINE))
    for key in ("success_share", "objective_per_vehicle"):
        mean, half, n = (math.nan, math.nan, 0) if base is None else paired_difference(seeds[key], base[1][key])
        row[f"{key}_diff_vs_cacc_tp"], row[f"{key}_diff_ci_half"], row["paired_seeds"] = mean, half, n
    paper = results.get((REFERENCE_FAMILY, name))
    row["success_vs_paper"] = math.nan if paper is None else agg["success_rate"] - paper[0]["success_rate"]
    row["wall_s"] = wall_s
    return row


def markdown(table: pd.DataFrame) -> str:
    """The table as markdown, one line per family and controller."""

    def rate(r: pd.Series, k: str) -> str:
        return f"{r[k + '_rate']:.4f} [{r[k + '_ci_low']:.4f}, {r[k + '_ci_high']:.4f}]"

    def pm(value: float, half: float, digits: int) -> str:
        if math.isnan(value):
            return "-"
        return f"{value:+.{digits}f} +- {half:.{digits}f}" if not math.isnan(half) else f"{value:+.{digits}f}"

    lines = [
        "| family | controller | vehicles | success [Wilson 95 %] | collision | road edge | timeout | "
        "objective / vehicle | success vs CACC-TP (paired) | objective vs CACC-TP (paired) | "
        "success vs paper road | wall |",
        "|" + "---|" * 12,
    ]
    for _, r in table.iterrows():
        lines.append(
            f"| {r['family']} | {r['controller']} | {int(r['merging_vehicles'])} | {rate(r, 'success')} | "
            f"{rate(r, 'collision')} | {rate(r, 'road_edge')} | {rate(r, 'timeout')} | "
            f"{r['objective_per_vehicle']:.1f} +- {r['objective_per_vehicle_ci_half']:.1f} | "
            f"{pm(r['success_share_diff_vs_cacc_tp'], r['success_share_diff_ci_half'], 4)} | "
            f"{pm(r['objective_per_vehicle_diff_vs_cacc_tp'], r['objective_per_vehicle_diff_ci_half'], 1)} | "
            f"{pm(r['success_vs_paper'], math.nan, 4)} | {r['wall_s']:.0f} s |"
        )
    return "\n".join(lines) + "\n"
