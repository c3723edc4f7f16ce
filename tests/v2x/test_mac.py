"""SB-SPS / ESB-SPS selection on hand-built sensing histories, plus hypothesis invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge.errors import ConfigError
from rampmerge.v2x.config import MacConfig
from rampmerge.v2x.mac import SensedScis, SensingHistory, exclusion, make_strategy, select_resource
from rampmerge.v2x.resources import reselection_counter_range, selection_window

CFG = MacConfig(rri_ms=20, t1_ms=4, t2_ms=20, subchannels=3)
NOW = 1000


def scis(rows):
    a = np.array(rows, dtype=np.float64).reshape(-1, 4)
    return SensedScis(
        a[:, 0].astype(np.int64),
        a[:, 1].astype(np.int64),
        np.full(len(a), 20, dtype=np.int64),
        a[:, 2].astype(np.int64),
        a[:, 3],
    )


# (subframe, subchannel, counter, rsrp_dbm)
HAND = scis(
    [
        (990, 1, 3, -100.0),  # A: recent, counter 3 -> exact uses 1010, 1030
        (945, 0, 10, -95.0),  # B: old for the standard (Q = 1 -> 965, past), exact uses 965..1125 -> 1005
        (995, 2, 5, -120.0),  # C: below threshold
        (992, 0, 1, -90.0),  # D: last use of its reservation; the standard still assumes 1012, 1032...
    ]
)
OWN_TX = np.array([988])  # step 5: hypothetical reservations 1008, 1028, ...


def excluded_set(scheme):
    hist = SensingHistory(HAND, OWN_TX, np.zeros((1000, 3)))
    y, x, remaining, th = exclusion(NOW, 25, make_strategy(scheme), CFG, hist)
    assert th == -110.0
    return {(int(a), int(b)) for a, b, r in zip(y, x, remaining, strict=False) if not r}


def test_hand_built_exclusion_sets_per_strategy():
    all_ch = lambda sf: {(sf, 0), (sf, 1), (sf, 2)}  # noqa: E731
    assert excluded_set("standard") == {(1010, 1), (1012, 0)} | all_ch(1008)
    assert excluded_set("enhanced") == all_ch(1010) | all_ch(1005) | all_ch(1008)
    assert excluded_set("enhanced-resource") == {(1010, 1), (1005, 0)} | all_ch(1008)
    assert excluded_set("random") == set()


def test_m_total_and_counter_ranges():
    y, x = selection_window(NOW, CFG)
    assert y.size == 51 and y.min() == 1004 and y.max() == 1020 and set(x) == {0, 1, 2}
    assert reselection_counter_range(20) == (25, 75)
    assert reselection_counter_range(50) == (10, 30)
    assert reselection_counter_range(100) == (5, 15)
    assert reselection_counter_range(1000) == (5, 15)


def test_threshold_raised_until_twenty_percent_remain():
    # Every candidate is blocked by a recent SCI; RSRPs grow by 0.5 dB per SCI.
    rows = [(t, c, 40, -109.0 + 0.5 * (3 * (t - 980) + c)) for t in range(980, 1000) for c in range(3)]
    hist = SensingHistory(scis(rows), np.zeros(0, dtype=np.int64), np.zeros((1000, 3)))
    strat = make_strategy("standard")
    y, x, remaining, th = exclusion(NOW, 25, strat, CFG, hist)
    need = math.ceil(0.2 * 51)
    blocking = strat.blocking_rsrp(NOW, y, x, 25, hist.scis, 20)
    assert np.all(blocking > -110)  # nothing free at the initial threshold
    assert remaining.sum() >= need
    assert (blocking <= th - 3.0).sum() < need  # the previous step was not enough
    assert (th + 110.0) % 3.0 == 0


def test_ranking_prefers_lowest_average_rssi():
    rssi = np.ones((1000, 3))
    rssi[:, 2] = 0.0  # subchannel 2 silent in every past subframe
    hist = SensingHistory(SensedScis.empty(), np.zeros(0, dtype=np.int64), rssi)
    for seed in range(20):
        sel = select_resource(NOW, 25, make_strategy("standard"), CFG, hist, np.random.default_rng(seed))
        assert sel.subchannel == 2  # 17 silent candidates >= 11 = |S_B|


sci_rows = st.lists(
    st.tuples(st.integers(0, 999), st.integers(0, 2), st.integers(1, 75), st.floats(-130, -60)), max_size=60
)


@settings(max_examples=60, deadline=None)
@given(
    rows=sci_rows,
    own=st.lists(st.integers(0, 999), max_size=5, unique=True),
    counter=st.integers(25, 75),
    scheme=st.sampled_from(["standard", "enhanced", "enhanced-resource", "random"]),
    seed=st.integers(0, 2**31),
)
def test_selection_invariants(rows, own, counter, scheme, seed):
    s = scis([(r[0], r[1], r[2], r[3]) for r in rows]) if rows else SensedScis.empty()
    hist = SensingHistory(s, np.array(sorted(own), dtype=np.int64), np.random.default_rng(seed).random((1000, 3)))
    strat = make_strategy(scheme)
    y, x, remaining, _th = exclusion(NOW, counter, strat, CFG, hist)
    need = math.ceil(0.2 * y.size)
    assert remaining.sum() >= need
    sel = select_resource(NOW, counter, strat, CFG, hist, np.random.default_rng(seed))
    assert NOW + CFG.t1_ms <= sel.subframe <= NOW + CFG.t2_ms
    assert 0 <= sel.subchannel < CFG.subchannels
    idx = np.flatnonzero((y == sel.subframe) & (x == sel.subchannel))[0]
    assert remaining[idx]
    if strat.senses:
        blocking = strat.blocking_rsrp(NOW, y, x, counter, s, 20)
        free = blocking <= CFG.rsrp_threshold_dbm
        if (free & remaining).sum() >= need:
            # Enough resources avoid every known above-threshold reservation: one of them is chosen.
            assert free[idx]


def test_every_scheme_name_has_its_strategy_and_only_those():
    """The built-in scheme names are listed once (v2x.config.SCHEMES); the MAC has exactly one strategy for each, and
    every accepted name (built-in or registered: tests/toys/test_toy_mac.py) makes its strategy."""
    from rampmerge.v2x.config import SCHEMES, scheme_names
    from rampmerge.v2x.mac import STRATEGIES, make_strategy

    assert tuple(STRATEGIES) == SCHEMES
    assert scheme_names()[: len(SCHEMES)] == SCHEMES
    assert [make_strategy(s).name for s in scheme_names()] == list(scheme_names())
    assert [make_strategy(s).name for s in SCHEMES] == list(SCHEMES)
    with pytest.raises(ConfigError, match="one of standard, enhanced, enhanced-resource, random"):
        make_strategy("esb")
