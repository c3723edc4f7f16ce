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
Table of V2X parameters (RRI 20 ms, 3 subchannels, T1 = 4, T2 = 20, keep_prob 0). Its ``scenario`` table is the
rest of the scripted scenario's :class:`~rampmerge.v2x.scenarios.MergeScenarioConfig` (densities, speeds, the
interferer box and motion, fixed counts per road, the geometry); ``interferers``, ``duration_s`` and ``warmup_s``
stay run keys and are refused inside it. Three metric switches reproduce the authors' AoI bookkeeping:
``threshold_inclusive``, ``truth_neighbours`` and ``stats_start_s``; their defaults are the paper's definitions.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from rampmerge import detmath
from rampmerge.config_io import from_mapping, require, to_mapping
from rampmerge.errors import ConfigError
from rampmerge.seeding import aoi_merge_streams
from rampmerge.v2x.config import SidelinkConfig
from rampmerge.v2x.metrics import aoi_over_rate, latest_delivery_index, position_error_over_rate
from rampmerge.v2x.profiles import expand_run
from rampmerge.v2x.reception import CAUSE_NAMES, ReceptionBatch
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

AOI_TH_MS: tuple[float, ...] = tuple(float(t) for t in range(40, 121, 10))
"""AoI_th of the paper's AOR figure (ms): 40, 50, ..., 120."""
E_TH_M: tuple[float, ...] = tuple(1.0 + 0.5 * i for i in range(9))
"""e_th of the paper's PEOR figure (m): 1.0, 1.5, ..., 5.0."""
D_M: tuple[float, ...] = (50.0, 100.0, 150.0, 200.0)
"""d of both figures (m)."""

#: Keys the run config refuses, each with the key of the full V2X config that holds its value.
MOVED_KEYS = {"scheme": "v2x.mac.scheme"}

#: MergeScenarioConfig fields that are the run's own keys: set at the top level, never in the ``scenario`` table.
RUN_SCENARIO_KEYS: tuple[str, ...] = ("interferers", "duration_s", "warmup_s")

TRUTH_WINDOW_M = 200.0
"""``truth_neighbours``: a neighbour is refreshed only within this x distance (the authors' RefreshBuffer window)."""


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
    scenario: MergeScenarioConfig = field(default_factory=MergeScenarioConfig)
    """The scripted scenario (``scenario.density_min_veh_per_km``, ``scenario.interferer_box_m``, ...), all but its
    ``interferers``, ``duration_s`` and ``warmup_s``, which are this run's keys above (refused here)."""
    stats_start_s: float = 0.0
    """Control-instant samples in the first this many seconds of the measured span are dropped [s] (beliefs still
    evolve). The authors' ns-3 script counts from 5 s of a 40 s run; its vehicles stand still until then, so
    ``warmup_s = 5``, ``duration_s = 35`` and 0 here is the same timeline."""
    threshold_inclusive: bool = False
    """AOR/PEOR count AoI >= AoI_th and error >= e_th (the authors' code) instead of > (the paper's definition)."""
    truth_neighbours: int = 0
    """0: every belief comes from deliveries. 2 (the authors' code, ``RefreshBuffer``): at each control instant of a
    vehicle on the air before P, its nearest same-road vehicle ahead and nearest behind (among scenario vehicles on
    the air, within 200 m in x) are refreshed with ground truth, as a delivery of age 0 at that instant, which
    later deliveries overwrite; samples of those pairs at that instant have AoI 0 and error 0."""

    def __post_init__(self) -> None:
        require(0 <= self.interferers <= 500, "interferers", self.interferers, "an integer in [0, 500]")
        require(0 < self.duration_s <= 3600, "duration_s", self.duration_s, "seconds in (0, 3600]")
        require(0 <= self.warmup_s <= 60, "warmup_s", self.warmup_s, "seconds in [0, 60]")
        for name in ("aoi_th_ms", "e_th_m", "d_m"):
            value = getattr(self, name)
            require(_grid_ok(value), name, list(value), "a non-empty list of distinct positive increasing numbers")
        unset = MergeScenarioConfig()
        for name in RUN_SCENARIO_KEYS:
            value = getattr(self.scenario, name)
            require(value == getattr(unset, name), f"scenario.{name}", value, f"unset: it is the run's key `{name}`")
        require(
            0.0 <= self.stats_start_s < self.duration_s,
            "stats_start_s",
            self.stats_start_s,
            f"seconds in [0, duration_s={self.duration_s})",
        )
        require(
            isinstance(self.threshold_inclusive, bool),
            "threshold_inclusive",
            self.threshold_inclusive,
            "true or false",
        )
        require(
            self.truth_neighbours in (0, 2) and not isinstance(self.truth_neighbours, bool),
            "truth_neighbours",
            self.truth_neighbours,
            "0 (none) or 2 (nearest ahead and behind)",
        )

    def scenario_config(self) -> MergeScenarioConfig:
        """The scripted scenario of this run: the ``scenario`` table with the run's interferers and timing."""
        return replace(self.scenario, interferers=self.interferers, duration_s=self.duration_s, warmup_s=self.warmup_s)


def truth_refreshes(
    scn: MergeScenario, phase_ms: np.ndarray, start_ms: int, end_ms: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``truth_neighbours = 2``: (link, time_ms, x_m, y_m) of every ground-truth refresh, in time order.

    At each control instant t of a scenario vehicle o on the air (from its lead-in until P), its nearest vehicle
    ahead and nearest behind on the same road, among the scenario vehicles on the air at t and within
    :data:`TRUTH_WINDOW_M` in x, are refreshed: link o * n + j, generated and delivered at t, at j's true position."""
    n = scn.n_scenario
    links, times, xs_out, ys_out = [], [], [], []
    for tick in np.arange(start_ms, end_ms, 100):
        t_obs = tick + phase_ms
        on_air = scn.on_air(t_obs)  # (n observers' instants, n vehicles)
        ok = (t_obs < end_ms) & np.diagonal(on_air)
        o = np.flatnonzero(ok)
        if not o.size:
            continue
        xs, ys = scn.scenario_xy(t_obs[o])
        x_o = xs[np.arange(o.size), o][:, None]
        dx = xs - x_o
        same = (scn.road[None, :] == scn.road[o][:, None]) & on_air[o] & (np.abs(dx) <= TRUTH_WINDOW_M)
        same[np.arange(o.size), o] = False
        for ahead in (True, False):
            cand = same & ((dx > 0) if ahead else (dx < 0))
            gap = np.where(cand, np.abs(dx), np.inf)
            j = gap.argmin(axis=1)
            has = np.isfinite(gap[np.arange(o.size), j])
            rows = np.flatnonzero(has)
            links.append(o[rows] * n + j[rows])
            times.append(t_obs[o[rows]])
            xs_out.append(xs[rows, j[rows]])
            ys_out.append(ys[rows, j[rows]])
    if not links:
        return (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
    return (
        np.concatenate(links).astype(np.int64),
        np.concatenate(times).astype(np.int64),
        np.concatenate(xs_out),
        np.concatenate(ys_out),
    )


LINK_RANGE_M = 100.0
"""Links counted in the run's link statistics: scenario transmitter and receiver closer than this (m), the d of the
study's AOR(80 ms, 100 m)."""


class LinkCounts:
    """Outcome counts of scenario-to-scenario packets within :data:`LINK_RANGE_M` during the measured span: the
    mechanism behind an AOR difference (half-duplex losses that ESB-SPS avoids against collisions it adds).

    A reception observer of the engine: it keeps the (sender, receiver, cause) of near pairs; which uids are
    scenario vehicles is known once the run has added them all (:meth:`row`)."""

    def __init__(self, from_ms: int) -> None:
        self.from_ms = from_ms
        self._parts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, batch: ReceptionBatch) -> None:
        keep = (batch.subframe >= self.from_ms) & (batch.distance_m < LINK_RANGE_M)
        self._parts.append((batch.tx_uid[keep], batch.rx_uid[keep], batch.cause[keep]))

    def row(self, is_scenario_uid: np.ndarray) -> dict[str, float]:
        """``pdr_100m``, the share of each loss cause (``loss_<cause>_100m``) among the counted packets and their
        number ``packets_100m``."""
        tx, rx, cause = (np.concatenate([p[i] for p in self._parts]) if self._parts else np.zeros(0, np.int64)
                         for i in range(3))  # fmt: skip
        both = is_scenario_uid[tx] & is_scenario_uid[rx]
        counts = np.bincount(cause[both].astype(np.int64), minlength=len(CAUSE_NAMES))
        total = int(counts.sum())
        share = counts / total if total else np.full(len(CAUSE_NAMES), np.nan)
        out = {"pdr_100m": float(share[0])}
        out.update({f"loss_{name}_100m": float(share[i]) for i, name in enumerate(CAUSE_NAMES) if i > 0})
        out["packets_100m"] = total
        return out


def control_instant_samples(
    run: MergeAoiRun, seed: int, links: dict[str, float] | None = None
) -> dict[str, np.ndarray]:
    """Control-instant samples (aoi_ms, error_m, distance_m) of one run, with who and when: observer and target
    (scenario vehicle indices) and time_ms (the observer's control instant). ``links``, if given, receives the
    run's link statistics (:class:`LinkCounts`) and the engine's selection statistics."""
    mob_seed, engine_seed, ctrl_seed = aoi_merge_streams(seed, run.interferers)
    scn = MergeScenario(run.scenario_config(), np.random.default_rng(mob_seed))
    counter = LinkCounts(round(run.warmup_s * 1000)) if links is not None else None
    engine = SidelinkEngine(run.v2x, engine_seed, reception_observer=counter)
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
    if counter is not None:
        links.update(counter.row(scn_of_uid >= 0))
        links.update(engine.selection_stats())
    r_s, t_s = scn_of_uid[rx_uid], scn_of_uid[tx_uid]
    keep = (r_s >= 0) & (t_s >= 0)
    n = scn.n_scenario
    link = r_s[keep] * n + t_s[keep]
    gen, deliv, px, py = gen[keep], deliv[keep], px[keep], py[keep]

    phase = np.random.default_rng(ctrl_seed).integers(0, 100, n)
    if run.truth_neighbours:
        # refreshes go after the deliveries: at a tie in time the refresh is the later write, as in the authors' code
        r_link, r_ms, r_x, r_y = truth_refreshes(scn, phase, int(run.warmup_s * 1000), end_ms)
        link, deliv, gen = np.concatenate([link, r_link]), np.concatenate([deliv, r_ms]), np.concatenate([gen, r_ms])
        px, py = np.concatenate([px, r_x]), np.concatenate([py, r_y])
    stats_from_ms = int(run.warmup_s * 1000) + round(run.stats_start_s * 1000)
    aoi_all, err_all, dist_all, who_all = [], [], [], []
    for tick in np.arange(int(run.warmup_s * 1000), end_ms, 100):
        t_obs = tick + phase
        t_obs = t_obs[t_obs < end_ms]
        if not t_obs.size:
            continue
        obs_idx = np.arange(t_obs.size)
        o = obs_idx[scn.observed(t_obs)[obs_idx, obs_idx]]
        if run.stats_start_s > 0:
            o = o[t_obs[o] >= stats_from_ms]  # instants before the statistics start are not counted
        if not o.size:
            continue
        tq = t_obs[o]
        xs, ys = scn.scenario_xy(tq)  # (len(o), n): every vehicle at each observer's instant
        oo, tt = np.nonzero(scn.observed(tq))
        oo_v = o[oo]
        other = oo_v != tt
        oo, oo_v, tt = oo[other], oo_v[other], tt[other]
        dist = detmath.hypot(xs[oo, oo_v] - xs[oo, tt], ys[oo, oo_v] - ys[oo, tt])
        q_ms = tq[oo]
        idx = latest_delivery_index(link, deliv, oo_v * n + tt, q_ms)
        has = idx >= 0
        last = np.maximum(idx, 0)
        aoi_all.append(np.where(has, q_ms - gen[last], np.inf))
        err_all.append(np.where(has, detmath.hypot(px[last] - xs[oo, tt], py[last] - ys[oo, tt]), np.inf))
        dist_all.append(dist)
        who_all.append(np.stack([oo_v, tt, q_ms]).astype(np.int64))
    if not aoi_all:  # no observer inside the area after the statistics start
        empty = np.zeros(0, dtype=np.int64)
        return {"aoi_ms": np.zeros(0), "error_m": np.zeros(0), "distance_m": np.zeros(0), "observer": empty,
                "target": empty, "time_ms": empty}  # fmt: skip
    who = np.concatenate(who_all, axis=1)
    return {
        "aoi_ms": np.concatenate(aoi_all),
        "error_m": np.concatenate(err_all),
        "distance_m": np.concatenate(dist_all),
        "observer": who[0],
        "target": who[1],
        "time_ms": who[2],
    }


def aor_column(aoi_th_ms: float, d_m: float) -> str:
    return f"aor_{aoi_th_ms:g}ms_{d_m:g}m"


def peor_column(e_th_m: float, d_m: float) -> str:
    return f"peor_{e_th_m:g}m_{d_m:g}m"


def summary_row(samples: Mapping[str, np.ndarray], run: MergeAoiRun | None = None) -> dict[str, float]:
    """AOR and PEOR on ``run``'s grids (default: the paper's), the mean AoI of heard pairs, the sample count."""
    run = run or MergeAoiRun()
    aoi_th, e_th, d_m = (np.asarray(g, dtype=np.float64) for g in (run.aoi_th_ms, run.e_th_m, run.d_m))
    inclusive = run.threshold_inclusive
    aor = aoi_over_rate(samples["aoi_ms"], samples["distance_m"], aoi_th, d_m, inclusive=inclusive)
    peor = position_error_over_rate(samples["error_m"], samples["distance_m"], e_th, d_m, inclusive=inclusive)
    row = {aor_column(th, d): float(aor[i, j]) for i, d in enumerate(run.d_m) for j, th in enumerate(run.aoi_th_ms)}
    row.update({peor_column(e, d): float(peor[i, j]) for i, d in enumerate(run.d_m) for j, e in enumerate(run.e_th_m)})
    heard = np.isfinite(samples["aoi_ms"])
    row["mean_aoi_ms"] = float(samples["aoi_ms"][heard].mean()) if heard.any() else float("nan")
    row["samples"] = int(samples["aoi_ms"].size)
    return row


# -- the sweep runner (``runner = "v2x-merge"``) ---------------------------------------------------------------
_SIDELINK_FIELDS = frozenset(f.name for f in fields(SidelinkConfig))
_SCENARIO_FIELDS = frozenset(f.name for f in fields(MergeScenarioConfig)) - set(RUN_SCENARIO_KEYS)


def _run_config(config: Mapping[str, Any]) -> MergeAoiRun:
    # v2x.profile / v2x.switches fill in their keys first (scenario and metric ones included; explicit keys win)
    config = expand_run(config)
    for old, new in MOVED_KEYS.items():
        if old in config:
            raise ConfigError(old, config[old], f"no longer a key of the v2x-merge run; use {new}")
    scenario = config.get("scenario")
    if isinstance(scenario, Mapping):
        for key in RUN_SCENARIO_KEYS:
            if key in scenario:
                raise ConfigError(f"scenario.{key}", scenario[key], f"not a scenario key; it is the run's `{key}`")
    try:
        return from_mapping(MergeAoiRun, config)
    except ConfigError as exc:
        # SidelinkConfig's own range checks name their field from the sidelink's root ("mac.rri_ms")
        head = exc.field.split(".")[0]
        if head in _SIDELINK_FIELDS:
            raise ConfigError(f"v2x.{exc.field}", exc.value, exc.allowed) from None
        # and MergeScenarioConfig's from its own root ("interferer_box_m", "geometry.main_lanes")
        if head in _SCENARIO_FIELDS:
            raise ConfigError(f"scenario.{exc.field}", exc.value, exc.allowed) from None
        raise


def validate_run(config: Mapping[str, Any]) -> dict[str, Any]:
    """The resolved run config (every default filled in, the whole ``v2x`` and ``scenario`` tables included; the
    scenario's interferers and timing are the run's keys, so its table leaves them out and can be read back)."""
    resolved = to_mapping(_run_config(config))
    for key in RUN_SCENARIO_KEYS:
        del resolved["scenario"][key]
    return resolved


def run(config: Mapping[str, Any], seed: int, out_dir: Path) -> dict[str, float]:
    run_config = _run_config(config)
    links: dict[str, float] = {}
    row = summary_row(control_instant_samples(run_config, seed, links), run_config)
    return {**row, **links}
