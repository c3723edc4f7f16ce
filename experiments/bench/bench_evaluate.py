"""Evaluate benchmark: ``rampmerge evaluate`` on the sweep executor vs a private process pool.

    python experiments/bench/bench_evaluate.py [--quick] [--seeds N] [--jobs 2]

The shipped policy (models/ppo_merge.npz) on the paper's scenario, N held-out seeds (20; --quick: 8), ``--jobs``
workers, both ways in the same run (:mod:`rampmerge.campaigns.bench.evaluate_pool`): baseline a ``spawn``
multiprocessing Pool (maxtasksperchild=20, chunksize 1) mapping :func:`rampmerge.sim.evaluate.evaluate_seed`, new
:func:`rampmerge.sweep.evaluate.run_evaluation`. Both write their tables, which must be the same bytes. Prints wall
seconds of each (best of ``--repeats``, alternating) and the ratio new / old; target <= 1.2. Exit 1 if the tables
differ.
"""

from __future__ import annotations

import argparse
import sys

from rampmerge.campaigns.bench.evaluate_pool import SeedsFailedError, evaluate_lines, run_evaluate_bench


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 seeds, 2 repeats")
    ap.add_argument("--seeds", type=int, default=None, help="held-out seeds (default 20; --quick: 8)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of both (default 2)")
    ap.add_argument("--chunk", type=int, default=None, help="seeds per worker process of the new way (default 20)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats, best kept (default 3; --quick 2)")
    args = ap.parse_args(argv)
    n = args.seeds or (8 if args.quick else 20)
    repeats = args.repeats or (2 if args.quick else 3)
    try:
        bench = run_evaluate_bench(n, args.jobs, args.chunk, repeats)
    except SeedsFailedError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    print("\n".join(evaluate_lines(bench)))
    return 0 if bench.same_tables else 1


if __name__ == "__main__":
    sys.exit(main())
