"""Benchmark: what the CPU-independent maths (rampmerge.detmath, no BLAS in the policy) costs.

    python experiments/bench/bench_detmath.py [--quick] [--baseline REV]

Two parts, each measured against a baseline in the same run (:mod:`rampmerge.campaigns.bench.detmath_cost`):
detmath's functions and the numpy policy's forward pass against numpy / math / BLAS in this process (median of 5),
then this tree against a git worktree of ``--baseline REV`` (default the last commit before detmath), in fresh
processes, alternating ``--repeats`` times (median): 4 coupled V2X episodes of 40 s with the lateral policy, 4
ground-truth episodes of the full policy behind the predictive shield, and ``rampmerge evaluate`` of the full
policy on 8 seeds. Prints each ratio new / old; the target is <= 1.05.

Run: ``make bench`` (or this script; ``--quick``: 2 episodes, 1 repeat of the loop, 4 evaluation seeds).
"""

from __future__ import annotations

import argparse
import sys

from rampmerge.campaigns.bench.detmath_cost import (
    DEFAULT_BASELINE,
    BaselineError,
    baseline_worktree,
    function_lines,
    function_ratios,
    tree_lines,
    tree_samples,
)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 episodes, 1 repeat, 4 evaluation seeds")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"git revision to compare with ({DEFAULT_BASELINE})")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats of the loop part (default 3)")
    ap.add_argument("--no-loop", action="store_true", help="the function part only")
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    episodes, seeds = (2, 4) if args.quick else (4, 8)
    print("\n".join(function_lines(function_ratios())))
    if args.no_loop:
        return 0
    try:
        with baseline_worktree(args.baseline) as base:
            samples = tree_samples(base, episodes, seeds, repeats)
    except BaselineError as err:
        print(f"error: --baseline: {err}")
        return 2
    print("\n".join(tree_lines(samples, args.baseline, episodes, seeds, repeats)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
