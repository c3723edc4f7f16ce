"""Training on V2X beliefs against its ground-truth twin: does a policy trained where it is evaluated do better
there?

For each policy kind (:data:`KINDS`), each training condition (:data:`CONDITIONS`) and each training seed, one
fine-tuning run starts from the shipped policy of that kind and trains its file's budget:

* ``truth``: ground truth (the twin);
* ``v2x-enhanced``: ESB-SPS (subframe reading) beliefs with 20 interferers, the evaluation's condition;
* ``mixture``: a per-episode draw of perfect / standard / enhanced beliefs with 0 / 20 / 40 interferers
  (:data:`rampmerge.envs.belief_mixture.PAPER_MIXTURE`).

Twins differ in the beliefs only: same start policy, seed (so the same episode seeds and traffic), budget and
reward. Each trained policy, and the shipped start policy, is then evaluated alone (no shield) under each
evaluation condition (:data:`~rampmerge.campaigns.conditions.BELIEFS`; :data:`EVAL_BELIEFS` by default) on the same
held-out seeds, into ``eval/<name>`` (the default condition) or ``eval-<beliefs>/<name>``.

Tables (:meth:`V2xTraining.tables`): ``policies.csv`` (one row per policy and evaluation condition: the rates
with Wilson intervals, the objective per vehicle, the training's median wall time per iteration and its last
training success), ``twins.csv`` (per kind, V2X condition and seed, and pooled over the seeds: V2X-trained minus
its ground-truth twin, success and collision shares paired over the evaluation seeds, and the cost of an
iteration against the twin's: the ratio of the medians, same invocation) and ``v2x_training.md``.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from rampmerge.campaigns.conditions import BELIEFS, TRUTH, belief_config
from rampmerge.campaigns.eval_table import FIRST_SEED
from rampmerge.campaigns.evaluation import share
from rampmerge.campaigns.training import EXPERIMENTS, EvaluationTarget, Results, TrainingRun, check_counts, shorten
from rampmerge.figures import distinct_names, seed_list
from rampmerge.sweep.paired import paired_difference

KINDS = {
    # the extended-observation lateral policy, the one shipped when this study was measured (finetune_lateral.toml)
    "lateral": (EXPERIMENTS / "finetune_lateral.toml", "models/ppo_merge_lateral_extended.npz"),
    "full": (EXPERIMENTS / "finetune_full.toml", "models/ppo_merge.npz"),
}
"""Policy kind -> (its fine-tuning file, the shipped policy it starts from)."""
CONDITIONS = (TRUTH, "v2x-enhanced", "mixture")
"""The training conditions; ground truth is every V2X condition's twin."""
EVAL_BELIEFS = "v2x-enhanced"
"""The default evaluation condition (:data:`~rampmerge.campaigns.conditions.BELIEFS`' name)."""
FULL_SEEDS, QUICK_SEEDS = 100, 2
START = "shipped"
"""The training condition's name in the tables for the shipped start policies."""


def training_mapping(kind: str, condition: str, seed: int, quick: bool) -> dict:
    """The TOML mapping of one fine-tuning run (the kind's file, the condition's beliefs, the seed)."""
    from rampmerge.envs.belief_mixture import PAPER_MIXTURE

    path, _ = KINDS[kind]
    mapping = tomllib.loads(path.read_text())
    mapping["ppo"]["seed"] = seed
    if quick:
        shorten(mapping)
        mapping["ppo"]["critic_warmup_iterations"] = 0
    scenario = mapping.setdefault("scenario", {})
    if condition == "v2x-enhanced":
        scenario["beliefs"] = {**scenario.get("beliefs", {}), "mode": "v2x", "interferers": 20}
        v2x = scenario.setdefault("v2x", {})
        v2x["mac"] = {**v2x.get("mac", {}), "scheme": "enhanced"}
    elif condition == "mixture":
        mapping.setdefault("env", {})["belief_mixture"] = list(PAPER_MIXTURE)
    return mapping


@dataclass(frozen=True)
class V2xTraining:
    """One invocation of the campaign (a :class:`~rampmerge.campaigns.training.Campaign`)."""

    out: Path
    kinds: tuple[str, ...]
    conditions: tuple[str, ...]
    train_seeds: tuple[int, ...]
    eval_beliefs: tuple[str, ...] = (EVAL_BELIEFS,)
    seeds: int = FULL_SEEDS
    """Evaluation seeds, from ``first_seed``."""
    first_seed: int = FIRST_SEED
    jobs: int = 2
    """Evaluation worker processes."""
    quick: bool = False
    """One short training iteration (CI)."""
    quiet: bool = False
    """No progress bar."""

    def trainings(self) -> list[TrainingRun]:
        runs = []
        for seed in self.train_seeds:  # seeds outermost: the twins of one seed run back to back (same machine load)
            for kind in self.kinds:
                for condition in self.conditions:
                    mapping = training_mapping(kind, condition, seed, self.quick)
                    folder = self.out / "train" / f"{kind}-{condition}-s{seed}"
                    runs.append(TrainingRun((kind, condition, seed), folder.name, folder, mapping))
        return runs

    def evaluations(self, policies: Mapping[Any, Path]) -> list[EvaluationTarget]:
        """Every policy and the shipped start policies alone under each evaluation condition; keys
        ``(beliefs, kind, condition, seed)``, seed -1 for a start policy."""
        from rampmerge.sim.evaluate import evaluation_config

        starts = {(kind, START, -1): Path(KINDS[kind][1]) for kind in self.kinds}
        targets = []
        for beliefs in self.eval_beliefs:
            where = self.out / ("eval" if beliefs == EVAL_BELIEFS else f"eval-{beliefs}")
            for (kind, condition, seed), policy in {**policies, **starts}.items():
                name = f"{kind}-{condition}" + (f"-s{seed}" if seed >= 0 else "")
                config = evaluation_config(belief_config(beliefs), "rl", str(policy), None, "none")
                meta = {"policy": str(policy), "beliefs": beliefs, "first_seed": self.first_seed}
                key = (beliefs, kind, condition, seed)
                targets.append(EvaluationTarget(key, f"{beliefs} {name}", where / name, config, meta))
        return targets

    def tables(self, results: Results) -> tuple[dict[str, pd.DataFrame], str, str]:
        by_beliefs: dict[str, Results] = {beliefs: {} for beliefs in self.eval_beliefs}
        for (beliefs, *key), result in results.items():
            by_beliefs[beliefs][tuple(key)] = result
        tables, twin_tables, text = [], [], []
        for beliefs, by_policy in by_beliefs.items():
            tables.append(policy_rows(self.out, by_policy, beliefs))
            twin_tables.append(twin_rows(by_policy, tables[-1], beliefs))
            text.append(markdown(tables[-1], twin_tables[-1], self.first_seed, self.seeds, beliefs))
        frames = {
            "policies.csv": pd.concat(tables, ignore_index=True),
            "twins.csv": pd.concat(twin_tables, ignore_index=True),
        }
        return frames, "v2x_training.md", "\n".join(text)


def campaign(
    out: Path,
    *,
    kinds: str = ",".join(KINDS),
    conditions: str = ",".join(CONDITIONS),
    train_seeds: str | None = None,
    seeds: int | None = None,
    first_seed: int = FIRST_SEED,
    eval_beliefs: str = EVAL_BELIEFS,
    jobs: int = 2,
    quick: bool = False,
    quiet: bool = False,
) -> V2xTraining:
    """The campaign of the command-line values (comma-separated names and seeds; training seeds None: 0,1,2,
    quick 0; evaluation seeds None: :data:`FULL_SEEDS`, quick :data:`QUICK_SEEDS`), checked: a bad one is a
    :class:`~rampmerge.figures.FigureError` naming its flag."""
    seeds = seeds if seeds is not None else (QUICK_SEEDS if quick else FULL_SEEDS)
    kind_names = distinct_names("--kinds", kinds, KINDS)
    twin = f", with {TRUTH} (the twin)"
    condition_names = distinct_names("--conditions", conditions, CONDITIONS, required=(TRUTH,), note=twin)
    trained = seed_list("--train-seeds", train_seeds or ("0" if quick else "0,1,2"))
    check_counts(seeds, jobs)
    evaluated = distinct_names("--eval-beliefs", eval_beliefs, BELIEFS)
    return V2xTraining(
        out, tuple(kind_names), tuple(condition_names), tuple(trained), tuple(evaluated), seeds, first_seed, jobs,
        quick, quiet,
    )  # fmt: skip


def training_summary(folder: Path) -> dict[str, float]:
    """The training columns of ``policies.csv`` from a training folder's progress.csv."""
    progress = pd.read_csv(folder / "progress.csv")
    return {
        "iterations": len(progress),
        "train_wall_s_per_iteration": float(progress["wall_s"].median()),
        "train_success_last": float(progress["success_rate"].iloc[-1]),
    }


def policy_rows(out: Path, results: Results, beliefs: str = EVAL_BELIEFS) -> pd.DataFrame:
    """``policies.csv``'s rows of one evaluation condition (``results`` keyed by (kind, condition, seed))."""
    rows = []
    for (kind, condition, seed), (agg, _) in results.items():
        row = {"evaluated_on": beliefs, "kind": kind, "trained_on": condition}
        row["train_seed"] = seed if seed >= 0 else math.nan
        row.update({k: agg[k] for k in agg})
        if seed >= 0:
            row.update(training_summary(out / "train" / f"{kind}-{condition}-s{seed}"))
        rows.append(row)
    return pd.DataFrame(rows)


def twin_rows(results: Results, policies: pd.DataFrame, beliefs: str = EVAL_BELIEFS) -> pd.DataFrame:
    """V2X-trained minus its ground-truth twin, per seed and pooled (the per-seed differences of every training
    seed, paired by evaluation seed)."""
    rows = []
    keys = {(k, c, s) for k, c, s in results if c not in (TRUTH, START)}
    for kind, condition in sorted({(k, c) for k, c, _ in keys}):
        seeds = sorted(s for k, c, s in keys if (k, c) == (kind, condition) and (kind, TRUTH, s) in results)
        pooled: dict[str, list[pd.Series]] = {"success_share": [], "collision_share": []}
        for seed in [*seeds, None]:
            row = {"evaluated_on": beliefs, "kind": kind, "trained_on": condition}
            row["train_seed"] = "pooled" if seed is None else seed
            for key in pooled:
                if seed is None:
                    a = pd.concat(pooled[key][0::2], ignore_index=True) if pooled[key] else pd.Series(dtype=float)
                    b = pd.concat(pooled[key][1::2], ignore_index=True) if pooled[key] else pd.Series(dtype=float)
                else:
                    a, b = (share(results[(kind, c, seed)][1], key) for c in (condition, TRUTH))
                    pooled[key] += [a, b]
                mean, half, n = paired_difference(a, b)
                row[f"{key}_diff_vs_truth_twin"], row[f"{key}_ci_half"], row["paired_seeds"] = mean, half, n
            row["iteration_cost_vs_twin"] = _cost_ratio(policies, kind, condition, seed)
            rows.append(row)
    return pd.DataFrame(rows)


def _cost_ratio(policies: pd.DataFrame, kind: str, condition: str, seed: int | None) -> float:
    """The median wall time per iteration of ``condition`` over its ground-truth twin's (one seed, or all)."""

    def median(c: str) -> float:
        sel = policies[(policies.kind == kind) & (policies.trained_on == c)]
        if seed is not None:
            sel = sel[sel.train_seed == seed]
        return float(sel["train_wall_s_per_iteration"].median()) if len(sel) else math.nan

    return median(condition) / median(TRUTH)


def markdown(
    policies: pd.DataFrame, twins: pd.DataFrame, first_seed: int, n_seeds: int, beliefs: str = EVAL_BELIEFS
) -> str:
    """``v2x_training.md``'s part of one evaluation condition: both tables."""
    what = "ground truth" if beliefs == TRUTH else f"{beliefs} (20 interferers)"
    lines = [
        f"Evaluation: {what}, net off, seeds {first_seed} .. "
        f"{first_seed + n_seeds - 1}; each policy alone (no shield).",
        "",
        "| kind | trained on | seed | success | collision | road edge | timeout | objective / veh | s / iteration |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in policies.iterrows():
        seed = "" if pd.isna(r.train_seed) else int(r.train_seed)
        wall = "" if pd.isna(r.get("train_wall_s_per_iteration", np.nan)) else f"{r.train_wall_s_per_iteration:.1f}"
        lines.append(
            f"| {r.kind} | {r.trained_on} | {seed} | {r.success_rate:.4f} | {r.collision_rate:.4f} | "
            f"{r.road_edge_rate:.4f} | {r.timeout_rate:.4f} | {r.objective_per_vehicle:.1f} | {wall} |"
        )
    lines += [
        "",
        "| kind | trained on | seed | success - twin | collision - twin | iteration cost vs twin |",
        "|---|---|---|---|---|---|",
    ]
    for _, r in twins.iterrows():
        lines.append(
            f"| {r.kind} | {r.trained_on} | {r.train_seed} | {r.success_share_diff_vs_truth_twin:+.4f} +- "
            f"{r.success_share_ci_half:.4f} | {r.collision_share_diff_vs_truth_twin:+.4f} +- "
            f"{r.collision_share_ci_half:.4f} | {r.iteration_cost_vs_twin:.2f}x |"
        )
    return "\n".join(lines) + "\n"
