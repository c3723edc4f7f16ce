"""fig-objective: the paper's objective per merging vehicle and per episode versus the number of vehicles, the full and
the lateral RL policy vs CACC-TP.

    python experiments/rl/fig_objective.py --out results/fig-objective [--quick]

Runs ``experiments/fig_objective.toml`` (fixed densities 15 / 20 / 28 / 35 / 40 veh/km, i.e. 3 / 4 / 6 / 7 / 8
vehicles per road, x the three controllers x 30 held-out seeds, 40 s episodes; ``--quick``:
``fig_objective_quick.toml``, 2 seeds of the four densities from 20 veh/km; resumable) into ``--out``, then writes
the tables and PNG of :mod:`rampmerge.campaigns.objective_figure` there.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import objective_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv, sweep_file
from rampmerge.campaigns.rl_figures import read_runs, sweep_figure_parser
from rampmerge.cli import main as rampmerge_main
from rampmerge.figures import FigureError, fail

EXPERIMENTS = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = sweep_figure_parser(__doc__, "2 seeds of four densities (fig_objective_quick.toml)")
    args = parser.parse_args(argv)
    rc = 0
    if not args.tables_only:
        sweep = sweep_file(EXPERIMENTS, "fig_objective", args.quick)
        rc = rampmerge_main(sweep_argv(sweep, args.out, args.jobs, args.quiet))
        if rc not in (0, 1):
            return rc
    try:
        table = figure.write_figure(args.out, read_runs(args.out))
    except FigureError as exc:
        return fail(str(exc))
    print(figure.compact_view(table).round(3).to_string())
    print(f"wrote {args.out}/objective_runs.csv, objective_table.csv, objective_paired.csv, objective_rates.csv, "
          "fig_objective.png")  # fmt: skip
    return rc


if __name__ == "__main__":
    sys.exit(main())
