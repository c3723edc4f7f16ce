"""Shared helpers of the ESB-SPS study scripts (fig_esb_regimes, fig_platform).

Not a package module: the scripts import it as a sibling (``sys.path[0]`` is their folder). Each study writes the
sweep it runs into its output folder as TOML (the record of what ran, resumable with ``rampmerge sweep``), runs it
in this process (the runs are spawned workers), and reduces the runs to paired differences enhanced - standard per
cell: every cell runs the same seeds, and runs with the same seed and interferers share scenario and engine seed
(common random numbers), so the difference per seed removes the variance the schemes share.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import tomli_w

from rampmerge.atomic import write_text_atomic
from rampmerge.sweep.paired import paired_differences

METRICS: tuple[str, ...] = ("aor_80ms_100m", "peor_2m_100m")
"""The study's two figures of merit: AOR(80 ms, 100 m) and PEOR(2 m, 100 m) (the issue's AOR; PEOR at the paper's
2 m, the value docs/v2x.md reports)."""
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


def run_study(name: str, spec: Mapping[str, Any], out: Path, jobs: int | None, quiet: bool) -> tuple[int, Path]:
    """Write ``spec`` as ``OUT/NAME.toml`` and run it into ``OUT/NAME/`` (resumable: finished runs are skipped).
    Returns (exit code, the sweep folder)."""
    from rampmerge.cli import main as rampmerge_main

    toml_path = out / f"{name}.toml"
    write_text_atomic(toml_path, tomli_w.dumps(dict(spec)))
    folder = out / name
    argv = ["sweep", str(toml_path), "--out", str(folder)]
    if quiet or not sys.stderr.isatty():
        argv.append("--quiet")
    if jobs is not None:
        argv += ["--jobs", str(jobs)]
    return rampmerge_main(argv), folder


def read_runs(folder: Path) -> pd.DataFrame:
    """The sweep's runs.csv with the scheme as ``scheme`` and list-valued keys as JSON text (hashable)."""
    # a copy: the studies add label columns to a frame of many columns (pandas warns on a fragmented one)
    return pd.read_csv(folder / "runs.csv").rename(columns={"v2x.mac.scheme": "scheme"}).copy()


def paired(
    runs: pd.DataFrame,
    cell_keys: Sequence[str],
    readings: Sequence[str] = READINGS,
    factor: str = "scheme",
    reference: str = "standard",
    label: str = "reading",
) -> pd.DataFrame:
    """Paired level - ``reference`` of ``factor`` per cell and metric (t-interval over seeds), the figures of merit
    and the mechanism columns the runs carry, in a stable row order; the level column is named ``label``."""
    present = [r for r in readings if r in set(runs[factor])]
    metrics = [m for m in (*METRICS, *MECHANISM) if m in runs.columns]
    table = paired_differences(runs, factor, reference, present, list(cell_keys), metrics)
    return table.rename(columns={"treatment": label})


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
