"""The spatial cut-off (``v2x.channel.cutoff_margin_db``): its distance, its neighbour lists, and what it may change.

The exact engine (no cut-off, the default) is pinned by test_regression.py. Here: a cut-off that reaches every pair
gives the exact engine's bytes through the neighbour-list path; a real cut-off never delivers beyond its distance,
does not depend on how blocks are cut, and is validated with a one-line error.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest
from test_regression import drive_merge_scenario

from rampmerge.errors import ConfigError
from rampmerge.v2x import sidelink_kernels
from rampmerge.v2x.channel import path_loss_db
from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig
from rampmerge.v2x.cutoff import cutoff_distance_m
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.reception import CAUSE_DELIVERED
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine


def _digest(batches: list, cols: tuple[str, ...], keys: tuple[str, ...]) -> str:
    h = hashlib.sha256()
    arrays = {c: np.concatenate([np.asarray(getattr(b, c)) for b in batches]) for c in cols}
    order = np.lexsort(tuple(arrays[k] for k in reversed(keys)))
    for c in cols:
        h.update(np.ascontiguousarray(arrays[c][order].astype(np.float64)).tobytes())
    return h.hexdigest()


def _highway_run(margin, length_m=2000.0, n=120, rri=100, block_ms=100, seconds=2.0, observe=True):
    hw = Highway(HighwayConfig(density_veh_per_m=n / length_m, length_m=length_m, lanes=3), np.random.default_rng(3))
    cfg = SidelinkConfig(
        mac=MacConfig(rri_ms=rri, t2_ms=min(rri, 100)),
        channel=ChannelConfig(wrap_x_m=length_m, cutoff_margin_db=margin),
        max_block_ms=block_ms,
    )
    rxs: list = []
    eng = SidelinkEngine(cfg, np.random.SeedSequence(5), hw.ids, reception_observer=rxs.append if observe else None)
    end = int(seconds * 1000)
    dels = [eng.advance(t, hw) for t in [*range(100, end, 100), end]]
    return cfg, rxs, dels


def _merge_run(margin, interferers=20, seconds=2.0):
    scn = MergeScenario(
        MergeScenarioConfig(interferers=interferers, duration_s=seconds, warmup_s=1.0), np.random.default_rng(5)
    )
    rxs: list = []
    cfg = SidelinkConfig(mac=MacConfig(scheme="standard"), channel=ChannelConfig(cutoff_margin_db=margin))
    eng = SidelinkEngine(cfg, np.random.SeedSequence(13), reception_observer=rxs.append)
    return rxs, drive_merge_scenario(eng, scn, seconds)


RX_COLS = ("tx_uid", "rx_uid", "subframe", "subchannel", "cause", "distance_m")
RX_KEYS = ("subframe", "tx_uid", "rx_uid")
DEL_COLS = ("receiver_uid", "sender_uid", "generation_ms", "delivery_ms", "x_m", "y_m")
DEL_KEYS = ("delivery_ms", "sender_uid", "receiver_uid")


def test_cutoff_distance_is_where_the_median_power_meets_floor_minus_margin():
    assert cutoff_distance_m(SidelinkConfig()) == np.inf
    for margin in (0.0, 10.0, 20.0):
        cfg = SidelinkConfig(channel=ChannelConfig(cutoff_margin_db=margin))
        d = cutoff_distance_m(cfg)
        power = cfg.channel.tx_power_dbm - path_loss_db(np.array([d - 0.01, d + 0.01]), cfg.channel)
        target = cfg.reception.power_floor_dbm - margin
        assert power[0] >= target > power[1]
    # the reading docs/v2x.md quotes: range ~215 m at the floor, ~386 m at 10 dB below it
    assert 210 < cutoff_distance_m(SidelinkConfig(channel=ChannelConfig(cutoff_margin_db=0.0))) < 220
    assert 380 < cutoff_distance_m(SidelinkConfig(channel=ChannelConfig(cutoff_margin_db=10.0))) < 390


@pytest.mark.parametrize("wrap", [0.0, 1000.0])
def test_neighbour_lists_are_every_column_within_reach(wrap):
    rng = np.random.default_rng(0)
    x = rng.uniform(-50.0, 1100.0, 300)
    x[:20] = x[20:40]  # ties
    reach = 180.0
    ptr, idx = sidelink_kernels.neighbour_lists(x, reach, wrap)
    for i in range(x.size):
        dx = np.abs(x - x[i])
        if wrap:
            dx = np.mod(dx, wrap)
            dx = np.minimum(dx, wrap - dx)
        want = set(np.flatnonzero(dx <= reach).tolist()) - {i}
        got = idx[ptr[i] : ptr[i + 1]].tolist()
        assert len(got) == len(set(got))
        assert set(got) == want


def test_a_cutoff_beyond_every_pair_gives_the_exact_engine_bytes():
    """The merge scenario spans a few hundred metres, so a 40 dB margin (several km) keeps every pair: the
    neighbour-list path then reproduces the exact engine bit for bit (it reorders nothing that is summed)."""
    exact = _merge_run(None)
    wide = _merge_run(40.0)
    assert _digest(exact[0], RX_COLS, RX_KEYS) == _digest(wide[0], RX_COLS, RX_KEYS)
    assert _digest(exact[1], DEL_COLS, DEL_KEYS) == _digest(wide[1], DEL_COLS, DEL_KEYS)


def test_cutoff_never_delivers_beyond_its_distance_and_reports_far_pairs_lost():
    cfg, rxs, _ = _highway_run(0.0)
    cut = cutoff_distance_m(cfg)
    cause = np.concatenate([b.cause for b in rxs])
    dist = np.concatenate([b.distance_m for b in rxs])
    assert np.isfinite(dist).all()  # an observer gets every pair's distance
    assert (dist[cause == CAUSE_DELIVERED] <= cut).all()
    assert (dist > cut).any() and (cause[dist > cut] != CAUSE_DELIVERED).all()
    for b in rxs:  # every (transmission, receiver) pair is still reported
        transmissions = np.unique(np.stack([b.tx_uid, b.subframe]), axis=1).shape[1]
        assert len(b.cause) == transmissions * (120 - 1)


def test_cutoff_results_do_not_depend_on_block_length():
    a = _highway_run(5.0, block_ms=100)
    b = _highway_run(5.0, block_ms=37)
    assert _digest(a[1], RX_COLS, RX_KEYS) == _digest(b[1], RX_COLS, RX_KEYS)
    assert _digest(a[2], DEL_COLS, DEL_KEYS) == _digest(b[2], DEL_COLS, DEL_KEYS)


def test_cutoff_without_observer_gives_the_same_deliveries():
    a = _highway_run(5.0, observe=True)
    b = _highway_run(5.0, observe=False)
    assert _digest(a[2], DEL_COLS, DEL_KEYS) == _digest(b[2], DEL_COLS, DEL_KEYS)


@pytest.mark.parametrize("bad", [-1.0, 61.0, True])
def test_bad_cutoff_margin_is_a_one_line_error(bad):
    with pytest.raises(ConfigError) as err:
        ChannelConfig(cutoff_margin_db=bad)
    assert "channel.cutoff_margin_db" in str(err.value) and "\n" not in str(err.value)
