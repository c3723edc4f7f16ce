"""The scenario table: CACC-TP, SUMO's lane changing and the shipped lateral policy on every road family.

Families (``rampmerge.families.FAMILIES``): the paper's parallel acceleration lane, three main lanes, a taper merge
and a lane drop. Each controller on each family is one ``rampmerge evaluate`` run on the shared sweep executor
(``OUT/<family>/<controller>/``, resumable), ground truth, safety net off, on the same seeds, so every row is paired
with CACC-TP on its family. The lateral policy was trained on the paper's road: ``success vs paper road`` is how
far it carries over. Columns: :mod:`rampmerge.campaigns.eval_scenarios`.

Full: 300 seeds from 7 100 000 per family (``make eval-scenarios``); quick (``--quick``): 2 seeds.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import eval_scenarios as table
from rampmerge.campaigns.eval_table import LATERAL_POLICY, add_seed_arguments, check_seed_arguments, script_exit
from rampmerge.families import FAMILIES
from rampmerge.figures import figure_parser


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    add_seed_arguments(
        parser, "results/eval-scenarios", table.QUICK_SEEDS, table.FULL_SEEDS, table.FIRST_SEED, " per family"
    )
    parser.add_argument(
        "--families", default=",".join(FAMILIES), help=f"comma-separated families (default: {', '.join(FAMILIES)})"
    )
    parser.add_argument("--only", default=",".join(table.NAMES), help="comma-separated controllers (default: all)")
    parser.add_argument(
        "--lateral-policy", default=LATERAL_POLICY, help=f"the rl-lateral rows' policy file (default {LATERAL_POLICY})"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    n = args.seeds if args.seeds is not None else (table.QUICK_SEEDS if args.quick else table.FULL_SEEDS)
    out = Path(args.out)

    def make_table() -> table.ScenarioTable:
        check_seed_arguments(n, args.first_seed, args.jobs)
        names, only = table.families(args.families), table.controllers(args.only)
        seeds = list(range(args.first_seed, args.first_seed + n))
        return table.run_table(out, seeds, names, only, args.lateral_policy, args.jobs, args.quiet, print)

    return script_exit(make_table, f"wrote {out}/{table.TABLE_NAMES[0]}, {table.TABLE_NAMES[1]}")


if __name__ == "__main__":
    sys.exit(main())
