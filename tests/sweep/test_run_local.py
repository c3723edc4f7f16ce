"""Local backend: tables, resume, fault isolation (a raising run, a really killed worker, a timeout),
determinism across job counts, Ctrl-C."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.cli import main
from rampmerge.sweep import load_sweep, run_sweep

TABLES = ("runs.csv", "aggregate.csv", "failures.csv")
HERE = Path(__file__).resolve().parent


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def tables(out: Path) -> dict[str, bytes]:
    return {name: (out / name).read_bytes() for name in TABLES}


TOY = 'runner = "toy"\nseeds = [1, 2, 3]\nmetrics = ["value", "count"]\n[grid]\nx = [1.0, 2.5]\n'


def test_tables_then_resume_skips_finished_and_redoes_interrupted(tmp_path: Path):
    sweep = write(tmp_path, TOY)
    out = tmp_path / "out"
    result = run_sweep(load_sweep(sweep), out, jobs=2)
    assert (result.n_runs, result.n_ok, result.n_failed, result.n_skipped) == (6, 6, 0, 0)
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs.columns) == [
        "run_id",
        "cell_id",
        "seed",
        "x",
        "fail_seed",
        "fail_how",
        "sleep_s",
        "value",
        "count",
        "label",
    ]
    assert list(zip(runs["cell_id"], runs["seed"], strict=True)) == [(0, 1), (0, 2), (0, 3), (1, 1), (1, 2), (1, 3)]
    agg = pd.read_csv(out / "aggregate.csv")
    assert list(agg.columns) == [
        "cell_id",
        "x",
        "metric",
        "n",
        "n_missing",
        "mean",
        "std",
        "ci95_low",
        "ci95_high",
        "ci95_half_width",
    ]
    row = agg[(agg["cell_id"] == 1) & (agg["metric"] == "value")].iloc[0]
    values = [2.5 * s + 0.1 for s in (1, 2, 3)]  # mean 5.1, std 2.5
    assert row["n"] == 3 and row["mean"] == pytest.approx(5.1) and row["std"] == pytest.approx(2.5)
    assert row["ci95_half_width"] == pytest.approx(4.302652729749464 * 2.5 / 3**0.5)
    assert row["ci95_low"] == pytest.approx(sum(values) / 3 - row["ci95_half_width"])
    assert pd.read_csv(out / "failures.csv").empty
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["sweep_sha256"] and manifest["started_at"] and manifest["runs"]["ok"] == 6
    first = tables(out)
    markers = sorted(out.glob("runs/*/summary.json"))
    mtimes = [p.stat().st_mtime_ns for p in markers]

    again = run_sweep(load_sweep(sweep), out, jobs=2)
    assert (again.n_skipped, again.n_ok) == (6, 0)
    assert [p.stat().st_mtime_ns for p in markers] == mtimes
    assert tables(out) == first

    # an interrupted run: files but no summary marker -> redone from an empty folder
    victim = markers[2].parent
    markers[2].unlink()
    (victim / "half-written.csv").write_text("partial")
    third = run_sweep(load_sweep(sweep), out, jobs=2)
    assert (third.n_skipped, third.n_ok) == (5, 1)
    assert not (victim / "half-written.csv").exists() and (victim / "summary.json").exists()
    assert tables(out) == first


@pytest.mark.parametrize(
    ("how", "kind", "needle"),
    [("raise", "error", "RuntimeError: toy failure for seed 2"), ("kill", "crash", "killed by SIGKILL")],
)
def test_failed_run_is_isolated_and_recorded(tmp_path: Path, capsys, how: str, kind: str, needle: str):
    sweep = write(tmp_path, TOY + f'[base]\nfail_seed = 2\nfail_how = "{how}"\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--jobs", "2", "--quiet"]) == 1
    assert "2 of 6 runs failed" in capsys.readouterr().err
    failures = pd.read_csv(out / "failures.csv")
    assert list(failures["seed"]) == [2, 2] and set(failures["kind"]) == {kind}
    assert all(needle in e for e in failures["error"])
    assert list(failures.columns) == ["run_id", "cell_id", "seed", "x", "kind", "error", "run_dir"]
    runs = pd.read_csv(out / "runs.csv")
    assert sorted(runs["seed"]) == [1, 1, 3, 3]
    agg = pd.read_csv(out / "aggregate.csv")
    assert set(agg["n"]) == {2} and set(agg["n_missing"]) == {1}
    for run in failures["run_dir"]:
        assert not (out / run / "summary.json").exists()


def test_timeout_kills_only_the_hanging_run(tmp_path: Path):
    sweep = write(
        tmp_path, 'runner = "toy"\nseeds = [1, 2]\ntimeout_s = 6.0\n[base]\nfail_seed = 2\nfail_how = "hang"\n'
    )
    out = tmp_path / "out"
    start = time.monotonic()
    result = run_sweep(load_sweep(sweep), out, jobs=2)
    assert time.monotonic() - start < 40
    assert (result.n_ok, result.n_failed) == (1, 1)
    failure = pd.read_csv(out / "failures.csv").iloc[0]
    assert failure["kind"] == "timeout" and "6 s" in failure["error"]


def test_episode_sweep_is_byte_identical_across_job_counts_and_chunks(tmp_path: Path):
    sweep = write(
        tmp_path,
        'seeds = [3, 4]\nmetrics = ["merges", "mean_speed_mps", "objective_total"]\n[base]\nsim.duration_s = 2.0\n'
        '[grid]\n"traffic.density_max_veh_per_km" = [30.0, 35.0]\n',
    )
    outs = {}
    for jobs, chunk in ((1, ["--chunk", "1"]), (2, [])):  # one process per run vs the runner's chunk (20)
        outs[jobs] = tmp_path / f"jobs{jobs}"
        assert main(["sweep", str(sweep), "--out", str(outs[jobs]), "--jobs", str(jobs), "--quiet", *chunk]) == 0
    assert tables(outs[1]) == tables(outs[2])
    runs = pd.read_csv(outs[1] / "runs.csv")
    assert len(runs) == 4 and "traffic.density_max_veh_per_km" in runs and "sim.duration_s" in runs
    assert "summary.seed" not in runs and "config_hash" in runs
    for run_id in runs["run_id"]:
        assert (outs[1] / "runs" / run_id / "trajectories.csv").is_file()
    m1, m2 = (json.loads((o / "manifest.json").read_text()) for o in outs.values())
    assert m1["jobs"] == 1 and m2["jobs"] == 2 and "libsumo" in m1["versions"]
    assert (m1["chunk"], m2["chunk"]) == (1, 20)


def test_ctrl_c_stops_cleanly_and_rerun_resumes(tmp_path: Path):
    # an unregistered "module:function" runner, so the subprocess needs no registration
    sweep = write(tmp_path, 'runner = "sweep_test_runners:run_toy"\nseeds = { count = 6 }\n[base]\nsleep_s = 0.7\n')
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    argv = [sys.executable, "-m", "rampmerge.cli", "sweep", str(sweep), "--out", str(out), "--jobs", "1", "--quiet"]
    # a shell that started the suite in the background hands SIGINT down ignored (POSIX: `cmd &` without job
    # control); the sweep must see Ctrl-C as a terminal would deliver it
    proc = subprocess.Popen(
        argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while not list(out.glob("runs/*/summary.json")) and time.monotonic() < deadline:
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted" in err
    done = len(pd.read_csv(out / "runs.csv"))
    assert 1 <= done < 6
    assert pd.read_csv(out / "failures.csv").empty  # the stopped run is not a failure
    assert len(list(out.glob("runs/*/summary.json"))) == done  # only whole results
    rerun = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=120, check=False)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{6 - done} ran, {done} already finished" in rerun.stdout
    assert len(pd.read_csv(out / "runs.csv")) == 6
