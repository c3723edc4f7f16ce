"""Paired differences (common random numbers): two arms run on the same seeds, compared seed by seed.

The difference per seed removes the variance the two arms share (same traffic, same channel draws where the
choices coincide). :func:`paired_difference` is the arithmetic, once: the t-based statistics
(:func:`rampmerge.stats.describe`) of ``a - b`` over the pairs both arms have. :func:`paired_differences`
applies it to the cells of a sweep that differ in one factor only (say the MAC scheme); the campaigns apply it
to two evaluations' per-seed tables.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import pandas as pd

from rampmerge.stats import describe


def paired_stats(a: pd.Series, b: pd.Series) -> dict[str, float]:
    """:func:`~rampmerge.stats.describe` of ``a - b``, aligned by label, over the pairs where both are finite:
    ``n``, ``mean``, ``std``, ``ci95_half_width``, ``ci95_low``, ``ci95_high`` (NaN where undefined)."""
    return _difference_stats(a - b)


def _difference_stats(diff: pd.Series) -> dict[str, float]:
    """:func:`~rampmerge.stats.describe` of the finite per-seed differences, in their order."""
    return describe(diff.dropna().astype(float).tolist())


def paired_difference(a: pd.Series, b: pd.Series) -> tuple[float, float, int]:
    """Mean and 95% t half-width of ``a - b`` over the labels (seeds) both have with finite values, and how many
    pairs that is; ``(nan, nan, 0)`` without a pair."""
    stats = paired_stats(a, b)
    if not stats["n"]:
        return math.nan, math.nan, 0
    return float(stats["mean"]), float(stats["ci95_half_width"]), int(stats["n"])


def paired_differences(
    runs: pd.DataFrame,
    factor: str,
    reference: object,
    treatments: Sequence[object],
    cell_keys: Sequence[str],
    metrics: Sequence[str],
) -> pd.DataFrame:
    """Per treatment level, cell and metric: the statistics of :func:`paired_stats` of ``treatment - reference``
    over the shared seeds.

    ``runs`` is a sweep's ``runs.csv`` (one row per run, with a ``seed`` column); ``cell_keys`` are the other
    factors that identify a cell. Seeds present for only one side are left out (``n`` counts the pairs).
    Columns: ``treatment``, the cell keys, ``metric``, ``n``, ``mean``, ``std``, ``ci95_half_width``,
    ``ci95_low``, ``ci95_high``.
    """
    index = [*cell_keys, "seed"]
    base = runs[runs[factor] == reference].set_index(index)
    rows = []
    for level in treatments:
        treated = runs[runs[factor] == level].set_index(index)
        common = treated.index.intersection(base.index).sort_values()
        for metric in metrics:
            diff = (treated.loc[common, metric] - base.loc[common, metric]).rename("diff").reset_index()
            groups = diff.groupby(list(cell_keys), sort=True) if cell_keys else [((), diff)]
            for key, group in groups:
                key = key if isinstance(key, tuple) else (key,)
                stats = _difference_stats(group["diff"])
                rows.append({"treatment": level, **dict(zip(cell_keys, key, strict=True)), "metric": metric, **stats})
    return pd.DataFrame(rows)
