"""fig-angles: heading Phi and steering delta over time, envelopes over ALL merging vehicles, RL vs CACC-TP.

    python experiments/rl/fig_angles.py --out results/fig-angles [--quick]

Runs ``experiments/fig_angles.toml`` (10 held-out seeds x the controllers, 40 s episodes; ``--quick``:
``fig_angles_quick.toml``, 3 seeds; resumable) into ``--out``, then writes the tables and PNG of
:mod:`rampmerge.campaigns.angles_figure` there.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import angles_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv, sweep_file
from rampmerge.campaigns.rl_figures import read_runs, sweep_figure_parser, takeover_rows
from rampmerge.cli import main as rampmerge_main
from rampmerge.figures import FigureError, fail

EXPERIMENTS = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = sweep_figure_parser(__doc__, "3 seeds instead of 10 (fig_angles_quick.toml)")
    args = parser.parse_args(argv)
    rc = 0
    if not args.tables_only:
        sweep = sweep_file(EXPERIMENTS, "fig_angles", args.quick)
        rc = rampmerge_main(sweep_argv(sweep, args.out, args.jobs, args.quiet))
        if rc not in (0, 1):
            return rc
    try:
        runs = read_runs(args.out)
        takeover, outcomes = takeover_rows(args.out, runs)
    except FigureError as exc:
        return fail(str(exc))
    summary = figure.write_figure(args.out, takeover, outcomes)
    print(summary.round(3).to_string(index=False))
    print(f"wrote {args.out}/angles_envelope.csv, angles_vehicles.csv, angles_summary.csv, fig_angles.png")
    return rc


if __name__ == "__main__":
    sys.exit(main())
