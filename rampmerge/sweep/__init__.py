"""Headless batch experiments: a sweep file (base config x grid x seeds) expanded into runs, executed in
fresh worker processes (a chunk of runs each, locally or on Ray), resumable, merged into tidy CSV tables.

Layers, each usable alone: :mod:`.spec` (parse and expand a sweep file), :mod:`.runners` (the runner
registry), :mod:`.execute` (what becomes of a run), :mod:`.worker` (what runs in a worker process),
:mod:`.local` and :mod:`.ray_backend` (the local and Ray schedulers; :mod:`.ray_cluster`: the cluster),
:mod:`.tables` (runs, aggregate, failures and the manifest), :mod:`.sweep` (the whole pipeline), :mod:`.evaluate`
(``rampmerge evaluate``'s seeds on the same executor).
"""

from __future__ import annotations

from rampmerge.sweep.runners import RunnerSpec, get_runner, register_runner
from rampmerge.sweep.spec import RunPlan, SweepSpec, load_sweep, parse_sweep, plan_runs
from rampmerge.sweep.sweep import SweepResult, run_sweep

__all__ = [
    "RunPlan",
    "RunnerSpec",
    "SweepResult",
    "SweepSpec",
    "get_runner",
    "load_sweep",
    "parse_sweep",
    "plan_runs",
    "register_runner",
    "run_sweep",
]
