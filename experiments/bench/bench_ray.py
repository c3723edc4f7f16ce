"""Env workers on Ray vs local processes: transitions per second of PPO's collection, measured in one run.

    python experiments/bench/bench_ray.py [--quick] [--workers N] [--steps S] [--repeats R]

Both backends of ``rampmerge train --workers N`` step the same N SUMO merge envs from the same seed with the same
actions for S steps (:mod:`rampmerge.campaigns.bench.env_backends`): baseline spawned processes over pipes, new
Ray actors on a local Ray instance of N CPUs. A transition is one valid slot stepped. Start-up is timed apart.
Prints transitions/s of each (best of R, alternating), the ratio Ray / local, and checks that both stepped the same
episodes (exit 1 if not).
"""

from __future__ import annotations

import argparse
import sys

from rampmerge.campaigns.bench.env_backends import backend_lines, run_backend_bench


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="300 steps, 1 repeat")
    ap.add_argument("--workers", type=int, default=2, help="env workers of each backend (default 2)")
    ap.add_argument("--steps", type=int, default=None, help="env steps per measurement (default 1000; --quick 300)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats, best kept (default 3; --quick 1)")
    args = ap.parse_args(argv)
    steps = args.steps or (300 if args.quick else 1000)
    repeats = args.repeats or (1 if args.quick else 3)
    bench = run_backend_bench(args.workers, steps, repeats)
    print("\n".join(backend_lines(bench)))
    if not bench.same_episodes:
        print("error: the two backends stepped different episodes", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
