from __future__ import annotations

from pathlib import Path

import pytest

from rampmerge.nets.build import net_for
from rampmerge.nets.frame import NetFrame, load_frame
from rampmerge.nets.geometry import RampGeometry


@pytest.fixture(scope="session")
def default_net() -> Path:
    return net_for(RampGeometry())


@pytest.fixture(scope="session")
def default_frame(default_net: Path) -> NetFrame:
    return load_frame(default_net)


@pytest.fixture(autouse=True, scope="session")
def _sb3_logs_in_the_test_tmp(tmp_path_factory: pytest.TempPathFactory):
    """stable-baselines3 makes a log folder per ``learn`` in the system temp folder (SB3-<date>) unless SB3_LOGDIR
    names one: the tests' go under pytest's temp folder instead, so a run leaves nothing in /tmp."""
    with pytest.MonkeyPatch.context() as patch:
        patch.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3-logs")))
        yield
