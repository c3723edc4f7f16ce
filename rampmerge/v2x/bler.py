"""BLER-vs-SINR tables for the transport block and their interpolation.

Defaults are the 190-byte link-level curves of 3GPP R1-160284 (as used by the Mode 4 analytical models).
Interpolation is linear in log10(BLER) between points; below the table BLER is 1, above it 0.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampmerge import detmath
from rampmerge.errors import ConfigError


@dataclass(frozen=True)
class BlerTable:
    """Monotone BLER curve: ``bler[i]`` at ``sinr_db[i]``."""

    name: str
    sinr_db: tuple[float, ...]
    bler: tuple[float, ...]

    def __post_init__(self) -> None:
        where = f"bler_table {self.name}"
        if len(self.sinr_db) != len(self.bler) or len(self.sinr_db) < 2:
            raise ConfigError(where, len(self.sinr_db), "at least two (sinr_db, bler) rows")
        # NaN fails every comparison below and would pass them all; inf makes the log-linear interpolation nan.
        if not all(math.isfinite(v) for v in self.sinr_db):
            raise ConfigError(where + " sinr_db", self.sinr_db, "finite numbers")
        if not all(math.isfinite(v) for v in self.bler):
            raise ConfigError(where + " bler", self.bler, "finite values in (0, 1]")
        if any(b <= a for a, b in zip(self.sinr_db, self.sinr_db[1:], strict=False)):
            raise ConfigError(where + " sinr_db", self.sinr_db, "strictly increasing values")
        if any(not (0.0 < b <= 1.0) for b in self.bler):
            raise ConfigError(where + " bler", self.bler, "values in (0, 1]")
        if any(b > a for a, b in zip(self.bler, self.bler[1:], strict=False)):
            raise ConfigError(where + " bler", self.bler, "non-increasing values")

    def at(self, sinr_db: np.ndarray | float) -> np.ndarray:
        """BLER at ``sinr_db`` (any shape)."""
        x = np.asarray(self.sinr_db)
        log_b = detmath.log10(np.asarray(self.bler, dtype=np.float64))
        s = np.asarray(sinr_db, dtype=np.float64)
        out = detmath.exp10(np.interp(s, x, log_b))
        out = np.where(s < x[0], 1.0, out)
        return np.where(s > x[-1], 0.0, out)


R05_12RB = BlerTable(
    "r05-12rb",
    (-2.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0),
    (1.0, 0.9, 0.7, 0.3, 0.09, 0.02, 0.002, 0.001),
)
R07_10RB = BlerTable(
    "r07-10rb",
    (0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 14.0, 16.0),
    (1.0, 0.9, 0.7, 0.4, 0.13, 0.045, 0.017, 0.007, 0.001),
)
MCS20_8RB_AWGN = BlerTable(
    "mcs20-8rb-awgn",
    (9.8, 10.0, 10.2, 10.4, 10.6, 10.8, 11.0, 11.2, 11.4, 11.6),
    (1.0, 0.9992, 0.9904, 0.9352, 0.7756, 0.4664, 0.2152, 0.0564, 0.0116, 0.0016),
)
"""The authors' reception: the AWGN SISO BLER of MCS 20, first transmission, that their ns-3 C-V2X Mode 4 platform
looks up for every PSSCH transport block (190-byte packets on a 10-RB subchannel, 2 SCI + 8 PSSCH RBs, MCS 20).

Source: github.com/FabianEckermann/ns-3_c-v2x (commit c59e2c8a7a5af0984297fd668b3a7b2a99f98633),
``src/lte/model/lte-phy-error-model.cc``: ``LtePhyErrorModel::GetPsschBler`` reads the NIST PUSCH AWGN tables
``PuschAwgnSisoBlerCurveXaxis`` / ``PuschAwgnSisoBlerCurveYaxis`` at row 4 * MCS + HARQ = 80 (MCS 20, no HARQ:
``harqInfoList`` is always empty on the V2X path of ``lte-spectrum-phy.cc``), SINR 9.8 .. 11.6 dB in 0.2 dB steps,
BLER 1 below 9.8 dB and 0 above 11.6 dB (its trailing zeros are dropped here: above the last row this table is 0 as
well). The NIST error model is the default there (``NistErrorModelEnabled`` true, ``FadingModel`` AWGN) and the
example script sets ``mcs = 20``, ``sizeSubchannel = 10``, adjacent PSCCH/PSSCH. The lookup takes the linear mean
SINR over the TB's RBs times 4 (see ``reception.sinr_gain_db``). The curve depends on the MCS only (the NIST tables
carry no RB count); the name records the allocation it stands for. One departure: ns-3 interpolates BLER linearly
in linear SINR between the 0.2 dB points, this table log-linearly in dB (up to 0.027 apart in BLER, near
11.1 dB; under 0.05 dB apart along the SINR axis)."""
BUILTIN_TABLES: dict[str, BlerTable] = {t.name: t for t in (R05_12RB, R07_10RB, MCS20_8RB_AWGN)}
# `auto` stays within the R1-160284 family: the MCS-20 AWGN curve is another model (no fading, one MCS), so it is
# named explicitly, never picked from an RB count
_AUTO_BY_PSSCH_RBS = {12: R05_12RB, 10: R07_10RB}


MAX_BLER_CSV_BYTES = 1 << 20
"""Largest BLER CSV read (1 MiB, tens of thousands of rows; link-level curves have tens)."""


def load_bler_csv(path: str | Path) -> BlerTable:
    """Read a UTF-8 CSV with header ``sinr_db,bler``; anything else is a :class:`ConfigError` naming the path."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError("bler_table", str(path), "an existing CSV file with columns sinr_db,bler")
    try:
        with p.open("rb") as fh:
            data = fh.read(MAX_BLER_CSV_BYTES + 1)
    except OSError as exc:
        raise ConfigError("bler_table", str(path), f"a readable CSV file ({exc.strerror or exc})") from None
    if len(data) > MAX_BLER_CSV_BYTES:
        raise ConfigError("bler_table", str(path), f"a CSV file of at most {MAX_BLER_CSV_BYTES} bytes")
    try:
        text = data.decode("utf-8-sig")  # a spreadsheet's byte-order mark is not part of the first column name
    except UnicodeDecodeError as exc:
        raise ConfigError("bler_table", str(path), f"a UTF-8 text file (byte {exc.start} is not UTF-8)") from None
    reader = csv.DictReader(io.StringIO(text, newline=""))
    try:
        header = set(reader.fieldnames or ())
        rows = [(float(r["sinr_db"]), float(r["bler"])) for r in reader] if {"sinr_db", "bler"} <= header else None
    except (TypeError, ValueError, csv.Error) as exc:
        raise ConfigError("bler_table", str(path), f"numeric sinr_db,bler rows ({exc})") from None
    if rows is None:
        raise ConfigError("bler_table", str(path), "a CSV whose header has columns sinr_db,bler")
    rows.sort()
    return BlerTable(p.name, tuple(r[0] for r in rows), tuple(r[1] for r in rows))


def resolve_bler_table(spec: str, pssch_rbs: int) -> BlerTable:
    """Turn a config value (`auto`, a builtin name or a CSV path) into a table."""
    if spec == "auto":
        table = _AUTO_BY_PSSCH_RBS.get(pssch_rbs)
        if table is None:
            raise ConfigError(
                "reception.bler_table",
                spec,
                f"a table name or CSV path ('auto' needs 10 or 12 PSSCH RBs, got {pssch_rbs})",
            )
        return table
    if spec in BUILTIN_TABLES:
        return BUILTIN_TABLES[spec]
    return load_bler_csv(spec)
