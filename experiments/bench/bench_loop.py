"""Benchmark: the traffic loop versus the bare ``sumo`` binary on the same scenarios.

20 episodes of 40 s at the paper's densities, perfect beliefs and (``--coupled``) V2X-coupled in a fresh process,
against the same vehicles as whole ``sumo`` processes and as native libsumo in-process: what is timed is
:mod:`rampmerge.campaigns.bench.loop`. Prints totals, the ratios and simulated seconds per wall second; median of 3
repeats; writes ``loop.csv``.
Run: ``make bench`` (or ``python experiments/bench/bench_loop.py [--coupled]``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from tqdm import tqdm

from rampmerge.campaigns.bench.loop import run_loop_bench
from rampmerge.sim.outputs import write_csv


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true", help="4 episodes, 1 repeat (smoke run)")
    parser.add_argument("--coupled", action="store_true", help="also time the V2X-coupled loop (40 interferers)")
    parser.add_argument("--out", type=Path, default=Path("results/bench"), help="folder for loop.csv")
    parser.add_argument("--quiet", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    args = parser.parse_args()
    episodes, repeats = (4, 1) if args.quick else (args.episodes, args.repeats)
    # One tick per timed batch of episodes (never inside a timed region); disable=None: off on a non-terminal.
    bar_options = {"unit": "batch", "file": sys.stderr, "disable": True if args.quiet else None}
    bar = tqdm(total=repeats * 3, desc=f"bench loop ({episodes} episodes a batch)", **bar_options)

    def emit(line: str) -> None:
        bar.close()  # the report's lines start after the last timed batch
        print(line)

    table = run_loop_bench(episodes, repeats, args.coupled, emit=emit, on_batch=lambda: bar.update(1))
    bar.close()
    write_csv(args.out / "loop.csv", table)
    print(f"  wrote {args.out / 'loop.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
