"""Two result folders side by side (``rampmerge compare A B``).

Two run folders (``rampmerge run --out``): every summary metric of A and B and ``B - A``. Two finished sweep
folders (``rampmerge sweep --out``): the runs are paired by cell and seed (common random numbers: the same seed
gives the same traffic on both sides) and each cell gets the paired difference ``B - A`` per metric with its
t-interval (:func:`rampmerge.sweep.paired.paired_differences`, :func:`rampmerge.stats.describe`).

A cell is the values of the config keys that vary within either sweep (its grid); keys that are constant within
each sweep but differ between them are what is compared (:attr:`SweepComparison.differs`). With no grid on
either side, the runs are paired by seed alone.

Two evaluation folders (``rampmerge evaluate --out``): the episodes are paired by seed (the same seed gives the
same traffic to both controllers), with the paired difference ``B - A`` of every per-episode metric of
``evaluation_episodes.csv`` (counts per episode: merging vehicles that succeeded, collided, ...; the objective)
and its t-interval; the settings that differ (controller, policy, beliefs, scheme, shield) come from
``evaluation.csv``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Collection
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from rampmerge.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

ID_COLUMNS = ("run_id", "cell_id", "seed", "config_hash")
"""Columns of a summary or runs table that identify a run rather than measure it."""

SIDE = "_side"
"""Column that tells the two sweeps apart while they are paired in one table."""

RUN_TABLE = "summary.csv"
SWEEP_MANIFEST = "manifest.json"
EVALUATION_TABLE = "evaluation.csv"
EVALUATION_EPISODES = "evaluation_episodes.csv"
EVALUATION_SETTINGS = ("controller", "policy", "beliefs", "v2x_scheme", "shield")
"""The columns of ``evaluation.csv`` that say what was evaluated (the rest are its results)."""
EVALUATION_HEADLINE = ("success", "collision", "road_edge", "timeout", "objective_total", "fuel_g")
"""The per-episode metrics ``compare`` prints for two evaluations without ``--all`` or ``--metrics``."""


def folder_kind(folder: str | Path, field: str) -> Literal["run", "sweep", "evaluation"]:
    """``"run"`` for a finished run folder, ``"sweep"`` for a finished sweep folder, ``"evaluation"`` for a
    finished ``rampmerge evaluate`` folder; anything else (an unfinished sweep included) is a
    :class:`ConfigError` naming ``field``."""
    from rampmerge.sweep.sweep import sweep_complete

    path = Path(folder)
    if (path / RUN_TABLE).is_file():
        return "run"
    if (path / EVALUATION_TABLE).is_file() and (path / EVALUATION_EPISODES).is_file():
        return "evaluation"
    if (path / SWEEP_MANIFEST).is_file():
        if sweep_complete(path):
            return "sweep"
        raise ConfigError(field, str(folder), "a finished sweep folder (this one is unfinished: rerun the sweep)")
    raise ConfigError(
        field,
        str(folder),
        "a finished run folder (summary.csv), sweep folder (manifest.json) or evaluation folder (evaluation.csv)",
    )


def _read(path: Path, field: str) -> pd.DataFrame:
    import pandas as pd

    try:
        return pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise ConfigError(field, str(path), f"a readable CSV table ({type(exc).__name__})") from None


def metric_columns(a: pd.DataFrame, b: pd.DataFrame, config: Collection[str] = ()) -> list[str]:
    """Numeric measurement columns present in both tables, in A's order (ids and ``config`` keys left out)."""
    import pandas as pd

    return [
        c
        for c in a.columns
        if c in b.columns
        and c not in ID_COLUMNS
        and c not in config
        and pd.api.types.is_numeric_dtype(a[c])
        and pd.api.types.is_numeric_dtype(b[c])
    ]


def _select(metrics: list[str], wanted: list[str] | None) -> list[str]:
    if wanted is None:
        return metrics
    unknown = [m for m in wanted if m not in metrics]
    if unknown:
        raise ConfigError("--metrics", ",".join(unknown), f"metrics of both folders: {', '.join(metrics)}")
    return list(wanted)


def compare_runs(a: str | Path, b: str | Path, metrics: list[str] | None = None) -> pd.DataFrame:
    """One row per metric: ``metric``, ``a``, ``b``, ``b_minus_a`` (NaN where either side has no value)."""
    import pandas as pd

    ta, tb = _read(Path(a) / RUN_TABLE, "A"), _read(Path(b) / RUN_TABLE, "B")
    for table, field, folder in ((ta, "A", a), (tb, "B", b)):
        if len(table) != 1:
            raise ConfigError(field, str(folder), f"a run folder whose {RUN_TABLE} has one row")
    names = _select(metric_columns(ta, tb), metrics)
    va, vb = ta.iloc[0][names].astype(float), tb.iloc[0][names].astype(float)
    return pd.DataFrame({"metric": names, "a": va.to_numpy(), "b": vb.to_numpy(), "b_minus_a": (vb - va).to_numpy()})


@dataclass(frozen=True)
class SweepComparison:
    """Paired differences of two sweeps and how they were paired."""

    table: pd.DataFrame
    """Per cell and metric: the cell keys, ``metric``, ``mean_a``, ``mean_b``, then ``n`` (pairs), ``mean``,
    ``std``, ``ci95_half_width``, ``ci95_low``, ``ci95_high`` of ``b - a``."""
    cell_keys: tuple[str, ...]
    """Config keys that identify a cell (those that vary within either sweep)."""
    differs: tuple[tuple[str, object, object], ...]
    """``(key, A's value, B's value)`` of the config keys constant in each sweep but different between them."""
    n_pairs: int
    n_a: int
    n_b: int
    metrics: tuple[str, ...]
    """The sweep's own metrics (A's aggregate.csv), the compact table's rows; ``table`` may hold more."""


def _config_columns(folder: Path, runs: pd.DataFrame) -> list[str]:
    """The config keys among the columns of ``runs.csv``: those of the first run's resolved config
    (``runs/<run_id>/summary.json``, flattened as the runs table flattens it), else the dotted columns."""
    from rampmerge.sweep.spec import flatten

    try:
        record = json.loads((folder / "runs" / str(runs["run_id"].iloc[0]) / "summary.json").read_text("utf-8"))
        keys = set(flatten(record["config"]))
    except (OSError, ValueError, KeyError, IndexError, TypeError, AttributeError):
        keys = {c for c in runs.columns if "." in c}
    return [c for c in runs.columns if c in keys]


def _runs_table(folder: Path, field: str) -> tuple[pd.DataFrame, list[str]]:
    manifest = json.loads((folder / SWEEP_MANIFEST).read_text(encoding="utf-8"))
    tables = manifest.get("tables", {})
    runs = _read(folder / tables.get("runs", "runs.csv"), field)
    listed: list[str] = []
    aggregate = folder / tables.get("aggregate", "aggregate.csv")
    if aggregate.is_file():
        agg = _read(aggregate, field)
        if "metric" in agg.columns:
            listed = list(dict.fromkeys(agg["metric"].astype(str)))
    return runs, listed


def _key_values(frame: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Cell keys as text (empty for missing), so that a NaN or a 30 vs 30.0 cannot split a cell."""
    out = frame.copy()
    for k in keys:
        out[k] = out[k].map(lambda v: "" if isinstance(v, float) and math.isnan(v) else str(v))
    return out


def _pairs(both: pd.DataFrame, varying: list[str]) -> pd.Index:
    """The (cell, seed) keys that both sides ran."""
    index = [*varying, "seed"]
    return both[both[SIDE] == "A"].set_index(index).index.intersection(both[both[SIDE] == "B"].set_index(index).index)


def _paired_table(both: pd.DataFrame, varying: list[str], names: list[str], pairs: pd.Index) -> pd.DataFrame:
    """Per cell and metric: each side's mean over the paired runs and the paired differences B - A with their
    95 % t-interval (:func:`rampmerge.sweep.paired.paired_differences`)."""
    from rampmerge.sweep.paired import paired_differences

    paired = paired_differences(both, SIDE, "A", ["B"], varying, names).drop(columns="treatment")
    common = both.set_index([*varying, "seed"]).loc[lambda f: f.index.isin(pairs)].reset_index()
    long = common.melt(id_vars=[*varying, SIDE], value_vars=names, var_name="metric")
    means = long.pivot_table(index=[*varying, "metric"], columns=SIDE, values="value", aggfunc="mean", dropna=False)
    means = means.rename(columns={"A": "mean_a", "B": "mean_b"}).reset_index()
    means.columns.name = None
    table = paired.merge(means, on=[*varying, "metric"], how="left")
    if varying:
        table = table.sort_values(varying, kind="stable", ignore_index=True)
    order = [*varying, "metric", "mean_a", "mean_b", "n", "mean", "std", "ci95_half_width", "ci95_low", "ci95_high"]
    return table[order]


def compare_sweeps(a: str | Path, b: str | Path, metrics: list[str] | None = None) -> SweepComparison:
    """Pair the runs of two finished sweeps by cell and seed; paired differences ``B - A`` per cell and metric."""
    import pandas as pd

    ra, listed = _runs_table(Path(a), "A")
    rb, _ = _runs_table(Path(b), "B")
    config_a, config_b = _config_columns(Path(a), ra), _config_columns(Path(b), rb)
    varying = [c for c in config_a if ra[c].nunique(dropna=False) > 1 or (c in rb and rb[c].nunique(dropna=False) > 1)]
    varying += [c for c in config_b if c not in config_a and rb[c].nunique(dropna=False) > 1]
    missing = [c for c in varying if c not in ra.columns or c not in rb.columns]
    if missing:
        raise ConfigError("B", str(b), f"a sweep with the same config keys as A (one lacks {', '.join(missing)})")
    differs = []
    for c in config_a:
        if c in varying or c not in rb.columns:
            continue
        va, vb = ra[c].tolist()[0], rb[c].tolist()[0]  # tolist: Python scalars, not numpy ones
        if str(va) != str(vb):
            differs.append((c, va, vb))
    names = _select(metric_columns(ra, rb, {*config_a, *config_b}), metrics)
    both = pd.concat(
        [
            _key_values(ra, varying)[[*varying, "seed", *names]].assign(**{SIDE: "A"}),
            _key_values(rb, varying)[[*varying, "seed", *names]].assign(**{SIDE: "B"}),
        ],
        ignore_index=True,
    )
    pairs = _pairs(both, varying)
    if len(pairs) == 0:
        raise ConfigError("B", str(b), "a sweep sharing cells and seeds with A (no run of B pairs with one of A)")
    table = _paired_table(both, varying, names, pairs)
    shown = tuple(m for m in (metrics or listed or names) if m in names)
    return SweepComparison(
        table=table,
        cell_keys=tuple(varying),
        differs=tuple(differs),
        n_pairs=len(pairs),
        n_a=len(ra),
        n_b=len(rb),
        metrics=shown,
    )


def compare_evaluations(a: str | Path, b: str | Path, metrics: list[str] | None = None) -> SweepComparison:
    """Pair the episodes of two finished evaluations by seed; paired differences ``B - A`` per metric."""
    import pandas as pd

    ea, eb = _read(Path(a) / EVALUATION_EPISODES, "A"), _read(Path(b) / EVALUATION_EPISODES, "B")
    sa, sb = _read(Path(a) / EVALUATION_TABLE, "A"), _read(Path(b) / EVALUATION_TABLE, "B")
    differs = tuple(
        (key, sa[key].tolist()[0], sb[key].tolist()[0])
        for key in EVALUATION_SETTINGS
        if key in sa.columns and key in sb.columns and str(sa[key].tolist()[0]) != str(sb[key].tolist()[0])
    )
    names = _select(metric_columns(ea, eb), metrics)
    both = pd.concat(
        [ea[["seed", *names]].assign(**{SIDE: "A"}), eb[["seed", *names]].assign(**{SIDE: "B"})], ignore_index=True
    )
    pairs = _pairs(both, [])
    if len(pairs) == 0:
        raise ConfigError("B", str(b), "an evaluation sharing seeds with A (no episode of B pairs with one of A)")
    table = _paired_table(both, [], names, pairs)
    shown = tuple(m for m in (metrics or EVALUATION_HEADLINE) if m in names)
    return SweepComparison(
        table=table, cell_keys=(), differs=differs, n_pairs=len(pairs), n_a=len(ea), n_b=len(eb), metrics=shown
    )
