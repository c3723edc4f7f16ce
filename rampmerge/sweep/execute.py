"""Run sweep runs, one per fresh process: the worker side and the local and Ray schedulers.

Why a fresh process per run: libsumo holds one simulation per process and is not thread-safe, and a SUMO
crash (segfault) must take down only its own run. The local scheduler starts one ``spawn`` process per
run and watches its exit (a pool would be broken by one dead worker); the Ray scheduler uses tasks with
``max_calls=1``. Either way the worker writes the run's ``summary.json`` last and atomically: a folder
without it is not a result.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import shutil
import signal
import sys
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from multiprocessing.connection import wait as wait_for_sentinels
from pathlib import Path
from typing import Any, Literal

from rampmerge.sweep.spec import RunPlan

log = logging.getLogger(__name__)

SUMMARY_FILE = "summary.json"
ERROR_FILE = "error.json"
RUN_FILE = "run.json"
LOG_FILE = "worker.log"

Status = Literal["ok", "failed"]
FailureKind = Literal["error", "crash", "timeout"]


@dataclass(frozen=True)
class RunOutcome:
    """What became of one run in this invocation."""

    plan: RunPlan
    status: Status
    kind: FailureKind | None = None
    """For failures: ``error`` (the runner raised), ``crash`` (its process died), ``timeout`` (killed)."""
    error: str = ""
    """One line: exception type and message, the signal, or the timeout."""


def usable_cores() -> int:
    """Cores this process may run on (respects CPU affinity, e.g. under a batch scheduler)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_dir(out: Path, plan: RunPlan) -> Path:
    return out / "runs" / plan.run_id


def _atomic_json(path: Path, data: Mapping[str, Any]) -> None:
    from rampmerge.sim.outputs import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=2) + "\n")  # key order kept: it is the column order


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

    Returns ``{"status": "ok", "summary": record}`` or ``{"status": "error", "error": one line}``.
    """
    from rampmerge.sweep.runners import resolve_target

    for p in task["import_paths"]:
        if p not in sys.path:
            sys.path.append(p)
    folder = Path(task["run_dir"])
    if folder.exists():  # an interrupted or failed earlier attempt: start from an empty folder
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    _atomic_json(folder / RUN_FILE, {k: task[k] for k in ("run_id", "runner", "seed", "config")})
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
        _atomic_json(folder / SUMMARY_FILE, record)
        return {"status": "ok", "summary": record}
    except Exception as exc:
        line = " ".join(f"{type(exc).__name__}: {exc}".split())
        _atomic_json(folder / ERROR_FILE, {"error": line, "traceback": traceback.format_exc()})
        return {"status": "error", "error": line}


def _child_main(task: Mapping[str, Any]) -> None:
    """Entry point of a local worker process: Ctrl-C is the parent's to handle (it terminates workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    outcome = execute_run(task)
    if outcome["status"] != "ok":
        sys.exit(1)


def _signal_name(exitcode: int) -> str:
    try:
        return signal.Signals(-exitcode).name
    except ValueError:
        return f"signal {-exitcode}"


def _local_outcome(plan: RunPlan, folder: Path, exitcode: int | None) -> RunOutcome:
    if exitcode == 0 and read_summary(folder, plan) is not None:
        return RunOutcome(plan, "ok")
    try:
        error = json.loads((folder / ERROR_FILE).read_text(encoding="utf-8"))["error"]
        return RunOutcome(plan, "failed", "error", error)
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if exitcode is not None and exitcode < 0:
        return RunOutcome(plan, "failed", "crash", f"worker process killed by {_signal_name(exitcode)}")
    return RunOutcome(plan, "failed", "crash", f"worker process exited with code {exitcode} and no summary")


def _stop(proc: multiprocessing.process.BaseProcess) -> None:
    proc.terminate()
    proc.join(5.0)
    if proc.is_alive():
        proc.kill()
        proc.join()


def run_local(
    plans: Iterable[RunPlan],
    out: Path,
    run_target: str,
    jobs: int,
    timeout_s: float | None,
    on_done: Callable[[RunOutcome], None],
) -> None:
    """Run every plan in its own spawned process, at most ``jobs`` at a time.

    On any exception (Ctrl-C included) the running workers are stopped and the exception propagates;
    their folders have no summary, so they are redone on the next invocation.
    """
    ctx = multiprocessing.get_context("spawn")
    pending = deque(plans)
    active: dict[int, tuple[multiprocessing.process.BaseProcess, RunPlan, float]] = {}
    try:
        while pending or active:
            while pending and len(active) < jobs:
                plan = pending.popleft()
                proc = ctx.Process(
                    target=_child_main,
                    args=(task_of(plan, out, run_target),),
                    daemon=True,
                    name=f"rampmerge-run-{plan.run_id}",
                )
                proc.start()
                deadline = time.monotonic() + timeout_s if timeout_s else math.inf
                active[proc.sentinel] = (proc, plan, deadline)
            next_deadline = min(d for _, _, d in active.values())
            wait_s = None if next_deadline == math.inf else max(0.0, next_deadline - time.monotonic())
            ready = wait_for_sentinels(list(active), timeout=wait_s)
            for sentinel in ready:
                proc, plan, _ = active.pop(sentinel)  # type: ignore[arg-type]
                proc.join()
                on_done(_local_outcome(plan, run_dir(out, plan), proc.exitcode))
            now = time.monotonic()
            for sentinel in [s for s, (_, _, d) in active.items() if d <= now]:
                proc, plan, _ = active.pop(sentinel)
                proc.kill()
                proc.join()
                on_done(RunOutcome(plan, "failed", "timeout", f"killed after the {timeout_s:g} s run timeout"))
    finally:
        for proc, _, _ in active.values():
            _stop(proc)


def run_ray(
    plans: Iterable[RunPlan],
    out: Path,
    run_target: str,
    jobs: int | None,
    timeout_s: float | None,
    address: str | None,
    on_done: Callable[[RunOutcome], None],
) -> None:
    """Run every plan as a Ray task (``max_calls=1``: a fresh worker process per run).

    ``address`` connects to a running cluster (``--out`` should then be on a filesystem the workers share,
    for the runs' own files); without it a local Ray instance with ``jobs`` CPUs is started and shut down.
    At most ``jobs`` tasks are in flight (default: the cluster's CPUs), so the timeout counts from when a
    task is submitted, worker start-up included.
    """
    try:
        import ray
    except ImportError:
        from rampmerge.errors import ConfigError

        raise ConfigError("--backend", "ray", "installed Ray (pip install 'rampmerge[ray]')") from None
    started_here = False
    if not ray.is_initialized():
        if address:
            try:
                ray.init(address=address, logging_level=logging.WARNING)
            except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ... for an unreachable cluster
                from rampmerge.errors import ConfigError

                raise ConfigError("--address", address, f"a reachable Ray cluster ({type(exc).__name__})") from None
        else:
            ray.init(
                num_cpus=jobs or len(os.sched_getaffinity(0)), include_dashboard=False, logging_level=logging.WARNING
            )
        started_here = True
    try:
        limit = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(max_calls=1, num_cpus=1, max_retries=0)(execute_run)
        pending = deque(plans)
        active: dict[Any, tuple[RunPlan, float]] = {}
        try:
            while pending or active:
                while pending and len(active) < limit:
                    plan = pending.popleft()
                    ref = remote.remote(task_of(plan, out, run_target))
                    active[ref] = (plan, time.monotonic() + timeout_s if timeout_s else math.inf)
                next_deadline = min(d for _, d in active.values())
                wait_s = None if next_deadline == math.inf else max(0.0, next_deadline - time.monotonic())
                ready, _ = ray.wait(list(active), num_returns=1, timeout=wait_s)
                for ref in ready:
                    plan, _ = active.pop(ref)
                    on_done(_ray_outcome(ray, ref, plan, out))
                now = time.monotonic()
                for ref in [r for r, (_, d) in active.items() if d <= now]:
                    plan, _ = active.pop(ref)
                    ray.cancel(ref, force=True)
                    on_done(RunOutcome(plan, "failed", "timeout", f"killed after the {timeout_s:g} s run timeout"))
        finally:
            for ref in active:
                ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()


def _ray_outcome(ray: Any, ref: Any, plan: RunPlan, out: Path) -> RunOutcome:
    try:
        result = ray.get(ref)
    except ray.exceptions.RayTaskError as exc:  # should not happen: execute_run catches Exception
        return RunOutcome(plan, "failed", "error", " ".join(str(exc).split())[:500])
    except ray.exceptions.RayError as exc:  # the worker process died (WorkerCrashedError, ...)
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        return RunOutcome(plan, "failed", "crash", f"worker process died ({type(exc).__name__}: {first})")
    if result["status"] != "ok":
        return RunOutcome(plan, "failed", "error", result["error"])
    folder = run_dir(out, plan)
    if read_summary(folder, plan) is None:  # a remote node without a shared filesystem: keep the marker here
        _atomic_json(folder / SUMMARY_FILE, result["summary"])
    return RunOutcome(plan, "ok")
