"""fig-aor / fig-peor: AOR(AoI_th, d) and PEOR(e_th, d), standard vs enhanced Mode 4, 0/20/40 interferers.

    python experiments/v2x/fig_aor_peor.py --metric both --out results/fig_aor_peor [--quick]

Per (interferers, seed) both schemes run on the same scenario and the same engine seed (common random numbers).
Writes aor.csv / peor.csv (per seed), aor_summary.csv / peor_summary.csv (mean, 95% CI, n), aor_diff.csv /
peor_diff.csv (paired enhanced - standard), aor.png / peor.png, and run_config.json.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from rampmerge.config_io import to_mapping
from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.v2x.cli import csv_text, write_text_atomic
from rampmerge.v2x.config import MacConfig, SidelinkConfig
from rampmerge.v2x.metrics import aoi_over_rate, latest_delivery_index, mean_ci95, position_error_over_rate
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

logger = logging.getLogger("fig_aor_peor")

AOI_TH_MS = np.arange(40, 121, 10)
E_TH_M = np.arange(1.0, 5.01, 0.5)
D_M = np.array([50, 100, 150, 200])
SCHEMES = ("standard", "enhanced")


def run_once(scheme: str, interferers: int, seed: int, duration_s: float, warmup_s: float = 2.0) -> dict:
    """One merge run; returns control-instant samples (aoi_ms, error_m, distance_m)."""
    root = np.random.SeedSequence([seed, interferers])
    mob_seed, engine_seed, ctrl_seed = root.spawn(3)
    scn = MergeScenario(
        MergeScenarioConfig(interferers=interferers, duration_s=duration_s, warmup_s=warmup_s),
        np.random.default_rng(mob_seed),
    )
    cfg = SidelinkConfig(mac=MacConfig(scheme=scheme, rri_ms=20, subchannels=3, t1_ms=4, t2_ms=20, keep_prob=0.0))
    engine = SidelinkEngine(cfg, engine_seed)
    for vid in scn.interferer_ids:
        engine.add_vehicle(vid)
    end_ms = round((warmup_s + duration_s) * 1000)
    batches = []
    on_air: set = set()
    for t in range(0, end_ms, 100):
        tx_mask = scn.transmitting(t)
        now_on = {scn.ids[i] for i in np.flatnonzero(tx_mask)}
        for vid in sorted(on_air - now_on, key=scn.index.get):
            engine.remove_vehicle(vid)
        for vid in sorted(now_on - on_air, key=scn.index.get):
            engine.add_vehicle(vid)
        on_air = now_on
        batches.append(engine.advance(t + 100, scn.state_fn(engine.active_ids)))
    rx_uid = np.concatenate([b.receiver_uid for b in batches])
    tx_uid = np.concatenate([b.sender_uid for b in batches])
    gen = np.concatenate([b.generation_ms for b in batches])
    deliv = np.concatenate([b.delivery_ms for b in batches])
    px = np.concatenate([b.x_m for b in batches])
    py = np.concatenate([b.y_m for b in batches])
    # Map engine uids to scenario indices (interferers -> -1).
    scn_of_uid = np.array([scn.index[v] if scn.index[v] < scn.n_scenario else -1 for v in engine.ids] + [-1])
    r_s, t_s = scn_of_uid[rx_uid], scn_of_uid[tx_uid]
    keep = (r_s >= 0) & (t_s >= 0)
    n = scn.n_scenario
    link_d = r_s[keep] * n + t_s[keep]
    gen, deliv, px, py = gen[keep], deliv[keep], px[keep], py[keep]

    # Control instants: every control period at a random per-vehicle phase, while observed in the measurement span.
    phase = np.random.default_rng(ctrl_seed).integers(0, 100, n)
    start = int(warmup_s * 1000)
    ticks = np.arange(start, end_ms, 100)
    aoi_all, err_all, dist_all = [], [], []
    for tick in ticks:
        t_obs = tick + phase
        t_obs = t_obs[t_obs < end_ms]
        obs_idx = np.arange(t_obs.size)
        if not t_obs.size:
            continue
        observed = scn.observed(t_obs)[obs_idx, obs_idx]
        o = obs_idx[observed]
        if not o.size:
            continue
        tq = t_obs[o]
        xs, ys = scn.scenario_xy(tq)  # (len(o), n): every vehicle at each observer's instant
        vis = scn.observed(tq)
        oo, tt = np.nonzero(vis)
        oo_v = o[oo]
        m = oo_v != tt
        oo, oo_v, tt = oo[m], oo_v[m], tt[m]
        dist = np.hypot(xs[oo, oo_v] - xs[oo, tt], ys[oo, oo_v] - ys[oo, tt])
        q_ms = tq[oo]
        idx = latest_delivery_index(link_d, deliv, oo_v * n + tt, q_ms)
        has = idx >= 0
        aoi = np.where(has, q_ms - gen[np.maximum(idx, 0)], np.inf)
        err = np.where(has, np.hypot(px[np.maximum(idx, 0)] - xs[oo, tt], py[np.maximum(idx, 0)] - ys[oo, tt]), np.inf)
        aoi_all.append(aoi)
        err_all.append(err)
        dist_all.append(dist)
    return {
        "aoi_ms": np.concatenate(aoi_all),
        "error_m": np.concatenate(err_all),
        "distance_m": np.concatenate(dist_all),
    }


def _rows(metric: str, results: dict) -> dict[str, list]:
    th = AOI_TH_MS if metric == "aor" else E_TH_M
    th_name = "aoi_th_ms" if metric == "aor" else "e_th_m"
    cols = {"scheme": [], "interferers": [], "seed": [], th_name: [], "d_m": [], "value": []}
    for (scheme, itf, seed), s in sorted(results.items()):
        if metric == "aor":
            grid = aoi_over_rate(s["aoi_ms"], s["distance_m"], th, D_M)
        else:
            grid = position_error_over_rate(s["error_m"], s["distance_m"], th, D_M)
        for di, d in enumerate(D_M):
            for ti, t in enumerate(th):
                cols["scheme"].append(scheme)
                cols["interferers"].append(itf)
                cols["seed"].append(seed)
                cols[th_name].append(t)
                cols["d_m"].append(int(d))
                cols["value"].append(float(grid[di, ti]))
    return cols


def _aggregate(cols: dict[str, list], th_name: str) -> tuple[dict, dict]:
    import pandas as pd

    df = pd.DataFrame(cols)
    summary = {"scheme": [], "interferers": [], th_name: [], "d_m": [], "mean": [], "ci95": [], "n": []}
    for (scheme, itf, th, d), g in df.groupby(["scheme", "interferers", th_name, "d_m"], sort=True):
        mean, half, n = mean_ci95(g["value"].to_numpy())
        for k, v in zip(summary, (scheme, itf, th, d, mean, half, n), strict=False):
            summary[k].append(v)
    wide = df.pivot_table(index=["interferers", th_name, "d_m", "seed"], columns="scheme", values="value")
    diff = {"scheme": [], "interferers": [], th_name: [], "d_m": [], "mean_diff": [], "ci95": [], "n": []}
    for scheme in (s for s in wide.columns if s != "standard"):
        for (itf, th, d), g in wide.groupby(level=[0, 1, 2], sort=True):
            mean, half, n = mean_ci95((g[scheme] - g["standard"]).to_numpy())
            for k, v in zip(diff, (scheme, itf, th, d, mean, half, n), strict=False):
                diff[k].append(v)
    return summary, diff


def _plot(
    summary: dict, th_name: str, interferers: list[int], path: Path, ylabel: str, schemes: tuple[str, ...] = SCHEMES
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    df = pd.DataFrame(summary)
    fig, axes = plt.subplots(1, len(interferers), figsize=(4.2 * len(interferers), 3.4), sharey=True, squeeze=False)
    styles = {50: "o", 100: "s", 150: "^", 200: "d"}
    colours = {"standard": "tab:red", "enhanced": "tab:green", "enhanced-resource": "tab:blue"}
    for ax, itf in zip(axes[0], interferers, strict=False):
        for scheme in schemes:
            for d in D_M:
                g = df[(df.scheme == scheme) & (df.interferers == itf) & (df.d_m == d)].sort_values(th_name)
                ax.errorbar(
                    g[th_name],
                    g["mean"],
                    yerr=g["ci95"].fillna(0),
                    color=colours[scheme],
                    marker=styles[int(d)],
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
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=130, metadata={"Software": None})
    plt.close(fig)
    tmp.replace(path)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--metric", default="both", help="aor, peor or both")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--duration-s", type=float, default=40.0)
    ap.add_argument("--interferers", default="0,20,40")
    ap.add_argument(
        "--schemes", default=",".join(SCHEMES), help="comma-separated schemes; must include standard (the reference)"
    )
    ap.add_argument("--quick", action="store_true", help="2 seeds x 6 s: a smoke run in well under a minute")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    try:
        if args.metric not in ("aor", "peor", "both"):
            raise ConfigError("--metric", args.metric, "aor, peor or both")
        try:
            interferers = [int(x) for x in args.interferers.split(",") if x.strip()]
        except ValueError:
            raise ConfigError("--interferers", args.interferers, "comma-separated integers") from None
        if not interferers or any(i < 0 or i > 500 for i in interferers):
            raise ConfigError("--interferers", args.interferers, "integers in [0, 500]")
        schemes = tuple(x.strip() for x in args.schemes.split(",") if x.strip())
        if "standard" not in schemes or any(
            x not in ("standard", "enhanced", "enhanced-resource", "random") for x in schemes
        ):
            raise ConfigError("--schemes", args.schemes, "schemes from standard, enhanced, enhanced-resource, random")
        seeds, duration = (2, 6.0) if args.quick else (args.seeds, args.duration_s)
        if not 1 <= seeds <= 100:
            raise ConfigError("--seeds", seeds, "an integer in [1, 100]")
        if not 0 < duration <= 3600:
            raise ConfigError("--duration-s", duration, "seconds in (0, 3600]")
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
        results = {}
        for itf in interferers:
            for seed in range(seeds):
                for scheme in schemes:
                    logger.info("run scheme=%s interferers=%d seed=%d", scheme, itf, seed)
                    results[(scheme, itf, seed)] = run_once(scheme, itf, seed, duration)
        metrics = ("aor", "peor") if args.metric == "both" else (args.metric,)
        for metric in metrics:
            th_name = "aoi_th_ms" if metric == "aor" else "e_th_m"
            cols = _rows(metric, results)
            summary, diff = _aggregate(cols, th_name)
            fmt = {"value": ".6f", "mean": ".6f", "ci95": ".6f", "mean_diff": ".6f", "e_th_m": ".1f"}
            write_text_atomic(args.out / f"{metric}.csv", csv_text(cols, fmt))
            write_text_atomic(args.out / f"{metric}_summary.csv", csv_text(summary, fmt))
            write_text_atomic(args.out / f"{metric}_diff.csv", csv_text(diff, fmt))
            _plot(summary, th_name, interferers, args.out / f"{metric}.png", metric.upper(), schemes)
        cfg = {
            "seeds": seeds,
            "duration_s": duration,
            "interferers": interferers,
            "scenario": to_mapping(replace(MergeScenarioConfig(), duration_s=duration)),
            "mac": to_mapping(MacConfig(scheme="standard", rri_ms=20)),
            "schemes": list(schemes),
        }
        write_text_atomic(args.out / "run_config.json", json.dumps(cfg, indent=2, sort_keys=True) + "\n")
    except RampmergeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
