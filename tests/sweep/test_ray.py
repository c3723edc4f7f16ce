"""Ray backend parity: the same sweep gives the same tables as the local backend, chunked or not (skipped
without Ray)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from rampmerge.sweep import load_sweep, run_sweep

pytest.importorskip("ray")

SWEEP = (
    'runner = "toy"\nseeds = [1, 2, 3]\nmetrics = ["value", "count"]\n[base]\nfail_seed = 2\nfail_how = "kill"\n'
    "[grid]\nx = [1.0, 2.5]\n"
)


def test_ray_backend_matches_local_and_isolates_a_killed_worker(tmp_path: Path):
    path = tmp_path / "sweep.toml"
    path.write_text(SWEEP)
    spec = load_sweep(path)
    local = run_sweep(spec, tmp_path / "local", jobs=2)
    ray_result = run_sweep(spec, tmp_path / "ray", backend="ray", jobs=2, max_retries=1)
    assert (local.n_ok, local.n_failed) == (ray_result.n_ok, ray_result.n_failed) == (4, 2)
    for name in ("runs.csv", "aggregate.csv"):
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "ray" / name).read_bytes()
    failures = {b: pd.read_csv(tmp_path / b / "failures.csv") for b in ("local", "ray")}
    key = ["run_id", "cell_id", "seed", "x", "kind"]
    assert failures["local"][key].equals(failures["ray"][key])
    assert set(failures["ray"]["kind"]) == {"crash"}
    resumed = run_sweep(spec, tmp_path / "ray", backend="ray", jobs=2, max_retries=1)
    assert (resumed.n_skipped, resumed.n_failed) == (4, 2)
    # chunks of 3 runs per task: a killed task keeps its finished runs, re-runs the others one per task
    chunked = run_sweep(spec, tmp_path / "ray3", backend="ray", jobs=2, chunk=3, max_retries=1)
    assert (chunked.n_ok, chunked.n_failed) == (4, 2)
    for name in ("runs.csv", "aggregate.csv"):
        assert (tmp_path / "ray3" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    assert pd.read_csv(tmp_path / "ray3" / "failures.csv")[key].equals(failures["local"][key])


def test_a_local_instance_listens_on_the_loopback_address_only():
    import ray

    from rampmerge.sweep.ray_cluster import connect

    assert connect(None, 1)
    try:
        assert ray.get_runtime_context().gcs_address.startswith("127.0.0.1:")
        assert {node["NodeManagerAddress"] for node in ray.nodes()} == {"127.0.0.1"}
    finally:
        ray.shutdown()


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["sweep", "SWEEP", "--out", "OUT", "--max-retries", "2"], "--max-retries"),
        (["sweep", "SWEEP", "--out", "OUT", "--backend", "ray", "--max-retries", "-1"], "--max-retries"),
        (
            ["evaluate", "--controller", "cacc-tp", "--seeds", "1", "--address", "127.0.0.1:1", "--out", "OUT"],
            "--address",
        ),
        (["train", "--address", "127.0.0.1:1", "--out", "OUT"], "--address"),
        (["train", "--workers", "0", "--out", "OUT"], "--workers"),
    ],
)
def test_bad_ray_options_are_one_line_errors_before_anything_runs(tmp_path, capsys, argv, field):
    from rampmerge.cli import main

    sweep = tmp_path / "sweep.toml"
    sweep.write_text(SWEEP)
    out = tmp_path / "out"
    argv = [str(sweep) if a == "SWEEP" else str(out) if a == "OUT" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {field}: "), err
    assert not out.exists()
