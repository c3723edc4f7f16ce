"""fig-esb-regimes: where ESB-SPS helps, where it hurts - maps of the paired enhanced - standard AOR and PEOR.

    python experiments/v2x/fig_esb_regimes.py --out results/fig-esb-regimes [--quick] [--jobs N] [--only NAME]

Runs the three sweeps of :mod:`rampmerge.campaigns.esb_regimes_figure` (threshold, layout, lines) into OUT, each
written there as TOML first (resumable), and writes ``regimes_<sweep>.csv`` and its PNGs into OUT. The quick
variant (``--quick``) runs 2 seeds x 3 s on corner cells.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from rampmerge.campaigns import esb_regimes_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv
from rampmerge.campaigns.v2x_study import write_study
from rampmerge.cli import main as rampmerge_main
from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="2 seeds x 3 s on corner cells")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--only", default=None, help="one sweep: threshold, layout or lines (default: all three)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    all_specs = figure.specs(figure.QUICK if args.quick else figure.FULL)
    try:
        if args.only is not None and args.only not in all_specs:
            raise ConfigError("--only", args.only, ", ".join(all_specs))
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
    except RampmergeError as exc:
        return fail(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    quiet = args.quiet or not sys.stderr.isatty()
    worst = 0
    for name, spec in all_specs.items():
        if args.only and name != args.only:
            continue
        toml_path, folder = write_study(name, spec, args.out)
        code = rampmerge_main(sweep_argv(toml_path, folder, args.jobs, quiet))
        if code not in (0, 1):
            return code
        worst = max(worst, code)
        figure.reduce(name, folder, args.out)
        print(f"wrote {args.out}/regimes_{name}.csv and PNGs")
    return worst


if __name__ == "__main__":
    sys.exit(main())
