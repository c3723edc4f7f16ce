"""Bit-for-bit regression of the engine: hashes of every transmission, reception outcome and delivery.

The expected digests were recorded from the reference (per-reselection block) engine before the speed-up, and
re-recorded once when the transcendental functions became rampmerge.detmath's (the same bits on every x86-64 CPU;
no transmission, reception outcome or delivery changed, only last-bit float columns: docs/v2x.md); an optimised
engine must reproduce them exactly. Rows are sorted canonically first, so the digest does not depend on how
the engine cuts its blocks or orders rows inside a batch. If a real bug fix changes outputs, re-record with
``python tests/v2x/test_regression.py`` and explain the change in docs/v2x.md.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from rampmerge.v2x.beliefs import DELIVERY_COLUMNS
from rampmerge.v2x.config import ChannelConfig, MacConfig, ReceptionConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

SCHEMES = ("standard", "enhanced", "enhanced-resource", "random")


def _digest(txs: list, rxs: list, dels: list) -> str:
    h = hashlib.sha256()

    def feed(batches: list, cols: tuple[str, ...], keys: tuple[str, ...]) -> None:
        arrays = {c: np.concatenate([np.asarray(getattr(b, c)) for b in batches]) for c in cols}
        order = np.lexsort(tuple(arrays[k] for k in reversed(keys)))
        for c in cols:
            a = arrays[c][order]
            h.update(c.encode())
            h.update(np.ascontiguousarray(a.astype(np.float64 if a.dtype.kind == "f" else np.int64)).tobytes())

    feed(txs, ("uid", "subframe", "subchannel", "counter"), ("subframe", "uid"))
    feed(rxs, ("tx_uid", "rx_uid", "subframe", "subchannel", "cause", "distance_m"), ("subframe", "tx_uid", "rx_uid"))
    feed(
        dels,
        DELIVERY_COLUMNS,
        ("delivery_ms", "sender_uid", "receiver_uid"),
    )
    return h.hexdigest()[:20]


def highway_digest(
    scheme: str, rri: int, content: str, step_ms: int = 100, n: int = 30, seconds: float = 3.0, block_ms: int = 100
) -> str:
    length = 600.0
    hw = Highway(HighwayConfig(density_veh_per_m=n / length, length_m=length, lanes=2), np.random.default_rng(7))
    cfg = SidelinkConfig(
        mac=MacConfig(scheme=scheme, rri_ms=rri, t2_ms=min(rri, 100)),
        channel=ChannelConfig(wrap_x_m=length),
        reception=ReceptionConfig(content_sampled_at=content),
        max_block_ms=block_ms,
    )
    txs, rxs = [], []
    eng = SidelinkEngine(
        cfg, np.random.SeedSequence(11), hw.ids, reception_observer=rxs.append, transmission_observer=txs.append
    )
    end = int(seconds * 1000)
    cuts = [*range(step_ms, end, step_ms), end]
    dels = [eng.advance(k, hw) for k in cuts]
    return _digest(txs, rxs, dels)


def merge_digest(scheme: str, interferers: int = 20, seconds: float = 3.0) -> str:
    """Merge scenario: vehicles join and leave every 100 ms step."""
    scn = MergeScenario(
        MergeScenarioConfig(interferers=interferers, duration_s=seconds, warmup_s=1.0), np.random.default_rng(5)
    )
    cfg = SidelinkConfig(mac=MacConfig(scheme=scheme))
    txs, rxs = [], []
    eng = SidelinkEngine(
        cfg, np.random.SeedSequence(13), reception_observer=rxs.append, transmission_observer=txs.append
    )
    dels = drive_merge_scenario(eng, scn, seconds)
    return _digest(txs, rxs, dels)


def drive_merge_scenario(eng: SidelinkEngine, scn: MergeScenario, seconds: float) -> list:
    """The scripted merge scenario through ``eng`` in 100 ms steps (1 s warm-up first): interferers from the start,
    scenario vehicles joining and leaving as they start and stop transmitting; the delivery batch of each step."""
    for vid in scn.interferer_ids:
        eng.add_vehicle(vid)
    on_air: set = set()
    dels = []
    for t in range(0, int((1.0 + seconds) * 1000), 100):
        now_on = {scn.ids[i] for i in np.flatnonzero(scn.transmitting(t))}
        for vid in sorted(on_air - now_on, key=scn.index.get):
            eng.remove_vehicle(vid)
        for vid in sorted(now_on - on_air, key=scn.index.get):
            eng.add_vehicle(vid)
        on_air = now_on
        dels.append(eng.advance(t + 100, scn.state_fn(eng.active_ids)))
    return dels


CASES = {
    **{
        (scheme, rri, content): (highway_digest, (scheme, rri, content))
        for scheme in SCHEMES
        for rri in (20, 100)
        for content in ("generation", "transmission")
    },
    ("standard", 20, "generation", "step37"): (highway_digest, ("standard", 20, "generation", 37)),
    ("enhanced", 20, "generation", "block37"): (highway_digest, ("enhanced", 20, "generation", 100, 30, 3.0, 37)),
    # Near saturation (55 vehicles on 60 resources per 20 ms): threshold raising, and the readings differ.
    **{("dense", scheme): (highway_digest, (scheme, 20, "generation", 100, 55, 2.0)) for scheme in SCHEMES},
    ("merge", "standard"): (merge_digest, ("standard",)),
    ("merge", "enhanced"): (merge_digest, ("enhanced",)),
}

EXPECTED: dict[tuple, str] = {
    ("enhanced", 20, "generation", "block37"): "3919eb8d13e730ad21e5",
    ("standard", 20, "generation"): "737e513a41618aa2472f",
    ("standard", 20, "transmission"): "a8c6dc7b01c2fac25935",
    ("standard", 100, "generation"): "a289df6e9fd41f11c38e",
    ("standard", 100, "transmission"): "33364a5f9128c0c2999c",
    ("enhanced", 20, "generation"): "3919eb8d13e730ad21e5",
    ("enhanced", 20, "transmission"): "05047c46c4c068de060c",
    ("enhanced", 100, "generation"): "86f1e5ada40e4fdc43d4",
    ("enhanced", 100, "transmission"): "74ceef70736a548e0817",
    ("enhanced-resource", 20, "generation"): "737e513a41618aa2472f",
    ("enhanced-resource", 20, "transmission"): "a8c6dc7b01c2fac25935",
    ("enhanced-resource", 100, "generation"): "a289df6e9fd41f11c38e",
    ("enhanced-resource", 100, "transmission"): "33364a5f9128c0c2999c",
    ("random", 20, "generation"): "670a6e69cf04763f682b",
    ("random", 20, "transmission"): "b5d389a360dadfe6c96d",
    ("random", 100, "generation"): "8d1a6a877e3528781b13",
    ("random", 100, "transmission"): "7acad1279ffa5c4eb4c2",
    ("standard", 20, "generation", "step37"): "737e513a41618aa2472f",
    ("dense", "standard"): "fe2baf2295ac0bb232a7",
    ("dense", "enhanced"): "0d26f76c4eaaca92dc48",
    ("dense", "enhanced-resource"): "eb4399d8815e7ef19163",
    ("dense", "random"): "2f1a40af9a80ceb391bf",
    ("merge", "standard"): "40d92aa210e63fea978c",
    ("merge", "enhanced"): "30dfe1ebb5208da90210",
}


@pytest.mark.parametrize("case", list(CASES), ids=lambda c: "-".join(map(str, c)))
def test_engine_reproduces_recorded_outputs_bit_for_bit(case):
    fn, args = CASES[case]
    assert fn(*args) == EXPECTED[case]


if __name__ == "__main__":
    for case, (fn, args) in CASES.items():
        print(f"    {case!r}: {fn(*args)!r},")
