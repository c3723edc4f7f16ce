"""Training on V2X beliefs against its ground-truth twin: does a policy trained where it is evaluated do better
there?

    python experiments/rl/v2x_training.py --out results/v2x-training [--quick] [--kinds lateral,full]
        [--conditions truth,v2x-enhanced,mixture] [--train-seeds 0,1,2] [--seeds 100]
        [--eval-beliefs v2x-enhanced,truth] [--jobs 2]

Both shipped policies fine-tuned (``experiments/rl/finetune_{lateral,full}.toml``) on ground truth, on ESB-SPS
beliefs with 20 interferers and on the belief mixture; every trained policy and the shipped ones evaluated alone
on the same held-out seeds. The conditions, the twins and the tables (``policies.csv``, ``twins.csv``,
``v2x_training.md``): :mod:`rampmerge.campaigns.v2x_training`. Outputs in ``--out``:
``train/<kind>-<condition>-s<seed>/`` (``rampmerge train`` folders, resumable), ``eval/<name>/`` (ESB-SPS) and
``eval-<beliefs>/<name>/`` for the other ``--eval-beliefs`` (``rampmerge evaluate`` folders, resumable).

Full (``make v2x-training``): 3 training seeds, 100 evaluation seeds from 7 000 000. Quick (``--quick``, CI): one
seed, 1 iteration of 200 transitions, 2 evaluation seeds. Measured results: docs/rl.md.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import v2x_training as study
from rampmerge.campaigns.training import run_script
from rampmerge.figures import figure_parser


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", default="results/v2x-training", help="output folder")
    parser.add_argument("--quick", action="store_true", help="1 short iteration, 1 seed, 2 evaluation seeds (CI)")
    kinds = ", ".join(study.KINDS)
    parser.add_argument("--kinds", default=",".join(study.KINDS), help=f"comma-separated policy kinds: {kinds}")
    what = ", ".join(study.CONDITIONS)
    parser.add_argument(
        "--conditions", default=",".join(study.CONDITIONS), help=f"comma-separated training conditions: {what}"
    )
    parser.add_argument("--train-seeds", default=None, help="comma-separated training seeds (default 0,1,2; quick 0)")
    parser.add_argument(
        "--seeds", type=int, help=f"evaluation seeds (default {study.FULL_SEEDS}; quick {study.QUICK_SEEDS})"
    )
    parser.add_argument(
        "--first-seed", type=int, default=study.FIRST_SEED, help=f"first evaluation seed ({study.FIRST_SEED})"
    )
    parser.add_argument(
        "--eval-beliefs", default=study.EVAL_BELIEFS, help="comma-separated evaluation conditions (default "
        f"{study.EVAL_BELIEFS}; also truth, v2x-standard)"
    )  # fmt: skip
    parser.add_argument("--jobs", type=int, default=2, help="evaluation worker processes (default 2)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    out = Path(args.out)
    return run_script(
        lambda: study.campaign(
            out,
            kinds=args.kinds,
            conditions=args.conditions,
            train_seeds=args.train_seeds,
            seeds=args.seeds,
            first_seed=args.first_seed,
            eval_beliefs=args.eval_beliefs,
            jobs=args.jobs,
            quick=args.quick,
            quiet=args.quiet,
        ),
        out,
    )


if __name__ == "__main__":
    sys.exit(main())
