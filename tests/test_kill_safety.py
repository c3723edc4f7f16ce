"""SIGKILL at 10 evenly spaced instants of ``rampmerge run`` and of ``rampmerge sweep``, each into a folder that
already holds a complete earlier result, leaves each time the old result, the complete new one, or (a sweep
only) top-level files without a manifest, which every reader treats as incomplete; never a mix. Then a rerun
gives the same bytes as an uninterrupted run.

The kill instants are k/11 (k = 1..10) of one uninterrupted run's wall time, measured first; where each one
lands (start-up, the episode, writing, the swap) depends on the machine, which is the point of spreading them.
Nothing asserts how long anything takes; the subprocess timeouts only guard against a hang.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import pandas as pd

from rampmerge.sweep.sweep import sweep_complete

KILLS = 10
HERE = Path(__file__).resolve().parent
RAMPMERGE = [sys.executable, "-m", "rampmerge.cli"]
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE / "sweep"), os.environ.get("PYTHONPATH", "")])}
"""The sweep's toy runner lives in tests/sweep/ (a ``"module:function"`` runner, imported by the workers)."""


def files(folder: Path) -> dict[str, bytes]:
    """Every non-hidden file under ``folder`` by relative path (hidden: the sweep's lock, atomic writes' temps)."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not any(part.startswith(".") for part in p.relative_to(folder).parts)
    }


def top_files(folder: Path) -> dict[str, bytes]:
    return {k: v for k, v in files(folder).items() if "/" not in k}


def timed(argv: list[str]) -> float:
    start = time.monotonic()
    done = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    return time.monotonic() - start


def killed_at(argv: list[str], delay_s: float) -> None:
    proc = subprocess.Popen(argv, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        time.sleep(delay_s)
        proc.kill()
        proc.wait(timeout=60)
    finally:
        proc.kill()


def fresh_copy(source: Path, out: Path) -> None:
    if out.exists():
        shutil.rmtree(out)
    shutil.copytree(source, out)


# ---- rampmerge run ---------------------------------------------------------------------------------------------


def test_sigkill_of_run_leaves_the_old_or_the_new_run_never_a_mix(tmp_path: Path):
    config = tmp_path / "short.toml"
    config.write_text("[sim]\nduration_s = 3.0\n")
    runs = tmp_path / "runs"
    old, new, out = runs / "old", runs / "new", runs / "out"

    def argv(seed: int, folder: Path, *extra: str) -> list[str]:
        return [*RAMPMERGE, "run", "--config", str(config), "--seed", str(seed), "--out", str(folder), *extra]

    timed(argv(1, old, "--log-beliefs"))  # the old result has a beliefs.csv the new one lacks
    duration_s = timed(argv(2, new))
    old_files, new_files = files(old), files(new)
    assert set(old_files) - set(new_files) == {"beliefs.csv"}

    seen = Counter()
    for k in range(1, KILLS + 1):
        fresh_copy(old, out)  # temporary siblings of earlier kills stay: the next run must not mind them
        killed_at(argv(2, out), duration_s * k / (KILLS + 1))
        assert out.is_dir(), f"kill {k}: the run folder is missing"
        state = files(out)
        assert state in (old_files, new_files), f"kill {k}: a mix of two runs: {sorted(state)}"
        seen["old" if state == old_files else "new"] += 1
        strays = {p.name for p in runs.iterdir()} - {"old", "new", "out"}
        assert all(name.startswith(".out.tmp-") or name.startswith(".out.old-") for name in strays), strays
    print(f"run: {dict(seen)} after {KILLS} kills over {duration_s:.2f} s")

    timed(argv(2, out))
    assert files(out) == new_files  # byte for byte an uninterrupted run (determinism)
    assert sorted(p.name for p in runs.iterdir()) == ["new", "old", "out"], "a killed run's temporaries stayed"


# ---- rampmerge sweep -------------------------------------------------------------------------------------------

SWEEP = 'runner = "sweep_test_runners:run_toy"\nseeds = {seeds}\n[base]\nsleep_s = 0.3\n'
OLD_SEEDS, NEW_SEEDS = "[1, 2]", "[1, 2, 3, 4, 5, 6]"


def run_folders_are_whole(out: Path) -> int:
    """Check every run folder: finished (marker and the runner's files agree) or unmarked; the finished count."""
    finished = 0
    for folder in sorted((out / "runs").iterdir()):
        marker = folder / "summary.json"
        if not marker.is_file():
            continue  # an interrupted run: no result, redone by the next invocation
        record = json.loads(marker.read_text())
        x, seed = (folder / "toy.txt").read_text().split()
        assert int(seed) == record["seed"] and record["metrics"]["value"] == float(x) * record["seed"] + 0.1
        finished += 1
    return finished


def marked(out: Path) -> set[str]:
    return {p.parent.name for p in out.glob("runs/*/summary.json")}


def wait_for_workers(out: Path) -> None:
    """Until no worker of a killed sweep is left (they die with it); bounded, a hang guard."""
    pids = [int(p.read_text()) for p in out.glob("runs/*/pid.txt") if p.read_text().strip()]
    for _ in range(200):
        alive = []
        for pid in pids:
            try:
                with open(f"/proc/{pid}/stat") as fh:
                    if fh.read().rsplit(")", 1)[1].split()[0] != "Z":
                        alive.append(pid)
            except OSError:
                pass
        if not alive:
            return
        time.sleep(0.05)
    raise AssertionError(f"workers {alive} outlived their sweep")


def test_sigkill_of_sweep_leaves_a_whole_result_or_a_recognisably_incomplete_one(tmp_path: Path):
    old_file, new_file = tmp_path / "old.toml", tmp_path / "new.toml"
    old_file.write_text(SWEEP.format(seeds=OLD_SEEDS))
    new_file.write_text(SWEEP.format(seeds=NEW_SEEDS))
    sweeps = tmp_path / "sweeps"
    old, new, out = sweeps / "old", sweeps / "new", sweeps / "out"

    def argv(sweep_file: Path, folder: Path) -> list[str]:
        return [*RAMPMERGE, "sweep", str(sweep_file), "--out", str(folder), "--jobs", "2", "--quiet"]

    timed(argv(old_file, old))
    duration_s = timed(argv(new_file, new))
    old_top = top_files(old)
    new_tables = {k: v for k, v in top_files(new).items() if k != "manifest.json"}  # the manifest has timestamps
    assert len(pd.read_csv(new / "runs.csv")) == 6 and sweep_complete(old) and sweep_complete(new)

    seen = Counter()
    for k in range(1, KILLS + 1):
        fresh_copy(old, out)
        killed_at(argv(new_file, out), duration_s * k / (KILLS + 1))
        wait_for_workers(out)
        finished = run_folders_are_whole(out)
        top = top_files(out)
        if top == old_top:  # runs/ may hold runs of the new sweep already: its resumable cache
            assert set(pd.read_csv(out / "runs.csv")["run_id"]) <= marked(out)
            seen["old"] += 1
        elif "manifest.json" in top:  # a manifest is only ever beside the whole new result
            assert sweep_complete(out), f"kill {k}: a manifest that does not match the tables"
            manifest = json.loads(top["manifest.json"])
            assert manifest["sweep_sha256"] == json.loads(top_files(new)["manifest.json"])["sweep_sha256"]
            assert set(pd.read_csv(out / "runs.csv")["run_id"]) == marked(out) and finished == 6
            assert {name: v for name, v in top.items() if name != "manifest.json"} == new_tables
            seen["new"] += 1
        else:  # killed while writing the top-level files: no manifest, so incomplete to every reader
            assert not sweep_complete(out)
            seen["incomplete"] += 1
    print(f"sweep: {dict(seen)} after {KILLS} kills over {duration_s:.2f} s")

    timed(argv(new_file, out))
    assert sweep_complete(out) and run_folders_are_whole(out) == 6
    assert {k: v for k, v in top_files(out).items() if k != "manifest.json"} == new_tables
