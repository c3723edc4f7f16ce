"""fig-aor / fig-peor: AOR(AoI_th, d) and PEOR(e_th, d) per scheme and interferer count, from the runs of a
``v2x-merge`` sweep (:mod:`rampmerge.studies.aoi_merge`).

:func:`write_metric` writes, for ``aor`` or ``peor``: ``<metric>.csv`` (per seed, long format),
``<metric>_summary.csv`` (mean, 95% CI, n), ``<metric>_diff.csv`` (paired scheme - standard over shared seeds) and
``<metric>.png`` in the paper's layout (one panel per interferer count, curves per d and scheme). The scheme is the
sweep's ``v2x.mac.scheme``; the thresholds and distances are each run's ``aoi_th_ms``, ``e_th_m`` and ``d_m``
(the runner's config, default the paper's grids).
"""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from rampmerge.atomic import write_text_atomic
from rampmerge.figures import FigureError, pyplot, save_png
from rampmerge.stats import describe
from rampmerge.studies.aoi_merge import aor_column, peor_column
from rampmerge.sweep.paired import paired_difference
from rampmerge.v2x.cli import csv_text

METRIC_NAMES = ("aor", "peor")
FORMATS = {"value": ".6f", "mean": ".6f", "ci95": ".6f", "mean_diff": ".6f", "e_th_m": ".1f"}
"""Fixed float formatting of the tables (same runs, same bytes)."""


def threshold_name(metric: str) -> str:
    """The threshold column of ``metric``: the AoI threshold of AOR, the position-error threshold of PEOR."""
    return "aoi_th_ms" if metric == "aor" else "e_th_m"


def schemes_of(runs: pd.DataFrame) -> tuple[str, ...]:
    """The sweep's schemes, ``standard`` first (the reference of the paired table); a :class:`FigureError`
    when the sweep has no standard runs."""
    schemes = tuple(sorted(runs["scheme"].unique(), key=lambda s: (s != "standard", s)))
    if "standard" not in schemes:
        raise FigureError("--sweep: no standard runs; allowed: a sweep that includes scheme standard")
    return schemes


def rows(metric: str, runs: pd.DataFrame) -> dict[str, list]:
    """Long-format per-seed table of one metric from the sweep's runs.csv (each run's own grids)."""
    th_name = threshold_name(metric)
    column = aor_column if metric == "aor" else peor_column
    cols: dict[str, list] = {"scheme": [], "interferers": [], "seed": [], th_name: [], "d_m": [], "value": []}
    for _, r in runs.sort_values(["scheme", "interferers", "seed"]).iterrows():
        # whole-number AoI thresholds as integers, so the tables read "40", not "40.0"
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


def _mean_ci(values: pd.Series) -> tuple[float, float, int]:
    """Mean, t-based 95% half width and n over the seeds that have a value."""
    d = describe([float(v) for v in values if v == v])  # NaN != NaN: seeds without a value are left out
    return d["mean"], d["ci95_half_width"], d["n"]


def aggregate(cols: dict[str, list], th_name: str) -> tuple[dict, dict]:
    """The summary (per scheme, interferers, threshold, d: mean, CI, n) and the paired difference of each scheme
    against ``standard`` over the shared seeds."""
    df = pd.DataFrame(cols)
    summary: dict[str, list] = {
        "scheme": [],
        "interferers": [],
        th_name: [],
        "d_m": [],
        "mean": [],
        "ci95": [],
        "n": [],
    }
    for (scheme, itf, th, d), g in df.groupby(["scheme", "interferers", th_name, "d_m"], sort=True):
        mean, half, n = _mean_ci(g["value"])
        for k, v in zip(summary, (scheme, itf, th, d, mean, half, n), strict=False):
            summary[k].append(v)
    wide = df.pivot_table(index=["interferers", th_name, "d_m", "seed"], columns="scheme", values="value")
    diff: dict[str, list] = {"scheme": [], "interferers": [], th_name: [], "d_m": [], "mean_diff": [], "ci95": [],
                             "n": []}  # fmt: skip
    for scheme in (s for s in wide.columns if s != "standard"):
        for (itf, th, d), g in wide.groupby(level=[0, 1, 2], sort=True):
            mean, half, n = paired_difference(g[scheme], g["standard"])
            for k, v in zip(diff, (scheme, itf, th, d, mean, half, n), strict=False):
                diff[k].append(v)
    return summary, diff


def plot(
    summary: dict, th_name: str, interferers: list[int], path: Path, ylabel: str, schemes: tuple[str, ...]
) -> None:
    """One panel per interferer count: the metric against the threshold, a curve per distance and scheme."""
    plt = pyplot()
    df = pd.DataFrame(summary)
    fig, axes = plt.subplots(1, len(interferers), figsize=(4.2 * len(interferers), 3.4), sharey=True, squeeze=False)
    distances = sorted(df["d_m"].unique())
    styles = dict(zip(distances, "os^dvp*hx+", strict=False))
    # the paper's colours for its schemes; any other scheme gets the next colour of the default cycle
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


def write_metric(runs: pd.DataFrame, metric: str, out: Path) -> None:
    """The three tables and the PNG of ``metric`` (``aor`` or ``peor``) into ``out``."""
    th_name = threshold_name(metric)
    interferers = sorted(int(i) for i in runs["interferers"].unique())
    cols = rows(metric, runs)
    summary, diff = aggregate(cols, th_name)
    write_text_atomic(out / f"{metric}.csv", csv_text(cols, FORMATS))
    write_text_atomic(out / f"{metric}_summary.csv", csv_text(summary, FORMATS))
    write_text_atomic(out / f"{metric}_diff.csv", csv_text(diff, FORMATS))
    plot(summary, th_name, interferers, out / f"{metric}.png", metric.upper(), schemes_of(runs))
