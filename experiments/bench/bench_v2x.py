"""MAC benchmark: simulated seconds per wall second on a straight highway (3 lanes, 2 km ring, 3 subchannels).

    python experiments/bench/bench_v2x.py [--quick]

Each (N, RRI) cell runs in its own process: standard SB-SPS, N = 20, 50, 100, 200, 600, 1000 vehicles at RRI 100 ms
and 20 ms, 1 s warm-up excluded from timing, median of 3 repeats; the kernels' first call with an empty and with a
filled numba cache; the spatial cut-off's cells beside the exact ones (:mod:`rampmerge.campaigns.bench.v2x_speed`).
``--cutoff-error``: the cut-off's error against the exact engine instead (:mod:`rampmerge.campaigns.bench.v2x_cutoff`).
Writes v2x.csv, v2x_first_call.csv, v2x.png and v2x_cutoff.csv (or cutoff_error_*.csv) into ``--out``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rampmerge.campaigns.bench.v2x_cutoff import cutoff_error
from rampmerge.campaigns.bench.v2x_speed import cutoff_cells, speed_table, write_speed_results


def _numbers(text: str, kind: type) -> list:
    return [kind(x) for x in text.split(",") if x]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N = 20, 50 only, 1 repeat of 1 s")
    ap.add_argument("--repeats", type=int, default=3, help="repeats per cell (median reported)")
    ap.add_argument("--sim-s", type=float, default=5.0, help="timed simulated seconds per repeat at N <= 100 "
                    "(scaled by 100 / N above, at least 0.1 s)")  # fmt: skip
    ap.add_argument("--sizes", default="20,50,100,200,600,1000", help="comma-separated vehicle counts")
    ap.add_argument("--rris", default="100,20", help="comma-separated RRIs [ms]")
    ap.add_argument("--out", type=Path, default=Path("results/bench"), help="folder for v2x.csv and v2x.png")
    ap.add_argument("--cutoff-margins", default="10", help="comma-separated v2x.channel.cutoff_margin_db values "
                    "timed separately from the exact engine ('' for none)")  # fmt: skip
    ap.add_argument("--cutoff-sizes", default="600,1000", help="vehicle counts of the cut-off cells")
    ap.add_argument("--cutoff-error", action="store_true", help="instead of timing: the cut-off's error against the "
                    "exact engine over seeds (PDR per distance bin, AOR), into cutoff_error*.csv")  # fmt: skip
    ap.add_argument("--seeds", type=int, default=4, help="seeds of --cutoff-error")
    args = ap.parse_args(argv)
    margins = _numbers(args.cutoff_margins, float)
    if args.cutoff_error:
        cutoff_error(margins, args.seeds, args.out, emit=print, progress=lambda line: print(line, file=sys.stderr,
                                                                                            flush=True))  # fmt: skip
        return 0
    sizes = [20, 50] if args.quick else _numbers(args.sizes, int)
    repeats, sim_s = (1, 1.0) if args.quick else (args.repeats, args.sim_s)
    rris = _numbers(args.rris, int)

    def emit(line: str) -> None:
        print(line, flush=True)

    rows, cold, warm = speed_table(sizes, rris, sim_s, repeats, emit)
    cut_sizes = [] if args.quick else _numbers(args.cutoff_sizes, int)
    cut_rows = cutoff_cells(rows, cut_sizes, rris, margins, sim_s, repeats, emit)
    write_speed_results(rows, cut_rows, args.out, cold["first_block_s"], warm["first_block_s"])
    return 0


if __name__ == "__main__":
    sys.exit(main())
