"""The AOR/PEOR experiment as a sweep runner (runner "v2x-merge"): the full V2X config, grids from config."""

from __future__ import annotations

import pytest

from rampmerge.cli import main
from rampmerge.config_io import to_mapping
from rampmerge.errors import ConfigError
from rampmerge.studies.aoi_merge import AOI_TH_MS, D_M, E_TH_M, aor_column, peor_column, run, validate_run
from rampmerge.sweep.runners import get_runner
from rampmerge.sweep.spec import parse_sweep, plan_runs
from rampmerge.v2x.config import MacConfig, SidelinkConfig


def test_validate_fills_defaults_and_rejects_bad_values():
    resolved = validate_run({"v2x": {"mac": {"scheme": "enhanced"}}})
    assert {k: resolved[k] for k in ("interferers", "duration_s", "warmup_s")} == {
        "interferers": 0,
        "duration_s": 40.0,
        "warmup_s": 2.0,
    }
    assert resolved["aoi_th_ms"] == [40.0, 50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 110.0, 120.0]
    assert resolved["e_th_m"] == [1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.0, 4.5, 5.0]
    assert resolved["d_m"] == [50.0, 100.0, 150.0, 200.0]
    # the V2X defaults are the MAC the runner used to build by hand (so the recorded figures stay the same)
    hand_built = SidelinkConfig(
        mac=MacConfig(scheme="enhanced", rri_ms=20, subchannels=3, t1_ms=4, t2_ms=20, keep_prob=0.0)
    )
    assert resolved["v2x"] == to_mapping(hand_built)
    with pytest.raises(ConfigError, match=r"v2x\.mac\.scheme"):
        validate_run({"v2x": {"mac": {"scheme": "better"}}})
    with pytest.raises(ConfigError, match=r"v2x\.mac\.rri_ms: 30"):
        validate_run({"v2x": {"mac": {"rri_ms": 30}}})
    with pytest.raises(ConfigError, match="interferers"):
        validate_run({"interferers": -1})
    with pytest.raises(ConfigError, match="aoi_th_ms"):
        validate_run({"aoi_th_ms": [50.0, 40.0]})


def test_old_top_level_scheme_names_the_new_key(tmp_path, capsys):
    with pytest.raises(ConfigError, match=r"scheme: 'enhanced' is invalid; allowed: .*use v2x\.mac\.scheme"):
        validate_run({"scheme": "enhanced"})
    old = tmp_path / "old.toml"
    old.write_text('runner = "v2x-merge"\nseeds = [0]\n[grid]\nscheme = ["standard", "enhanced"]\n')
    assert main(["sweep", str(old), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "use v2x.mac.scheme" in err


def test_run_returns_the_papers_grid_and_is_deterministic(tmp_path):
    cfg = validate_run({"interferers": 5, "duration_s": 1.0, "warmup_s": 1.0})
    a = run(cfg, 3, tmp_path)
    b = run(cfg, 3, tmp_path)
    assert a == b
    cols = [aor_column(t, d) for d in D_M for t in AOI_TH_MS] + [peor_column(e, d) for d in D_M for e in E_TH_M]
    assert list(a)[: len(cols)] == cols and "aor_40ms_50m" in a and "peor_1.5m_200m" in a
    assert all(0.0 <= a[c] <= 1.0 for c in cols)
    # AOR falls (weakly) as the threshold rises, at every distance
    for d in D_M:
        values = [a[aor_column(t, d)] for t in AOI_TH_MS]
        assert values == sorted(values, reverse=True)
    assert a["mean_aoi_ms"] > 4.0 and a["samples"] > 0


def test_grids_come_from_the_config_and_the_mac_is_swept(tmp_path):
    small = validate_run(
        {"interferers": 5, "duration_s": 1.0, "warmup_s": 1.0, "aoi_th_ms": [60], "e_th_m": [2.0], "d_m": [100]}
    )
    row = run(small, 3, tmp_path)
    assert [c for c in row if c.startswith(("aor_", "peor_"))] == ["aor_60ms_100m", "peor_2m_100m"]
    full = run(validate_run({"interferers": 5, "duration_s": 1.0, "warmup_s": 1.0}), 3, tmp_path)
    assert row["aor_60ms_100m"] == full["aor_60ms_100m"] and row["samples"] == full["samples"]
    slower = run(
        validate_run({"interferers": 5, "duration_s": 1.0, "warmup_s": 1.0, "v2x": {"mac": {"rri_ms": 100}}}),
        3,
        tmp_path,
    )
    assert slower["mean_aoi_ms"] > full["mean_aoi_ms"]  # packets every 100 ms instead of 20: older beliefs
    spec = parse_sweep({"runner": "v2x-merge", "seeds": [0], "grid": {"v2x.mac.rri_ms": [20, 100]}})
    assert [p.config["v2x"]["mac"]["rri_ms"] for p in plan_runs(spec)] == [20, 100]


def test_registered_as_a_builtin_runner():
    spec = get_runner("v2x-merge")
    assert spec.run == "rampmerge.studies.aoi_merge:run"
