"""fig-trajectories: lateral position y over time of the merging vehicles, the full and lateral RL policies, CACC-TP.

    python experiments/rl/fig_trajectories.py --out results/fig-trajectories [--quick] [--vehicle ramp.1]

Runs ``experiments/fig_trajectories.toml`` (40 s episodes, the same held-out seed for every controller; resumable)
into ``--out``, then writes the tables and PNG of :mod:`rampmerge.campaigns.trajectories_figure` there.
``--quick`` runs the same sweep (it is already a few seconds); it exists so that every figure has one.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import trajectories_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv, sweep_file
from rampmerge.campaigns.rl_figures import read_runs, sweep_figure_parser, takeover_rows
from rampmerge.cli import main as rampmerge_main
from rampmerge.figures import FigureError, fail

EXPERIMENTS = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = sweep_figure_parser(__doc__, "reduced run (the same two episodes here)")
    parser.add_argument(
        "--vehicle", help="merging vehicle of panel (a) (default: the first one every controller took over)"
    )
    parser.add_argument("--seed", type=int, help="episode seed of the panels (default: the sweep's first seed)")
    args = parser.parse_args(argv)
    rc = 0
    if not args.tables_only:
        sweep = sweep_file(EXPERIMENTS, "fig_trajectories", args.quick)
        rc = rampmerge_main(sweep_argv(sweep, args.out, args.jobs, args.quiet))
        if rc not in (0, 1):
            return rc
    try:
        runs = read_runs(args.out)
        seed = figure.choose_seed(runs, args.seed)
        takeover, outcomes = takeover_rows(args.out, runs)
        vehicle = figure.pick_vehicle(outcomes, seed, args.vehicle)
    except FigureError as exc:
        return fail(str(exc))
    vehicles = figure.write_figure(args.out, takeover, outcomes, seed, vehicle)
    print(vehicles.groupby("controller")["outcome"].value_counts().unstack(fill_value=0).to_string())
    print(f"wrote {args.out}/trajectories_takeover.csv, trajectory_vehicles.csv, fig_trajectories.png")
    return rc


if __name__ == "__main__":
    sys.exit(main())
