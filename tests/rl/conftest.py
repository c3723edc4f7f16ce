from __future__ import annotations

import pytest

pytest.importorskip("torch")
pytest.importorskip("torchrl")
