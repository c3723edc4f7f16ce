"""Write a run's tables into the folder it is given. Every file is written atomically (:mod:`rampmerge.atomic`).

``summary.csv`` is written last, so its presence marks a finished run (the batch runner relies on it).
No timestamps go into any file: the same seed gives the same bytes.
"""

from __future__ import annotations

import json
import platform
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd
import tomli_w

from rampmerge.atomic import write_text_atomic

FLOAT_FORMAT = "%.6f"


def write_csv(path: Path, frame: pd.DataFrame) -> None:
    write_text_atomic(path, frame.to_csv(index=False, float_format=FLOAT_FORMAT, lineterminator="\n"))


def table(rows: Iterable[tuple], columns: tuple[str, ...]) -> pd.DataFrame:
    return pd.DataFrame.from_records(list(rows), columns=list(columns))


def write_toml(path: Path, data: Mapping[str, Any]) -> None:
    write_text_atomic(path, tomli_w.dumps(dict(data)))


def versions() -> dict[str, str]:
    from rampmerge import __version__
    from rampmerge.sumo_tools import package_version

    out = {"rampmerge": __version__, "python": platform.python_version()}
    for dist in ("eclipse-sumo", "libsumo", "sumolib", "numpy", "pandas", "lxml", "torch", "torchrl"):
        v = package_version(dist)
        if v is not None:
            out[dist] = v
    return out


def write_manifest(path: Path, manifest: Mapping[str, Any]) -> None:
    write_text_atomic(path, json.dumps(manifest, indent=2, sort_keys=True) + "\n")
