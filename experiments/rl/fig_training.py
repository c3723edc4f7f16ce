"""fig-training: mean episode reward and success rate per PPO iteration, over several training seeds.

    python experiments/rl/fig_training.py --out results/fig-training [--quick] [--seeds 0,1,2]

Full: ``rampmerge train --config experiments/rl/train_budget.toml --seed S`` for each seed (the ``make train``
budget: 250 iterations of 4000 transitions, 2 env workers). Quick: the same command with
``experiments/rl/train_smoke.toml`` (2 iterations of 400 transitions): it shows that the pipeline runs and what the
curves look like at the start of training, **not** learning. Copy ``runs/ppo_budget`` to ``--out/seed_0`` to
reuse a ``make train`` run. Writes the tables and PNG of :mod:`rampmerge.campaigns.training_figure` into ``--out``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import training_figure as figure
from rampmerge.figures import FigureError, fail, figure_parser, seed_list

REPO = Path(__file__).resolve().parents[2]
BUDGET = REPO / "experiments" / "rl" / "train_budget.toml"
SMOKE = REPO / "experiments" / "rl" / "train_smoke.toml"
SHIPPED = REPO / "models" / "ppo_merge_progress.csv"


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", type=Path, required=True, help="folder for the training runs, tables and PNG")
    parser.add_argument("--quick", action="store_true", help="train_smoke.toml (2 tiny iterations per seed)")
    parser.add_argument("--seeds", default="0,1,2", help="training seeds (default 0,1,2)")
    parser.add_argument("--iterations", type=int, help="override the config's iteration count (e.g. a partial run)")
    parser.add_argument("--no-shipped", action="store_true", help="leave out models/ppo_merge_progress.csv")
    parser.add_argument("--tables-only", action="store_true", help="no training, only rebuild tables and PNG")
    args = parser.parse_args(argv)
    try:
        seeds = seed_list("--seeds", args.seeds)
        if args.iterations is not None and args.iterations < 1:
            raise FigureError(f"--iterations: {args.iterations} is invalid; allowed: >= 1")
    except FigureError as exc:
        return fail(str(exc))
    rc = 0
    for seed in [] if args.tables_only else seeds:
        code = figure.train_seed(SMOKE if args.quick else BUDGET, args.out / f"seed_{seed}", seed, args.iterations)
        if code == 130:
            return code
        if code != 0:
            print(f"warning: training seed {seed} exited with {code}", file=sys.stderr)
            rc = 1
    try:
        frames = [figure.read_progress(args.out / f"seed_{s}" / "progress.csv", s, "trained") for s in seeds]
        if not args.no_shipped:
            frames.append(figure.read_progress(SHIPPED, 0, "shipped"))
    except FigureError as exc:
        return fail(str(exc))
    title = figure.figure_title(args.seeds, args.quick, args.iterations)
    table = figure.write_figure(args.out, frames, title)
    print(table[table["iteration"] == table["iteration"].max()].round(3).to_string(index=False))
    print(f"wrote {args.out}/training_progress.csv, training_band.csv, fig_training.png")
    return rc


if __name__ == "__main__":
    sys.exit(main())
