"""The local scheduler: spawned worker processes on this machine, a chunk of runs each, with per-run timeouts.

Each worker takes its next run over a pipe when it reports the previous one, so the load balances; a run in
flight when its reused worker died or timed out is re-run alone in a fresh process (the rules:
:mod:`rampmerge.sweep.execute`). What a worker does: :mod:`rampmerge.sweep.worker`.
"""

from __future__ import annotations

import json
import logging
import math
import multiprocessing
import os
import signal
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from multiprocessing.connection import Connection
from multiprocessing.connection import wait as wait_for_sentinels
from pathlib import Path
from typing import Any

from rampmerge.procs import context as worker_context
from rampmerge.sweep.execute import FailureKind, RunOutcome, timeout_outcome
from rampmerge.sweep.spec import RunPlan
from rampmerge.sweep.worker import ERROR_FILE, read_summary, run_dir, task_of, with_log_tail, worker_main

log = logging.getLogger(__name__)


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
    return RunOutcome(plan, "failed", "crash", with_log_tail(line, folder))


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
            target=worker_main,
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
                        lost(worker, "timeout", timeout_outcome(worker.plan, timeout_s))
    finally:
        for worker in workers:
            _stop(worker.proc)
            worker.conn.close()
