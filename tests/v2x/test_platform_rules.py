"""The selection switches of the authors' platform on hand-built sensing histories, and in the engine.

Every case is computed by hand for MacConfig(rri 20, T1 4, T2 20, 3 subchannels) at a selection at n = 1000: the
candidates are y = 1004..1020 x subchannels 0..2 (M_total = 51, |S_B| = ceil(10.2) = 11, floor: 10), and each
candidate subframe is the only one of its residue mod 20. Each test fails if its switch is removed.
"""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.v2x import mac_choice_kernels
from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.mac import (
    RSRP_OFFSET_DB,
    SensedScis,
    SensingHistory,
    candidates_needed,
    exclusion,
    make_strategy,
    select_resource,
)
from rampmerge.v2x.sidelink import SidelinkEngine

NOW = 1000
START = NOW - 1000
NO_TX = np.zeros(0, dtype=np.int64)


def cfg(**kw) -> MacConfig:
    return MacConfig(rri_ms=20, t1_ms=4, t2_ms=20, subchannels=3, **kw)


def scis(rows) -> SensedScis:
    """rows of (subframe, subchannel, counter, rsrp_dbm)."""
    a = np.array(rows, dtype=np.float64).reshape(-1, 4)
    ints = lambda c: a[:, c].astype(np.int64)  # noqa: E731
    return SensedScis(ints(0), ints(1), np.full(len(a), 20, dtype=np.int64), ints(2), a[:, 3])


def excluded(scheme: str, mac: MacConfig, history: SensingHistory, counter: int = 25) -> set[tuple[int, int]]:
    y, x, remaining, _th = exclusion(NOW, counter, make_strategy(scheme), mac, history)
    return {(int(a), int(b)) for a, b, r in zip(y, x, remaining, strict=True) if not r}


def whole(sf: int) -> set[tuple[int, int]]:
    return {(sf, 0), (sf, 1), (sf, 2)}


def history(rows=(), own=NO_TX, rssi=None, transmissions=None) -> SensingHistory:
    s = scis(rows) if len(rows) else SensedScis.empty()
    return SensingHistory(s, np.asarray(own, dtype=np.int64), np.zeros((1000, 3)) if rssi is None else rssi,
                          transmissions)  # fmt: skip


# ---------------------------------------------------------------------------------------------------- step 5
def test_half_duplex_exclusion_off_keeps_the_hypothetical_reservations():
    # own transmission at 988 (in the last 20 ms: Q = 5): hypothetical uses 1008, 1028, ... -> subframe 1008 out
    h = history(own=[988])
    assert excluded("standard", cfg(), h) == whole(1008)
    assert excluded("enhanced", cfg(), h) == whole(1008)
    assert excluded("standard", cfg(half_duplex_exclusion=False), h) == set()
    assert excluded("enhanced", cfg(half_duplex_exclusion=False), h) == set()


# ---------------------------------------------------------------------------------------------------- sensing
# B: old SCI with a long counter (exact uses ..., 985, 1005, ...); D: recent SCI on its last use (counter 1)
B = (945, 0, 10, -95.0)
D = (992, 0, 1, -90.0)


def test_last_period_sensing_marks_positions_seen_in_the_last_rri_only():
    h = history([B, D])
    # window: the exact counter projection excludes B's use 1005 and ignores D (no use left)
    assert excluded("enhanced-resource", cfg(), h) == {(1005, 0)}
    assert excluded("enhanced", cfg(), h) == whole(1005)
    # standard: D assumed repeated (1012); B from more than 20 ms ago has Q = 1 -> 965, in the past
    assert excluded("standard", cfg(), h) == {(1012, 0)}
    # last-period: only D (992 >= 1000 - 20) marks its position 12, whatever the counter; B (945) is too old
    last = cfg(sensing="last-period")
    assert excluded("enhanced-resource", last, h) == {(1012, 0)}
    assert excluded("standard", last, h) == {(1012, 0)}
    assert excluded("enhanced", last, h) == whole(1012)  # the subframe reading matches the subframe only


def test_last_period_rsrp_is_the_db_mean_of_the_position_over_the_window():
    # position 12, subchannel 0: SCIs at 992 (-100 dBm), 972 (-125), 952 (-124): dB mean -116.33 < -110
    h = history([(992, 0, 30, -100.0), (972, 0, 30, -125.0), (952, 0, 30, -124.0)])
    assert excluded("standard", cfg(), h) == {(1012, 0)}  # window: the recent SCI alone, -100 > -110
    assert excluded("standard", cfg(sensing="last-period"), h) == set()
    # with the last one stronger the mean is -106.33: excluded
    h2 = history([(992, 0, 30, -70.0), (972, 0, 30, -125.0), (952, 0, 30, -124.0)])
    assert excluded("standard", cfg(sensing="last-period"), h2) == {(1012, 0)}


def test_sensing_delay_hides_the_last_subframes_scis():
    h = history([(997, 2, 5, -100.0)])  # standard: assumed at 1017 on subchannel 2
    assert excluded("standard", cfg(), h) == {(1017, 2)}
    assert excluded("standard", cfg(sensing_delay_ms=2), h) == {(1017, 2)}  # [998, 1000) hidden
    assert excluded("standard", cfg(sensing_delay_ms=3), h) == set()  # [997, 1000) hidden
    # last-period sees [980, 1000 - d): with d = 5 the positions 15..19 (candidates 1015..1019) are never occupied
    rows = [(t, 1, 30, -100.0) for t in range(980, 1000)]
    seen = excluded("standard", cfg(sensing="last-period", sensing_delay_ms=5), history(rows))
    assert {y for y, _x in seen} == set(range(1004, 1015)) | {1020}


def test_sensing_delay_hides_the_last_subframes_s_rssi():
    rssi = np.zeros((1000, 3))
    rssi[996 - START, 0] = 1.0  # only position 996: candidate (1016, 0), 50 positions 996, 976, ..., 16
    y, x = np.array([1016]), np.array([0])
    e = mac_choice_kernels.average_rssi_mw(NOW, y, x, NO_TX, rssi, 20, 0)
    assert e[0] == pytest.approx(1.0 / 50)
    assert mac_choice_kernels.average_rssi_mw(NOW, y, x, NO_TX, rssi, 20, 5)[0] == 0.0  # 996 hidden: 0 over 49


# ---------------------------------------------------------------------------------------------------- RSRP measure
def power_of_rsrp(rsrp_dbm: float) -> float:
    """Received power [mW] of a transmission with this per-RE RSRP."""
    return 10.0 ** ((rsrp_dbm + RSRP_OFFSET_DB) / 10.0)


def test_subframe_mean_rsrp_is_diluted_by_a_weak_second_transmission():
    # SCI at 990 on subchannel 1 with its own RSRP -108 dBm (> -110: standard excludes (1010, 1)); a second, weak
    # transmission in the same subframe on subchannel 0 (40 dB down, no SCI). Subframe mean over K = 2:
    # 10 log10((P + P / 1e4) / 2) - offset = -108 - 3.0103 + 0.0004 = -111.01 dBm -> below the threshold, kept.
    rssi = np.zeros((1000, 3))
    rssi[990 - START, 1] = power_of_rsrp(-108.0)
    rssi[990 - START, 0] = power_of_rsrp(-148.0)
    k = np.zeros(1000, dtype=np.int64)
    k[990 - START] = 2
    h = history([(990, 1, 30, -108.0)], rssi=rssi, transmissions=k)
    assert excluded("standard", cfg(), h) == {(1010, 1)}
    assert excluded("standard", cfg(rsrp_measure="subframe-mean"), h) == set()
    # without a recorded K, the subchannels that carried power (2) stand in for it: same value
    h_no_k = history([(990, 1, 30, -108.0)], rssi=rssi)
    assert excluded("standard", cfg(rsrp_measure="subframe-mean"), h_no_k) == set()


def test_subframe_mean_rsrp_is_raised_by_a_strong_neighbour():
    # own RSRP -115 (kept by the standard); a strong transmission on subchannel 2 of the same subframe at -80 dBm
    # RSRP: mean over K = 2 = -80 - 3.01 + tiny = -83.0 -> excluded.
    rssi = np.zeros((1000, 3))
    rssi[990 - START, 1] = power_of_rsrp(-115.0)
    rssi[990 - START, 2] = power_of_rsrp(-80.0)
    h = history([(990, 1, 30, -115.0)], rssi=rssi)
    assert excluded("standard", cfg(), h) == set()
    assert excluded("standard", cfg(rsrp_measure="subframe-mean"), h) == {(1010, 1)}


def test_subframe_mean_is_averaged_in_db_over_the_position_in_the_window_reading():
    # SCIs at 990 and 970 on subchannel 1, each alone in its subframe (K = 1): subframe means -100 and -124 dBm.
    # Per-transmitter: the standard projects the recent one (-100) onto 1010 -> excluded. Subframe-mean: both are
    # at position (10, 1), dB mean -112 -> kept.
    rssi = np.zeros((1000, 3))
    rssi[990 - START, 1] = power_of_rsrp(-100.0)
    rssi[970 - START, 1] = power_of_rsrp(-124.0)
    h = history([(990, 1, 30, -100.0), (970, 1, 30, -124.0)], rssi=rssi)
    assert excluded("standard", cfg(), h) == {(1010, 1)}
    assert excluded("standard", cfg(rsrp_measure="subframe-mean"), h) == set()


# ---------------------------------------------------------------------------------------------------- step 8
ONE_OF_51 = 0.019  # |S_B| = ceil(0.969) = 1: the candidate of lowest E is chosen, whatever the draws


def ranked_history() -> SensingHistory:
    """A = (1004, 0): one position (984) at 1 mW, 49 empty. B = (1005, 0): all 50 positions at 1e-3 mW. Every other
    candidate: 1 mW everywhere. Every non-empty (subframe, subchannel) carries a sensed SCI of -150 dBm (no
    exclusion), so the dB average counts it."""
    rssi = np.ones((1000, 3))
    rssi[4::20, 0] = 0.0  # residue 4 (A's positions)
    rssi[984 - START, 0] = 1.0
    rssi[5::20, 0] = 1e-3  # residue 5 (B's positions)
    t, c = np.nonzero(rssi > 0)
    rows = np.column_stack([t + START, c, np.full(t.size, 30), np.full(t.size, -150.0)])
    return history(rows, rssi=rssi)


def chosen(mac: MacConfig, h: SensingHistory, seed: int = 0, scheme: str = "standard") -> tuple[int, int]:
    sel = select_resource(NOW, 25, make_strategy(scheme), mac, h, np.random.default_rng(seed))
    return sel.subframe, sel.subchannel


def test_rssi_average_db_ranks_by_the_mean_in_db():
    # linear: E_A = 1/50 = 0.02, E_B = 1e-3 -> B. dB: E_A = (0 + 49 (-200)) / 50 = -196, E_B = -30 -> A.
    h = ranked_history()
    assert chosen(cfg(min_candidate_fraction=ONE_OF_51), h) == (1005, 0)
    assert chosen(cfg(min_candidate_fraction=ONE_OF_51, rssi_average="db"), h) == (1004, 0)


def test_rssi_average_db_counts_unsensed_positions_at_minus_200():
    rssi = np.zeros((1000, 3))
    rssi[984 - START, 0] = 1e-9  # -90 dBm at A's position 984
    y, x = np.array([1004]), np.array([0])
    sensed = mac_choice_kernels.average_rssi_db(NOW, y, x, rssi, 20, 0, np.array([984]), np.array([0]))
    assert sensed[0] == pytest.approx((-90.0 + 49 * -200.0) / 50)
    unsensed = mac_choice_kernels.average_rssi_db(NOW, y, x, rssi, 20, 0, NO_TX, NO_TX)
    assert unsensed[0] == -200.0  # power but no SCI decoded there
    one_sci = (np.array([984]), np.array([0]))
    visible = mac_choice_kernels.average_rssi_db(NOW, y, x, rssi, 20, 15, *one_sci)
    assert visible[0] == pytest.approx((-90.0 + 49 * -200.0) / 50)  # 984 < 1000 - 15: still known
    assert mac_choice_kernels.average_rssi_db(NOW, y, x, rssi, 20, 16, *one_sci)[0] == -200.0  # [984, 1000) hidden


def test_rssi_spacing_100ms_averages_every_100th_subframe():
    # A = (1004, 0): 1 mW at 984 only -> rri: 1/50 = 0.02; 100 ms (904, 804, ..., 4): 0.
    # B = (1005, 0): 0.5 mW at 905 only -> rri: 0.5/50 = 0.01; 100 ms: 0.5/10 = 0.05. Others: 1 mW.
    rssi = np.ones((1000, 3))
    rssi[4::20, 0] = 0.0
    rssi[984 - START, 0] = 1.0
    rssi[5::20, 0] = 0.0
    rssi[905 - START, 0] = 0.5
    h = history(rssi=rssi)
    assert chosen(cfg(min_candidate_fraction=ONE_OF_51), h) == (1005, 0)
    assert chosen(cfg(min_candidate_fraction=ONE_OF_51, rssi_spacing="100ms"), h) == (1004, 0)


def test_last_period_ranks_unoccupied_candidates_at_the_empty_value():
    # (1010, 2) is the one candidate with empty S-RSSI, so the window reading chooses it; under last-period no
    # candidate is occupied (no SCI), so every E is the empty value and the earliest candidate wins the tie.
    rssi = np.ones((1000, 3))
    rssi[10::20, 2] = 0.0
    h = history(rssi=rssi)
    one = dict(min_candidate_fraction=ONE_OF_51, sb_ties="earliest")
    assert chosen(cfg(**one), h) == (1010, 2)
    assert chosen(cfg(sensing="last-period", **one), h) == (1004, 0)


def test_sb_rounding_floor_changes_the_survivors_step_7_needs():
    assert candidates_needed(cfg(), 51) == 11
    assert candidates_needed(cfg(sb_rounding="floor"), 51) == 10
    assert candidates_needed(cfg(sb_rounding="floor", min_candidate_fraction=0.01), 51) == 1  # at least one
    # 41 candidates blocked at -100 dBm by recent SCIs; 10 free: (1004..1006, all) and (1007, 0).
    free = whole(1004) | whole(1005) | whole(1006) | {(1007, 0)}
    blocked = [(y, x) for y in range(1004, 1021) for x in range(3) if (y, x) not in free]
    rows = [(y - 20 if y < 1020 else 980, x, 30, -100.0) for y, x in blocked]  # 980: Q = 5 reaches 1020
    h = history(rows)
    _, _, remaining, th = exclusion(NOW, 25, make_strategy("standard"), cfg(), h)
    assert th == -98.0 and remaining.all()  # 10 < 11: -107, -104, -101, -98
    _, _, remaining, th = exclusion(NOW, 25, make_strategy("standard"), cfg(sb_rounding="floor"), h)
    assert th == -110.0 and int(remaining.sum()) == 10


def test_sb_ties_earliest_keeps_the_first_candidates_and_the_same_draws():
    h = history()  # every E = 0: all tie
    first_11 = whole(1004) | whole(1005) | whole(1006) | {(1007, 0), (1007, 1)}
    picks = {chosen(cfg(sb_ties="earliest"), h, seed) for seed in range(20)}
    assert picks <= first_11 and len(picks) > 1
    assert not {chosen(cfg(), h, seed) for seed in range(20)} <= first_11
    # the MAC stream advances by the same draws either way
    for mac in (cfg(), cfg(sb_ties="earliest", sb_rounding="floor")):
        rng = np.random.default_rng(5)
        select_resource(NOW, 25, make_strategy("standard"), mac, h, rng)
        assert rng.random() == pytest.approx(_after_one_selection(5))


def _after_one_selection(seed: int) -> float:
    rng = np.random.default_rng(seed)
    rng.random(51)
    rng.random()
    return float(rng.random())


# ---------------------------------------------------------------------------------------------------- config
@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("half_duplex_exclusion", "no"),
        ("sensing", "period"),
        ("sensing_delay_ms", 21),
        ("sensing_delay_ms", -1),
        ("sensing_delay_ms", 2.5),
        ("rsrp_measure", "mean"),
        ("rssi_average", "log"),
        ("rssi_spacing", "50ms"),
        ("sb_rounding", "round"),
        ("sb_ties", "latest"),
    ],
)
def test_bad_values_name_the_field(field, value):
    with pytest.raises(ConfigError, match=f"mac.{field}"):
        cfg(**{field: value})


# ---------------------------------------------------------------------------------------------------- engine
SWITCHES = {
    "half_duplex_exclusion": False,
    "sensing": "last-period",
    "sensing_delay_ms": 4,
    "rsrp_measure": "subframe-mean",
    "rssi_average": "db",
    "rssi_spacing": "100ms",
    "sb_rounding": "floor",
    "sb_ties": "earliest",
}


def engine_transmissions(scheme: str = "standard", block_ms: int = 100, **mac) -> np.ndarray:
    n, length = 30, 600.0
    hw = Highway(HighwayConfig(density_veh_per_m=n / length, length_m=length, lanes=2), np.random.default_rng(3))
    config = SidelinkConfig(
        mac=MacConfig(scheme=scheme, **mac), channel=ChannelConfig(wrap_x_m=length), max_block_ms=block_ms
    )
    txs = []
    eng = SidelinkEngine(config, np.random.SeedSequence(3), hw.ids, transmission_observer=txs.append)
    for k in range(100, 2001, 100):
        eng.advance(k, hw)
    cols = [np.concatenate([getattr(b, c) for b in txs]) for c in ("uid", "subframe", "subchannel")]
    a = np.stack(cols)
    return a[:, np.lexsort((a[0], a[1]))]


def test_each_switch_reaches_the_engine_and_changes_its_selections():
    base = engine_transmissions()
    assert np.array_equal(base, engine_transmissions(**{k: getattr(MacConfig(), k) for k in SWITCHES}))
    for name, value in SWITCHES.items():
        assert not np.array_equal(base, engine_transmissions(**{name: value})), name


@pytest.mark.parametrize("scheme", ["standard", "enhanced"])
def test_all_switches_together_do_not_depend_on_block_cuts(scheme):
    a = engine_transmissions(scheme, 100, **SWITCHES)
    assert np.array_equal(a, engine_transmissions(scheme, 23, **SWITCHES))
    assert not np.array_equal(a, engine_transmissions(scheme, 100))
