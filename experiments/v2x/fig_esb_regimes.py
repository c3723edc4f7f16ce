"""fig-esb-regimes: where ESB-SPS helps, where it hurts - maps of the paired enhanced - standard AOR and PEOR.

    python experiments/v2x/fig_esb_regimes.py --out results/fig-esb-regimes [--quick] [--jobs N]

Three sweeps of the ``v2x-merge`` runner (the scripted merge scenario of fig-aor, 3GPP-exact sidelink), every cell
with SB-SPS and both ESB-SPS readings on the same seeds (common random numbers), 3 seeds x 10 s after the 2 s
warm-up:

* ``threshold``: RSRP threshold (-110 .. -90 dBm) x interferers (0 .. 60);
* ``layout``: subchannels (2 .. 5) x RRI (20, 50, 100 ms) for two subchannel layouts, 12 + 2 RBs (today's default,
  rate-0.5 BLER table) and 10 RBs (2 SCI + 8 PSSCH at MCS 20, the authors' platform), at 0 and 40 interferers;
* ``lines``: one factor at a time at 0 / 20 / 40 interferers: interferer placement (around the adjusting area or
  the authors' box), radio range (h_E 1 m or 0 m), density (half, the paper's, double).

The other factors stay at the paper's values (RSRP threshold -110 dBm, 3 subchannels of 12 + 2 RBs, RRI 20 ms).
OUT gets each sweep's TOML and folder, ``regimes_<sweep>.csv`` (reading, cell, metric, n, mean, std, CI, sign:
'-' the reading significantly fresher, '+' staler, '0' not distinguishable) and heat maps / line plots
``regimes_<sweep>_<metric>.png``. The quick variant (``--quick``, ~1-2 min) runs 2 seeds x 3 s on corner cells.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path
from typing import Any

import v2x_figlib as lib

from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail, pyplot, save_png

LAYOUTS: dict[str, dict[str, Any]] = {
    "12+2": {"v2x.reception.rbs_per_subchannel": 14, "v2x.reception.sci_rbs": 2, "v2x.reception.bler_table": "auto"},
    "10 (mcs20)": {
        "v2x.reception.rbs_per_subchannel": 10,
        "v2x.reception.sci_rbs": 2,
        "v2x.reception.bler_table": "mcs20-8rb-awgn",
    },
}
"""Subchannel layouts of the layout map: today's (12 PSSCH + 2 SCI RBs, R1-160284 rate 0.5) and the authors'
(10 RBs: 2 SCI + 8 PSSCH, AWGN BLER of MCS 20)."""
AUTHORS_BOX_M = [-575.0, -175.0, -55.0, 5.0]
PAPER_DENSITY = (28.0, 35.0)
"""The scripted scenario's density range per road (veh/km), MergeScenarioConfig's default."""

FULL = {
    "seeds": 3,
    "duration_s": 10.0,
    "thresholds": [-110.0, -105.0, -100.0, -95.0, -90.0],
    "interferers": [0, 20, 40, 60],
    "subchannels": [2, 3, 4, 5],
    "rri_ms": [20, 50, 100],
    "layout_interferers": [0, 40],
    "line_interferers": [0, 20, 40],
}
QUICK = {
    "seeds": 2,
    "duration_s": 3.0,
    "thresholds": [-110.0, -90.0],
    "interferers": [0, 40],
    "subchannels": [2, 5],
    "rri_ms": [20, 100],
    "layout_interferers": [40],
    "line_interferers": [40],
}


def _spec(description: str, p: dict[str, Any], grid: dict[str, list], cases: list | None = None) -> dict[str, Any]:
    base = {"duration_s": p["duration_s"], "warmup_s": 2.0}
    return lib.v2x_merge_sweep(description, p["seeds"], base, {**grid, "v2x.mac.scheme": list(lib.SCHEMES)}, cases)


def specs(p: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """The three sweeps (name -> sweep TOML data)."""
    threshold = _spec(
        "ESB-SPS regimes: RSRP threshold x interferers",
        p,
        {"interferers": p["interferers"], "v2x.mac.rsrp_threshold_dbm": p["thresholds"]},
    )
    layout = _spec(
        "ESB-SPS regimes: subchannel layout x RRI",
        p,
        {
            "interferers": p["layout_interferers"],
            "v2x.mac.subchannels": p["subchannels"],
            "v2x.mac.rri_ms": p["rri_ms"],
        },
        cases=list(LAYOUTS.values()),
    )
    # one factor at a time; the first case states the paper's values explicitly (a case needs a key)
    lines = _spec(
        "ESB-SPS regimes: placement, radio range, density, one at a time",
        p,
        {"interferers": p["line_interferers"]},
        cases=[
            {"v2x.channel.environment_height_m": 1.0},
            {"scenario.interferer_box_m": AUTHORS_BOX_M},
            {"v2x.channel.environment_height_m": 0.0},
            {
                "scenario.density_min_veh_per_km": PAPER_DENSITY[0] / 2,
                "scenario.density_max_veh_per_km": PAPER_DENSITY[1] / 2,
            },
            {
                "scenario.density_min_veh_per_km": PAPER_DENSITY[0] * 2,
                "scenario.density_max_veh_per_km": PAPER_DENSITY[1] * 2,
            },
        ],
    )
    return {"threshold": threshold, "layout": layout, "lines": lines}


def _layout_name(row) -> str:
    return "10 (mcs20)" if int(row["v2x.reception.rbs_per_subchannel"]) == 10 else "12+2"


def _line_name(row) -> str:
    """Which factor a lines cell changes (the others at the paper's values). The runs table fills every cell key
    with the run's resolved value, so a factor is recognised by its departure from the paper's value."""
    box = row.get("scenario.interferer_box_m")
    if isinstance(box, str) and box:
        return "authors' box"
    dmin, dmax = row.get("scenario.density_min_veh_per_km"), row.get("scenario.density_max_veh_per_km")
    if dmin == dmin and dmin is not None and (float(dmin), float(dmax)) != PAPER_DENSITY:
        return f"density {dmin:g}-{dmax:g}/km"
    if float(row.get("v2x.channel.environment_height_m", 1.0)) == 0.0:
        return "h_E 0 m"
    return "paper"


def _heatmaps(table, x: str, y: str, panels: list[tuple[str, dict]], metric: str, path: Path, title: str) -> None:
    plt = pyplot()
    ncol = 2
    nrow = (len(panels) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(5.2 * ncol, 3.6 * nrow), squeeze=False)
    sub = table[table["metric"] == metric]
    vmax = max(float(sub["mean"].abs().max()), 1e-3) if len(sub) else 1.0
    for ax, (name, where) in zip(axes.flat, panels, strict=False):
        cell = sub
        for k, v in where.items():
            cell = cell[cell[k] == v]
        xs = sorted(cell[x].unique())
        ys = sorted(cell[y].unique())
        grid = [[float("nan")] * len(xs) for _ in ys]
        for _, r in cell.iterrows():
            grid[ys.index(r[y])][xs.index(r[x])] = r["mean"]
        im = ax.imshow(grid, cmap="RdBu_r", vmin=-vmax, vmax=vmax, origin="lower", aspect="auto")
        for _, r in cell.iterrows():
            mark = {"-": " *", "+": " *"}.get(lib.significant(r), "")
            ax.text(xs.index(r[x]), ys.index(r[y]), f"{r['mean']:+.3f}{mark}\n+-{r['ci95_half_width']:.3f}",
                    ha="center", va="center", fontsize=7)  # fmt: skip
        ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
        ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
        ax.set_xlabel(x.split(".")[-1])
        ax.set_ylabel(y.split(".")[-1])
        ax.set_title(name, fontsize=9)
        fig.colorbar(im, ax=ax, shrink=0.8)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    fig.suptitle(f"{title}: {metric} enhanced - standard (blue: ESB-SPS fresher; * 95% CI excludes 0)", fontsize=10)
    fig.tight_layout()
    save_png(fig, path, metadata={"Software": None})


def _lines_plot(table, metric: str, path: Path) -> None:
    plt = pyplot()
    sub = table[table["metric"] == metric]
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharey=True)
    for ax, reading in zip(axes, lib.READINGS, strict=True):
        part = sub[sub["reading"] == reading]
        for name, g in part.groupby("factor", sort=True):
            g = g.sort_values("interferers")
            ax.errorbar(g["interferers"], g["mean"], yerr=g["ci95_half_width"], marker="o", capsize=3, label=name)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel("interferers")
        ax.set_title(reading, fontsize=9)
    axes[0].set_ylabel(f"{metric}: enhanced - standard")
    axes[1].legend(fontsize=7)
    fig.tight_layout()
    save_png(fig, path, metadata={"Software": None})


def reduce(name: str, folder: Path, out: Path) -> None:
    runs = lib.read_runs(folder)
    if name == "threshold":
        table = lib.paired(runs, ["interferers", "v2x.mac.rsrp_threshold_dbm"])
        lib.write_table(table, out / "regimes_threshold.csv")
        panels = [(reading, {"reading": reading}) for reading in lib.READINGS]
        for metric in lib.METRICS:
            _heatmaps(table, "interferers", "v2x.mac.rsrp_threshold_dbm", panels, metric,
                      out / f"regimes_threshold_{metric}.png", "RSRP threshold x interferers")  # fmt: skip
    elif name == "layout":
        runs["layout"] = [_layout_name(r) for _, r in runs.iterrows()]
        table = lib.paired(runs, ["layout", "interferers", "v2x.mac.subchannels", "v2x.mac.rri_ms"])
        lib.write_table(table, out / "regimes_layout.csv")
        panels = [
            (f"{reading}, {layout} RBs, {itf} interferers", {"reading": reading, "layout": layout, "interferers": itf})
            for layout in sorted(table["layout"].unique())
            for itf in sorted(table["interferers"].unique())
            for reading in lib.READINGS
        ]
        for metric in lib.METRICS:
            _heatmaps(table, "v2x.mac.rri_ms", "v2x.mac.subchannels", panels, metric,
                      out / f"regimes_layout_{metric}.png", "subchannels x RRI")  # fmt: skip
    else:
        runs["factor"] = [_line_name(r) for _, r in runs.iterrows()]
        table = lib.paired(runs, ["factor", "interferers"])
        lib.write_table(table, out / "regimes_lines.csv")
        for metric in lib.METRICS:
            _lines_plot(table, metric, out / f"regimes_lines_{metric}.png")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="2 seeds x 3 s on corner cells (~1-2 min)")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--only", default=None, help="one sweep: threshold, layout or lines (default: all three)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    all_specs = specs(QUICK if args.quick else FULL)
    try:
        if args.only is not None and args.only not in all_specs:
            raise ConfigError("--only", args.only, ", ".join(all_specs))
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
    except RampmergeError as exc:
        return fail(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    worst = 0
    for name, spec in all_specs.items():
        if args.only and name != args.only:
            continue
        code, folder = lib.run_study(name, spec, args.out, args.jobs, args.quiet)
        if code not in (0, 1):
            return code
        worst = max(worst, code)
        reduce(name, folder, args.out)
        print(f"wrote {args.out}/regimes_{name}.csv and PNGs")
    return worst


if __name__ == "__main__":
    sys.exit(main())
