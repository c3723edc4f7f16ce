"""Shield benchmark: the wall time of a shielded evaluation episode against the unshielded one.

    python experiments/bench/bench_shield.py [--quick] [--seeds N] [--repeats R]

For each shipped policy (lateral, full) and each of N evaluation seeds (from 7 000 000; 4, --quick: 1), one
``rampmerge evaluate`` episode with no shield (the baseline), the predictive shield and the backup shield,
alternating in this process, R times (3; --quick: 1) (:mod:`rampmerge.campaigns.bench.shield_cost`). Prints, per
policy and shield, the median over seeds of the per-seed median wall time's ratio to the baseline's, and the
vehicles the shield took over, and writes ``results/bench/shield.csv`` (one row per policy, shield, seed and
repeat).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from rampmerge.campaigns.bench.shield_cost import FIRST_SEED, REPO_ROOT, shield_episodes, shield_lines
from rampmerge.sim.outputs import write_csv


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 seed, 1 repeat")
    ap.add_argument("--seeds", type=int, default=None, help="evaluation seeds per policy (default 4; --quick: 1)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats (default 3; --quick: 1)")
    ap.add_argument("--out", default=str(REPO_ROOT / "results" / "bench" / "shield.csv"), help="CSV output")
    args = ap.parse_args(argv)
    seeds = range(FIRST_SEED, FIRST_SEED + (args.seeds or (1 if args.quick else 4)))
    table = shield_episodes(seeds, args.repeats or (1 if args.quick else 3))
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_csv(Path(args.out), table)
    print("\n".join(shield_lines(table)))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
