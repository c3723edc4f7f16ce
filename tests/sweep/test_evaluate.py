"""`rampmerge evaluate` on the sweep executor: the same tables as one in-process episode per seed, for any job
count and chunk size; resume; a worker's ConfigError is one line and exit 2, never a hang."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rampmerge.cli import main
from rampmerge.config import ExperimentConfig, load_config
from rampmerge.errors import ConfigError
from rampmerge.sim.evaluate import (
    aggregate,
    evaluate_seed,
    evaluation_config,
    policy_digest,
    validate_run,
    write_evaluation,
)
from rampmerge.sweep.spec import run_id

TABLES = ("evaluation_episodes.csv", "evaluation.csv")
HERE = Path(__file__).resolve().parent
POLICY = HERE.parents[1] / "models" / "ppo_merge.npz"


@pytest.fixture
def short_config(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text("[sim]\nduration_s = 12.0\n")
    return path


def evaluate(config: Path, out: Path, *extra: str) -> int:
    argv = ["evaluate", "--controller", "cacc-tp", "--seeds", "3", "--config", str(config), "--out", str(out)]
    return main([*argv, *extra])


def tables(out: Path) -> dict[str, bytes]:
    return {name: (out / name).read_bytes() for name in TABLES}


def markers(out: Path) -> dict[str, int]:
    return {p.parent.name: p.stat().st_mtime_ns for p in out.glob("runs/*/summary.json")}


def test_same_tables_as_in_process_episodes_for_any_jobs_and_chunk(tmp_path: Path, short_config: Path):
    assert evaluate(short_config, tmp_path / "a", "--jobs", "1", "--chunk", "1") == 0
    assert evaluate(short_config, tmp_path / "b", "--jobs", "2", "--chunk", "2") == 0
    assert tables(tmp_path / "a") == tables(tmp_path / "b")
    # the rows are exactly evaluate_seed's, run in this process (what the old pool returned)
    config = evaluation_config(load_config(str(short_config)), "cacc-tp", "", None)
    rows = [evaluate_seed(config, seed) for seed in (1_000_000, 1_000_001, 1_000_002)]
    write_evaluation(tmp_path / "direct", rows, aggregate(rows), {})
    episodes = (tmp_path / "direct" / "evaluation_episodes.csv").read_bytes()
    assert (tmp_path / "a" / "evaluation_episodes.csv").read_bytes() == episodes


def test_rerun_skips_finished_seeds_and_redoes_a_lost_one(tmp_path: Path, short_config: Path, capsys):
    out = tmp_path / "out"
    assert evaluate(short_config, out, "--jobs", "2") == 0
    first, before = tables(out), markers(out)
    assert len(before) == 3
    assert evaluate(short_config, out, "--jobs", "2") == 0
    assert markers(out) == before and tables(out) == first
    lost = sorted(before)[0]
    (out / "runs" / lost / "summary.json").unlink()
    assert evaluate(short_config, out, "--jobs", "2") == 0
    after = markers(out)
    assert {k: v for k, v in after.items() if k != lost} == {k: v for k, v in before.items() if k != lost}
    assert after[lost] != before[lost] and tables(out) == first


def test_a_workers_config_error_is_one_line_and_exit_2_without_hanging(tmp_path: Path, short_config: Path):
    # a belief provider that refuses the run when the episode builds it, inside a worker process: the error must
    # cross back (a missing policy file no longer gets this far: the parent reads it before any worker starts)
    provider = "sweep_test_runners:refusing_provider"
    argv = [sys.executable, "-m", "rampmerge.cli", "evaluate", "--controller", "cacc-tp", "--beliefs", provider]
    argv += ["--seeds", "4", "--jobs", "2", "--config", str(short_config), "--out", str(tmp_path / "out")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False, env=env)  # the hang guard
    assert done.returncode == 2, done.stderr
    assert done.stderr.startswith("error: ") and done.stderr.count("\n") == 1, done.stderr
    assert "refusing_provider" in done.stderr and "ConfigError" in done.stderr and "seed" in done.stderr
    assert not (tmp_path / "out" / "evaluation.csv").exists()


def test_a_missing_policy_is_refused_in_the_parent_before_any_worker(tmp_path: Path, short_config: Path, capsys):
    out = tmp_path / "out"
    argv = ["evaluate", "--policy", str(tmp_path / "missing.npz"), "--seeds", "4", "--jobs", "2"]
    assert main([*argv, "--config", str(short_config), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--policy" in err and "missing.npz" in err and "seed" not in err
    assert not out.exists()  # no runs/, no .sweep.lock


def test_bad_jobs_and_chunk_are_one_line_errors(tmp_path: Path, short_config: Path, capsys):
    assert evaluate(short_config, tmp_path / "a", "--jobs", "0") == 2
    assert evaluate(short_config, tmp_path / "b", "--chunk", "0") == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ["error: --jobs: 0 is invalid; allowed: an integer >= 1", err[1]] and "--chunk: 0" in err[1]


def test_a_policys_run_identity_follows_its_arrays_not_its_file_bytes(tmp_path: Path):
    with np.load(POLICY) as data:
        arrays = {name: data[name] for name in data.files}
    np.savez(tmp_path / "a.npz", **arrays)
    np.savez(tmp_path / "b.npz", **dict(reversed(arrays.items())))  # the same policy, other bytes (entry order)
    np.savez(tmp_path / "c.npz", **{**arrays, "b0": arrays["b0"] + 1})  # retrained
    assert (tmp_path / "a.npz").read_bytes() != (tmp_path / "b.npz").read_bytes()
    assert policy_digest(str(tmp_path / "a.npz")) == policy_digest(str(tmp_path / "b.npz")) is not None
    assert policy_digest(str(tmp_path / "c.npz")) != policy_digest(str(tmp_path / "a.npz"))
    assert policy_digest("") is None
    with pytest.raises(ConfigError) as info:  # read in the parent at planning: refused there, not in each worker
        policy_digest(str(tmp_path / "missing.npz"))
    assert info.value.field == "merge.policy"
    np.savez(tmp_path / "partial.npz", W0=arrays["W0"], b0=arrays["b0"])  # not a whole exported policy
    with pytest.raises(ConfigError, match="format_version"):
        policy_digest(str(tmp_path / "partial.npz"))

    def identity(policy: Path) -> str:
        config = evaluation_config(ExperimentConfig(), "rl", str(tmp_path / "policy.npz"), None)
        (tmp_path / "policy.npz").write_bytes(policy.read_bytes())  # the same path, the file replaced
        return run_id("evaluate", validate_run({"experiment": config.to_dict()}), 1_000_000)

    assert identity(tmp_path / "a.npz") == identity(tmp_path / "b.npz") != identity(tmp_path / "c.npz")


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_bar_on_a_terminal_counts_seeds_and_quiet_turns_it_off(tmp_path: Path, short_config: Path, capsys):
    assert evaluate(short_config, tmp_path / "piped", "--seeds", "2") == 0
    assert "evaluate:" not in capsys.readouterr().err  # stderr not a terminal: no bar in logs
    for name, extra in (("a", ()), ("b", ("--quiet",))):
        terminal = _Terminal()
        with contextlib.redirect_stderr(terminal):
            assert evaluate(short_config, tmp_path / name, "--seeds", "2", *extra) == 0
        if extra:
            assert "evaluate:" not in terminal.getvalue()
        else:
            assert "evaluate: 100%" in terminal.getvalue() and "2/2" in terminal.getvalue()
    assert tables(tmp_path / "a") == tables(tmp_path / "b")  # the bar changes nothing written
