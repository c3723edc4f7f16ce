"""Training on V2X beliefs against its ground-truth twin (issue 14): does a policy trained where it is evaluated
do better there?

For each policy kind (``lateral``: experiments/rl/finetune_lateral.toml, ``full``: finetune_full.toml), each
training condition and each training seed, one fine-tuning run starts from the shipped policy of that kind and
trains the file's budget:

* ``truth``: ground truth (the twin);
* ``v2x-enhanced``: ESB-SPS (subframe reading) beliefs with 20 interferers, the evaluation's condition;
* ``mixture``: a per-episode draw of perfect / standard / enhanced beliefs with 0 / 20 / 40 interferers
  (:data:`rampmerge.rl.belief_mixture.PAPER_MIXTURE`).

Twins differ in the beliefs only: same start policy, seed (so the same episode seeds and traffic), budget and
reward. Each trained policy, and the shipped start policy, is then evaluated alone (no shield) under enhanced
V2X with 20 interferers and the safety net off (eval_table.py's ``v2x-enhanced``) on the same held-out seeds.

Outputs in ``--out``: ``train/<kind>-<condition>-s<seed>/`` (each a ``rampmerge train`` folder, resumable),
``eval/<kind>-<condition>-s<seed>/`` (each a ``rampmerge evaluate`` folder, resumable; ``--eval-beliefs`` adds
other evaluation conditions, e.g. ``truth``, into ``eval-<beliefs>/``), and

* ``policies.csv``: one row per policy and evaluation condition (``evaluated_on``): success / collision /
  road-edge / timeout rates (Wilson intervals),
  objective per vehicle, the training's median wall time per iteration and its training success;
* ``twins.csv``: per kind, V2X condition and seed, and pooled over the seeds: the paired difference (V2X-trained
  minus its ground-truth twin) of the success share and the collision share over the evaluation seeds (t
  interval), and the cost of an iteration against the twin's (ratio of the medians, same invocation);
* ``v2x_training.md``: both tables.

Full (``make v2x-training``): 3 training seeds, 100 evaluation seeds from 7 000 000. Quick (``--quick``, CI): one
seed, 1 iteration of 200 transitions, 2 evaluation seeds.
"""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

from rampmerge.errors import RampmergeError
from rampmerge.figures import FigureError, distinct_names, fail, figure_parser, seed_list

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from eval_table import BELIEFS, FIRST_SEED, belief_config, evaluate_into, paired, share  # noqa: E402

KINDS = {
    # the extended-observation lateral policy, the one shipped when this study was measured (finetune_lateral.toml)
    "lateral": (HERE / "finetune_lateral.toml", "models/ppo_merge_lateral_extended.npz"),
    "full": (HERE / "finetune_full.toml", "models/ppo_merge.npz"),
}
TRUTH = "truth"
CONDITIONS = (TRUTH, "v2x-enhanced", "mixture")
EVAL_BELIEFS = "v2x-enhanced"
"""The evaluation condition of the issue (eval_table.py's name); ``--eval-beliefs`` adds others (``truth``)."""
FULL_SEEDS, QUICK_SEEDS = 100, 2
START = "shipped"


def training_mapping(kind: str, condition: str, seed: int, quick: bool) -> dict:
    """The TOML mapping of one fine-tuning run (the kind's file, the condition's beliefs, the seed)."""
    from rampmerge.rl.belief_mixture import PAPER_MIXTURE

    path, _ = KINDS[kind]
    mapping = tomllib.loads(path.read_text())
    mapping["ppo"]["seed"] = seed
    if quick:
        mapping["workers"] = 1
        mapping["ppo"].update(iterations=1, frames_per_batch=200, minibatch_size=64, epochs=1)
        mapping["ppo"]["critic_warmup_iterations"] = 0
    scenario = mapping.setdefault("scenario", {})
    if condition == "v2x-enhanced":
        scenario["beliefs"] = {**scenario.get("beliefs", {}), "mode": "v2x", "interferers": 20}
        v2x = scenario.setdefault("v2x", {})
        v2x["mac"] = {**v2x.get("mac", {}), "scheme": "enhanced"}
    elif condition == "mixture":
        mapping.setdefault("env", {})["belief_mixture"] = list(PAPER_MIXTURE)
    return mapping


def train_all(args, out: Path) -> dict[tuple[str, str, int], Path]:
    from rampmerge.config_io import from_mapping
    from rampmerge.rl.train_sumo import TrainConfig, train_from_config

    policies = {}
    for seed in args.train_seeds:  # seeds outermost: the twins of one seed run back to back (same machine load)
        for kind in args.kinds:
            for condition in args.conditions:
                cfg = from_mapping(TrainConfig, training_mapping(kind, condition, seed, args.quick))
                folder = out / "train" / f"{kind}-{condition}-s{seed}"
                print(f"training {folder.name} ({cfg.ppo.iterations} iterations)", flush=True)
                policies[(kind, condition, seed)] = train_from_config(cfg, folder)
    return policies


def training_summary(folder: Path) -> dict[str, float]:
    progress = pd.read_csv(folder / "progress.csv")
    return {
        "iterations": len(progress),
        "train_wall_s_per_iteration": float(progress["wall_s"].median()),
        "train_success_last": float(progress["success_rate"].iloc[-1]),
    }


def evaluate_all(args, out: Path, policies: dict) -> dict[str, dict[tuple[str, str, int], tuple[dict, pd.DataFrame]]]:
    """Every policy (and the shipped start policies) alone under each of ``args.eval_beliefs``, into
    ``eval/<name>`` (the issue's condition) or ``eval-<beliefs>/<name>``."""
    from rampmerge.sim.evaluate import evaluation_config

    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    targets = dict(policies)
    for kind in args.kinds:
        targets[(kind, START, -1)] = Path(KINDS[kind][1])
    results: dict[str, dict] = {}
    for beliefs in args.eval_beliefs:
        where = out / ("eval" if beliefs == EVAL_BELIEFS else f"eval-{beliefs}")
        results[beliefs] = {}
        for (kind, condition, seed), policy in targets.items():
            name = f"{kind}-{condition}" + (f"-s{seed}" if seed >= 0 else "")
            config = evaluation_config(belief_config(beliefs), "rl", str(policy), None, "none")
            meta = {"policy": str(policy), "beliefs": beliefs, "first_seed": args.first_seed}
            agg, per = evaluate_into(config, seeds, where / name, args.jobs, args.quiet, meta)
            results[beliefs][(kind, condition, seed)] = (agg, per)
            print(f"{beliefs} {name}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f}")
    return results


def policy_rows(out: Path, results: dict, beliefs: str = EVAL_BELIEFS) -> pd.DataFrame:
    rows = []
    for (kind, condition, seed), (agg, _) in results.items():
        row = {"evaluated_on": beliefs, "kind": kind, "trained_on": condition}
        row["train_seed"] = seed if seed >= 0 else math.nan
        row.update({k: agg[k] for k in agg})
        if seed >= 0:
            row.update(training_summary(out / "train" / f"{kind}-{condition}-s{seed}"))
        rows.append(row)
    return pd.DataFrame(rows)


def twin_rows(results: dict, policies: pd.DataFrame, beliefs: str = EVAL_BELIEFS) -> pd.DataFrame:
    """V2X-trained minus its ground-truth twin, per seed and pooled (the per-seed differences of every training
    seed, paired by evaluation seed)."""
    rows = []
    keys = {(k, c, s) for k, c, s in results if c not in (TRUTH, START)}
    for kind, condition in sorted({(k, c) for k, c, _ in keys}):
        seeds = sorted(s for k, c, s in keys if (k, c) == (kind, condition) and (kind, TRUTH, s) in results)
        pooled = {"success_share": [], "collision_share": []}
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
                mean, half, n = paired(a, b)
                row[f"{key}_diff_vs_truth_twin"], row[f"{key}_ci_half"], row["paired_seeds"] = mean, half, n
            cost = _cost_ratio(policies, kind, condition, seed)
            row["iteration_cost_vs_twin"] = cost
            rows.append(row)
    return pd.DataFrame(rows)


def _cost_ratio(policies: pd.DataFrame, kind: str, condition: str, seed) -> float:
    def median(c: str) -> float:
        sel = policies[(policies.kind == kind) & (policies.trained_on == c)]
        if seed is not None:
            sel = sel[sel.train_seed == seed]
        return float(sel["train_wall_s_per_iteration"].median()) if len(sel) else math.nan

    return median(condition) / median(TRUTH)


def markdown(policies: pd.DataFrame, twins: pd.DataFrame, args, beliefs: str = EVAL_BELIEFS) -> str:
    what = "ground truth" if beliefs == TRUTH else f"{beliefs} (20 interferers)"
    lines = [
        f"Evaluation: {what}, net off, seeds {args.first_seed} .. "
        f"{args.first_seed + args.seeds - 1}; each policy alone (no shield).",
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


def check_arguments(args) -> None:
    """Check and resolve the parsed arguments in place (names to lists, defaults); a bad one is a FigureError."""
    args.seeds = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else FULL_SEEDS)
    args.kinds = distinct_names("--kinds", args.kinds, KINDS)
    twin = f", with {TRUTH} (the twin)"
    args.conditions = distinct_names("--conditions", args.conditions, CONDITIONS, required=(TRUTH,), note=twin)
    args.train_seeds = seed_list("--train-seeds", args.train_seeds or ("0" if args.quick else "0,1,2"))
    if args.seeds < 1:
        raise FigureError(f"--seeds: {args.seeds} is invalid; allowed: >= 1")
    if args.jobs < 1:
        raise FigureError(f"--jobs: {args.jobs} is invalid; allowed: >= 1")
    args.eval_beliefs = distinct_names("--eval-beliefs", args.eval_beliefs, BELIEFS)


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", default="results/v2x-training", help="output folder")
    parser.add_argument("--quick", action="store_true", help="1 short iteration, 1 seed, 2 evaluation seeds (CI)")
    parser.add_argument("--kinds", default=",".join(KINDS), help=f"comma-separated policy kinds: {', '.join(KINDS)}")
    what = ", ".join(CONDITIONS)
    parser.add_argument(
        "--conditions", default=",".join(CONDITIONS), help=f"comma-separated training conditions: {what}"
    )
    parser.add_argument("--train-seeds", default=None, help="comma-separated training seeds (default 0,1,2; quick 0)")
    parser.add_argument("--seeds", type=int, help=f"evaluation seeds (default {FULL_SEEDS}; quick {QUICK_SEEDS})")
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED, help=f"first evaluation seed ({FIRST_SEED})")
    parser.add_argument(
        "--eval-beliefs", default=EVAL_BELIEFS, help=f"comma-separated evaluation conditions (default {EVAL_BELIEFS}; "
        "also truth, v2x-standard)"
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="evaluation worker processes (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        check_arguments(args)
    except FigureError as exc:
        return fail(str(exc))
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        policies = train_all(args, out)
        results = evaluate_all(args, out, policies)
    except RampmergeError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        print(f"interrupted; rerun to resume ({out})", file=sys.stderr)
        return 130
    from rampmerge.sim.outputs import write_csv

    tables, twin_tables, text = [], [], []
    for beliefs, by_policy in results.items():
        tables.append(policy_rows(out, by_policy, beliefs))
        twin_tables.append(twin_rows(by_policy, tables[-1], beliefs))
        text.append(markdown(tables[-1], twin_tables[-1], args, beliefs))
    write_csv(out / "policies.csv", pd.concat(tables, ignore_index=True))
    write_csv(out / "twins.csv", pd.concat(twin_tables, ignore_index=True))
    from rampmerge.atomic import write_text_atomic

    write_text_atomic(out / "v2x_training.md", "\n".join(text))
    print(f"wrote {out}/policies.csv, twins.csv, v2x_training.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
