"""`rampmerge run --gui` drives sumo-gui through TraCI and gives the same episode as the headless run.

Needs a display: it runs under Xvfb when `xvfb-run` is installed (Debian's xvfb package) and is skipped elsewhere.
The refusal without a display is tested in tests/test_sumo_outputs.py.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

RAMPMERGE = [sys.executable, "-m", "rampmerge.cli"]


@pytest.mark.skipif(shutil.which("xvfb-run") is None, reason="no xvfb-run for a virtual display")
def test_the_gui_run_equals_the_headless_run(tmp_path: Path):
    config = tmp_path / "short.toml"
    config.write_text("[sim]\nduration_s = 3.0\n")
    common = ["run", "--seed", "1", "--config", str(config)]
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    gui = subprocess.run(
        ["xvfb-run", "-a", *RAMPMERGE, *common, "--gui", "--delay", "0", "--start", "--out", str(tmp_path / "gui")],
        capture_output=True, text=True, timeout=180, env=env,
    )  # fmt: skip
    assert gui.returncode == 0, gui.stderr
    headless = subprocess.run([*RAMPMERGE, *common, "--out", str(tmp_path / "headless")], timeout=180, env=env)
    assert headless.returncode == 0
    for name in ("trajectories.csv", "events.csv"):
        assert (tmp_path / "gui" / name).read_bytes() == (tmp_path / "headless" / name).read_bytes(), name
    # the summary differs only in the config's hash (sim.gui and its options are part of the config)
    gui_summary, headless_summary = (
        pd.read_csv(tmp_path / run / "summary.csv").drop(columns="config_hash") for run in ("gui", "headless")
    )
    pd.testing.assert_frame_equal(gui_summary, headless_summary)
