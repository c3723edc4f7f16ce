"""The AOR/PEOR experiment as a sweep runner (runner "v2x-merge")."""

from __future__ import annotations

import pytest

from rampmerge.errors import ConfigError
from rampmerge.sweep.runners import get_runner
from rampmerge.v2x.merge_aoi import AOI_TH_MS, D_M, E_TH_M, aor_column, peor_column, run, validate_run


def test_validate_fills_defaults_and_rejects_bad_values():
    assert validate_run({"scheme": "enhanced"}) == {
        "scheme": "enhanced",
        "interferers": 0,
        "duration_s": 40.0,
        "warmup_s": 2.0,
    }
    with pytest.raises(ConfigError, match="scheme"):
        validate_run({"scheme": "better"})
    with pytest.raises(ConfigError, match="interferers"):
        validate_run({"interferers": -1})


def test_run_returns_the_papers_grid_and_is_deterministic(tmp_path):
    cfg = validate_run({"scheme": "standard", "interferers": 5, "duration_s": 1.0, "warmup_s": 1.0})
    a = run(cfg, 3, tmp_path)
    b = run(cfg, 3, tmp_path)
    assert a == b
    cols = [aor_column(t, d) for d in D_M for t in AOI_TH_MS] + [peor_column(e, d) for d in D_M for e in E_TH_M]
    assert all(0.0 <= a[c] <= 1.0 for c in cols)
    # AOR falls (weakly) as the threshold rises, at every distance
    for d in D_M:
        values = [a[aor_column(t, d)] for t in AOI_TH_MS]
        assert values == sorted(values, reverse=True)
    assert a["mean_aoi_ms"] > 4.0 and a["samples"] > 0


def test_registered_as_a_builtin_runner():
    spec = get_runner("v2x-merge")
    assert spec.run == "rampmerge.v2x.merge_aoi:run"
