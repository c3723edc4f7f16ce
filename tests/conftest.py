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
