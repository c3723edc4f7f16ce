"""The evaluation table: every merge controller on the same held-out seeds, ground truth or V2X beliefs.

CACC-TP, SUMO's own lane changing (sumo-lc), the full (a, delta) policy and the lateral policy, each alone,
behind the predictive shield and behind the backup-controller shield (``+backup-brake``: its prediction lets the
vehicles ahead brake at 4.5 m/s^2), on the same seeds (common random numbers: the same traffic for every
controller). Each controller is one ``rampmerge evaluate`` run on the shared sweep executor (crash isolation,
resume, progress; ``OUT/<controller>/``), with the evaluation's episode rule (``rampmerge.sim.evaluate``). The
table's columns: :mod:`rampmerge.campaigns.eval_table`.

Full: seeds 7 000 000 .. 7 000 999 (``--seeds 1000``); quick (``--quick``): 5 seeds. Tuning uses seeds from
2 000 000; the report, these.

Under V2X (``--beliefs truth,v2x-enhanced,v2x-standard``): every controller also drives on what C-V2X Mode 4
delivered (ESB-SPS subframe reading or SB-SPS, 20 interferers, ``sim.safety_net = false``, the default), into
``OUT/<beliefs>/<controller>/``; the table gains a ``beliefs`` column and, per controller, the paired cost against
the same controller under ground truth on the same seeds. ``make eval-table-v2x``: 300 seeds.
"""

from __future__ import annotations

import sys
from pathlib import Path

from rampmerge.campaigns import eval_table as table
from rampmerge.campaigns.conditions import BELIEFS, TRUTH
from rampmerge.figures import figure_parser


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    table.add_seed_arguments(parser, "results/eval-table", table.QUICK_SEEDS, table.FULL_SEEDS, table.FIRST_SEED)
    parser.add_argument("--only", help="comma-separated controllers to run (default: all; the table holds those run)")
    parser.add_argument(
        "--lateral-policy",
        default=table.LATERAL_POLICY,
        help=f"policy file of the rl-lateral rows (default {table.LATERAL_POLICY}; e.g. "
        "models/ppo_merge_lateral_extended.npz, the extended-observation policy of the earlier tables)",
    )
    parser.add_argument(
        "--beliefs", default=TRUTH, help=f"comma-separated belief conditions (default {TRUTH}): {', '.join(BELIEFS)}"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    n = args.seeds if args.seeds is not None else (table.QUICK_SEEDS if args.quick else table.FULL_SEEDS)
    only = list(table.NAMES) if not args.only else args.only.split(",")
    out = Path(args.out)

    def make_table() -> table.EvalTable:
        table.check_arguments(n, args.first_seed, args.jobs, only, args.lateral_policy)
        conditions = table.conditions(args.beliefs)
        seeds = list(range(args.first_seed, args.first_seed + n))
        return table.run_table(out, seeds, only, conditions, args.lateral_policy, args.jobs, args.quiet, print)

    return table.script_exit(make_table, f"wrote {out}/eval_table.csv, eval_table.md")


if __name__ == "__main__":
    sys.exit(main())
