"""The whole sweep: plan and validate every run, skip finished ones, execute the rest, write the tables.

Nothing is written and no process is started until every run's config has been validated. The output
folder holds ``runs/<run_id>/`` (one per run), the merged tables, a copy of the sweep file
(``sweep.toml``) and ``manifest.json``; a lock file keeps two sweeps from writing into it at once.

Runs write only under ``runs/`` (each marked finished by its ``summary.json``, written last). The top-level
files are rewritten together at the end: ``manifest.json`` is removed, the tables and ``sweep.toml`` are
written (each atomically), and the manifest, naming their sha256 digests, is written last. So a sweep killed
at any instant leaves the earlier invocation's top-level files, this one's, or none of a manifest
(:func:`sweep_complete` is False: incomplete; the next invocation resumes from the markers).
"""

from __future__ import annotations

import fcntl
import glob
import hashlib
import json
import logging
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from rampmerge.atomic import write_text_atomic
from rampmerge.errors import ConfigError
from rampmerge.sweep.execute import RunOutcome, usable_cores
from rampmerge.sweep.local import run_local
from rampmerge.sweep.ray_backend import run_ray
from rampmerge.sweep.runners import get_runner
from rampmerge.sweep.spec import RunPlan, SweepSpec, plan_runs, prepare_runs
from rampmerge.sweep.tables import all_versions, git_commit, manifest_text, table_texts, utc_now
from rampmerge.sweep.worker import read_summary, run_dir

log = logging.getLogger(__name__)

Backend = Literal["local", "ray"]
LOCK_FILE = ".sweep.lock"
MANIFEST_FILE = "manifest.json"
SWEEP_COPY = "sweep.toml"
TOP_FILES = (MANIFEST_FILE, SWEEP_COPY)
"""Top-level files besides the tables (whose names the sweep file may set)."""


@dataclass(frozen=True)
class SweepResult:
    """Counts of one invocation (the tables hold the results)."""

    out: Path
    n_runs: int
    n_skipped: int
    """Runs already finished by an earlier invocation."""
    n_ok: int
    n_failed: int
    interrupted: bool
    failures: tuple[RunOutcome, ...] = field(default=())

    @property
    def n_not_run(self) -> int:
        return self.n_runs - self.n_skipped - self.n_ok - self.n_failed


@dataclass(frozen=True)
class Execution:
    """What one invocation did with a list of planned runs."""

    finished: tuple[tuple[RunPlan, dict[str, Any]], ...]
    """Every finished run (earlier invocations' included) with its summary record, in plan order."""
    failures: tuple[RunOutcome, ...]
    n_skipped: int
    n_ok: int
    interrupted: bool


@contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock file: two sweeps (or evaluations) never write into one folder at once."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK_FILE, "w") as lock:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigError("--out", str(out), "a folder no other running sweep is writing to") from None
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def check_options(
    backend: str, jobs: int | None, chunk: int | None, timeout_s: float | None, max_retries: int | None = None
) -> None:
    """One-line errors for bad executor options (before anything is written)."""
    if backend not in ("local", "ray"):
        raise ConfigError("--backend", backend, "local or ray")
    if max_retries is not None:
        if backend != "ray":
            raise ConfigError("--max-retries", max_retries, "only with --backend ray")
        if isinstance(max_retries, bool) or not isinstance(max_retries, int) or max_retries < 0:
            raise ConfigError("--max-retries", max_retries, "an integer >= 0 (re-runs of a task whose node died)")
    if jobs is not None and (isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1):
        raise ConfigError("--jobs", jobs, "an integer >= 1")
    if chunk is not None and (isinstance(chunk, bool) or not isinstance(chunk, int) or chunk < 1):
        raise ConfigError("--chunk", chunk, "an integer >= 1 (runs per worker process)")
    if timeout_s is not None and not timeout_s > 0:
        raise ConfigError("--timeout-s", timeout_s, "a number of seconds > 0")


def run_sweep(
    spec: SweepSpec,
    out: Path,
    *,
    backend: Backend = "local",
    jobs: int | None = None,
    chunk: int | None = None,
    address: str | None = None,
    timeout_s: float | None = None,
    sweep_text: bytes | None = None,
    progress: Callable[[RunOutcome | None, int, int], None] | None = None,
    max_retries: int | None = None,
) -> SweepResult:
    """Run (or resume) a sweep into ``out``.

    ``jobs``: parallel runs (local default: the number of cores; Ray default: the cluster's CPUs).
    ``chunk``: runs per worker process (overrides the sweep file's, whose default is the runner's).
    ``timeout_s`` overrides the sweep file's. ``max_retries`` (Ray): re-runs of a task whose worker or node
    died (default :data:`~rampmerge.sweep.ray_cluster.RAY_MAX_RETRIES`). ``progress(outcome, done, total)`` is
    called once with ``outcome=None`` after the finished runs are counted, then after each run. A Ctrl-C stops the
    workers, writes the tables of the whole results so far, and returns ``interrupted=True``.
    """
    check_options(backend, jobs, chunk, timeout_s, max_retries)
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", str(out), "a folder (it exists as a file)")
    plans = plan_runs(spec)  # every run validated before anything is written
    timeout = timeout_s if timeout_s is not None else spec.timeout_s
    chunk = chunk or spec.chunk or get_runner(spec.runner).chunk
    with locked(out):
        return _run_locked(spec, out, plans, backend, jobs, chunk, address, timeout, sweep_text, progress, max_retries)


def execute_plans(
    spec: SweepSpec,
    out: Path,
    plans: list[RunPlan],
    *,
    backend: Backend,
    jobs: int | None,
    chunk: int,
    address: str | None,
    timeout: float | None,
    progress: Callable[[RunOutcome | None, int, int], None] | None,
    max_retries: int | None = None,
) -> Execution:
    """Skip the finished plans, run the others (under ``out``'s lock, which the caller holds).

    A Ctrl-C stops the workers and returns ``interrupted=True`` with the whole results so far; any other
    exception (e.g. raised by ``progress`` to stop early) stops the workers and propagates.
    """
    runner = get_runner(spec.runner)
    finished: dict[str, tuple[RunPlan, dict[str, Any]]] = {}
    todo = []
    for plan in plans:
        record = read_summary(run_dir(out, plan), plan)
        if record is None:
            todo.append(plan)
        else:
            finished[plan.run_id] = (plan, record)
    n_skipped = len(finished)
    log.info("%d runs: %d already finished, %d to run", len(plans), n_skipped, len(todo))
    failures: list[RunOutcome] = []
    n_ok = 0
    if progress:
        progress(None, n_skipped, len(plans))

    def on_done(outcome: RunOutcome) -> None:
        nonlocal n_ok
        if outcome.status == "ok":
            record = read_summary(run_dir(out, outcome.plan), outcome.plan)
            if record is None:  # cannot normally happen: the worker wrote it before reporting success
                outcome = RunOutcome(outcome.plan, "failed", "crash", "summary.json missing after the run")
            else:
                finished[outcome.plan.run_id] = (outcome.plan, record)
                n_ok += 1
        if outcome.status == "failed":
            failures.append(outcome)
        if progress:  # first: a caller that stops at this failure (raising) reports it itself
            progress(outcome, n_skipped + n_ok + len(failures), len(plans))
        if outcome.status == "failed":
            log.warning(
                "run %s (cell %d, seed %d) failed: %s",
                outcome.plan.run_id,
                outcome.plan.cell_id,
                outcome.plan.seed,
                outcome.error,
            )

    interrupted = False
    try:
        if todo:
            prepare_runs(spec, todo)
            if backend == "ray":
                run_ray(todo, out, runner.run, jobs, timeout, address, on_done, chunk, runner.inputs, max_retries)
            else:
                run_local(todo, out, runner.run, jobs or usable_cores(), timeout, on_done, chunk)
    except KeyboardInterrupt:
        interrupted = True
        log.warning("interrupted: stopped the running workers; their runs are redone on the next invocation")
    failed_ids = {f.plan.run_id for f in failures}
    for plan in todo:  # a worker may have written its marker just before the interruption: a whole result
        if plan.run_id not in finished and plan.run_id not in failed_ids:
            record = read_summary(run_dir(out, plan), plan)
            if record is not None:
                finished[plan.run_id] = (plan, record)
                n_ok += 1
    in_order = tuple(finished[p.run_id] for p in plans if p.run_id in finished)
    return Execution(in_order, tuple(failures), n_skipped, n_ok, interrupted)


def _run_locked(
    spec: SweepSpec,
    out: Path,
    plans: list[RunPlan],
    backend: Backend,
    jobs: int | None,
    chunk: int,
    address: str | None,
    timeout: float | None,
    sweep_text: bytes | None,
    progress: Callable[[RunOutcome | None, int, int], None] | None,
    max_retries: int | None,
) -> SweepResult:

    started = utc_now()
    remove_stale_temporaries(out, [*TOP_FILES, spec.tables.runs, spec.tables.aggregate, spec.tables.failures])
    done = execute_plans(
        spec,
        out,
        plans,
        backend=backend,
        jobs=jobs,
        chunk=chunk,
        address=address,
        timeout=timeout,
        progress=progress,
        max_retries=max_retries,
    )
    failures = list(done.failures)
    texts = table_texts(spec, out, plans, list(done.finished), [(f.plan, f.kind or "error", f.error) for f in failures])
    if sweep_text is not None:
        texts[SWEEP_COPY] = sweep_text.decode("utf-8")
    result = SweepResult(out, len(plans), done.n_skipped, done.n_ok, len(failures), done.interrupted, done.failures)
    manifest = manifest_text(
        {
            "sweep_file": spec.source,
            "sweep_sha256": spec.sha256,
            "base_file": spec.base_file,
            "base_sha256": spec.base_sha256,
            "description": spec.description,
            "runner": spec.runner,
            "backend": backend,
            "jobs": jobs if jobs is not None or backend == "ray" else usable_cores(),
            "chunk": chunk,
            "address": address,
            "timeout_s": timeout,
            "versions": all_versions(backend),
            "git": git_commit(Path(__file__).resolve().parent),
            "started_at": started,
            "finished_at": utc_now(),
            "interrupted": done.interrupted,
            "runs": {
                "planned": len(plans),
                "skipped_finished": done.n_skipped,
                "ok": done.n_ok,
                "failed": len(failures),
                "not_run": result.n_not_run,
            },
            "tables": {
                "runs": spec.tables.runs,
                "aggregate": spec.tables.aggregate,
                "failures": spec.tables.failures,
            },
            "files_sha256": {name: hashlib.sha256(text.encode("utf-8")).hexdigest() for name, text in texts.items()},
        }
    )
    # The top-level files change together, everything computed beforehand so that this takes milliseconds:
    # until here they are the earlier invocation's (runs write only under runs/); without manifest.json they
    # are incomplete; the manifest, written last, names their digests.
    (out / MANIFEST_FILE).unlink(missing_ok=True)
    for name, text in texts.items():
        write_text_atomic(out / name, text)
    if sweep_text is None:  # an earlier invocation's copy would describe another sweep
        (out / SWEEP_COPY).unlink(missing_ok=True)
    write_text_atomic(out / MANIFEST_FILE, manifest)
    return result


def remove_stale_temporaries(out: Path, names: list[str]) -> None:
    """Remove the hidden temporary files that an atomic write of one of ``names`` left when it was killed
    (``.<name>.XXXX.tmp``). Only under ``out``'s lock: no other writer is using them."""
    for name in names:
        for path in out.glob(f".{glob.escape(name)}.*.tmp"):
            if path.is_file() and not path.is_symlink():
                path.unlink(missing_ok=True)


def sweep_complete(out: Path) -> bool:
    """Whether ``out`` holds the whole top-level result of one invocation: a manifest whose digests match the
    tables and the sweep copy beside it (an invocation killed while writing them leaves no manifest)."""
    try:
        manifest = json.loads((out / MANIFEST_FILE).read_text(encoding="utf-8"))
        digests = manifest["files_sha256"]
        names = list(manifest["tables"].values())
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return False
    if not isinstance(digests, dict) or any(name not in digests for name in names):
        return False
    return all(isinstance(n, str) and (out / n).is_file() and file_sha256(out / n) == d for n, d in digests.items())


def file_sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
