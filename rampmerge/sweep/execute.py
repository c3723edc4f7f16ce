"""Run sweep runs in fresh worker processes: the worker side and the local and Ray schedulers.

Why fresh processes: libsumo holds one simulation per process and is not thread-safe, and a SUMO crash
(segfault) must take down only its own run. Why a *chunk* of runs per process: starting a process (Python,
numpy, pandas, libsumo) costs more than a short episode, so a worker may run up to ``chunk`` runs one after
the other before it exits. A pool would still be wrong: one dead worker breaks it, and an exception that
cannot be unpickled hangs it. So the local scheduler starts ``spawn`` processes itself, hands each worker
its next run over a pipe when it reports the previous one, and watches its exit; the Ray scheduler sends a
chunk per task with ``max_calls=1``. A local worker writes each run's ``summary.json`` last and atomically
as the run finishes; a Ray worker, which shares no disk with the sweep, returns each run's metrics and files
through Ray and the sweep writes them, ``summary.json`` last. Either way a folder without it is not a result.

Crash isolation with chunks: a run that was in flight when its worker died or timed out is re-run alone in
a fresh process, unless it was the first run of its process (then it already ran alone) and its failure is
final. So a failure is only ever recorded for a run that failed by itself, the finished runs of a chunk stay
finished, and the tables do not depend on the chunk size.

A local worker dies with the sweep that started it (``prctl(PR_SET_PDEATHSIG)`` on Linux, a watchdog thread
elsewhere): a worker of a SIGKILLed sweep must not go on writing results that nobody will collect, into a
folder that a rerun may already be using. A failure's one-line error carries the last line the run printed
(``worker.log``) where the exception alone does not say why (libsumo's "Process Error" hides SUMO's message).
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
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_for_sentinels
from pathlib import Path
from typing import Any, Literal

from rampmerge.atomic import write_text_atomic
from rampmerge.procs import context as worker_context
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
    user_error: bool = False
    """The runner raised a :class:`~rampmerge.errors.RampmergeError` (bad input or environment, not a bug)."""


def usable_cores() -> int:
    """Cores this process may run on (respects CPU affinity, e.g. under a batch scheduler)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def run_dir(out: Path, plan: RunPlan) -> Path:
    return out / "runs" / plan.run_id


def _atomic_json(path: Path, data: Mapping[str, Any]) -> None:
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
        if redirect_output:  # the cause may be only in what the run printed (SUMO: "Process Error" + its stderr)
            sys.stdout.flush()
            sys.stderr.flush()
            line = _with_log_tail(line, folder)
        user_error = isinstance(exc, RampmergeError)
        _atomic_json(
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


def _with_log_tail(line: str, folder: Path) -> str:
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


def _worker_main(conn: Connection, task: Mapping[str, Any], parent_pid: int) -> None:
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


def _signal_name(exitcode: int) -> str:
    try:
        return signal.Signals(-exitcode).name
    except ValueError:
        return f"signal {-exitcode}"


def _local_outcome(plan: RunPlan, folder: Path, exitcode: int | None) -> RunOutcome:
    if exitcode == 0 and read_summary(folder, plan) is not None:
        return RunOutcome(plan, "ok")
    try:
        error = json.loads((folder / ERROR_FILE).read_text(encoding="utf-8"))
        return RunOutcome(plan, "failed", "error", error["error"], bool(error.get("user_error", False)))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    if exitcode is not None and exitcode < 0:
        line = f"worker process killed by {_signal_name(exitcode)}"
    else:
        line = f"worker process exited with code {exitcode} and no summary"
    return RunOutcome(plan, "failed", "crash", _with_log_tail(line, folder))


def _stop(proc: multiprocessing.process.BaseProcess) -> None:
    proc.terminate()
    proc.join(5.0)
    if proc.is_alive():
        proc.kill()
        proc.join()


@dataclass
class _Worker:
    """Parent-side bookkeeping of one local worker process (mutated as the worker moves through its chunk)."""

    proc: multiprocessing.process.BaseProcess
    conn: Connection
    plan: RunPlan | None
    """The run in flight; None once the worker was told to exit."""
    deadline: float
    limit: int
    """Runs this process may start (``chunk``, or 1 for a run re-run alone)."""
    runs: int = 1
    """Runs started in this process so far."""


def _timeout_outcome(plan: RunPlan, timeout_s: float | None) -> RunOutcome:
    return RunOutcome(plan, "failed", "timeout", f"killed after the {timeout_s:g} s run timeout")


def run_local(
    plans: Iterable[RunPlan],
    out: Path,
    run_target: str,
    jobs: int,
    timeout_s: float | None,
    on_done: Callable[[RunOutcome], None],
    chunk: int = 1,
) -> None:
    """Run every plan in spawned worker processes, at most ``jobs`` runs at a time and at most ``chunk``
    runs per process (each worker takes the next pending run when it reports one, so the load balances).

    The per-run timeout counts from when the run is handed over (for a process's first run, from its
    start, start-up included). On any exception (Ctrl-C included) the running workers are stopped and the
    exception propagates; their runs have no summary, so they are redone on the next invocation.
    """
    # spawned workers that never import the caller's main (rampmerge.procs): `run_evaluation` and sweeps called
    # from a script without a main guard, from stdin or from a notebook
    ctx = worker_context
    pending = deque(plans)
    alone: deque[RunPlan] = deque()  # in flight when a reused worker died: re-run in a process of its own
    workers: list[_Worker] = []

    def deadline() -> float:
        return time.monotonic() + timeout_s if timeout_s else math.inf

    def start(plan: RunPlan, limit: int) -> None:
        parent_conn, child_conn = ctx.Pipe()
        proc = ctx.Process(
            target=_worker_main,
            args=(child_conn, task_of(plan, out, run_target), os.getpid()),
            daemon=True,
            name=f"rampmerge-run-{plan.run_id}",
        )
        proc.start()
        child_conn.close()  # the parent keeps only its end, so a dead worker reads as EOF
        workers.append(_Worker(proc, parent_conn, plan, deadline(), limit))

    def lost(worker: _Worker, kind: FailureKind, outcome: RunOutcome) -> None:
        """The worker is gone with ``worker.plan`` in flight: a result, a final failure, or a re-run alone."""
        plan = worker.plan
        assert plan is not None
        worker.plan = None
        if read_summary(run_dir(out, plan), plan) is not None:  # finished just before the end
            on_done(RunOutcome(plan, "ok"))
        elif worker.runs == 1:
            on_done(outcome)
        else:
            log.info("run %s was in flight when its worker ended (%s); re-running it alone", plan.run_id, kind)
            alone.append(plan)

    try:
        # Until no run is left in flight. Workers told to exit are not waited for at the end: they have
        # reported everything, and a graceful interpreter shutdown (libsumo, pandas) costs ~0.5 s each; the
        # finally below terminates them, as a pool does.
        while pending or alone or any(w.plan is not None for w in workers):
            while (alone or pending) and sum(w.plan is not None for w in workers) < jobs:
                if alone:
                    start(alone.popleft(), 1)
                else:
                    start(pending.popleft(), chunk)
            waitables: list[Any] = [w.conn for w in workers] + [w.proc.sentinel for w in workers]
            next_deadline = min(w.deadline for w in workers)
            wait_s = None if next_deadline == math.inf else max(0.0, next_deadline - time.monotonic())
            wait_for_sentinels(waitables, timeout=wait_s)
            for worker in list(workers):
                if worker.plan is not None and worker.conn.poll():
                    try:
                        result = worker.conn.recv()
                    except (EOFError, OSError):  # died: handled below with its exit code
                        result = None
                    if result is not None:
                        plan, worker.plan = worker.plan, None
                        if result["status"] == "ok":
                            on_done(RunOutcome(plan, "ok"))
                        else:
                            on_done(RunOutcome(plan, "failed", "error", result["error"], result["user_error"]))
                        next_plan = pending.popleft() if pending and worker.runs < worker.limit else None
                        try:
                            worker.conn.send(None if next_plan is None else task_of(next_plan, out, run_target))
                        except (BrokenPipeError, OSError):
                            if next_plan is not None:
                                pending.appendleft(next_plan)  # never started: not a failure
                            next_plan = None
                        if next_plan is not None:
                            worker.plan, worker.runs = next_plan, worker.runs + 1
                            worker.deadline = deadline()
                        else:
                            worker.deadline = time.monotonic() + 60.0  # time to exit before it is killed
                if not worker.proc.is_alive():
                    worker.proc.join()
                    workers.remove(worker)
                    worker.conn.close()
                    if worker.plan is not None:
                        code = worker.proc.exitcode
                        lost(worker, "crash", _local_outcome(worker.plan, run_dir(out, worker.plan), code))
                elif worker.deadline <= time.monotonic():
                    worker.proc.kill()
                    worker.proc.join()
                    workers.remove(worker)
                    worker.conn.close()
                    if worker.plan is not None:
                        lost(worker, "timeout", _timeout_outcome(worker.plan, timeout_s))
    finally:
        for worker in workers:
            _stop(worker.proc)
            worker.conn.close()


# ---- the Ray backend: results come back through Ray, nothing relies on a shared disk ------------------------


def remote_task_of(plan: RunPlan, run_target: str, shipped: Mapping[str, tuple[str, str]]) -> dict[str, Any]:
    """The picklable description of one run sent to a Ray worker. It names no path of this machine: the files
    the run reads are placeholders for their content (``inputs``: key -> (sha256, name)), there is no run folder
    (the worker runs in a scratch folder of its own node) and no import path (the code comes in the runtime env)."""
    from rampmerge.rl.ray_cluster import ship_config

    return {
        "run_id": plan.run_id,
        "runner": plan.runner,
        "run_target": run_target,
        "seed": plan.seed,
        "config": ship_config(plan.config, shipped),
        "inputs": dict(shipped),
    }


def folder_files(folder: Path) -> dict[str, bytes]:
    """Every file a run wrote into ``folder`` (relative POSIX path -> bytes) but the markers the driver writes."""
    if not folder.is_dir():
        return {}
    files = (p for p in sorted(folder.rglob("*")) if p.is_file() and not p.is_symlink())
    named = ((p.relative_to(folder).as_posix(), p) for p in files)
    return {name: p.read_bytes() for name, p in named if name not in (RUN_FILE, SUMMARY_FILE)}


def execute_remote_chunk(tasks: list[Mapping[str, Any]], blobs: Mapping[str, Any]) -> list[dict[str, Any]]:
    """A Ray task: each run in a scratch folder of this node, its shipped inputs written here first; returns per
    run ``{"status", "metrics" | "error", "user_error", "files"}`` (the files it wrote, for the driver to write)."""
    import tempfile

    import ray

    from rampmerge.rl.ray_cluster import NET_CACHE_KEY, localize, materialize

    results = []
    for task in tasks:
        digests = sorted({digest for digest, _name in task["inputs"].values()})
        data = dict(zip(digests, ray.get([blobs[d] for d in digests]), strict=True))
        local = materialize(task["inputs"], data)
        scratch = Path(tempfile.mkdtemp(prefix="rampmerge-run-"))
        try:
            folder = scratch / task["run_id"]
            local_task = {**task, "config": localize(task["config"], local), "run_dir": str(folder), "import_paths": []}
            result = execute_run(local_task)
            summary = result.pop("summary", None)
            if summary is not None:
                result["metrics"] = summary["metrics"]
            result["files"] = folder_files(folder)
            # which local copy stood for which config key: the driver puts its own paths back (write_returned_run)
            result["local_inputs"] = {k: v for k, v in local.items() if not k.startswith(NET_CACHE_KEY)}
        finally:
            shutil.rmtree(scratch, ignore_errors=True)
        results.append(result)
    return results


def write_returned_run(out: Path, plan: RunPlan, result: Mapping[str, Any]) -> None:
    """Write a run that a Ray worker returned into its folder under ``out``, as a local worker would have:
    its files, ``run.json`` and, for a finished run, ``summary.json`` last (with this machine's config)."""
    folder = run_dir(out, plan)
    if folder.exists():
        shutil.rmtree(folder)
    folder.mkdir(parents=True)
    back = _driver_paths(plan, result.get("local_inputs", {}))
    for name, data in result.get("files", {}).items():
        path = (folder / name).resolve()
        if folder.resolve() not in path.parents:  # a name like ../x from a worker: not this run's file
            raise ValueError(f"run {plan.run_id} returned a file outside its folder: {name!r}")
        path.parent.mkdir(parents=True, exist_ok=True)
        for local, driver in back.items():
            data = data.replace(local.encode(), driver.encode())
        path.write_bytes(data)
    record: dict[str, Any] = {"run_id": plan.run_id, "runner": plan.runner, "seed": plan.seed}
    record["config"] = dict(plan.config)  # the key order of a local worker's record
    _atomic_json(folder / RUN_FILE, record)
    if result["status"] == "ok":
        metrics = {k: back.get(v, v) if isinstance(v, str) else v for k, v in result["metrics"].items()}
        _atomic_json(folder / SUMMARY_FILE, {**record, "metrics": metrics})


def _driver_paths(plan: RunPlan, local_inputs: Mapping[str, str]) -> dict[str, str]:
    """Node-local copy -> the path the driver's config names, for each file shipped by content: what the run
    wrote about its inputs (its config.toml, a policy column) then reads as a local run's does. Its config hash
    already agrees (``ExperimentConfig.digest`` hashes a named file's content)."""
    from rampmerge.rl.ray_cluster import get_dotted

    return {local: str(get_dotted(plan.config, key)) for key, local in local_inputs.items()}


class _InputReader:
    """The inputs of each run, each distinct file read and put into the object store once."""

    def __init__(self, inputs_target: str | None, ray: Any) -> None:
        from rampmerge.sweep.runners import resolve_target

        self.inputs_of = resolve_target(inputs_target) if inputs_target else None
        self.ray = ray
        self.by_path: dict[str, tuple[str, str]] = {}
        self.refs: dict[str, Any] = {}

    def shipped(self, plan: RunPlan) -> dict[str, tuple[str, str]]:
        from rampmerge.rl.ray_cluster import NET_CACHE_KEY, read_inputs

        out = {}
        for key, path in (self.inputs_of(dict(plan.config)) if self.inputs_of else {}).items():
            if path not in self.by_path:
                shipped, blobs = read_inputs({key: path})
                digest = shipped[key][0]
                if digest not in self.refs:
                    self.refs[digest] = self.ray.put(blobs[digest])
                self.by_path[path] = (digest, Path(path).name)
            digest, name = self.by_path[path]
            out[key] = (digest, key[len(NET_CACHE_KEY) :] if key.startswith(NET_CACHE_KEY) else name)
        return out


def _config_targets(plans: Iterable[RunPlan]) -> set[str]:
    """``"module:function"`` strings in the runs' configs (e.g. ``beliefs.mode`` naming a provider): their
    modules travel with the code too."""
    from rampmerge.sweep.spec import flatten
    from rampmerge.targets import is_target

    return {v for plan in plans for v in flatten(plan.config).values() if isinstance(v, str) and is_target(v)}


def run_ray(
    plans: Iterable[RunPlan],
    out: Path,
    run_target: str,
    jobs: int | None,
    timeout_s: float | None,
    address: str | None,
    on_done: Callable[[RunOutcome], None],
    chunk: int = 1,
    inputs_target: str | None = None,
    max_retries: int | None = None,
) -> None:
    """Run the plans as Ray tasks of up to ``chunk`` consecutive runs (``max_calls=1``: a fresh worker process
    per task), on the cluster at ``address`` or on a local Ray instance of ``jobs`` CPUs started here.

    Nothing relies on a disk shared with the workers: each task carries its runs' configs and the digests of
    the files they read (``inputs_target``, the runner's ``inputs`` hook), the files go through the object
    store, the code through the runtime env (:mod:`rampmerge.rl.ray_cluster`); a worker runs in a scratch
    folder of its own node and returns each run's metrics and files, and this process writes the run folders.

    A task whose worker process or node died is re-run by Ray up to ``max_retries`` times (default
    :data:`~rampmerge.rl.ray_cluster.RAY_MAX_RETRIES`); only the attempt that returns is written, once. A task
    that still fails re-runs its runs one per task, and a single run's failure is recorded (so a run that
    kills its process costs 1 + ``max_retries`` attempts, where the local backend records it after one: Ray
    does not tell a SUMO crash from a lost node). At most ``jobs`` tasks are in flight (default: the
    cluster's CPUs), so the timeout counts from when a task is submitted, worker start-up and retries
    included; a task of n runs gets n times the per-run timeout.
    """
    from rampmerge.rl.ray_cluster import RAY_MAX_RETRIES, connect, require_ray

    ray = require_ray()
    todo = list(plans)
    started_here = connect(address, jobs, sorted({run_target, *_config_targets(todo)}))
    try:
        limit = jobs or max(1, int(ray.cluster_resources().get("CPU", 1)))
        retries = RAY_MAX_RETRIES if max_retries is None else max_retries
        remote = ray.remote(max_calls=1, num_cpus=1, max_retries=retries, retry_exceptions=False)(execute_remote_chunk)
        reader = _InputReader(inputs_target, ray)
        pending = deque(todo[i : i + chunk] for i in range(0, len(todo), chunk))
        active: dict[Any, tuple[list[RunPlan], float]] = {}
        reported: set[str] = set()

        def done(outcome: RunOutcome) -> None:
            if outcome.plan.run_id not in reported:  # a result reaches the tables once, whatever Ray re-ran
                reported.add(outcome.plan.run_id)
                on_done(outcome)

        def lost(group: list[RunPlan], failure: Callable[[RunPlan], RunOutcome]) -> None:
            if len(group) == 1:
                done(failure(group[0]))
            else:
                pending.extendleft([plan] for plan in reversed(group))

        def submit(group: list[RunPlan]) -> Any:
            tasks = []
            needed: dict[str, Any] = {}
            for plan in group:
                shipped = reader.shipped(plan)
                needed.update({digest: reader.refs[digest] for digest, _name in shipped.values()})
                tasks.append(remote_task_of(plan, run_target, shipped))
            return remote.remote(tasks, needed)

        try:
            while pending or active:
                while pending and len(active) < limit:
                    group = pending.popleft()
                    deadline = time.monotonic() + timeout_s * len(group) if timeout_s else math.inf
                    active[submit(group)] = (group, deadline)
                next_deadline = min(d for _, d in active.values())
                wait_s = None if next_deadline == math.inf else max(0.0, next_deadline - time.monotonic())
                ready, _ = ray.wait(list(active), num_returns=1, timeout=wait_s)
                for ref in ready:
                    group, _ = active.pop(ref)
                    try:
                        results = ray.get(ref)
                    except ray.exceptions.RayError as exc:  # its worker or node died, past every retry
                        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                        line = f"worker process died ({type(exc).__name__}: {first})"[:500]
                        lost(group, lambda plan, line=line: RunOutcome(plan, "failed", "crash", line))
                        continue
                    for plan, result in zip(group, results, strict=True):
                        if plan.run_id not in reported:
                            write_returned_run(out, plan, result)
                            done(_ray_outcome(plan, result))
                now = time.monotonic()
                for ref in [r for r, (_, d) in active.items() if d <= now]:
                    group, _ = active.pop(ref)
                    ray.cancel(ref, force=True)
                    lost(group, lambda plan: _timeout_outcome(plan, timeout_s))
        finally:
            for ref in active:
                ray.cancel(ref, force=True)
    finally:
        if started_here:
            ray.shutdown()


def _ray_outcome(plan: RunPlan, result: Mapping[str, Any]) -> RunOutcome:
    if result["status"] != "ok":
        return RunOutcome(plan, "failed", "error", result["error"], result["user_error"])
    return RunOutcome(plan, "ok")
