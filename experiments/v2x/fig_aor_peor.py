"""fig-aor / fig-peor: AOR(AoI_th, d) and PEOR(e_th, d), SB-SPS vs ESB-SPS, 0/20/40 interferers.

    python experiments/v2x/fig_aor_peor.py --out results/fig-aor-peor [--quick] [--jobs N] [--sweep FILE]

Runs the sweep ``experiments/fig_aor.toml`` (``fig_aor_quick.toml`` with ``--quick``; runner ``v2x-merge``) into
``OUT/sweep`` (resumable), then writes the tables and PNGs of :mod:`rampmerge.campaigns.aor_peor_figure` into OUT.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rampmerge.campaigns import aor_peor_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv
from rampmerge.campaigns.v2x_study import read_runs
from rampmerge.cli import main as rampmerge_main
from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail

EXPERIMENTS = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--sweep", type=Path, default=None, help="sweep file (default experiments/fig_aor[_quick].toml)")
    ap.add_argument("--quick", action="store_true", help="the quick sweep: 2 seeds x 6 s")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--metric", default="both", help="aor, peor or both (tables and plots to write)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    args = ap.parse_args(argv)
    try:
        if args.metric not in ("aor", "peor", "both"):
            raise ConfigError("--metric", args.metric, "aor, peor or both")
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
        sweep = args.sweep or EXPERIMENTS / ("fig_aor_quick.toml" if args.quick else "fig_aor.toml")
        if not sweep.is_file():
            raise ConfigError("--sweep", str(sweep), "an existing sweep file")
    except RampmergeError as exc:
        return fail(str(exc))
    # the sweep's bar is for a person watching; logs stay clean
    quiet = args.quiet or not sys.stderr.isatty()
    code = rampmerge_main(sweep_argv(sweep, args.out / "sweep", args.jobs, quiet))
    if code not in (0, 1):
        return code
    runs = read_runs(args.out / "sweep")
    try:
        figure.schemes_of(runs)
    except RampmergeError as exc:
        return fail(str(exc))
    for metric in figure.METRIC_NAMES if args.metric == "both" else (args.metric,):
        figure.write_metric(runs, metric, args.out)
    print(f"wrote {args.out}/{{aor,peor}}{{,_summary,_diff}}.csv and PNGs ({len(runs)} runs)")
    return code


if __name__ == "__main__":
    sys.exit(main())
