"""fig-platform: how each switch of the authors' platform moves the ESB-SPS - SB-SPS difference.

    python experiments/v2x/fig_platform.py --out results/fig-platform [--quick] [--jobs N]

Runs the three sweeps of :mod:`rampmerge.campaigns.platform_figure` (switches, choices, released selection) into
OUT, each written there as TOML first (resumable), and writes their tables and PNG into OUT. The quick variant
(``--quick``) runs 2 seeds x 3 s on four cases and 40 interferers.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from rampmerge.campaigns import platform_figure as figure
from rampmerge.campaigns.figure_sweep import sweep_argv
from rampmerge.campaigns.v2x_study import write_study
from rampmerge.cli import main as rampmerge_main
from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="2 seeds x 3 s on four cases")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = figure.QUICK if args.quick else figure.FULL
    try:
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
    except RampmergeError as exc:
        return fail(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    quiet = args.quiet or not sys.stderr.isatty()
    studies = [
        ("switches", figure.spec(p), lambda folder: figure.reduce(folder, args.out, figure.cases(p["cases"])),
         "platform_switches.csv and .png"),
        ("choices", figure.choices_spec(p), lambda folder: figure.reduce_choices(folder, args.out),
         "platform_choices.csv and platform_choices_effect.csv"),
        ("released", figure.released_spec(p), lambda folder: figure.reduce_released(folder, args.out),
         "platform_released_selection.csv"),
    ]  # fmt: skip
    worst = 0
    for name, spec, reduce, written in studies:
        toml_path, folder = write_study(name, spec, args.out)
        code = rampmerge_main(sweep_argv(toml_path, folder, args.jobs, quiet))
        if code not in (0, 1):
            return code
        worst = max(worst, code)
        reduce(folder)
        print(f"wrote {args.out}/{written}")
    return worst


if __name__ == "__main__":
    sys.exit(main())
