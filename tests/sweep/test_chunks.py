"""A chunk of runs per worker process: same tables for any chunk size and job count, finished runs of a
dead worker stay finished, and the run in flight is re-run alone before a failure is recorded."""

from __future__ import annotations

import logging
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.cli import main
from rampmerge.sweep import load_sweep, run_sweep

TABLES = ("runs.csv", "aggregate.csv", "failures.csv")


def tables(out: Path) -> dict[str, bytes]:
    return {name: (out / name).read_bytes() for name in TABLES}


def pids(out: Path) -> dict[tuple[int, int], str]:
    """(cell_id, seed) -> the pid of the worker process that ran it."""
    runs = pd.read_csv(out / "runs.csv")
    return {
        (int(c), int(s)): (out / "runs" / r / "pid.txt").read_text()
        for r, c, s in zip(runs["run_id"], runs["cell_id"], runs["seed"], strict=True)
    }


@pytest.mark.parametrize("how", ["raise", "kill"])
def test_tables_are_byte_identical_for_any_chunk_size_and_job_count(tmp_path: Path, how: str):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(
        f'runner = "toy"\nseeds = [1, 2, 3, 4, 5]\n[base]\nfail_seed = 3\nfail_how = "{how}"\n[grid]\nx = [1.0, 2.5]\n'
    )
    outs = {}
    for jobs, chunk in ((1, 1), (2, 3), (2, 10)):
        outs[jobs, chunk] = out = tmp_path / f"j{jobs}c{chunk}"
        result = run_sweep(load_sweep(sweep), out, jobs=jobs, chunk=chunk)
        assert (result.n_ok, result.n_failed) == (8, 2)
    first = tables(outs[1, 1])
    for out in outs.values():
        assert tables(out) == first
    # the chunks really shared processes: with one process per run every pid would differ
    assert len(set(pids(outs[2, 10]).values())) < 8 == len(set(pids(outs[1, 1]).values()))


def test_a_killed_worker_keeps_its_finished_runs_and_its_run_in_flight_is_rerun_alone(tmp_path: Path, caplog):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('runner = "toy"\nseeds = [1, 2, 3, 4, 5, 6]\n[base]\nfail_seed = 3\nfail_how = "kill"\n')
    out = tmp_path / "out"
    with caplog.at_level(logging.INFO, logger="rampmerge.sweep.local"):
        result = run_sweep(load_sweep(sweep), out, jobs=1, chunk=4)
    assert (result.n_ok, result.n_failed) == (5, 1)
    by_seed = {seed: pid for (_, seed), pid in pids(out).items()}
    assert by_seed[1] == by_seed[2]  # one worker ran seeds 1, 2, then died in seed 3
    assert by_seed[4] != by_seed[1]  # the rest ran in a new worker
    reruns = [r.getMessage() for r in caplog.records if "re-running it alone" in r.getMessage()]
    assert len(reruns) == 1 and "crash" in reruns[0]
    failure = pd.read_csv(out / "failures.csv").iloc[0]
    assert failure["seed"] == 3 and failure["kind"] == "crash" and "SIGKILL" in failure["error"]


def test_a_hanging_run_in_a_chunk_times_out_alone(tmp_path: Path):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('runner = "toy"\nseeds = [1, 2, 3]\ntimeout_s = 4.0\n[base]\nfail_seed = 2\nfail_how = "hang"\n')
    out = tmp_path / "out"
    result = run_sweep(load_sweep(sweep), out, jobs=1, chunk=3)
    assert (result.n_ok, result.n_failed) == (2, 1)
    failure = pd.read_csv(out / "failures.csv").iloc[0]
    assert failure["seed"] == 2 and failure["kind"] == "timeout"


def test_chunk_from_file_and_command_line_and_bad_values(tmp_path: Path, capsys):
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('runner = "toy"\nseeds = [1, 2, 3]\nchunk = 3\n')
    assert load_sweep(sweep).chunk == 3
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "a"), "--jobs", "1", "--quiet"]) == 0
    assert len(set(pids(tmp_path / "a").values())) == 1
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "b"), "--jobs", "1", "--chunk", "1", "--quiet"]) == 0
    assert len(set(pids(tmp_path / "b").values())) == 3
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "c"), "--chunk", "0"]) == 2
    sweep.write_text('runner = "toy"\nseeds = [1]\nchunk = 0\n')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "d")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert "--chunk: 0 is invalid" in err[-2] and "chunk: 0 is invalid" in err[-1]
    assert not (tmp_path / "c").exists() and not (tmp_path / "d").exists()
