"""The paper's AOR/PEOR experiment on the scripted merge scenario, as a sweep runner (``runner = "v2x-merge"``).

One run = one MAC scheme, one number of interference vehicles, one seed: the scripted merge scenario
(:mod:`rampmerge.v2x.scenarios`) drives the sidelink engine for the warm-up plus the measured span; at every
scenario vehicle's control instants (every 100 ms at a random per-vehicle phase, while it is inside the
adjusting area) the AoI and position error of every other observed scenario vehicle are sampled. The summary
row holds AOR(AoI_th, d) and PEOR(e_th, d) on the paper's grid. Runs with the same seed and interferers share
the scenario and the engine seed, so schemes are compared on common random numbers.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rampmerge.config_io import from_mapping, require, to_mapping
from rampmerge.v2x.config import SCHEMES, MacConfig, SidelinkConfig
from rampmerge.v2x.metrics import aoi_over_rate, latest_delivery_index, position_error_over_rate
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

AOI_TH_MS = np.arange(40, 121, 10)
"""AoI_th of the paper's AOR figure (ms)."""
E_TH_M = np.arange(1.0, 5.01, 0.5)
"""e_th of the paper's PEOR figure (m)."""
D_M = np.array([50, 100, 150, 200])
"""d of both figures (m)."""


@dataclass(frozen=True)
class MergeAoiRun:
    """One run of the AOR/PEOR experiment (the paper's Table of V2X parameters for the MAC)."""

    scheme: str = "standard"
    """MAC scheme: standard, enhanced, enhanced-resource or random."""
    interferers: int = 0
    """Pure-interference transmitters (paper: 0, 20, 40)."""
    duration_s: float = 40.0
    """Measured span after the warm-up (paper: 40 s)."""
    warmup_s: float = 2.0
    """MAC warm-up with vehicles at rest (s)."""

    def __post_init__(self) -> None:
        require(self.scheme in SCHEMES, "scheme", self.scheme, "one of " + ", ".join(SCHEMES))
        require(0 <= self.interferers <= 500, "interferers", self.interferers, "an integer in [0, 500]")
        require(0 < self.duration_s <= 3600, "duration_s", self.duration_s, "seconds in (0, 3600]")
        require(0 <= self.warmup_s <= 60, "warmup_s", self.warmup_s, "seconds in [0, 60]")


def control_instant_samples(run: MergeAoiRun, seed: int) -> dict[str, np.ndarray]:
    """Control-instant samples (aoi_ms, error_m, distance_m) of one run."""
    root = np.random.SeedSequence([seed, run.interferers])
    mob_seed, engine_seed, ctrl_seed = root.spawn(3)
    scn = MergeScenario(
        MergeScenarioConfig(interferers=run.interferers, duration_s=run.duration_s, warmup_s=run.warmup_s),
        np.random.default_rng(mob_seed),
    )
    cfg = SidelinkConfig(mac=MacConfig(scheme=run.scheme, rri_ms=20, subchannels=3, t1_ms=4, t2_ms=20, keep_prob=0.0))
    engine = SidelinkEngine(cfg, engine_seed)
    for vid in scn.interferer_ids:
        engine.add_vehicle(vid)
    end_ms = round((run.warmup_s + run.duration_s) * 1000)
    batches = []
    on_air: set = set()
    for t in range(0, end_ms, 100):
        now_on = {scn.ids[i] for i in np.flatnonzero(scn.transmitting(t))}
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
    # engine uid -> scenario index (interferers -> -1)
    scn_of_uid = np.array([scn.index[v] if scn.index[v] < scn.n_scenario else -1 for v in engine.ids] + [-1])
    r_s, t_s = scn_of_uid[rx_uid], scn_of_uid[tx_uid]
    keep = (r_s >= 0) & (t_s >= 0)
    n = scn.n_scenario
    link = r_s[keep] * n + t_s[keep]
    gen, deliv, px, py = gen[keep], deliv[keep], px[keep], py[keep]

    phase = np.random.default_rng(ctrl_seed).integers(0, 100, n)
    aoi_all, err_all, dist_all = [], [], []
    for tick in np.arange(int(run.warmup_s * 1000), end_ms, 100):
        t_obs = tick + phase
        t_obs = t_obs[t_obs < end_ms]
        if not t_obs.size:
            continue
        obs_idx = np.arange(t_obs.size)
        o = obs_idx[scn.observed(t_obs)[obs_idx, obs_idx]]
        if not o.size:
            continue
        tq = t_obs[o]
        xs, ys = scn.scenario_xy(tq)  # (len(o), n): every vehicle at each observer's instant
        oo, tt = np.nonzero(scn.observed(tq))
        oo_v = o[oo]
        other = oo_v != tt
        oo, oo_v, tt = oo[other], oo_v[other], tt[other]
        dist = np.hypot(xs[oo, oo_v] - xs[oo, tt], ys[oo, oo_v] - ys[oo, tt])
        q_ms = tq[oo]
        idx = latest_delivery_index(link, deliv, oo_v * n + tt, q_ms)
        has = idx >= 0
        last = np.maximum(idx, 0)
        aoi_all.append(np.where(has, q_ms - gen[last], np.inf))
        err_all.append(np.where(has, np.hypot(px[last] - xs[oo, tt], py[last] - ys[oo, tt]), np.inf))
        dist_all.append(dist)
    return {
        "aoi_ms": np.concatenate(aoi_all),
        "error_m": np.concatenate(err_all),
        "distance_m": np.concatenate(dist_all),
    }


def aor_column(aoi_th_ms: float, d_m: float) -> str:
    return f"aor_{aoi_th_ms:g}ms_{d_m:g}m"


def peor_column(e_th_m: float, d_m: float) -> str:
    return f"peor_{e_th_m:g}m_{d_m:g}m"


def summary_row(samples: Mapping[str, np.ndarray]) -> dict[str, float]:
    aor = aoi_over_rate(samples["aoi_ms"], samples["distance_m"], AOI_TH_MS, D_M)
    peor = position_error_over_rate(samples["error_m"], samples["distance_m"], E_TH_M, D_M)
    row = {aor_column(th, d): float(aor[i, j]) for i, d in enumerate(D_M) for j, th in enumerate(AOI_TH_MS)}
    row.update({peor_column(e, d): float(peor[i, j]) for i, d in enumerate(D_M) for j, e in enumerate(E_TH_M)})
    heard = np.isfinite(samples["aoi_ms"])
    row["mean_aoi_ms"] = float(samples["aoi_ms"][heard].mean()) if heard.any() else float("nan")
    row["samples"] = int(samples["aoi_ms"].size)
    return row


# -- the sweep runner (``runner = "v2x-merge"``) ---------------------------------------------------------------
def validate_run(config: Mapping[str, Any]) -> dict[str, Any]:
    return to_mapping(from_mapping(MergeAoiRun, config))


def run(config: Mapping[str, Any], seed: int, out_dir: Path) -> dict[str, float]:
    return summary_row(control_instant_samples(from_mapping(MergeAoiRun, config), seed))
