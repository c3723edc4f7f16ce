"""MAC benchmark: simulated seconds per wall second on a straight highway (3 subchannels).

    python experiments/bench/bench_v2x.py [--quick]

N = 20, 50, 100, 200, 600 vehicles at RRI 100 ms and 20 ms, standard SB-SPS, 2 km ring road, engine advanced in
100 ms steps (as the traffic loop drives it), 1 s warm-up excluded from timing, median of 3 repeats.
ns-3 reference (the paper's platform, same machine class, RRI 100 ms): 0.5, 3.8, 23, 111 wall s per simulated s at
20, 50, 100, 200 vehicles.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.sidelink import SidelinkEngine

NS3_WALL_PER_SIM_S = {20: 0.5, 50: 3.8, 100: 23.0, 200: 111.0}
TARGETS = {(600, 100): 1.0, (50, 20): 50.0}


def measure(n: int, rri_ms: int, sim_s: float, seed: int) -> float:
    length = 2000.0
    hw = Highway(HighwayConfig(density_veh_per_m=n / length, length_m=length, lanes=3), np.random.default_rng(seed))
    cfg = SidelinkConfig(mac=MacConfig(rri_ms=rri_ms, t2_ms=min(100, rri_ms)), channel=ChannelConfig(wrap_x_m=length))
    eng = SidelinkEngine(cfg, np.random.SeedSequence(seed), hw.ids)
    for t in range(100, 1001, 100):
        eng.advance(t, hw)
    start = time.perf_counter()
    end = 1000 + int(sim_s * 1000)
    for t in range(1100, end + 1, 100):
        eng.advance(t, hw)
    return sim_s / (time.perf_counter() - start)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="N = 20, 50 only, 1 repeat of 1 s")
    ap.add_argument("--repeats", type=int, default=3, help="repeats per cell (median reported)")
    ap.add_argument("--sim-s", type=float, default=5.0, help="timed simulated seconds per repeat (N = 600: / 2.5)")
    ap.add_argument("--sizes", default="20,50,100,200,600", help="comma-separated vehicle counts")
    ap.add_argument("--rris", default="100,20", help="comma-separated RRIs [ms]")
    ap.add_argument("--out", type=Path, default=Path("results/bench"), help="folder for v2x.csv and v2x.png")
    args = ap.parse_args(argv)
    rows = []
    sizes = (20, 50) if args.quick else tuple(int(x) for x in args.sizes.split(","))
    repeats, sim_s = (1, 1.0) if args.quick else (args.repeats, args.sim_s)
    print(
        f"{'N':>5} {'RRI ms':>7} {'sim s / wall s':>15} {'wall s / sim s':>15} {'ns-3 wall/sim':>14} "
        f"{'speed-up vs ns-3':>17} {'target':>8}"
    )
    for rri in (int(x) for x in args.rris.split(",")):
        for n in sizes:
            rate = statistics.median(
                measure(n, rri, sim_s if n < 600 else sim_s / 2.5, seed) for seed in range(repeats)
            )
            ref = NS3_WALL_PER_SIM_S.get(n) if rri == 100 else None
            ref_s = f"{ref:14.1f}" if ref else f"{'-':>14}"
            up = f"{ref * rate:16.0f}x" if ref else f"{'-':>17}"
            tgt = TARGETS.get((n, rri))
            tgt_s = (f"{'>=' + format(tgt, 'g') + 'x':>6}" + (" ok" if rate >= tgt else " NO")) if tgt else ""
            print(f"{n:5d} {rri:7d} {rate:15.2f} {1 / rate:15.4f} {ref_s} {up} {tgt_s}", flush=True)
            rows.append({"vehicles": n, "rri_ms": rri, "sim_s_per_wall_s": rate, "ns3_wall_s_per_sim_s": ref})
    write_results(rows, args.out)
    return 0


def write_results(rows: list[dict], out: Path) -> None:
    """``v2x.csv`` (vehicles, rri_ms, sim_s_per_wall_s, ns3_wall_s_per_sim_s) and ``v2x.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from rampmerge.sim.outputs import write_csv

    table = pd.DataFrame(rows)
    write_csv(out / "v2x.csv", table)
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    for rri, g in table.groupby("rri_ms"):
        ax.loglog(g["vehicles"], g["sim_s_per_wall_s"], marker="o", label=f"rampmerge, RRI {rri} ms")
    ref = table.dropna(subset=["ns3_wall_s_per_sim_s"]).drop_duplicates("vehicles")
    if len(ref):
        ns3 = 1.0 / ref["ns3_wall_s_per_sim_s"]
        ax.loglog(ref["vehicles"], ns3, "k--", marker="x", label="ns-3 Mode 4, RRI 100 ms")
    ax.axhline(1.0, color="grey", lw=0.8)
    ax.set_xlabel("vehicles")
    ax.set_ylabel("simulated s per wall s")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    tmp = out / ".v2x.tmp.png"
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(out / "v2x.png")


if __name__ == "__main__":
    sys.exit(main())
