"""What the ESB-SPS study figures (fig-platform, fig-esb-regimes) share: the figures of merit, the sweep each
study writes, and the paired table it reduces its runs to.

A study writes the sweep it runs into its output folder as TOML (the record of what ran, resumable with
``rampmerge sweep``), the script runs it, and the runs are reduced to paired differences enhanced - standard per
cell with :func:`rampmerge.sweep.paired.paired_differences`: every cell runs the same seeds, and runs with the same
seed and interferers share scenario and engine seed (common random numbers), so the difference per seed removes
the variance the schemes share.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import tomli_w

from rampmerge.atomic import write_text_atomic

METRICS: tuple[str, ...] = ("aor_80ms_100m", "peor_2m_100m")
"""The studies' two figures of merit: AOR(80 ms, 100 m) and PEOR(2 m, 100 m) (PEOR at the paper's 2 m, the value
docs/v2x.md reports)."""
MECHANISM: tuple[str, ...] = (
    "pdr_100m",
    "loss_hd_100m",
    "loss_collision_100m",
    "threshold_raised_share",
    "threshold_raise_mean_db",
)
"""The run's link and selection statistics (``rampmerge.studies.aoi_merge.LinkCounts``, ``selection_stats``),
paired like the figures of merit: what ESB-SPS trades, half-duplex losses avoided against collisions added when the
+3 dB loop has to re-admit occupied resources."""
READINGS: tuple[str, ...] = ("enhanced", "enhanced-resource")
"""ESB-SPS in both readings, each compared with ``standard`` (SB-SPS) on the same seeds."""
SCHEMES: tuple[str, ...] = ("standard", *READINGS)


def v2x_merge_sweep(
    description: str, seeds: int, base: Mapping[str, Any], grid: Mapping[str, list], cases: list | None = None
) -> dict[str, Any]:
    """A ``v2x-merge`` sweep's TOML data: ``seeds`` seeds from 0 (every cell on the same ones), the base config,
    the grid (dotted keys) and optional cases."""
    spec: dict[str, Any] = {
        "description": description,
        "runner": "v2x-merge",
        "seeds": {"count": seeds, "start": 0},
        "timeout_s": 1800.0,
        "base": dict(base),
        "grid": dict(grid),
    }
    if cases:
        spec["cases"] = cases
    return spec


def write_study(name: str, spec: Mapping[str, Any], out: Path) -> tuple[Path, Path]:
    """Write ``spec`` as ``OUT/NAME.toml``; returns (that file, ``OUT/NAME/``, the folder to run it into)."""
    toml_path = out / f"{name}.toml"
    write_text_atomic(toml_path, tomli_w.dumps(dict(spec)))
    return toml_path, out / name


def read_runs(folder: Path) -> pd.DataFrame:
    """The sweep's runs.csv with the scheme as ``scheme`` and list-valued keys as JSON text (hashable)."""
    # a copy: the studies add label columns to a frame of many columns (pandas warns on a fragmented one)
    return pd.read_csv(folder / "runs.csv").rename(columns={"v2x.mac.scheme": "scheme"}).copy()


def paired_metrics(runs: pd.DataFrame) -> list[str]:
    """The figures of merit and the mechanism columns that ``runs`` carries, in a stable order."""
    return [m for m in (*METRICS, *MECHANISM) if m in runs.columns]


def significant(row: Mapping[str, Any]) -> str:
    """'-' (CI below 0: the reading fresher), '+' (CI above 0: staler) or '0' (CI spans 0 or too few seeds)."""
    low, high = row["ci95_low"], row["ci95_high"]
    if not (low == low and high == high):  # NaN: fewer than two seeds
        return "0"
    return "-" if high < 0 else "+" if low > 0 else "0"


def write_table(table: pd.DataFrame, path: Path) -> None:
    """CSV with fixed float formatting (same runs, same bytes) and the sign column."""
    table = table.copy()
    table["sign"] = [significant(r) for _, r in table.iterrows()]
    write_text_atomic(path, table.to_csv(index=False, float_format="%.6f", lineterminator="\n"))
