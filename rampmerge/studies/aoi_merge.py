"""The paper's AOR/PEOR experiment on the scripted merge scenario, as a sweep runner (``runner = "v2x-merge"``).

One run = one V2X configuration, one number of interference vehicles, one seed: the scripted merge scenario
(:mod:`rampmerge.v2x.scenarios`) drives the sidelink engine for the warm-up plus the measured span; at every
scenario vehicle's control instants (every 100 ms at a random per-vehicle phase, while it is inside the
adjusting area) the AoI and position error of every other observed scenario vehicle are sampled. The summary
row holds AOR(AoI_th, d) and PEOR(e_th, d) on the run's threshold grids (default: the paper's). Runs with the
same seed and interferers share the scenario and the engine seed, so schemes are compared on common random
numbers.

The run's ``v2x`` table is a whole :class:`~rampmerge.v2x.config.SidelinkConfig` (``v2x.mac.scheme``,
``v2x.mac.rri_ms``, ``v2x.channel.*``, ...), so a sweep can vary any of it; its defaults are the paper's
Table of V2X parameters (RRI 20 ms, 3 subchannels, T1 = 4, T2 = 20, keep_prob 0).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rampmerge.config_io import from_mapping, require, to_mapping
from rampmerge.errors import ConfigError
from rampmerge.seeding import aoi_merge_streams
from rampmerge.v2x.config import SidelinkConfig
from rampmerge.v2x.metrics import aoi_over_rate, latest_delivery_index, position_error_over_rate
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

AOI_TH_MS: tuple[float, ...] = tuple(float(t) for t in range(40, 121, 10))
"""AoI_th of the paper's AOR figure (ms): 40, 50, ..., 120."""
E_TH_M: tuple[float, ...] = tuple(1.0 + 0.5 * i for i in range(9))
"""e_th of the paper's PEOR figure (m): 1.0, 1.5, ..., 5.0."""
D_M: tuple[float, ...] = (50.0, 100.0, 150.0, 200.0)
"""d of both figures (m)."""

#: Keys of the run config before it took the full V2X config, and where each went.
MOVED_KEYS = {"scheme": "v2x.mac.scheme"}


def _grid_ok(values: tuple[float, ...]) -> bool:
    return bool(values) and all(v > 0 for v in values) and list(values) == sorted(set(values))


@dataclass(frozen=True)
class MergeAoiRun:
    """One run of the AOR/PEOR experiment."""

    interferers: int = 0
    """Pure-interference transmitters (paper: 0, 20, 40)."""
    duration_s: float = 40.0
    """Measured span after the warm-up (paper: 40 s)."""
    warmup_s: float = 2.0
    """MAC warm-up with vehicles at rest (s)."""
    aoi_th_ms: tuple[float, ...] = AOI_TH_MS
    """AoI thresholds of the AOR columns (ms), increasing. Paper: 40 .. 120 in steps of 10."""
    e_th_m: tuple[float, ...] = E_TH_M
    """Position-error thresholds of the PEOR columns (m), increasing. Paper: 1.0 .. 5.0 in steps of 0.5."""
    d_m: tuple[float, ...] = D_M
    """Observer-target distances d of both (m), increasing: a sample counts for d when its distance is < d.
    Paper: 50, 100, 150, 200."""
    v2x: SidelinkConfig = field(default_factory=SidelinkConfig)
    """The sidelink layer (MAC scheme and timing, channel, reception); see docs/v2x.md."""

    def __post_init__(self) -> None:
        require(0 <= self.interferers <= 500, "interferers", self.interferers, "an integer in [0, 500]")
        require(0 < self.duration_s <= 3600, "duration_s", self.duration_s, "seconds in (0, 3600]")
        require(0 <= self.warmup_s <= 60, "warmup_s", self.warmup_s, "seconds in [0, 60]")
        for name in ("aoi_th_ms", "e_th_m", "d_m"):
            value = getattr(self, name)
            require(_grid_ok(value), name, list(value), "a non-empty list of distinct positive increasing numbers")


def control_instant_samples(run: MergeAoiRun, seed: int) -> dict[str, np.ndarray]:
    """Control-instant samples (aoi_ms, error_m, distance_m) of one run."""
    mob_seed, engine_seed, ctrl_seed = aoi_merge_streams(seed, run.interferers)
    scn = MergeScenario(
        MergeScenarioConfig(interferers=run.interferers, duration_s=run.duration_s, warmup_s=run.warmup_s),
        np.random.default_rng(mob_seed),
    )
    engine = SidelinkEngine(run.v2x, engine_seed)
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


def summary_row(samples: Mapping[str, np.ndarray], run: MergeAoiRun | None = None) -> dict[str, float]:
    """AOR and PEOR on ``run``'s grids (default: the paper's), the mean AoI of heard pairs, the sample count."""
    run = run or MergeAoiRun()
    aoi_th, e_th, d_m = (np.asarray(g, dtype=np.float64) for g in (run.aoi_th_ms, run.e_th_m, run.d_m))
    aor = aoi_over_rate(samples["aoi_ms"], samples["distance_m"], aoi_th, d_m)
    peor = position_error_over_rate(samples["error_m"], samples["distance_m"], e_th, d_m)
    row = {aor_column(th, d): float(aor[i, j]) for i, d in enumerate(run.d_m) for j, th in enumerate(run.aoi_th_ms)}
    row.update({peor_column(e, d): float(peor[i, j]) for i, d in enumerate(run.d_m) for j, e in enumerate(run.e_th_m)})
    heard = np.isfinite(samples["aoi_ms"])
    row["mean_aoi_ms"] = float(samples["aoi_ms"][heard].mean()) if heard.any() else float("nan")
    row["samples"] = int(samples["aoi_ms"].size)
    return row


# -- the sweep runner (``runner = "v2x-merge"``) ---------------------------------------------------------------
def _run_config(config: Mapping[str, Any]) -> MergeAoiRun:
    for old, new in MOVED_KEYS.items():
        if old in config:
            raise ConfigError(old, config[old], f"no longer a key of the v2x-merge run; use {new}")
    try:
        return from_mapping(MergeAoiRun, config)
    except ConfigError as exc:
        # SidelinkConfig's own range checks name their field from the sidelink's root ("mac.rri_ms")
        if exc.field.split(".")[0] in {"mac", "channel", "reception", "max_block_ms"}:
            raise ConfigError(f"v2x.{exc.field}", exc.value, exc.allowed) from None
        raise


def validate_run(config: Mapping[str, Any]) -> dict[str, Any]:
    """The resolved run config (every default filled in, the whole ``v2x`` table included)."""
    return to_mapping(_run_config(config))


def run(config: Mapping[str, Any], seed: int, out_dir: Path) -> dict[str, float]:
    run_config = _run_config(config)
    return summary_row(control_instant_samples(run_config, seed), run_config)
