"""``rampmerge train --logger tensorboard``: progress.csv's columns as TensorBoard scalars; csv stays as it was."""

from __future__ import annotations

import csv
import math

import pytest

from rampmerge.cli import main
from rampmerge.errors import ConfigError
from rampmerge.rl import ppo, ppo_io

pytest.importorskip("libsumo")

TINY = """\
workers = 1
[ppo]
iterations = 1
frames_per_batch = 200
minibatch_size = 100
epochs = 1
lr = 3e-4
seed = 0
"""
WALL_COLUMNS = ("wall_s", "env_steps_per_s")


def rows_of(path):
    with path.open(newline="") as fh:
        return list(csv.DictReader(fh))


def test_tensorboard_logger_writes_every_progress_column(tmp_path, monkeypatch):
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    monkeypatch.chdir(tmp_path)
    (tmp_path / "tiny.toml").write_text(TINY)
    common = ["train", "--config", "tiny.toml", "--threads", "1"]
    assert main([*common, "--logger", "tensorboard", "--out", "tb"]) == 0
    assert main([*common, "--out", "plain"]) == 0
    assert not (tmp_path / "plain" / ppo_io.TENSORBOARD_DIR).exists()  # csv, the default, writes no event file

    [row] = rows_of(tmp_path / "tb" / ppo_io.PROGRESS_NAME)
    [plain] = rows_of(tmp_path / "plain" / ppo_io.PROGRESS_NAME)
    assert list(row) == list(plain)  # progress.csv as without TensorBoard: same columns, same numbers
    assert {k: v for k, v in row.items() if k not in WALL_COLUMNS} == {
        k: v for k, v in plain.items() if k not in WALL_COLUMNS
    }

    events = list((tmp_path / "tb" / ppo_io.TENSORBOARD_DIR).rglob("events.out.tfevents.*"))
    assert events
    acc = EventAccumulator(str(events[0].parent))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for key in ("policy_loss", "value_loss", "approx_kl", "clip_fraction", "explained_variance"):
        assert key in tags, key
    assert tags == set(row)  # every column of progress.csv, nothing else
    for name, text in row.items():
        [scalar] = acc.Scalars(name)
        assert scalar.step == 1
        expected = float(text)
        assert math.isnan(scalar.value) if math.isnan(expected) else scalar.value == pytest.approx(expected, rel=1e-6)


def test_tensorboard_missing_is_a_one_line_error(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(ppo_io, "tensorboard_available", lambda: False)
    assert main(["train", "--logger", "tensorboard", "--out", "o"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --logger: 'tensorboard' is invalid; allowed: csv"), err
    assert "tensorboard is not installed" in err
    assert not (tmp_path / "o").exists()  # refused before anything was written


def test_logger_value_is_checked():
    with pytest.raises(ConfigError, match=r"ppo\.logger"):
        ppo.PPOConfig(logger="wandb")
