"""The sweep behind a figure: which sweep file a figure runs and the ``rampmerge sweep`` arguments that run it.

The figure scripts hand these arguments to :func:`rampmerge.cli.main` themselves (the command line stays the one
place that turns a sweep's errors into an exit code), then call the figure's module on the finished folder.
"""

from __future__ import annotations

from pathlib import Path


def sweep_file(experiments: Path, name: str, quick: bool) -> Path:
    """``<experiments>/<name>.toml`` or, with ``quick``, ``<experiments>/<name>_quick.toml`` when that exists."""
    quick_path = experiments / f"{name}_quick.toml"
    return quick_path if quick and quick_path.is_file() else experiments / f"{name}.toml"


def sweep_argv(sweep: Path, out: Path, jobs: int | None, quiet: bool) -> list[str]:
    """The ``rampmerge sweep`` arguments that run ``sweep`` into ``out``. Resumable: finished runs are skipped, so
    a rerun only redoes the tables."""
    argv = ["sweep", str(sweep), "--out", str(out)]
    if quiet:
        argv.append("--quiet")
    if jobs is not None:
        argv += ["--jobs", str(jobs)]
    return argv
