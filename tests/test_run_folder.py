"""``rampmerge run`` replaces its run folder as a whole: a rerun leaves no file of the old run, a failed, refused,
SIGTERMed or SIGKILLed run leaves the old run as it was, and temporary siblings of killed runs are cleaned up."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rampmerge.cli import main
from rampmerge.sim.runner import TMP_MARK, remove_stale_siblings

SHORT = "[sim]\nduration_s = 2.0\n"
LONG = "[sim]\nduration_s = 600.0\n"  # long enough to be stopped mid-run (it never runs to its end here)
RAMPMERGE = [sys.executable, "-c", "import sys; from rampmerge.cli import main; sys.exit(main())"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def siblings(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


def run(config: Path, seed: int, out: Path, *extra: str) -> int:
    return main(["run", "--config", str(config), "--seed", str(seed), "--out", str(out), *extra])


@pytest.fixture
def short(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_a_rerun_replaces_the_folder_as_a_whole(tmp_path, short):
    out, fresh = tmp_path / "out", tmp_path / "fresh"
    assert run(short, 1, out, "--log-beliefs") == 0
    assert (out / "beliefs.csv").is_file()
    assert run(short, 2, out) == 0
    assert run(short, 2, fresh) == 0
    assert snapshot(out) == snapshot(fresh), "the old run's beliefs.csv (or any byte of it) stayed"
    assert siblings(out) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["fresh", "out", "short.toml"]


def test_make_demo_twice_succeeds_into_the_same_folder(tmp_path, short):
    out = tmp_path / "results" / "demo"
    assert run(short, 1, out) == 0
    first = snapshot(out)
    assert run(short, 1, out) == 0
    assert snapshot(out) == first


def test_a_run_folder_with_its_plot_is_replaced_as_a_whole(tmp_path, short):
    """`make demo` runs, then plots into the run folder; run twice, the second run replaces the folder, plot and
    all (the old plot belongs to the old run), instead of refusing it as a folder of other files."""
    from rampmerge.report.run_plot import plot_run

    out = tmp_path / "results" / "demo"
    assert run(short, 1, out) == 0
    first = snapshot(out)
    assert plot_run(out).name == "run.png"
    assert run(short, 1, out) == 0
    assert snapshot(out) == first  # the new run's files, and no stale run.png beside them
    assert plot_run(out).is_file()


def test_an_out_folder_with_other_files_is_refused_and_kept(tmp_path, short, capsys):
    out = tmp_path / "results"
    out.mkdir()
    (out / "paper.pdf").write_bytes(b"%PDF")
    (out / "summary.csv").write_text("an older run\n")
    assert run(short, 1, out) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: --out: ") and "paper.pdf" in err
    assert snapshot(out) == {"paper.pdf": b"%PDF", "summary.csv": b"an older run\n"}
    assert siblings(out) == []


def test_a_run_that_fails_at_run_time_leaves_the_old_run_and_nothing_else(tmp_path, short, capsys):
    out = tmp_path / "out"
    assert run(short, 1, out) == 0
    before = snapshot(out)
    jam = tmp_path / "jam.toml"  # validates, but its 24 vehicles do not fit on the ramp: found while running
    jam.write_text(SHORT + "[traffic]\ndensity_min_veh_per_km = 120.0\ndensity_max_veh_per_km = 120.0\n")
    assert run(jam, 1, out) == 2
    assert "traffic.density_max_veh_per_km: 120.0 is invalid" in capsys.readouterr().err
    assert snapshot(out) == before and siblings(out) == []
    new = tmp_path / "a" / "b" / "new"  # parents it had to make are gone again
    assert run(jam, 1, new) == 2
    assert not (tmp_path / "a").exists()


def test_stale_temporary_siblings_are_removed_but_a_live_one_is_kept(tmp_path, short):
    out = tmp_path / "out"
    stale = tmp_path / f".out{TMP_MARK}dead1234"  # left by a SIGKILLed run
    stale.mkdir()
    (stale / "trajectories.csv").write_text("half\n")
    live = tmp_path / f".out{TMP_MARK}live5678"  # a run still writing holds a lock on its folder
    live.mkdir()
    fd = os.open(live, os.O_RDONLY | os.O_DIRECTORY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        other = tmp_path / ".outer.tmp-x"  # another --out's sibling (name prefix only) is not ours
        other.mkdir()
        assert run(short, 1, out) == 0
        assert not stale.exists() and live.is_dir() and other.is_dir()
    finally:
        os.close(fd)
    assert remove_stale_siblings(out) == [live]  # unlocked now: stale


def _start(config: Path, out: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [*RAMPMERGE, "run", "--config", str(config), "--seed", "3", "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def _wait_for_temporary(proc: subprocess.Popen[bytes], out: Path) -> None:
    """Until the run's temporary sibling exists (the episode is then running); bounded (hang guard)."""
    for _ in range(600):
        if siblings(out) or proc.poll() is not None:
            break
        time.sleep(0.05)
    assert proc.poll() is None and siblings(out), "the run did not start its temporary folder"


def test_sigterm_removes_the_temporary_folder_and_keeps_the_old_run(tmp_path, short):
    out = tmp_path / "out"
    assert run(short, 1, out) == 0
    before = snapshot(out)
    long = tmp_path / "long.toml"
    long.write_text(LONG)
    proc = _start(long, out)
    try:
        _wait_for_temporary(proc, out)
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130 and err.decode().strip() == "interrupted"
    assert siblings(out) == [] and snapshot(out) == before


def test_sigkill_keeps_the_old_run_and_the_next_run_cleans_up(tmp_path, short):
    out = tmp_path / "out"
    assert run(short, 1, out) == 0
    before = snapshot(out)
    long = tmp_path / "long.toml"
    long.write_text(LONG)
    proc = _start(long, out)
    try:
        _wait_for_temporary(proc, out)
        proc.kill()
        proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert snapshot(out) == before
    assert len(siblings(out)) == 1, "the killed run's temporary folder is left (hidden, beside --out)"
    assert run(short, 2, out) == 0
    assert siblings(out) == [] and snapshot(out)["manifest.json"] != before["manifest.json"]
