"""The shared atomic writer: exact bytes, shared permissions, and a failed write leaves the old file whole."""

from __future__ import annotations

import os
import stat

import pytest

from rampmerge import atomic
from rampmerge.sim import outputs
from rampmerge.v2x import cli


def test_text_is_written_as_utf8_bytes_without_newline_translation(tmp_path):
    path = tmp_path / "sub" / "t.csv"
    atomic.write_text_atomic(path, "a,b\r\nµ,1\n")
    assert path.read_bytes() == "a,b\r\nµ,1\n".encode()
    assert stat.S_IMODE(path.stat().st_mode) == 0o644  # mkstemp alone would leave 0600
    assert sorted(p.name for p in path.parent.iterdir()) == ["t.csv"]  # no temporary file left


def test_bytes_replace_an_existing_file(tmp_path):
    path = tmp_path / "f.png"
    path.write_bytes(b"old")
    atomic.write_bytes_atomic(path, b"\x89PNG new")
    assert path.read_bytes() == b"\x89PNG new"


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path, monkeypatch):
    path = tmp_path / "summary.csv"
    path.write_text("old\n")

    def broken_fsync(fd: int) -> None:
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", broken_fsync)
    with pytest.raises(OSError, match="disk full"):
        atomic.write_text_atomic(path, "new\n")
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["summary.csv"]


def test_the_writers_share_one_implementation():
    assert outputs.write_text_atomic is atomic.write_text_atomic
    assert cli.write_text_atomic is atomic.write_text_atomic
