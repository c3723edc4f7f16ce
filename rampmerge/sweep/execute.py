"""Run sweep runs in fresh worker processes: what becomes of a run, and where each part of the executor lives.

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

The parts: :mod:`rampmerge.sweep.worker` (what runs in the child: one run into its folder, the markers, the
worker loop), :mod:`rampmerge.sweep.local` (the local scheduler), :mod:`rampmerge.sweep.ray_backend` (the Ray
scheduler) over :mod:`rampmerge.sweep.ray_cluster` (connecting, shipping code and files). This module holds
what both schedulers report: one :class:`RunOutcome` per run.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Literal

from rampmerge.sweep.spec import RunPlan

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


def timeout_outcome(plan: RunPlan, timeout_s: float | None) -> RunOutcome:
    return RunOutcome(plan, "failed", "timeout", f"killed after the {timeout_s:g} s run timeout")
