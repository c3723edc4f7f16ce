"""The v2x-merge run's mechanism statistics: link outcome shares of near scenario pairs and the engine's
threshold escalation (what docs/v2x.md's regime map reads the ESB-SPS trade from)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from rampmerge.studies.aoi_merge import LinkCounts, run
from rampmerge.v2x.reception import CAUSE_NAMES, ReceptionBatch


def _batch(tx, rx, sub, dist, cause) -> ReceptionBatch:
    a = lambda v: np.asarray(v)  # noqa: E731
    return ReceptionBatch(a(tx), a(rx), a(sub), np.zeros(len(tx), dtype=np.int64), a(dist), a(cause))


def test_link_counts_keep_near_scenario_pairs_of_the_measured_span_only():
    counts = LinkCounts(from_ms=2000)
    # uid 0 is an interferer, 1 and 2 scenario vehicles
    counts(_batch([1, 1, 2, 0, 1, 2], [2, 2, 1, 1, 2, 1], [2000, 2500, 2600, 2600, 1999, 3000],
                  [10.0, 50.0, 99.9, 10.0, 10.0, 100.0], [0, 4, 1, 4, 4, 0]))  # fmt: skip
    row = counts.row(np.array([False, True, True]))
    # kept: (1->2 delivered), (1->2 collision), (2->1 hd); dropped: interferer, before 2 s, at 100 m
    assert row["packets_100m"] == 3
    assert row["pdr_100m"] == pytest.approx(1 / 3)
    assert row["loss_collision_100m"] == pytest.approx(1 / 3)
    assert row["loss_hd_100m"] == pytest.approx(1 / 3)
    assert row["loss_propagation_100m"] == 0.0
    assert set(row) == {"pdr_100m", "packets_100m", *(f"loss_{c}_100m" for c in CAUSE_NAMES[1:])}


def test_run_row_carries_link_and_selection_statistics():
    # ESB-SPS (subframe reading) among 40 interferers: whole subframes excluded, so the loop escalates
    base = {"interferers": 40, "duration_s": 2.0, "warmup_s": 1.0, "v2x": {"mac": {"scheme": "enhanced"}}}
    row = run(base, 0, Path("."))
    shares = [row["pdr_100m"], *(row[f"loss_{c}_100m"] for c in CAUSE_NAMES[1:])]
    assert sum(shares) == pytest.approx(1.0)
    assert row["packets_100m"] > 100 and row["selections"] > 10
    assert 0.0 < row["threshold_raised_share"] <= 1.0
    assert row["threshold_raise_mean_db"] > 0.0
    # a threshold above every sensed RSRP never needs raising
    never = run({**base, "v2x": {"mac": {"scheme": "enhanced", "rsrp_threshold_dbm": 10.0}}}, 0, Path("."))
    assert never["threshold_raised_share"] == 0.0 and never["threshold_raise_mean_db"] == 0.0
    assert never["selections"] == row["selections"]
