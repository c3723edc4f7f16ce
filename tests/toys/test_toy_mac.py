"""A MAC scheme added from outside the package runs a short sidelink simulation, named by config alone."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.v2x.config import ChannelConfig, MacConfig, SidelinkConfig, scheme_names
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.mac import make_strategy, unregister_scheme
from rampmerge.v2x.sidelink import SidelinkEngine

from . import toy_mac


@pytest.fixture
def toy_scheme():
    toy_mac.register()
    yield toy_mac.NAME
    unregister_scheme(toy_mac.NAME)


def _transmissions(scheme: str, *, half_duplex_exclusion: bool = True) -> tuple[np.ndarray, ...]:
    """(uid, subframe, subchannel) of every transmission of 40 vehicles on a 300 m ring over 2 s."""
    length_m = 300.0
    hw = Highway(HighwayConfig(density_veh_per_m=40 / length_m, length_m=length_m, lanes=2), np.random.default_rng(5))
    mac = MacConfig(scheme=scheme, rri_ms=20, t2_ms=20, half_duplex_exclusion=half_duplex_exclusion)
    txs = []
    engine = SidelinkEngine(
        SidelinkConfig(mac=mac, channel=ChannelConfig(wrap_x_m=length_m)),
        np.random.SeedSequence(5),
        hw.ids,
        transmission_observer=txs.append,
    )
    for until in range(100, 2001, 100):
        engine.advance(until, hw)
    return tuple(np.concatenate([getattr(t, c) for t in txs]) for c in ("uid", "subframe", "subchannel"))


def test_a_registered_scheme_selects_in_the_engine(toy_scheme):
    assert toy_scheme in scheme_names()
    assert make_strategy(toy_scheme).name == toy_scheme
    toy = _transmissions(toy_scheme)
    # the toy's own switch reached the compiled selection: it picks what standard picks without step 5 ...
    for a, b in zip(toy, _transmissions("standard", half_duplex_exclusion=False), strict=True):
        np.testing.assert_array_equal(a, b)
    # ... which is not what standard picks with it
    standard = _transmissions("standard")
    assert any(a.shape != b.shape or (a != b).any() for a, b in zip(toy, standard, strict=True))


def test_an_unregistered_scheme_is_refused(toy_scheme):
    unregister_scheme(toy_scheme)
    try:
        with pytest.raises(ConfigError, match=r"mac\.scheme"):
            MacConfig(scheme=toy_scheme)
        with pytest.raises(ConfigError, match="one of standard"):
            make_strategy(toy_scheme)
    finally:
        toy_mac.register()
