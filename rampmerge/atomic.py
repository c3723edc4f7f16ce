"""Atomic file writes: a reader (a resumed sweep, a figure script, another process) sees the old file or the new
one, never a partial one. Standard library only, so every layer (``v2x`` included) may use it.

The data go to a temporary file in the target's folder (``os.replace`` is atomic only within one file system),
are flushed and fsynced (so a crash right after the rename cannot leave an empty file under the final name), and
the temporary file is renamed over the target.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from rampmerge.errors import ConfigError

FILE_MODE = 0o644
"""Permissions of written files: ``mkstemp`` creates 0600, but results are meant to be shared."""


def write_bytes_atomic(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, creating the parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            os.chmod(tmp, FILE_MODE)
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` as UTF-8 to ``path`` atomically; line endings are kept as given (no newline translation)."""
    write_bytes_atomic(path, text.encode("utf-8"))


def writable_folder(text: str | Path, field: str = "--out") -> Path:
    """An output folder (``field``), checked before any work: an existing folder we can write into, or a path whose
    nearest existing parent is one (so the command can create it). Probing writes and removes one hidden
    entry; the folder itself is not created here, so a refused command leaves nothing behind."""
    text = str(text)
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ConfigError(field, text, "a folder (it exists as a file)")
    existing = path
    while not existing.is_dir():
        if existing.exists() or existing.parent == existing:
            raise ConfigError(field, text, f"a writable folder ({existing} is not a folder)")
        existing = existing.parent
    try:
        if existing == path:
            fd, probe = tempfile.mkstemp(prefix=".rampmerge-write-probe.", dir=path)
            os.close(fd)
            os.unlink(probe)
        else:
            os.rmdir(tempfile.mkdtemp(prefix=".rampmerge-write-probe.", dir=existing))
    except OSError as exc:
        raise ConfigError(field, text, f"a writable folder ({exc.strerror or exc} in {existing})") from None
    return path
