"""Sweeps under bad input found at run time, SUMO start failures and a SIGKILLed parent; the top-level files of a
sweep and of an evaluation change together."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.cli import main
from rampmerge.sim import outputs
from rampmerge.sim.evaluate import write_evaluation
from rampmerge.sweep import load_sweep, run_sweep
from rampmerge.sweep.sweep import sweep_complete

HERE = Path(__file__).resolve().parent
TOY = 'runner = "toy"\nseeds = [1, 2, 3]\n[grid]\nx = [1.0, 2.5]\n'


def write(tmp_path: Path, text: str, name: str = "sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def sweep(sweep_file: Path, out: Path, *extra: str) -> int:
    return main(["sweep", str(sweep_file), "--out", str(out), "--jobs", "2", "--quiet", *extra])


def test_bad_input_found_while_running_is_exit_2_with_the_first_error(tmp_path: Path, capsys):
    sweep_file = write(tmp_path, TOY + '[base]\nfail_seed = 2\nfail_how = "config"\n')
    out = tmp_path / "out"
    assert sweep(sweep_file, out) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err
    assert err.startswith(f"error: {sweep_file}: cell 0 (x=1.0), seed 2: x: 1.0 is invalid; allowed: a value that ")
    assert "[2 of 6 runs failed on bad input; see" in err
    failures = pd.read_csv(out / "failures.csv")  # the tables are still written: 4 runs did finish
    assert list(failures["seed"]) == [2, 2] and set(failures["kind"]) == {"error"}
    assert len(pd.read_csv(out / "runs.csv")) == 4


def test_bad_input_beside_a_bug_is_still_exit_1(tmp_path: Path, capsys):
    text = 'runner = "toy"\nseeds = [1, 2]\n[base]\nfail_seed = 2\n[[cases]]\nfail_how = "config"\n'
    sweep_file = write(tmp_path, text + '[[cases]]\nfail_how = "raise"\n')
    assert sweep(sweep_file, tmp_path / "out") == 1
    assert "2 of 4 runs failed" in capsys.readouterr().err


def test_a_density_whose_vehicles_do_not_fit_is_exit_2(tmp_path: Path, capsys):
    text = 'seeds = [1]\n[base]\nsim.duration_s = 1.0\n[grid]\n"traffic.density_max_veh_per_km" = [30.0, 120.0]\n'
    assert sweep(write(tmp_path, text), tmp_path / "out") == 2  # it validates (<= 140); its vehicles do not fit
    err = capsys.readouterr().err.strip()
    assert "cell 1 (traffic.density_max_veh_per_km=120.0), seed 1: traffic.density_max_veh_per_km: 120.0" in err
    assert "allowed: a density at which " in err and "vehicles fit insertion-safely" in err and err.count("\n") == 0


def test_a_sumo_start_failure_records_what_sumo_said(tmp_path: Path, capsys):
    sweep_file = write(tmp_path, 'runner = "sweep_test_runners:run_sumo_missing_net"\nseeds = [1]\n')
    out = tmp_path / "out"
    assert sweep(sweep_file, out) == 2  # SumoError: the environment, not a bug
    error = pd.read_csv(out / "failures.csv")["error"].iloc[0]
    assert error.startswith("SumoError: SUMO failed to start: Process Error (worker.log: Error: ")
    assert "missing.net.xml" in error and "not accessible" in error  # SUMO's own message, from its stderr
    assert "not accessible" in capsys.readouterr().err


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:  # a zombie (not yet reaped by init) is dead
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_workers_die_with_a_sigkilled_sweep(tmp_path: Path):
    sleep_s = 4.0
    text = f'runner = "sweep_test_runners:run_toy"\nseeds = [1, 2]\n[base]\nsleep_s = {sleep_s}\n'
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    argv = [sys.executable, "-m", "rampmerge.cli", "sweep", str(write(tmp_path, text)), "--out", str(out)]
    proc = subprocess.Popen([*argv, "--jobs", "2", "--quiet"], env=env, stderr=subprocess.DEVNULL)
    try:
        for _ in range(1200):  # until both runs are running (each writes its worker's pid first); a hang guard
            pid_files = list(out.glob("runs/*/pid.txt"))
            if len(pid_files) == 2 or proc.poll() is not None:
                break
            time.sleep(0.05)
        assert len(pid_files) == 2 and proc.poll() is None
        running_since = time.monotonic()
        pids = [int(p.read_text()) for p in pid_files]
        proc.kill()
        proc.wait(timeout=30)
    finally:
        proc.kill()
    for _ in range(200):  # bounded: the kernel kills them at the parent's death
        if not any(_alive(pid) for pid in pids):
            break
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in pids), "a worker outlived its sweep"
    while time.monotonic() < running_since + sleep_s + 1.0:  # past the point where a survivor would finish
        time.sleep(0.1)
    assert list(out.glob("runs/*/summary.json")) == []


def test_the_top_level_files_change_together_at_the_end(tmp_path: Path):
    old_text = 'runner = "toy"\nseeds = [1, 2]\n'
    out = tmp_path / "out"
    assert sweep(write(tmp_path, old_text, "old.toml"), out) == 0
    assert sweep_complete(out)
    manifest = json.loads((out / "manifest.json").read_text())
    assert set(manifest["files_sha256"]) == {"runs.csv", "aggregate.csv", "failures.csv", "sweep.toml"}
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    stale = out / ".runs.csv.k1ll3d.tmp"  # left by an atomic write that was SIGKILLed
    stale.write_text("half")

    def stop_after_one(outcome, done, total):
        if outcome is not None:
            raise RuntimeError("stopped")  # as a kill would: the new sweep's top-level files are not written

    new_text = 'runner = "toy"\nseeds = [1, 2, 3, 4]\n'
    with pytest.raises(RuntimeError, match="stopped"):
        run_sweep(load_sweep(write(tmp_path, new_text, "new.toml")), out, sweep_text=new_text.encode(),
                  progress=stop_after_one, jobs=1)  # fmt: skip
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before  # sweep.toml too
    assert sweep_complete(out) and not stale.exists()

    (out / "runs.csv").write_text("run_id\n")  # tables that do not match the manifest are not a result
    assert not sweep_complete(out)
    (out / "manifest.json").unlink()
    assert not sweep_complete(out)
    assert sweep(write(tmp_path, new_text, "new.toml"), out) == 0
    assert sweep_complete(out) and (out / "sweep.toml").read_text() == new_text
    assert len(pd.read_csv(out / "runs.csv")) == 4


def test_an_evaluation_killed_between_its_tables_leaves_no_finished_marker(tmp_path: Path, monkeypatch):
    out = tmp_path / "eval"
    write_evaluation(out, [{"seed": 1, "success": 1}], {"success_rate": 1.0}, {"controller": "cacc-tp"})
    written = []

    def dies_before_the_second(path: Path, frame) -> None:
        if written:
            raise KeyboardInterrupt  # the process ends here
        written.append(path.name)
        outputs.write_text_atomic(path, frame.to_csv(index=False, lineterminator="\n"))

    monkeypatch.setattr(outputs, "write_csv", dies_before_the_second)
    with pytest.raises(KeyboardInterrupt):
        write_evaluation(out, [{"seed": 2, "success": 0}], {"success_rate": 0.0}, {"controller": "cacc-tp"})
    assert written == ["evaluation_episodes.csv"]
    assert not (out / "evaluation.csv").exists(), "the old evaluation.csv beside the new episodes would be a mix"
