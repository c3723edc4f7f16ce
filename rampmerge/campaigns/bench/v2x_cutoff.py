"""The spatial cut-off's error against the exact sidelink engine on the same seeds (common random numbers).

PDR and the collision share per 25 m bin on the 2 km ring (600 vehicles, RRI 100 ms; 200 vehicles, RRI 20 ms), and
AOR(80 ms, d) on the merge scenario with 40 interferers (RRI 20 ms, ESB-SPS and SB-SPS). Paired differences (cut-off
minus exact), mean +- 95 % CI over seeds, and the whole-run speed-up of each margin.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from rampmerge.campaigns.bench.timing import ratio
from rampmerge.campaigns.bench.v2x_speed import ring_engine

PDR_CASES = ((600, 100, 3.0), (200, 20, 2.0))  # vehicles, RRI [ms], timed simulated s after the 1 s warm-up
AOR_DISTANCES_M = (100, 200)


def t_ci(diffs: np.ndarray) -> tuple[float, float]:
    """Mean and 95 % t half-width of paired differences (NaN-safe over seeds)."""
    from scipy import stats

    d = diffs[np.isfinite(diffs)]
    if d.size < 2:
        return (float(d.mean()) if d.size else float("nan")), float("nan")
    return float(d.mean()), float(stats.t.ppf(0.975, d.size - 1) * d.std(ddof=1) / math.sqrt(d.size))


def cutoff_error(margins: Sequence[float], seeds: int, out: Path, emit: Callable[[str], None],
                 progress: Callable[[str], None]) -> None:  # fmt: skip
    """Runs both comparisons, writes ``cutoff_error_pdr.csv`` and ``cutoff_error_aor.csv`` into ``out``, emits the
    tables, and reports each run's wall time to ``progress``."""
    import pandas as pd

    from rampmerge.sim.outputs import write_csv

    pdr = pd.DataFrame(_pdr_rows(margins, seeds, progress))
    write_csv(out / "cutoff_error_pdr.csv", pdr)
    emit(f"cut-off error: PDR and collision share, cut-off minus exact, mean +- 95 % CI over {seeds} seeds (paired)")
    for (n, rri), g in pdr.groupby(["vehicles", "rri_ms"]):
        exact = g[g["margin_db"].isna()].set_index(["seed", "distance_m"])
        for margin in margins:
            m = g[g["margin_db"] == margin].set_index(["seed", "distance_m"])
            speed = ratio(
                exact["wall_s"].groupby("seed").first().median(), m["wall_s"].groupby("seed").first().median()
            )
            emit(f"  N={n} RRI {rri} ms, margin {margin:g} dB (whole-run speed-up {speed:.2f}x, observer on):")
            worst = (0.0, 0.0)
            for d in sorted(set(g["distance_m"])):
                if d > 400:
                    continue
                dp = (m["pdr"] - exact["pdr"]).xs(d, level="distance_m").to_numpy()
                dc = (m["collision"] - exact["collision"]).xs(d, level="distance_m").to_numpy()
                (mp, hp), (mc, hc) = t_ci(dp), t_ci(dc)
                worst = max(worst, (abs(mp), d))
                pdr_exact = exact["pdr"].xs(d, level="distance_m").mean()
                emit(f"    {d:6.1f} m  PDR {pdr_exact:.4f}  dPDR {mp:+.4f} +- {hp:.4f}  "
                     f"dcollision {mc:+.4f} +- {hc:.4f}")  # fmt: skip
            emit(f"    largest |mean dPDR| {worst[0]:.4f} at {worst[1]:.1f} m")
    aor = pd.DataFrame(_aor_rows(margins, seeds, progress))
    write_csv(out / "cutoff_error_aor.csv", aor)
    emit("cut-off error: AOR(80 ms, d) on the merge scenario (40 interferers, 10 s), cut-off minus exact")
    for scheme, g in aor.groupby("scheme"):
        exact = g[g["margin_db"].isna()].set_index("seed")
        for margin in margins:
            m = g[g["margin_db"] == margin].set_index("seed")
            cells = []
            for d in AOR_DISTANCES_M:
                col = f"aor_80ms_{d}m"
                mean, half = t_ci((m[col] - exact[col]).to_numpy())
                cells.append(f"d={d} m: {exact[col].mean():.4f} {mean:+.4f} +- {half:.4f}")
            speed = ratio(exact["wall_s"].median(), m["wall_s"].median())
            emit(f"  {scheme}, margin {margin:g} dB: " + "; ".join(cells) + f"  (speed-up {speed:.2f}x)")


def _pdr_rows(margins: Sequence[float], seeds: int, progress: Callable[[str], None]) -> list[dict]:
    from rampmerge.v2x.metrics import PdrAccumulator

    rows = []
    for n, rri, seconds in PDR_CASES:
        for seed in range(seeds):
            for margin in [None, *margins]:
                acc = PdrAccumulator(bin_m=25.0, max_m=500.0, from_subframe=1000)
                eng, hw = ring_engine(n, rri, 100 + seed, margin, observer=acc)
                t0 = time.perf_counter()
                for t in range(100, 1000 + round(seconds * 1000) + 1, 100):
                    eng.advance(t, hw)
                wall = time.perf_counter() - t0
                table = acc.table()
                for i, d in enumerate(table["distance_m"]):
                    rows.append({"vehicles": n, "rri_ms": rri, "seed": seed, "margin_db": margin,
                                 "distance_m": float(d), "pdr": float(table["pdr"][i]),
                                 "collision": float(table["collision"][i]), "wall_s": wall})  # fmt: skip
                progress(f"pdr n={n} rri={rri} seed={seed} margin={margin}: {wall:.1f} s")
    return rows


def _aor_rows(margins: Sequence[float], seeds: int, progress: Callable[[str], None]) -> list[dict]:
    from rampmerge.studies.aoi_merge import MergeAoiRun, control_instant_samples, summary_row
    from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig

    rows = []
    for scheme in ("enhanced", "standard"):
        for seed in range(seeds):
            for margin in [None, *margins]:
                channel = ChannelConfig(**({} if margin is None else {"cutoff_margin_db": margin}))
                v2x = SidelinkConfig(mac=MacConfig(scheme=scheme), channel=channel)
                run = MergeAoiRun(interferers=40, duration_s=10.0, v2x=v2x)
                t0 = time.perf_counter()
                row = summary_row(control_instant_samples(run, seed), run)
                row.update({"scheme": scheme, "seed": seed, "margin_db": margin, "wall_s": time.perf_counter() - t0})
                rows.append(row)
                progress(f"aor {scheme} seed={seed} margin={margin}: {row['wall_s']:.1f} s")
    return rows
