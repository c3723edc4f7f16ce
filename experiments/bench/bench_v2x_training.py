"""V2X training benchmark: the cost of a training iteration on V2X beliefs against ground truth.

    python experiments/bench/bench_v2x_training.py [--quick] [--iterations N] [--repeats R]

The lateral fine-tuning config shrunk to one env in-process, 400 transitions per iteration and one epoch, for N
iterations (3; --quick: 1), trained under three belief conditions in this run, alternating
(:mod:`rampmerge.campaigns.bench.v2x_training`): baseline ground truth, ESB-SPS beliefs with 20 interferers, and the
per-episode mixture. Prints the median seconds per iteration of each (over the iterations of every repeat) and the
ratio to ground truth.
"""

from __future__ import annotations

import argparse
import sys

from rampmerge.campaigns.bench.v2x_training import iteration_lines, iteration_seconds


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 iteration, 1 repeat")
    ap.add_argument("--iterations", type=int, default=None, help="iterations per training (default 3; --quick: 1)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats (default 3; --quick: 1)")
    args = ap.parse_args(argv)
    iterations = args.iterations or (1 if args.quick else 3)
    repeats = args.repeats or (1 if args.quick else 3)
    print("\n".join(iteration_lines(iteration_seconds(iterations, repeats), iterations, repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
