"""Paired differences between factor levels, on a hand-made runs table."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from rampmerge.sweep.paired import paired_differences


def test_paired_differences_hand_computed():
    rows = []
    for seed, (std, enh) in enumerate([(1.0, 2.0), (3.0, 3.5), (5.0, 7.5)]):
        rows.append({"mode": "standard", "load": 20, "seed": seed, "m": std})
        rows.append({"mode": "enhanced", "load": 20, "seed": seed, "m": enh})
    rows.append({"mode": "enhanced", "load": 20, "seed": 9, "m": 100.0})  # no partner: left out
    out = paired_differences(pd.DataFrame(rows), "mode", "standard", ["enhanced"], ["load"], ["m"])
    assert len(out) == 1
    row = out.iloc[0]
    diffs = [1.0, 0.5, 2.5]
    mean = sum(diffs) / 3
    std = math.sqrt(sum((d - mean) ** 2 for d in diffs) / 2)
    assert row["n"] == 3 and row["mean"] == pytest.approx(mean) and row["std"] == pytest.approx(std)
    # t(0.975, 2) = 4.302652729911275
    assert row["ci95_half_width"] == pytest.approx(4.302652729911275 * std / math.sqrt(3))
    assert row["treatment"] == "enhanced" and row["load"] == 20
