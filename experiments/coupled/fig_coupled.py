"""Tables and figure of the V2X-coupled merge experiment, from a finished sweep folder.

    python experiments/coupled/fig_coupled.py results/fig-coupled

Reads ``runs.csv`` of ``experiments/fig_coupled.toml`` (or its quick variant) and writes the tables and PNG of
:mod:`rampmerge.campaigns.coupled_figure` into the same folder.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import coupled_figure as figure
from rampmerge.figures import FigureError, fail, figure_parser


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("sweep_dir", type=Path, help="folder of a finished fig_coupled sweep")
    args = parser.parse_args(argv)
    try:
        runs = figure.read_runs(args.sweep_dir)
    except FigureError as exc:
        return fail(str(exc))
    table = figure.write_figure(runs, args.sweep_dir)
    print(figure.compact_view(table).round(3).to_string())
    print(
        f"wrote {args.sweep_dir}/coupled_table.csv, coupled_paired.csv, coupled_leaders_paired.csv, "
        "coupled_correction_paired.csv, fig_coupled.png"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
