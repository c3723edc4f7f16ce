"""Paired differences between levels of one factor of a sweep (common random numbers).

Every cell of a sweep runs the same seeds, so two cells that differ in one factor only (say the MAC scheme)
can be compared seed by seed: the difference per seed removes the variance the two share (same traffic, same
channel draws where the choices coincide). The CI is the t-based one of :func:`rampmerge.stats.describe`.
"""

from __future__ import annotations

from collections.abc import Sequence

import pandas as pd

from rampmerge.stats import describe


def paired_differences(
    runs: pd.DataFrame,
    factor: str,
    reference: object,
    treatments: Sequence[object],
    cell_keys: Sequence[str],
    metrics: Sequence[str],
) -> pd.DataFrame:
    """Per treatment level, cell and metric: statistics of ``treatment - reference`` over the shared seeds.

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
                stats = describe(group["diff"].dropna().astype(float).tolist())
                rows.append({"treatment": level, **dict(zip(cell_keys, key, strict=True)), "metric": metric, **stats})
    return pd.DataFrame(rows)
