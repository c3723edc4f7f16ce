"""Sweep files: expansion, hashing, and bad input rejected before any run starts."""

from __future__ import annotations

from pathlib import Path

import pytest

from rampmerge.cli import main
from rampmerge.errors import ConfigError
from rampmerge.stats import describe, t_quantile
from rampmerge.sweep.spec import load_sweep, parse_sweep, plan_runs


def test_grid_times_seeds_in_file_order():
    spec = parse_sweep({"runner": "toy", "seeds": [5, 6], "grid": {"x": [1.0, 2.0, 3.0], "sleep_s": [0.0, 0.01]}})
    plans = plan_runs(spec)
    assert len(plans) == 3 * 2 * 2
    assert [(p.cell_id, p.seed) for p in plans[:4]] == [(0, 5), (0, 6), (1, 5), (1, 6)]
    assert [dict(p.cell) for p in plans[::2]][:3] == [
        {"x": 1.0, "sleep_s": 0.0},
        {"x": 1.0, "sleep_s": 0.01},
        {"x": 2.0, "sleep_s": 0.0},
    ]
    assert plans[0].config == {"x": 1.0, "fail_seed": -1, "fail_how": "raise", "sleep_s": 0.0}  # resolved
    assert len({p.run_id for p in plans}) == len(plans)


def test_seed_count_cases_and_nested_grid_keys():
    spec = parse_sweep(
        {
            "seeds": {"count": 3, "start": 10},
            "base": {"sim": {"duration_s": 2.0}},
            "cases": [
                {"traffic.density_min_veh_per_km": 20.0, "traffic.density_max_veh_per_km": 20.0},
                {"traffic": {"density_min_veh_per_km": 30.0, "density_max_veh_per_km": 30.0}},
            ],
            "grid": {"vehicle": {"headway_s": [1.0, 1.5]}},
        }
    )
    assert spec.seeds == (10, 11, 12)
    assert spec.cell_keys == ("traffic.density_min_veh_per_km", "traffic.density_max_veh_per_km", "vehicle.headway_s")
    plans = plan_runs(spec)
    assert len(plans) == 2 * 2 * 3
    last = plans[-1].config
    assert last["traffic"]["density_max_veh_per_km"] == 30.0 and last["vehicle"]["headway_s"] == 1.5
    assert last["sim"]["duration_s"] == 2.0 and last["sim"]["step_length_s"] == 0.1  # defaults filled in


def test_run_hash_is_stable_and_keyed_by_resolved_config_seed_and_runner():
    a = plan_runs(parse_sweep({"seeds": [1, 2]}))
    b = plan_runs(parse_sweep({"seeds": [2, 1], "base": {"sim": {"step_length_s": 0.1}}}))  # default spelt out
    assert {p.seed: p.run_id for p in a} == {p.seed: p.run_id for p in b}
    assert a[0].run_id != a[1].run_id
    c = plan_runs(parse_sweep({"seeds": [1], "base": {"sim": {"duration_s": 39.0}}}))
    assert c[0].run_id != a[0].run_id
    toy = plan_runs(parse_sweep({"runner": "toy", "seeds": [1]}))
    assert toy[0].run_id not in {p.run_id for p in a}
    assert a[0].run_id == plan_runs(parse_sweep({"seeds": [1]}))[0].run_id and len(a[0].run_id) == 16


def test_t_interval_matches_hand_computation():
    assert t_quantile(0.975, 1) == pytest.approx(12.706204736174707, rel=1e-12)
    assert t_quantile(0.975, 4) == pytest.approx(2.7764451051977987, rel=1e-12)
    assert t_quantile(0.975, 29) == pytest.approx(2.045229642132703, rel=1e-12)
    stats = describe([1.0, 2.0, 3.0, 4.0, 5.0])
    assert stats["mean"] == 3.0 and stats["std"] == pytest.approx(1.5811388300841898)
    assert stats["ci95_half_width"] == pytest.approx(2.7764451051977987 * 1.5811388300841898 / 5**0.5)
    assert describe([2.0])["n"] == 1 and describe([2.0])["std"] != describe([2.0])["std"]  # NaN


BAD = [
    ("seeds = [1]\nbogus = 3\n", "bogus: 3 is invalid; allowed: one of the known keys"),
    ("seeds = [1]\n[base.traffic]\ndensity_nope = 1.0\n", "traffic.density_nope"),
    ("seeds = [1]\n[grid]\n", "grid: {} is invalid"),
    ('seeds = [1]\n[grid]\n"sim.duration_s" = []\n', "grid.sim.duration_s: [] is invalid; allowed: a non-empty list"),
    ("seeds = [1]\n[grid\n", "valid TOML"),
    (
        'seeds = [1]\n[grid]\n"traffic.density_max_veh_per_km" = [30.0, 500.0]\n',
        "grid cell 1 (traffic.density_max_veh_per_km=500.0): traffic.density_max_veh_per_km: 500.0 is invalid; "
        "allowed: <= 140",
    ),
    ('seeds = [1]\nrunner = "nope"\n', "runner: 'nope' is invalid; allowed: one of episode"),
    ('[grid]\n"sim.duration_s" = [2.0]\n', "seeds: None is invalid"),
    ("seeds = [1, 1]\n", "distinct seeds"),
    ("seeds = { count = 0 }\n", "seeds.count: 0 is invalid"),
    ('seeds = [1]\n[tables]\nruns = "../x.csv"\n', "tables.runs"),
    ('seeds = [1]\n[grid]\n"sim.duration_s" = [2.0]\n[[cases]]\n"sim.duration_s" = 3.0\n', "a key not also in"),
]


@pytest.mark.parametrize(("text", "needle"), BAD)
def test_bad_sweep_file_is_one_line_exit_2_before_any_run(tmp_path: Path, capsys, text: str, needle: str):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1, err
    assert needle in err
    assert not out.exists(), "nothing may be written before every run is validated"


def test_missing_file_and_bad_options(tmp_path: Path, capsys):
    assert main(["sweep", str(tmp_path / "none.toml"), "--out", str(tmp_path / "o")]) == 2
    good = tmp_path / "good.toml"
    good.write_text('runner = "toy"\nseeds = [1]\n')
    assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--jobs", "0"]) == 2
    assert main(["sweep", str(good), "--out", str(tmp_path / "o"), "--address", "x:1"]) == 2
    err = capsys.readouterr().err
    assert "--jobs: 0 is invalid" in err and "--address" in err
    assert not (tmp_path / "o").exists()


def test_shipped_experiment_sweeps_are_valid():
    root = Path(__file__).resolve().parents[2] / "experiments"
    files = sorted(root.glob("*.toml"))
    assert files
    for path in files:
        assert plan_runs(load_sweep(path))


def test_errors_are_config_errors():
    with pytest.raises(ConfigError, match="grid cell 0"):
        plan_runs(parse_sweep({"runner": "toy", "seeds": [1], "grid": {"x": [-1.0]}}))
