"""What runs in a sweep's worker process: one run into its folder, the markers that say what became of it.

A worker writes ``run.json`` first, the run's stdout/stderr into ``worker.log``, and ``summary.json`` last and
atomically as the run finishes (``error.json`` when the runner raised), so a folder without ``summary.json`` is
not a result (:func:`read_summary`). A local worker (:func:`worker_main`) runs the task it was started with,
then each task its parent sends, and dies with its parent (:func:`die_with_parent`). Why fresh processes and
chunks: :mod:`rampmerge.sweep.execute`.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
import traceback
from collections.abc import Mapping
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

from rampmerge.atomic import write_text_atomic
from rampmerge.sweep.spec import RunPlan

SUMMARY_FILE = "summary.json"
ERROR_FILE = "error.json"
RUN_FILE = "run.json"
LOG_FILE = "worker.log"


def run_dir(out: Path, plan: RunPlan) -> Path:
    return out / "runs" / plan.run_id


def write_json_atomic(path: Path, data: Mapping[str, Any]) -> None:
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")  # key order kept: it is the column order


def read_summary(folder: Path, plan: RunPlan) -> dict[str, Any] | None:
    """The run's summary record if the folder holds a finished run of exactly this plan, else None."""
    try:
        record = json.loads((folder / SUMMARY_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if (
        not isinstance(record, dict)
        or record.get("run_id") != plan.run_id
        or not isinstance(record.get("metrics"), dict)
    ):
        return None
    return record


def _scalar(name: str, value: Any) -> Any:
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        value = value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"metric {name!r} is a {type(value).__name__}; a runner returns int, float, str, bool or None")


def task_of(plan: RunPlan, out: Path, run_target: str) -> dict[str, Any]:
    """The picklable description of one run sent to a worker."""
    return {
        "run_id": plan.run_id,
        "runner": plan.runner,
        "run_target": run_target,
        "seed": plan.seed,
        "config": dict(plan.config),
        "run_dir": str(run_dir(out, plan).resolve()),
        # lets a worker import runners that live next to the driver's code (local runs, tests); a path
        # that does not exist on a remote node is ignored by the import system
        "import_paths": [p for p in sys.path if p and Path(p).is_dir()],
    }


def execute_run(task: Mapping[str, Any], redirect_output: bool = True) -> dict[str, Any]:
    """Run one task in this (fresh) process; write ``summary.json`` last, or ``error.json`` on failure.

    Returns ``{"status": "ok", "summary": record}`` or ``{"status": "error", "error": one line,
    "user_error": bool}``.
    """
    from rampmerge.errors import RampmergeError
    from rampmerge.sweep.runners import resolve_target

    for p in task["import_paths"]:
        if p not in sys.path:
            sys.path.append(p)
    folder = Path(task["run_dir"])
    if folder.exists():  # an interrupted or failed earlier attempt: start from an empty folder
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    write_json_atomic(folder / RUN_FILE, {k: task[k] for k in ("run_id", "runner", "seed", "config")})
    if redirect_output:  # SUMO and libraries print to the C-level stdout/stderr; keep that with the run
        fd = os.open(folder / LOG_FILE, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.close(fd)
    try:
        run = resolve_target(task["run_target"])
        returned = run(dict(task["config"]), task["seed"], folder)
        if not isinstance(returned, Mapping):
            raise TypeError(f"the runner returned a {type(returned).__name__}; it must return a mapping")
        metrics = {str(k): _scalar(str(k), v) for k, v in returned.items()}
        record = {k: task[k] for k in ("run_id", "runner", "seed", "config")}
        record["metrics"] = metrics
        write_json_atomic(folder / SUMMARY_FILE, record)
        return {"status": "ok", "summary": record}
    except Exception as exc:
        line = " ".join(f"{type(exc).__name__}: {exc}".split())
        if redirect_output:  # the cause may be only in what the run printed (SUMO: "Process Error" + its stderr)
            sys.stdout.flush()
            sys.stderr.flush()
            line = with_log_tail(line, folder)
        user_error = isinstance(exc, RampmergeError)
        write_json_atomic(
            folder / ERROR_FILE, {"error": line, "user_error": user_error, "traceback": traceback.format_exc()}
        )
        return {"status": "error", "error": line, "user_error": user_error}


LOG_TAIL_CHARS = 300
"""At most this much of ``worker.log``'s last line goes into a failure's one-line error."""


def log_tail(folder: Path) -> str:
    """The last non-blank line of the run's ``worker.log`` (its stdout/stderr), shortened; "" if none."""
    try:
        with open(folder / LOG_FILE, "rb") as fh:
            fh.seek(max(0, fh.seek(0, os.SEEK_END) - 8192))
            text = fh.read().decode("utf-8", errors="replace")
    except OSError:
        return ""
    lines = [" ".join(line.split()) for line in text.splitlines()]
    last = next((line for line in reversed(lines) if line), "")
    return last if len(last) <= LOG_TAIL_CHARS else last[: LOG_TAIL_CHARS - 3] + "..."


def with_log_tail(line: str, folder: Path) -> str:
    """``line`` with the last line the run printed, where that says more (e.g. why SUMO did not start)."""
    tail = log_tail(folder)
    return f"{line} (worker.log: {tail})" if tail and tail not in line else line


def execute_chunk(tasks: list[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Run ``tasks`` one after the other in this process (a Ray task); each writes its own marker."""
    return [execute_run(task) for task in tasks]


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def die_with_parent(parent_pid: int) -> None:
    """End this worker when the sweep that started it dies, however it dies (SIGKILL, OOM killer): a worker
    of a dead sweep would go on writing results into a folder that a rerun may already be using.

    Linux: the kernel sends SIGKILL at the parent's death (``prctl(PR_SET_PDEATHSIG)``; checked against a
    parent that died before the call). Elsewhere: a daemon thread that polls the parent's pid."""
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            prctl = ctypes.CDLL(None, use_errno=True).prctl
            armed = prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0) == 0
        except (OSError, AttributeError):
            armed = False
        if armed:
            if os.getppid() != parent_pid:  # the parent died before the call: nobody would signal us
                os._exit(1)
            return
    import threading

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(1.0)
        os._exit(1)

    threading.Thread(target=watch, name="rampmerge-parent-watch", daemon=True).start()


def worker_main(conn: Connection, task: Mapping[str, Any], parent_pid: int) -> None:
    """Entry point of a local worker process: run ``task``, report, and run what the parent sends next
    until it sends ``None``. Ctrl-C is the parent's to handle (it terminates workers); the worker dies with it."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    next_task: Mapping[str, Any] | None = task
    while next_task is not None:
        result = execute_run(next_task)
        result.pop("summary", None)  # the parent reads the marker file; the pipe carries the status only
        conn.send(result)
        next_task = conn.recv()
