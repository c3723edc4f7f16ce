"""Training seeds and ablations (issue 11): each variant trained on several seeds, every policy evaluated alone
on the tuning seeds, and the rule that picks the shipped policy.

    python experiments/rl/train_seeds.py --out results/train-seeds [--quick] [--variants lateral,full]
        [--train-seeds 0,1,2] [--ablation-seeds 0] [--seeds 100] [--first-seed 2000000] [--jobs 2]

Variants (:data:`VARIANTS`): a training file, or a base variant and the keys an ablation changes in it, nothing
else:

* ``lateral``: ``experiments/rl/train_lateral.toml`` (``make train-lateral``, the shipped lateral policy
  ``models/ppo_merge_lateral.npz``; the paper's observation);
* ``lateral-extended``: the same with ``env.observation = "extended"`` (the extended observation on; the lateral
  policy shipped until session 8, ``models/ppo_merge_lateral_extended.npz``, training seed 0);
* ``lateral-no-level-start``: ``lateral`` with ``env.level_start_share = 0`` (the level-start curriculum off);
* ``lateral-extended-no-level-start``: the same change on ``lateral-extended``;
* ``lateral-extended-smooth``: ``lateral-extended`` with ten times the steering-rate weight (``k_steer_rate``
  0.1 -> 1) and five times the lateral-jerk weight (0.1 -> 0.5): does a costlier steering rate stop the
  extended-observation policy's oscillation around the lane centre?
* ``lateral-extended-yaw``: ``lateral-extended`` with the yaw-rate term (``k_yaw_rate = 0.5`` per 0.05 rad/s): the
  objective's yaw-rate share as a cost, where the smooth variant only prices changes of the steering;
* ``full``: ``experiments/rl/train_full.toml`` (``make train-full``): the full (a, delta) policy on the corrected,
  net-off loop with the lateral policy's recipe (the paper's observation);
* ``full-extended``: the same with ``env.observation = "extended"``.

The variants without a base train on ``--train-seeds``, the ablations on ``--ablation-seeds`` (default the same;
an ablation costs as much as its base, so a study may run them on fewer seeds: the ablation table pairs the
seeds both have). Each (variant, seed) trains into ``OUT/<variant>/seed_<S>/``, a ``rampmerge train`` folder: a
rerun resumes it from its checkpoint, and a finished one is not retrained (copy ``runs/ppo_lateral`` to
``OUT/lateral/seed_<S>`` to reuse a ``make train-lateral`` run: the same command, so the same bytes). Every policy
and CACC-TP are then evaluated alone (no shield) under ground truth on the same tuning seeds (from 2 000 000: the
held-out seeds from 7 000 000 are the evaluation table's), into ``OUT/eval/<variant>-s<S>/`` and
``OUT/eval/cacc-tp/`` (``rampmerge evaluate`` folders, resumable).

**The rule that picks the shipped policy of a variant**: training seed 0 (:data:`PREREGISTERED_SEED`) ships,
unless another seed is better on the variant's criterion (:attr:`Variant.criterion`) on the tuning seeds, with
the paired 95% interval of the difference to seed 0 (per evaluation seed) excluding zero; then the best of those
by that criterion, then the lower collision rate, then the lower objective per merging vehicle, then the lower
seed. Why not simply the best of three: with every seed at or near 1.000, the best of three by objective is a
selection on noise, and the numbers reported for the shipped file would be biased upwards by it. The criteria:

* ``"success"`` (every variant but ``lateral``; fixed before any seed was evaluated, session 7): the success
  share per merging vehicle, higher is better;
* ``"yaw"`` (``lateral``, the paper-observation policy shipped from session 8): the objective's yaw-rate share per
  merging vehicle, lower is better, and a seed qualifies only if it succeeds at least as often as seed 0 and
  collides no more. It is issue 11's target for the lateral policy (the yaw share below CACC-TP's). It was fixed
  in session 8 *after* session 7's tuning-seed and fig-objective numbers of this variant's three seeds were
  known (models/README.md says so beside the pick); it reads the tuning seeds only, never the report's
  7 000 000 .. 7 000 999.

``variants.csv`` names the pick and whether the shipped file (``models/``) holds its arrays.

Outputs in ``--out``:

* ``seeds.csv``: one row per (variant, seed): the training (iterations, wall time, mean training success over
  the last 10 iterations, the first iteration whose 10-iteration mean success reaches 0.95, the measured share
  of level starts) and the evaluation (success / collision / road-edge / timeout rates with Wilson intervals,
  objective per vehicle and its yaw-rate share, the paired difference of both against CACC-TP over the seeds (t
  interval), offset and heading at O (p95), peak lateral acceleration), and ``picked``;
* ``variants.csv``: per variant over its seeds: mean, min and max of the success rate, mean collision rate,
  objective and yaw share, the picked seed, ``shipped_equals_pick``;
* ``ablations.csv``: each ablation minus its base variant, pooled over the training seeds both have, paired by
  evaluation seed (t interval): success share, collision share, objective and yaw share per vehicle;
* ``train_seeds.md``: the three tables.

Full (``make train-seeds``): every variant on seeds 0, 1, 2 (24 trainings of 20-40 min on 2 cores), 100 tuning
seeds. Quick (``--quick``, CI): ``lateral``, ``lateral-no-level-start`` and ``full`` on seeds 0 and 1, 1
iteration of 200 transitions, 2 evaluation seeds.
"""

from __future__ import annotations

import math
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from rampmerge.errors import RampmergeError
from rampmerge.figures import FigureError, distinct_names, fail, figure_parser, seed_list

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from eval_table import evaluate_into, paired, share  # noqa: E402


@dataclass(frozen=True)
class Variant:
    #: the training file of a variant without a base (an ablation starts from its base's mapping instead)
    config: Path | None = None
    #: dotted TOML keys the variant sets in its base's mapping (an ablation changes these and nothing else)
    changes: tuple[tuple[str, object], ...] = ()
    #: the variant an ablation starts from and is compared with (same seeds), or None
    base: str | None = None
    #: the shipped file that this variant's pick should be, or None
    shipped: str | None = None
    #: what the pick rule compares against seed 0 (the module docstring): "success" or "yaw"
    criterion: str = "success"


VARIANTS = {
    "lateral": Variant(HERE / "train_lateral.toml", shipped="models/ppo_merge_lateral.npz", criterion="yaw"),
    "lateral-extended": Variant(
        changes=(("env.observation", "extended"),), base="lateral", shipped="models/ppo_merge_lateral_extended.npz"
    ),
    "lateral-no-level-start": Variant(changes=(("env.level_start_share", 0.0),), base="lateral"),
    "lateral-extended-no-level-start": Variant(changes=(("env.level_start_share", 0.0),), base="lateral-extended"),
    "lateral-extended-smooth": Variant(
        changes=(("env.reward.k_steer_rate", 1.0), ("env.reward.k_lat_jerk", 0.5)), base="lateral-extended"
    ),
    "lateral-extended-yaw": Variant(changes=(("env.reward.k_yaw_rate", 0.5),), base="lateral-extended"),
    "full": Variant(HERE / "train_full.toml"),
    "full-extended": Variant(changes=(("env.observation", "extended"),), base="full"),
}
QUICK_VARIANTS = "lateral,lateral-no-level-start,full"
FIRST_SEED = 2_000_000
"""The tuning seeds (issue 11: tune on seeds from 2 000 000, report once on 7 000 000 .. 7 000 999)."""
FULL_SEEDS, QUICK_SEEDS = 100, 2
BASELINE = "cacc-tp"
PREREGISTERED_SEED = 0
"""The seed a variant ships unless another is significantly better (the rule in the module docstring)."""
WINDOW = 10
"""Iterations in the training-success window (the last ``WINDOW``; the first whose mean reaches 0.95)."""


def variant_mapping(variant: str) -> dict:
    """A variant's TOML mapping without seed: its file, or its base's mapping with its changes applied."""
    from rampmerge.sweep.spec import set_dotted

    spec = VARIANTS[variant]
    mapping = variant_mapping(spec.base) if spec.base else tomllib.loads(spec.config.read_text())
    for dotted, value in spec.changes:
        set_dotted(mapping, dotted, value)
    return mapping


def training_mapping(variant: str, seed: int, quick: bool) -> dict:
    """The TOML mapping of one training run: :func:`variant_mapping`, the seed (quick: a short run)."""
    from rampmerge.sweep.spec import set_dotted

    mapping = variant_mapping(variant)
    set_dotted(mapping, "ppo.seed", seed)
    if quick:
        mapping["workers"] = 1
        mapping["ppo"].update(iterations=1, frames_per_batch=200, minibatch_size=64, epochs=1)
    return mapping


def train_all(args, out: Path) -> dict[tuple[str, int], Path]:
    from rampmerge.config_io import from_mapping
    from rampmerge.rl.train_sumo import TrainConfig, train_from_config

    policies = {}
    for seed in sorted(set(args.train_seeds) | set(args.ablation_seeds)):
        for variant in args.variants:
            if seed not in (args.ablation_seeds if VARIANTS[variant].base else args.train_seeds):
                continue
            cfg = from_mapping(TrainConfig, training_mapping(variant, seed, args.quick))
            folder = out / variant / f"seed_{seed}"
            print(f"training {variant} seed {seed} ({cfg.ppo.iterations} iterations)", flush=True)
            policies[(variant, seed)] = train_from_config(cfg, folder)
    return policies


def training_summary(progress: pd.DataFrame) -> dict[str, float]:
    """The training columns of ``seeds.csv`` from a progress.csv."""
    success = progress["success_rate"].astype(float)
    window = success.rolling(WINDOW, min_periods=min(WINDOW, len(success))).mean()
    reached = window[window >= 0.95]
    return {
        "iterations": len(progress),
        "train_wall_s": float(progress["wall_s"].sum()),
        "train_success_last10": float(success.iloc[-WINDOW:].mean()),
        "first_iteration_success_095": float(reached.index[0] + 1) if len(reached) else math.nan,
        "train_level_start_share": float(progress["level_start_share"].astype(float).mean())
        if "level_start_share" in progress
        else math.nan,
    }


def evaluate_all(args, out: Path, policies: dict) -> dict:
    """Every policy and CACC-TP alone under ground truth on the tuning seeds: ``{(variant, seed): (agg, per
    seed)}`` with ``(BASELINE, -1)`` for CACC-TP."""
    from rampmerge.config import ExperimentConfig
    from rampmerge.sim.evaluate import evaluation_config

    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    targets = {(BASELINE, -1): ("cacc-tp", "")}
    targets.update({key: ("rl", str(path)) for key, path in policies.items()})
    results = {}
    for (variant, seed), (controller, policy) in targets.items():
        name = variant if seed < 0 else f"{variant}-s{seed}"
        config = evaluation_config(ExperimentConfig(), controller, policy, None, "none")
        meta = {"controller": controller, "policy": policy, "shield": "none", "first_seed": args.first_seed}
        agg, per = evaluate_into(config, seeds, out / "eval" / name, args.jobs, args.quiet, meta)
        results[(variant, seed)] = (agg, per)
        print(f"{name}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f}", flush=True)
    return results


AGG_COLUMNS = (
    "merging_vehicles",
    *(f"{k}_{s}" for k in ("success", "collision", "road_edge", "timeout") for s in ("rate", "ci_low", "ci_high")),
    "objective_per_vehicle",
    "objective_abs_yaw_rate_per_vehicle",
    "offset_at_o_p95_m",
    "heading_at_o_p95_deg",
    "max_abs_lateral_accel_mps2",
)


def seed_rows(out: Path, results: dict) -> pd.DataFrame:
    base = results[(BASELINE, -1)][1]
    rows = []
    for (variant, seed), (agg, seeds) in results.items():
        if seed < 0:
            continue
        row = {"variant": variant, "train_seed": seed}
        row.update(training_summary(pd.read_csv(out / variant / f"seed_{seed}" / "progress.csv")))
        row.update({k: agg[k] for k in AGG_COLUMNS})
        for key, name in (("objective_per_vehicle", "objective"), ("yaw_per_vehicle", "yaw")):
            mean, half, _ = paired(share(seeds, key), share(base, key))
            row[f"{name}_diff_vs_cacc_tp"], row[f"{name}_diff_vs_cacc_tp_ci_half"] = mean, half
        reference = results.get((variant, PREREGISTERED_SEED))
        for key, name in (("success_share", "success"), ("yaw_per_vehicle", "yaw")):
            mean, half = (
                (math.nan, math.nan) if reference is None else paired(share(seeds, key), share(reference[1], key))[:2]
            )
            row[f"{name}_diff_vs_seed0"], row[f"{name}_diff_vs_seed0_ci_half"] = mean, half
        rows.append(row)
    table = pd.DataFrame(rows)
    table["picked"] = False
    for variant in table["variant"].unique():
        table.loc[pick(table[table.variant == variant], VARIANTS[variant].criterion), "picked"] = True
    return table


def pick(rows: pd.DataFrame, criterion: str = "success"):
    """The index of the shipped policy among one variant's rows (the module docstring's rule): seed 0 unless
    another seed is significantly better on ``criterion`` ("success": higher success share; "yaw": lower yaw-rate
    share, at no lower success and no more collisions than seed 0)."""
    preregistered = rows.index[rows["train_seed"] == PREREGISTERED_SEED]
    if criterion == "success":
        by = ["neg_success", "collision_rate", "objective_per_vehicle", "train_seed"]
        rows = rows.assign(neg_success=-rows["success_rate"])
        better = rows["success_diff_vs_seed0"] - rows["success_diff_vs_seed0_ci_half"] > 0
    elif criterion == "yaw":
        by = ["objective_abs_yaw_rate_per_vehicle", "collision_rate", "objective_per_vehicle", "train_seed"]
        better = rows["yaw_diff_vs_seed0"] + rows["yaw_diff_vs_seed0_ci_half"] < 0
        if len(preregistered):
            zero = rows.loc[preregistered[0]]
            better &= (rows["success_rate"] >= zero["success_rate"]) & (
                rows["collision_rate"] <= zero["collision_rate"]
            )
    else:
        raise ValueError(f"criterion: {criterion!r} is invalid; allowed: success, yaw")
    if len(preregistered):
        if not better.any():
            return preregistered[0]
        rows = rows[better]
    return rows.sort_values(by, kind="stable").index[0]


def same_arrays(a: Path, b: Path) -> bool:
    """Whether two policy files hold the same named arrays, bit for bit."""
    if not (a.is_file() and b.is_file()):
        return False
    with np.load(a, allow_pickle=False) as x, np.load(b, allow_pickle=False) as y:
        if sorted(x.files) != sorted(y.files):
            return False
        return all(x[k].dtype == y[k].dtype and np.array_equal(x[k], y[k]) for k in x.files)


def variant_rows(out: Path, seeds: pd.DataFrame, repo: Path) -> pd.DataFrame:
    rows = []
    for variant, group in seeds.groupby("variant", sort=False):
        picked = group[group.picked].iloc[0]
        spec = VARIANTS[variant]
        shipped = repo / spec.shipped if spec.shipped else None
        pick_file = out / variant / f"seed_{int(picked.train_seed)}" / "policy.npz"
        rows.append(
            {
                "variant": variant,
                "seeds": len(group),
                "success_mean": group.success_rate.mean(),
                "success_min": group.success_rate.min(),
                "success_max": group.success_rate.max(),
                "collision_mean": group.collision_rate.mean(),
                "objective_mean": group.objective_per_vehicle.mean(),
                "yaw_mean": group.objective_abs_yaw_rate_per_vehicle.mean(),
                "offset_at_o_p95_mean_m": group.offset_at_o_p95_m.mean(),
                "picked_seed": int(picked.train_seed),
                "shipped": spec.shipped or "",
                "shipped_equals_pick": same_arrays(shipped, pick_file) if shipped else math.nan,
            }
        )
    return pd.DataFrame(rows)


ABLATION_KEYS = ("success_share", "collision_share", "objective_per_vehicle", "yaw_per_vehicle")


def ablation_rows(results: dict) -> pd.DataFrame:
    """Each ablation minus its base, pooled over the training seeds both have, paired by evaluation seed."""
    rows = []
    variants = sorted({v for v, s in results if s >= 0})
    for variant in variants:
        base = VARIANTS[variant].base
        if base is None:
            continue
        seeds = sorted(s for v, s in results if v == variant and (base, s) in results)
        if not seeds:
            continue
        row = {"ablation": variant, "base": base, "train_seeds": ",".join(map(str, seeds))}
        for key in ABLATION_KEYS:
            a = pd.concat([share(results[(variant, s)][1], key) for s in seeds], ignore_index=True)
            b = pd.concat([share(results[(base, s)][1], key) for s in seeds], ignore_index=True)
            row[f"{key}_diff"], row[f"{key}_ci_half"], row["paired"] = paired(a, b)
        rows.append(row)
    return pd.DataFrame(rows, columns=["ablation", "base", "train_seeds", "paired"] + [
        f"{k}_{s}" for k in ABLATION_KEYS for s in ("diff", "ci_half")
    ])  # fmt: skip


def markdown(seeds: pd.DataFrame, variants: pd.DataFrame, ablations: pd.DataFrame, args) -> str:
    lines = [
        f"Tuning seeds {args.first_seed} .. {args.first_seed + args.seeds - 1}, ground truth, net off, each policy "
        f"alone; the pick: seed {PREREGISTERED_SEED} unless another is better on the variant's criterion with the "
        "paired 95 % interval excluding zero (success: succeeds more often; yaw: a lower yaw-rate share at no lower "
        "success and no more collisions), then the best by that criterion, collisions, objective, seed. Criteria: "
        + ", ".join(f"{v} {VARIANTS[v].criterion}" for v in seeds["variant"].unique())
        + ".",
        "",
        "| variant | seed | iterations | train min | train success (last 10) | first it. >= 0.95 | success | "
        "collision | road edge | timeout | objective / veh (vs CACC-TP) | yaw / veh (vs CACC-TP) | p95 \\|y\\| at O | "
        "picked |",
        "|" + "---|" * 14,
    ]
    for _, r in seeds.iterrows():
        first = "-" if math.isnan(r.first_iteration_success_095) else int(r.first_iteration_success_095)
        lines.append(
            f"| {r.variant} | {r.train_seed} | {r.iterations} | {r.train_wall_s / 60:.1f} | "
            f"{r.train_success_last10:.3f} | {first} | {r.success_rate:.4f} | {r.collision_rate:.4f} | "
            f"{r.road_edge_rate:.4f} | {r.timeout_rate:.4f} | {r.objective_per_vehicle:.1f} "
            f"({r.objective_diff_vs_cacc_tp:+.1f} +- {r.objective_diff_vs_cacc_tp_ci_half:.1f}) | "
            f"{r.objective_abs_yaw_rate_per_vehicle:.2f} ({r.yaw_diff_vs_cacc_tp:+.2f} +- "
            f"{r.yaw_diff_vs_cacc_tp_ci_half:.2f}) | {r.offset_at_o_p95_m:.3f} m | {'yes' if r.picked else ''} |"
        )
    lines += [
        "",
        "| variant | seeds | success mean (min, max) | collision mean | objective mean | yaw mean | picked seed | "
        "shipped file = pick |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for _, r in variants.iterrows():
        shipped = "-" if not r.shipped else ("yes" if r.shipped_equals_pick else "no")
        lines.append(
            f"| {r.variant} | {r.seeds} | {r.success_mean:.4f} ({r.success_min:.4f}, {r.success_max:.4f}) | "
            f"{r.collision_mean:.4f} | {r.objective_mean:.1f} | {r.yaw_mean:.2f} | {r.picked_seed} | {shipped} |"
        )
    if len(ablations):
        lines += [
            "",
            "| ablation - base | training seeds | success | collision | objective / veh | yaw / veh |",
            "|---|---|---|---|---|---|",
        ]
        for _, r in ablations.iterrows():
            lines.append(
                f"| {r.ablation} - {r.base} | {r.train_seeds} | {r.success_share_diff:+.4f} +- "
                f"{r.success_share_ci_half:.4f} | {r.collision_share_diff:+.4f} +- {r.collision_share_ci_half:.4f} | "
                f"{r.objective_per_vehicle_diff:+.1f} +- {r.objective_per_vehicle_ci_half:.1f} | "
                f"{r.yaw_per_vehicle_diff:+.2f} +- {r.yaw_per_vehicle_ci_half:.2f} |"
            )
    return "\n".join(lines) + "\n"


def check_arguments(args) -> None:
    """Check and resolve the parsed arguments in place; a bad one is a FigureError."""
    args.seeds = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else FULL_SEEDS)
    text = args.variants or (QUICK_VARIANTS if args.quick else ",".join(VARIANTS))
    args.variants = distinct_names("--variants", text, VARIANTS)
    args.train_seeds = seed_list("--train-seeds", args.train_seeds or ("0,1" if args.quick else "0,1,2"))
    args.ablation_seeds = (
        seed_list("--ablation-seeds", args.ablation_seeds) if args.ablation_seeds else args.train_seeds
    )
    if args.seeds < 1:
        raise FigureError(f"--seeds: {args.seeds} is invalid; allowed: >= 1")
    if not 0 <= args.first_seed < 2**40 - args.seeds:
        raise FigureError(f"--first-seed: {args.first_seed} is invalid; allowed: 0 .. 2**40 - seeds (training seeds)")
    if args.jobs < 1:
        raise FigureError(f"--jobs: {args.jobs} is invalid; allowed: >= 1")


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", default="results/train-seeds", help="output folder")
    parser.add_argument("--quick", action="store_true", help="3 variants, 2 seeds, 1 short iteration (CI)")
    names = ", ".join(VARIANTS)
    parser.add_argument("--variants", default=None, help=f"comma-separated variants (default all): {names}")
    parser.add_argument("--train-seeds", default=None, help="comma-separated training seeds (default 0,1,2; quick 0,1)")
    parser.add_argument(
        "--ablation-seeds", default=None, help="training seeds of the ablations (default: --train-seeds)"
    )
    parser.add_argument("--seeds", type=int, help=f"evaluation seeds (default {FULL_SEEDS}; quick {QUICK_SEEDS})")
    parser.add_argument("--first-seed", type=int, default=FIRST_SEED, help=f"first evaluation seed ({FIRST_SEED})")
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
        results = evaluate_all(args, out, train_all(args, out))
    except RampmergeError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        print(f"interrupted; rerun to resume ({out})", file=sys.stderr)
        return 130
    from rampmerge.atomic import write_text_atomic
    from rampmerge.sim.outputs import write_csv

    seeds = seed_rows(out, results)
    variants = variant_rows(out, seeds, HERE.parents[1])
    ablations = ablation_rows(results)
    write_csv(out / "seeds.csv", seeds)
    write_csv(out / "variants.csv", variants)
    write_csv(out / "ablations.csv", ablations)
    write_text_atomic(out / "train_seeds.md", markdown(seeds, variants, ablations, args))
    print(f"wrote {out}/seeds.csv, variants.csv, ablations.csv, train_seeds.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
