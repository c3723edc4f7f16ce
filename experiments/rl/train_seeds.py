"""Training seeds and ablations: each variant trained on several seeds, every policy evaluated alone on the tuning
seeds, and the rule that picks the shipped policy.

    python experiments/rl/train_seeds.py --out results/train-seeds [--quick] [--variants lateral,full]
        [--train-seeds 0,1,2] [--ablation-seeds 0] [--seeds 100] [--first-seed 2000000] [--jobs 2]

The variants, the pick rule and the tables (``seeds.csv``, ``variants.csv``, ``ablations.csv``,
``train_seeds.md``): :mod:`rampmerge.campaigns.train_seeds`. Each (variant, seed) trains into
``OUT/<variant>/seed_<S>/``, a ``rampmerge train`` folder: a rerun resumes it from its checkpoint, and a finished
one is not retrained (copy ``runs/ppo_lateral`` to ``OUT/lateral/seed_<S>`` to reuse a ``make train-lateral`` run:
the same command, so the same bytes); the evaluations go to ``OUT/eval/`` (resumable).

Full (``make train-seeds``): every variant on seeds 0, 1, 2 (24 trainings of 20-40 min on 2 cores), 100 tuning
seeds. Quick (``--quick``, CI): ``lateral``, ``lateral-no-level-start`` and ``full`` on seeds 0 and 1, 1
iteration of 200 transitions, 2 evaluation seeds. Measured results: docs/results.md, models/README.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import train_seeds as study
from rampmerge.campaigns.training import run_script
from rampmerge.figures import figure_parser


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", default="results/train-seeds", help="output folder")
    parser.add_argument("--quick", action="store_true", help="3 variants, 2 seeds, 1 short iteration (CI)")
    names = ", ".join(study.VARIANTS)
    parser.add_argument("--variants", default=None, help=f"comma-separated variants (default all): {names}")
    parser.add_argument("--train-seeds", default=None, help="comma-separated training seeds (default 0,1,2; quick 0,1)")
    parser.add_argument(
        "--ablation-seeds", default=None, help="training seeds of the ablations (default: --train-seeds)"
    )
    parser.add_argument(
        "--seeds", type=int, help=f"evaluation seeds (default {study.FULL_SEEDS}; quick {study.QUICK_SEEDS})"
    )
    parser.add_argument(
        "--first-seed", type=int, default=study.FIRST_SEED, help=f"first evaluation seed ({study.FIRST_SEED})"
    )
    parser.add_argument("--jobs", type=int, default=2, help="evaluation worker processes (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    out = Path(args.out)
    return run_script(
        lambda: study.campaign(
            out,
            variants=args.variants,
            train_seeds=args.train_seeds,
            ablation_seeds=args.ablation_seeds,
            seeds=args.seeds,
            first_seed=args.first_seed,
            jobs=args.jobs,
            quick=args.quick,
            quiet=args.quiet,
        ),
        out,
    )


if __name__ == "__main__":
    sys.exit(main())
