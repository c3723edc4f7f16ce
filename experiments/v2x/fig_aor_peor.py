"""fig-aor / fig-peor: AOR(AoI_th, d) and PEOR(e_th, d), SB-SPS vs ESB-SPS, 0/20/40 interferers.

    python experiments/v2x/fig_aor_peor.py --out results/fig-aor-peor [--quick] [--jobs N] [--sweep FILE]

Runs the sweep ``experiments/fig_aor.toml`` (``fig_aor_quick.toml`` with ``--quick``; runner ``v2x-merge``,
:mod:`rampmerge.studies.aoi_merge`) into ``OUT/sweep`` (resumable), then writes into OUT: aor.csv / peor.csv (per
seed, long format), aor_summary.csv / peor_summary.csv (mean, 95% CI, n), aor_diff.csv / peor_diff.csv (paired
scheme - standard over shared seeds) and aor.png / peor.png in the paper's layout (one panel per interferer
count, curves per d and scheme). The scheme is the sweep's ``v2x.mac.scheme``; the thresholds and distances are
each run's ``aoi_th_ms``, ``e_th_m`` and ``d_m`` (the runner's config, default the paper's grids).
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from rampmerge.atomic import write_text_atomic
from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail, pyplot, save_png
from rampmerge.stats import describe
from rampmerge.studies.aoi_merge import aor_column, peor_column
from rampmerge.v2x.cli import csv_text

logger = logging.getLogger("fig_aor_peor")

EXPERIMENTS = Path(__file__).resolve().parents[1]


def _rows(metric: str, runs) -> dict[str, list]:
    """Long-format per-seed table of one metric from the sweep's runs.csv (each run's own grids)."""
    th_name = "aoi_th_ms" if metric == "aor" else "e_th_m"
    column = aor_column if metric == "aor" else peor_column
    cols = {"scheme": [], "interferers": [], "seed": [], th_name: [], "d_m": [], "value": []}
    for _, r in runs.sort_values(["scheme", "interferers", "seed"]).iterrows():
        # whole-number thresholds as integers, so the tables read "40" as before the grids became config
        th = [int(t) if metric == "aor" and float(t).is_integer() else t for t in json.loads(r[th_name])]
        for d in json.loads(r["d_m"]):
            for t in th:
                cols["scheme"].append(r["scheme"])
                cols["interferers"].append(int(r["interferers"]))
                cols["seed"].append(int(r["seed"]))
                cols[th_name].append(t)
                cols["d_m"].append(int(d) if float(d).is_integer() else d)
                cols["value"].append(float(r[column(t, d)]))
    return cols


def _mean_ci(values) -> tuple[float, float, int]:
    """Mean, t-based 95% half width and n over the seeds that have a value."""
    d = describe([float(v) for v in values if v == v])  # NaN != NaN: seeds without a value are left out
    return d["mean"], d["ci95_half_width"], d["n"]


def _aggregate(cols: dict[str, list], th_name: str) -> tuple[dict, dict]:
    import pandas as pd

    df = pd.DataFrame(cols)
    summary = {"scheme": [], "interferers": [], th_name: [], "d_m": [], "mean": [], "ci95": [], "n": []}
    for (scheme, itf, th, d), g in df.groupby(["scheme", "interferers", th_name, "d_m"], sort=True):
        mean, half, n = _mean_ci(g["value"])
        for k, v in zip(summary, (scheme, itf, th, d, mean, half, n), strict=False):
            summary[k].append(v)
    wide = df.pivot_table(index=["interferers", th_name, "d_m", "seed"], columns="scheme", values="value")
    diff = {"scheme": [], "interferers": [], th_name: [], "d_m": [], "mean_diff": [], "ci95": [], "n": []}
    for scheme in (s for s in wide.columns if s != "standard"):
        for (itf, th, d), g in wide.groupby(level=[0, 1, 2], sort=True):
            mean, half, n = _mean_ci(g[scheme] - g["standard"])
            for k, v in zip(diff, (scheme, itf, th, d, mean, half, n), strict=False):
                diff[k].append(v)
    return summary, diff


def _plot(
    summary: dict, th_name: str, interferers: list[int], path: Path, ylabel: str, schemes: tuple[str, ...]
) -> None:
    import pandas as pd

    plt = pyplot()
    df = pd.DataFrame(summary)
    fig, axes = plt.subplots(1, len(interferers), figsize=(4.2 * len(interferers), 3.4), sharey=True, squeeze=False)
    distances = sorted(df["d_m"].unique())
    styles = dict(zip(distances, "os^dvp*hx+", strict=False))
    # the paper's colours for its schemes; a scheme added later gets the next colour of the default cycle
    colours = {"standard": "tab:red", "enhanced": "tab:green", "enhanced-resource": "tab:blue"}
    spare = iter(c for c in ("tab:purple", "tab:orange", "tab:brown", "tab:gray") if c not in colours.values())
    for scheme in schemes:
        colours.setdefault(scheme, next(spare, "black"))
    for ax, itf in zip(axes[0], interferers, strict=False):
        for scheme in schemes:
            for d in distances:
                g = df[(df.scheme == scheme) & (df.interferers == itf) & (df.d_m == d)].sort_values(th_name)
                ax.errorbar(
                    g[th_name],
                    g["mean"],
                    yerr=g["ci95"].fillna(0),
                    color=colours[scheme],
                    marker=styles.get(d, "o"),
                    ms=4,
                    lw=1,
                    capsize=2,
                    label=f"{scheme}, d={d} m",
                )
        ax.set_title(f"{itf} interference vehicles")
        ax.set_xlabel("AoI threshold [ms]" if th_name == "aoi_th_ms" else "position error threshold [m]")
        ax.grid(alpha=0.3)
    axes[0][0].set_ylabel(ylabel)
    axes[0][-1].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_png(fig, path, dpi=130, metadata={"Software": None})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--sweep", type=Path, default=None, help="sweep file (default experiments/fig_aor[_quick].toml)")
    ap.add_argument("--quick", action="store_true", help="the quick sweep: 2 seeds x 6 s, about a minute")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--metric", default="both", help="aor, peor or both (tables and plots to write)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar (also off when stderr is not a terminal)")
    args = ap.parse_args(argv)
    import pandas as pd

    from rampmerge.cli import main as rampmerge_main

    try:
        if args.metric not in ("aor", "peor", "both"):
            raise ConfigError("--metric", args.metric, "aor, peor or both")
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
        sweep = args.sweep or EXPERIMENTS / ("fig_aor_quick.toml" if args.quick else "fig_aor.toml")
        if not sweep.is_file():
            raise ConfigError("--sweep", str(sweep), "an existing sweep file")
    except RampmergeError as exc:
        return fail(str(exc))
    sweep_argv = ["sweep", str(sweep), "--out", str(args.out / "sweep")]
    if args.quiet or not sys.stderr.isatty():  # the sweep's bar, for a person watching; logs stay clean
        sweep_argv.append("--quiet")
    if args.jobs is not None:
        sweep_argv += ["--jobs", str(args.jobs)]
    code = rampmerge_main(sweep_argv)
    if code not in (0, 1):
        return code
    runs = pd.read_csv(args.out / "sweep" / "runs.csv").rename(columns={"v2x.mac.scheme": "scheme"})
    interferers = sorted(int(i) for i in runs["interferers"].unique())
    schemes = tuple(sorted(runs["scheme"].unique(), key=lambda s: (s != "standard", s)))
    if "standard" not in schemes:
        return fail("--sweep: no standard runs; allowed: a sweep that includes scheme standard")
    metrics = ("aor", "peor") if args.metric == "both" else (args.metric,)
    for metric in metrics:
        th_name = "aoi_th_ms" if metric == "aor" else "e_th_m"
        cols = _rows(metric, runs)
        summary, diff = _aggregate(cols, th_name)
        fmt = {"value": ".6f", "mean": ".6f", "ci95": ".6f", "mean_diff": ".6f", "e_th_m": ".1f"}
        write_text_atomic(args.out / f"{metric}.csv", csv_text(cols, fmt))
        write_text_atomic(args.out / f"{metric}_summary.csv", csv_text(summary, fmt))
        write_text_atomic(args.out / f"{metric}_diff.csv", csv_text(diff, fmt))
        _plot(summary, th_name, interferers, args.out / f"{metric}.png", metric.upper(), schemes)
    print(f"wrote {args.out}/{{aor,peor}}{{,_summary,_diff}}.csv and PNGs ({len(runs)} runs)")
    return code


if __name__ == "__main__":
    sys.exit(main())
