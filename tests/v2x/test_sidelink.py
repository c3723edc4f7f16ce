"""Engine invariants on small highways: timing, half-duplex, counters, causes, AoI bound, CRN, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.stats import describe
from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.metrics import PdrAccumulator, link_average_aoi
from rampmerge.v2x.reception import CAUSE_COLLISION
from rampmerge.v2x.sidelink import SidelinkEngine


def run(n=30, length=600.0, rri=20, scheme="standard", seconds=2.0, seed=3, step_ms=100, **mac):
    hw = Highway(HighwayConfig(density_veh_per_m=n / length, length_m=length, lanes=2), np.random.default_rng(seed))
    cfg = SidelinkConfig(
        mac=MacConfig(scheme=scheme, rri_ms=rri, t2_ms=min(rri, 100), **mac), channel=ChannelConfig(wrap_x_m=length)
    )
    txs, rxs = [], []
    eng = SidelinkEngine(
        cfg, np.random.SeedSequence(seed), hw.ids, reception_observer=rxs.append, transmission_observer=txs.append
    )
    deliveries = [eng.advance(k, hw) for k in range(step_ms, int(seconds * 1000) + 1, step_ms)]
    return eng, txs, rxs, deliveries


def cat(batches, *cols):
    return [np.concatenate([getattr(b, c) for b in batches]) for c in cols]


def test_delivery_timing_and_latency_bounds():
    _, _, _, dels = run()
    gen, tx, deliv = cat(dels, "generation_ms", "transmission_subframe", "delivery_ms")
    assert gen.size > 1000
    assert np.all(deliv == tx + 4)
    assert np.all((tx - gen >= 4) & (tx - gen <= 20))


def test_no_reception_in_own_transmit_subframe():
    _, txs, _, dels = run()
    uid, sf = cat(txs, "uid", "subframe")
    sent = set(zip(uid.tolist(), sf.tolist(), strict=False))
    r, t = cat(dels, "receiver_uid", "transmission_subframe")
    assert not any((a, b) in sent for a, b in zip(r.tolist(), t.tolist(), strict=False))


def test_counters_stay_in_range_and_count_down():
    _, txs, _, _ = run(seconds=3.0)
    uid, sf, counter = cat(txs, "uid", "subframe", "counter")
    for u in np.unique(uid):
        c = counter[uid == u][np.argsort(sf[uid == u])]
        assert c.min() >= 1 and c.max() <= 75
        starts = np.flatnonzero(np.r_[True, np.diff(c) != -1])
        assert np.all(c[starts[1:]] >= 25)  # a new reservation starts with a fresh counter in [25, 75]
        assert np.all(c[starts[1:] - 1] == 1)  # and the previous one ran down to 1


def test_every_packet_generated_is_sent_once_per_rri():
    _eng, txs, _, _ = run(seconds=1.0)
    uid, _sf = cat(txs, "uid", "subframe")
    per = np.bincount(uid)
    assert per.min() >= 49 - 2 and per.max() <= 50  # ~1000 ms / 20 ms, minus the first selection delay


def test_loss_causes_and_delivered_share_sum_to_one_per_bin():
    _, _, rxs, _ = run()
    acc = PdrAccumulator()
    for b in rxs:
        acc(b)
    tab = acc.table()
    ok = tab["n_packets"] > 0
    total = tab["pdr"] + tab["hd"] + tab["below_threshold"] + tab["propagation"] + tab["collision"]
    assert ok.sum() >= 10
    np.testing.assert_allclose(total[ok], 1.0)


def test_average_aoi_never_below_lower_bound():
    _, _, _, dels = run(seconds=3.0)
    r, s, g, d = cat(dels, "receiver_uid", "sender_uid", "generation_ms", "delivery_ms")
    checked = 0
    for link in np.unique(r * 1000 + s):
        m = (r * 1000 + s) == link
        if m.sum() < 10:
            continue
        gg = g[m]
        generated = (gg.max() - gg.min()) // 20 + 1
        res = link_average_aoi(gg, d[m], 20, generated)
        assert res.average_aoi_ms >= res.lower_bound_ms - 1e-9
        assert res.independent_loss_ms >= res.lower_bound_ms - 1e-9
        checked += 1
    assert checked > 100


def test_same_seed_same_output_and_seed_matters():
    a = run(seconds=1.0)[3]
    b = run(seconds=1.0)[3]
    c = run(seconds=1.0, seed=4)[3]
    cols = ("receiver_uid", "sender_uid", "generation_ms", "delivery_ms", "x_m")
    for x, y in zip(cat(a, *cols), cat(b, *cols), strict=False):
        assert np.array_equal(x, y)
    assert not np.array_equal(cat(a, "generation_ms")[0], cat(c, "generation_ms")[0])


def test_common_random_numbers_when_choices_coincide():
    # With an unreachable RSRP threshold no SCI excludes anything, so enhanced and enhanced-resource make the
    # same choices; the channel must then give identical outcomes.
    a = run(scheme="enhanced", seconds=1.5, rsrp_threshold_dbm=0.0)
    b = run(scheme="enhanced-resource", seconds=1.5, rsrp_threshold_dbm=0.0)
    ca = cat(a[2], "cause", "distance_m")
    cb = cat(b[2], "cause", "distance_m")
    assert np.array_equal(ca[0], cb[0]) and np.array_equal(ca[1], cb[1])
    # ...while the default threshold makes them differ (so the test can fail).
    c = run(scheme="enhanced", seconds=1.5)
    d = run(scheme="enhanced-resource", seconds=1.5)
    assert not np.array_equal(cat(c[1], "subchannel")[0], cat(d[1], "subchannel")[0])


def test_step_size_does_not_change_results():
    a = run(seconds=1.0, step_ms=100)[3]
    b = run(seconds=1.0, step_ms=37)[3]
    b_cut = cat(b, "delivery_ms", "receiver_uid", "sender_uid")
    a_cut = cat(a, "delivery_ms", "receiver_uid", "sender_uid")
    keep = b_cut[0] < 999
    keep_a = a_cut[0] < 999
    for x, y in zip(a_cut, b_cut, strict=False):
        assert np.array_equal(np.sort(x[keep_a]), np.sort(y[keep]))


def test_sensing_beats_random_selection_on_collisions():
    diffs = []
    for seed in range(4):
        shares = {}
        for scheme in ("standard", "random"):
            _, _, rxs, _ = run(n=60, length=1000.0, rri=100, scheme=scheme, seconds=3.0, seed=seed)
            cause, dist, sf = cat(rxs, "cause", "distance_m", "subframe")
            m = (dist < 150) & (sf >= 1000)
            shares[scheme] = np.mean(cause[m] == CAUSE_COLLISION)
        diffs.append(shares["random"] - shares["standard"])
    ci = describe(diffs)
    assert ci["ci95_low"] > 0, (diffs, ci)


def test_vehicles_join_and_leave():
    hw = Highway(HighwayConfig(density_veh_per_m=0.02, length_m=1000.0, lanes=1), np.random.default_rng(0))
    cfg = SidelinkConfig(channel=ChannelConfig(wrap_x_m=1000.0))
    txs = []
    eng = SidelinkEngine(cfg, np.random.SeedSequence(0), hw.ids[:10], transmission_observer=txs.append)
    cols = {vid: i for i, vid in enumerate(hw.ids)}

    def states(subframes):
        full = hw(subframes)
        idx = np.array([cols[v] for v in eng.active_ids])
        return type(full)(*(getattr(full, f)[:, idx] for f in ("x_m", "y_m", "speed_mps", "heading_rad", "road")))

    eng.advance(500, states)
    eng.remove_vehicle(hw.ids[0])
    eng.add_vehicle(hw.ids[15])
    eng.advance(1000, states)
    uid, sf = cat(txs, "uid", "subframe")
    assert sf[uid == eng.uid_of[hw.ids[0]]].max() < 500
    assert sf[uid == eng.uid_of[hw.ids[15]]].min() >= 504
    with pytest.raises(ConfigError):
        eng.remove_vehicle(hw.ids[0])
    with pytest.raises(ConfigError):
        eng.add_vehicle(hw.ids[1])
