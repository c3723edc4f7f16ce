"""Issue 15's timing switches of ``v2x.mac``: when selections happen (``reselection_trigger``), how long a joining
vehicle listens (``listen_before_first_ms``) and what receivers keep of a departed vehicle
(``departed_reservations``). Each case is checked against a rule computed by hand and fails without its switch."""

from __future__ import annotations

import numpy as np
import pytest
from test_regression import _digest

from rampmerge.errors import ConfigError
from rampmerge.seeding import SIDELINK_MAC, vehicle_seed
from rampmerge.v2x.beliefs import VehicleStates
from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.resources import reselection_counter_range
from rampmerge.v2x.sidelink import SidelinkEngine


def cat(batches, *cols):
    return [np.concatenate([np.asarray(getattr(b, c)) for b in batches]) for c in cols]


def static_states(eng: SidelinkEngine, pos: dict):
    """state_fn of vehicles standing still at ``pos[id] = (x, y)``, columns in the engine's active order."""

    def states(subframes: np.ndarray) -> VehicleStates:
        xy = np.array([pos[v] for v in eng.active_ids], dtype=float).reshape(-1, 2)
        shape = (len(subframes), xy.shape[0])
        z = np.zeros(shape)
        return VehicleStates(np.broadcast_to(xy[:, 0], shape), np.broadcast_to(xy[:, 1], shape), z, z, z.astype(int))

    return states


# ------------------------------------------------------------------------------------------ reselection_trigger
def first_two_reservations(seed: int, rri: int, t1: int, t2: int, sc: int):
    """The MAC draws of uid 0 in the engine's order (phase; per selection keep, counter, ties, pick), read as the
    `random` scheme reads them: candidate pick * M of the subframe-major window. Returns the phase and, per
    selection, (counter, offset of the chosen subframe from the trigger, subchannel)."""
    rng = np.random.default_rng(vehicle_seed(np.random.SeedSequence(seed), 0, SIDELINK_MAC))
    lo, hi = reselection_counter_range(rri)
    phase = int(rng.integers(rri))
    m = (t2 - t1 + 1) * sc
    picks = []
    for _ in range(2):
        rng.random()  # keep draw (keep_prob 0)
        counter = int(rng.integers(lo, hi + 1))
        rng.random(m)  # ties
        idx = min(int(rng.random() * m), m - 1)
        picks.append((counter, t1 + idx // sc, idx % sc))
    return phase, picks


def run_pair(seed: int, rri: int, trigger: str, seconds: float):
    """uid 0 and a listener 10 m away, both with the `random` scheme (no sensing: picks are the draws above)."""
    cfg = SidelinkConfig(mac=MacConfig(scheme="random", rri_ms=rri, t2_ms=min(rri, 100), reselection_trigger=trigger))
    txs = []
    eng = SidelinkEngine(cfg, np.random.SeedSequence(seed), ("a", "b"), transmission_observer=txs.append)
    states = static_states(eng, {"a": (0.0, 0.0), "b": (10.0, 0.0)})
    dels = [eng.advance(k, states) for k in range(100, int(seconds * 1000) + 1, 100)]
    uid, sf, ch, counter = cat(txs, "uid", "subframe", "subchannel", "counter")
    mine = uid == 0
    order = np.argsort(sf[mine])
    sender, gen, tx = cat(dels, "sender_uid", "generation_ms", "transmission_subframe")
    return sf[mine][order], ch[mine][order], counter[mine][order], gen[sender == 0], tx[sender == 0]


@pytest.mark.parametrize("rri", [100, 20])
def test_counter_expiry_reselects_the_subframe_after_the_last_use(rri):
    t1, t2, sc = 4, min(rri, 100), 3
    branches = set()
    for seed in range(12 if rri == 100 else 3):
        phase, ((c0, off0, x0), (c1, off1, x1)) = first_two_reservations(seed, rri, t1, t2, sc)
        y0 = phase + off0  # first selection at the first packet, g0 = phase, in both modes
        last0 = y0 + (c0 - 1) * rri
        g_next = phase + c0 * rri  # the first packet the first reservation does not carry
        trigger = last0 + 1  # counter-expiry: the subframe after the counter reached 0
        y1 = trigger + off1
        empty_first = y1 <= g_next  # no packet generated since the last use: the use is empty, yet counted
        first1, count1 = (y1 + rri, c1 - 1) if empty_first else (y1, c1)
        latency1 = (y1 - g_next - 1) % rri + 1
        branches.add(empty_first)

        sf, ch, counter, gen, tx = run_pair(seed, rri, "counter-expiry", seconds=(c0 + c1 + 3) * rri / 1000)
        np.testing.assert_array_equal(sf[:c0], y0 + rri * np.arange(c0))
        np.testing.assert_array_equal(counter[:c0], c0 - np.arange(c0))
        assert np.all(ch[:c0] == x0)
        assert sf[c0] == first1 and ch[c0] == x1 and counter[c0] == count1, (seed, sf[c0 - 1 : c0 + 2])
        on_second = (tx >= first1) & (tx <= first1 + (count1 - 1) * rri)
        assert np.all(tx[on_second] - gen[on_second] == latency1)
        assert np.all((gen - phase) % rri == 0)  # packets stay on the generation grid
        assert len(np.unique(gen)) == len(np.unique(tx))  # one transmission per packet

        # next-packet (the default): the second selection waits for the packet at g_next
        sf_np, _, counter_np, _, _ = run_pair(seed, rri, "next-packet", seconds=(c0 + c1 + 3) * rri / 1000)
        assert sf_np[c0] == g_next + off1 and counter_np[c0] == c1
        assert (sf_np[c0], counter_np[c0]) != (sf[c0], counter[c0])
    if rri == 100:
        assert branches == {True, False}  # both the empty-first-use and the direct case were checked


def highway_run(step_ms: int, block_ms: int, seconds: float = 2.0, **mac):
    length = 600.0
    hw = Highway(HighwayConfig(density_veh_per_m=30 / length, length_m=length, lanes=2), np.random.default_rng(7))
    cfg = SidelinkConfig(
        mac=MacConfig(t2_ms=min(mac.get("rri_ms", 20), 100), **mac),
        channel=ChannelConfig(wrap_x_m=length),
        max_block_ms=block_ms,
    )
    txs, rxs = [], []
    eng = SidelinkEngine(
        cfg, np.random.SeedSequence(11), hw.ids, reception_observer=rxs.append, transmission_observer=txs.append
    )
    end = int(seconds * 1000)
    dels = [eng.advance(k, hw) for k in [*range(step_ms, end, step_ms), end]]
    return txs, rxs, dels


@pytest.mark.parametrize(("scheme", "rri", "keep"), [("standard", 20, 0.0), ("enhanced", 100, 0.5)])
def test_counter_expiry_does_not_depend_on_steps_or_blocks(scheme, rri, keep):
    mac = {"scheme": scheme, "rri_ms": rri, "keep_prob": keep, "reselection_trigger": "counter-expiry"}
    seconds = 2.0 if rri == 20 else 3.0
    ref = highway_run(100, 100, seconds, **mac)
    digests = {_digest(*highway_run(s, b, seconds, **mac)) for s, b in ((37, 100), (100, 37), (250, 1000))}
    assert digests == {_digest(*ref)}
    default = highway_run(100, 100, seconds, **{**mac, "reselection_trigger": "next-packet"})
    assert _digest(*default) != _digest(*ref)
    gen, tx, sender = cat(ref[2], "generation_ms", "transmission_subframe", "sender_uid")
    assert np.all((tx - gen >= 1) & (tx - gen <= rri))
    assert len(set(zip(sender.tolist(), gen.tolist(), strict=True))) == len(
        set(zip(sender.tolist(), tx.tolist(), strict=True))
    )


# ------------------------------------------------------------------------------------------ listen_before_first_ms
def test_listening_delays_a_lone_vehicle_by_exactly_l():
    def subframes(listen: int) -> np.ndarray:
        cfg = SidelinkConfig(mac=MacConfig(listen_before_first_ms=listen))
        txs = []
        eng = SidelinkEngine(cfg, np.random.SeedSequence(4), ("a",), transmission_observer=txs.append)
        states = static_states(eng, {"a": (0.0, 0.0)})
        for k in range(100, 3001, 100):
            eng.advance(k, states)
        return cat(txs, "subframe")[0]

    base, late = subframes(0), subframes(300)
    np.testing.assert_array_equal(late, base[base < 3000 - 300] + 300)


def clusters(n: int, mac: MacConfig, seed: int):
    """n pairs (A_i, B_i) 20 m apart, pairs 10 km apart (the cut-off isolates them: no S-RSSI crosses pairs)."""
    cfg = SidelinkConfig(mac=mac, channel=ChannelConfig(cutoff_margin_db=10.0))
    txs = []
    eng = SidelinkEngine(cfg, np.random.SeedSequence(seed), transmission_observer=txs.append)
    pos = {("A", i): (10_000.0 * i, 0.0) for i in range(n)} | {("B", i): (10_000.0 * i + 20.0, 0.0) for i in range(n)}
    return eng, txs, static_states(eng, pos)


def first_tx_of_b(eng, txs, n):
    uid, sf = cat(txs, "uid", "subframe")
    out = []
    for i in range(n):
        a, b = eng.uid_of[("A", i)], eng.uid_of[("B", i)]
        s_b = sf[uid == b].min()
        out.append((s_b, sf[uid == a]))
    return out


def test_a_listening_vehicle_avoids_the_reservation_it_sensed():
    # One subchannel, RRI 20: B's first window holds 17 subframes and A's reservation is one of them. Without
    # listening B has heard at most its random phase (< 20 ms), so about half the B pick from an empty history
    # (uniform: 1 in 17 lands on A); listening 1000 ms every B has sensed A's SCI in the last 20 ms, so A's subframe
    # is excluded (RSRP at 20 m far above -110 dBm) and never chosen.
    n = 150
    hits = {}
    for listen in (0, 1000):
        eng, txs, states = clusters(n, MacConfig(subchannels=1, listen_before_first_ms=listen), seed=2)
        for i in range(n):
            eng.add_vehicle(("A", i))
        join_b = listen + 500  # A is on the air by then
        eng.advance(join_b, states)
        for i in range(n):
            eng.add_vehicle(("B", i))
        eng.advance(join_b + listen + 60, states)
        hits[listen] = sum(bool(np.isin(s_b, a_sf)) for s_b, a_sf in first_tx_of_b(eng, txs, n))
    assert hits[1000] == 0
    assert hits[0] >= 1, hits


# ------------------------------------------------------------------------------------------ departed_reservations
def test_dropped_departed_reservations_free_the_phantom_subframe():
    # `enhanced` (subframe reading), 3 subchannels, RRI 20. B listens while A transmits, A leaves at 300 ms, B's first
    # selection comes in [300, 320). Kept: A's SCIs still project its next uses (its counter is >= 20 left), so every
    # candidate in A's subframe is excluded and B's first use is never in A's subframe (mod 20). Dropped: B forgot
    # them; A's two other subchannels there have E = 0 like the free candidates, so some B pick that subframe.
    n = 100
    same = {}
    for departed in ("kept", "dropped"):
        mac = MacConfig(scheme="enhanced", listen_before_first_ms=200, departed_reservations=departed)
        eng, txs, states = clusters(n, mac, seed=3)
        for i in range(n):
            eng.add_vehicle(("A", i))  # first packet in [200, 220)
        eng.advance(100, states)
        for i in range(n):
            eng.add_vehicle(("B", i))  # first packet in [300, 320)
        eng.advance(300, states)
        for i in range(n):
            eng.remove_vehicle(("A", i))
        eng.advance(400, states)
        same[departed] = sum(
            int(a_sf.size > 0 and (s_b - a_sf.max()) % 20 == 0) for s_b, a_sf in first_tx_of_b(eng, txs, n)
        )
    assert same["kept"] == 0
    assert same["dropped"] >= 1, same


# ------------------------------------------------------------------------------------------ bad values
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("reselection_trigger", "at-expiry"),
        ("listen_before_first_ms", -1),
        ("listen_before_first_ms", 1001),
        ("listen_before_first_ms", 2.5),
        ("listen_before_first_ms", True),
        ("departed_reservations", "forgotten"),
    ],
)
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=f"mac.{field}"):
        MacConfig(**{field: value})
