from __future__ import annotations

import sys
from pathlib import Path

HERE = str(Path(__file__).resolve().parent)
# spawned workers (and Ray workers) resolve test runners by import: make this folder importable whatever
# pytest's import mode is; workers inherit sys.path from the driver
if HERE not in sys.path:
    sys.path.insert(0, HERE)

from sweep_test_runners import register  # noqa: E402

register()
