"""The Ray scheduler: chunks of runs as Ray tasks, results back through Ray, nothing relies on a shared disk.

Each task carries its runs' configs and the digests of the files they read; the files go through the object
store and the code through the runtime env (:mod:`rampmerge.sweep.ray_cluster`). A Ray worker runs each run in a
scratch folder of its own node (:func:`execute_remote_chunk`) and returns its metrics and files; the driver
writes the run folders as a local worker would have (:func:`write_returned_run`), ``summary.json`` last.
"""

from __future__ import annotations

import math
import shutil
import time
from collections import deque
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from rampmerge.sweep.execute import RunOutcome, timeout_outcome
from rampmerge.sweep.spec import RunPlan
from rampmerge.sweep.worker import RUN_FILE, SUMMARY_FILE, execute_run, run_dir, write_json_atomic


def remote_task_of(plan: RunPlan, run_target: str, shipped: Mapping[str, tuple[str, str]]) -> dict[str, Any]:
    """The picklable description of one run sent to a Ray worker. It names no path of this machine: the files
    the run reads are placeholders for their content (``inputs``: key -> (sha256, name)), there is no run folder
    (the worker runs in a scratch folder of its own node) and no import path (the code comes in the runtime env)."""
    from rampmerge.sweep.ray_cluster import ship_config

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

    from rampmerge.sweep.ray_cluster import NET_CACHE_KEY, localize, materialize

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
    write_json_atomic(folder / RUN_FILE, record)
    if result["status"] == "ok":
        metrics = {k: back.get(v, v) if isinstance(v, str) else v for k, v in result["metrics"].items()}
        write_json_atomic(folder / SUMMARY_FILE, {**record, "metrics": metrics})


def _driver_paths(plan: RunPlan, local_inputs: Mapping[str, str]) -> dict[str, str]:
    """Node-local copy -> the path the driver's config names, for each file shipped by content: what the run
    wrote about its inputs (its config.toml, a policy column) then reads as a local run's does. Its config hash
    already agrees (``ExperimentConfig.digest`` hashes a named file's content)."""
    from rampmerge.sweep.ray_cluster import get_dotted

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
        from rampmerge.sweep.ray_cluster import NET_CACHE_KEY, read_inputs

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
    store, the code through the runtime env (:mod:`rampmerge.sweep.ray_cluster`); a worker runs in a scratch
    folder of its own node and returns each run's metrics and files, and this process writes the run folders.

    A task whose worker process or node died is re-run by Ray up to ``max_retries`` times (default
    :data:`~rampmerge.sweep.ray_cluster.RAY_MAX_RETRIES`); only the attempt that returns is written, once. A task
    that still fails re-runs its runs one per task, and a single run's failure is recorded (so a run that
    kills its process costs 1 + ``max_retries`` attempts, where the local backend records it after one: Ray
    does not tell a SUMO crash from a lost node). At most ``jobs`` tasks are in flight (default: the
    cluster's CPUs), so the timeout counts from when a task is submitted, worker start-up and retries
    included; a task of n runs gets n times the per-run timeout.
    """
    from rampmerge.sweep.ray_cluster import RAY_MAX_RETRIES, connect, require_ray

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
                    lost(group, lambda plan: timeout_outcome(plan, timeout_s))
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
