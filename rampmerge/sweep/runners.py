"""The runner registry: what one run of a sweep *is*.

A runner is a function ``run(config: dict, seed: int, out_dir: Path) -> Mapping[str, scalar]`` that writes
its own files into ``out_dir`` and returns the run's summary row (metric name -> int, float, str, bool or
None). The sweep writes the run's ``summary.json`` marker itself, last and atomically.

A runner may name two hooks, both run in the parent process before any run starts:

- ``validate(config: dict) -> dict``: check one run's config and return it *resolved* (every default
  filled in); raise :class:`~rampmerge.errors.ConfigError` for a bad value. The resolved config is what
  gets hashed, saved and passed to ``run``. Without it the config is passed as written.
- ``prepare(configs: list[dict]) -> None``: one-off work shared by many runs (e.g. building each distinct
  SUMO network once, so parallel workers never race on the same cache file).

And one hook for the Ray backend, run in the parent after ``prepare``:

- ``inputs(config: dict) -> dict[str, str]``: every file one run reads by path, as dotted config key (or
  :data:`rampmerge.sweep.ray_cluster.NET_CACHE_KEY` + net file name) -> path here. A Ray worker gets each by
  content, never by path (:mod:`rampmerge.sweep.ray_cluster`); a runner without the hook reads no files.

Functions are named by ``"module:function"`` strings and imported lazily, so that a fresh worker process
(spawn start method, or a Ray worker) can resolve them by import and nothing heavy is imported before it
is needed. Adding a runner is one function in its own module plus one line in :data:`BUILTIN_RUNNERS`
(or a call of :func:`register_runner`, e.g. from a test).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rampmerge import targets
from rampmerge.errors import ConfigError
from rampmerge.targets import is_target


@dataclass(frozen=True)
class RunnerSpec:
    """A registered runner: its name in sweep files and its lazily imported functions."""

    name: str
    """The name a sweep file uses (``runner = "episode"``); it is part of every run's hash."""
    run: str
    """``"module:function"`` of ``run(config, seed, out_dir) -> summary row``."""
    validate: str | None = None
    """``"module:function"`` of ``validate(config) -> resolved config`` (raises ConfigError)."""
    prepare: str | None = None
    """``"module:function"`` of ``prepare(resolved configs) -> None``, run once in the parent."""
    chunk: int = 1
    """Default runs per worker process (a sweep's ``chunk`` or ``--chunk`` overrides it). More than 1 only
    for runners whose result does not depend on what ran before in the same process (tested for the
    built-in ones), and whose runs are short enough that starting a process matters."""
    inputs: str | None = None
    """``"module:function"`` of ``inputs(resolved config) -> {dotted key: path}``: the files a run reads (Ray)."""

    def __post_init__(self) -> None:
        for field in ("run", "validate", "prepare", "inputs"):
            value = getattr(self, field)
            if value is not None and not is_target(value):
                raise ConfigError(f"runner.{field}", value, "a 'module:function' string")
        if isinstance(self.chunk, bool) or not isinstance(self.chunk, int) or self.chunk < 1:
            raise ConfigError("runner.chunk", self.chunk, "an integer >= 1")


def resolve_target(target: str) -> Callable[..., Any]:
    """Import ``"module:function"`` and return the function."""
    return targets.resolve_target(target, "runner", "a registered runner name or a 'module:function' string")


# ---- the built-in ``episode`` runner: one SUMO episode (rampmerge.sim.runner.write_run) --------------------


def validate_episode(config: Mapping[str, Any]) -> dict[str, Any]:
    """Resolve an :class:`~rampmerge.config.ExperimentConfig` mapping (unknown keys and bad values raise); an RL
    controller's policy file is read and checked here too, in the parent, so a missing or damaged one is one
    line before any worker starts (not one failed run per seed)."""
    from rampmerge.config import config_from_dict

    resolved = config_from_dict(dict(config))
    if resolved.merge.controller == "rl" and resolved.merge.policy:
        from rampmerge.control.policy_numpy import EXPORTED, NumpyPolicy
        from rampmerge.sim.wiring import resolve_policy_path

        found = resolve_policy_path(resolved.merge.policy)  # as the episode finds and loads it
        if not found.is_file():
            raise ConfigError("merge.policy", resolved.merge.policy, f"{EXPORTED} (no such file)")
        NumpyPolicy.load(found)
    return resolved.to_dict()


def prepare_episode(configs: list[dict[str, Any]]) -> None:
    """Build every distinct network once, in the parent, before parallel workers look for it."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.loop import resolve_nets

    resolve_nets(config_from_dict(config) for config in configs)


def run_episode(config: Mapping[str, Any], seed: int, out_dir: Path) -> dict[str, Any]:
    """One headless SUMO episode; writes the episode's tables into ``out_dir`` (see ``rampmerge run``).

    In place (:func:`~rampmerge.sim.runner.write_run`), not swapped in as ``rampmerge run`` does: the run's
    folder is the executor's, which empties it first, keeps ``run.json`` and ``worker.log`` in it, and writes
    its ``summary.json`` marker only after this returns; a folder without the marker is not a result."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.runner import write_run

    return write_run(config_from_dict(dict(config)), seed, out_dir)


def episode_inputs(config: Mapping[str, Any]) -> dict[str, str]:
    """The files an episode reads: its net (built or ``net_file``), ``merge.policy``, a BLER CSV."""
    from rampmerge.sweep.ray_cluster import experiment_inputs

    return experiment_inputs(config)


def evaluate_inputs(config: Mapping[str, Any]) -> dict[str, str]:
    """The files an ``evaluate`` run reads: those of its ``experiment`` config."""
    from rampmerge.sweep.ray_cluster import experiment_inputs

    return experiment_inputs(config, "experiment.")


def v2x_merge_inputs(config: Mapping[str, Any]) -> dict[str, str]:
    """The file a ``v2x-merge`` run reads: a BLER CSV (``v2x.reception.bler_table`` when it names a file)."""
    table = config.get("v2x", {}).get("reception", {}).get("bler_table")
    return {"v2x.reception.bler_table": table} if isinstance(table, str) and table and Path(table).is_file() else {}


#: Episodes of the paper's scenario take ~0.5 s in a warm process and ~1.3 s with a fresh one, so SUMO
#: runners reuse a worker for up to 20 runs: the start-up is paid once per 20.
SUMO_CHUNK = 20

#: Runners known by name. Later kinds of runs (PPO training, ...) add one line each, pointing at a function
#: in their own module.
BUILTIN_RUNNERS: dict[str, RunnerSpec] = {
    "episode": RunnerSpec(
        name="episode",
        run="rampmerge.sweep.runners:run_episode",
        validate="rampmerge.sweep.runners:validate_episode",
        prepare="rampmerge.sweep.runners:prepare_episode",
        inputs="rampmerge.sweep.runners:episode_inputs",
        chunk=SUMO_CHUNK,
    ),
    "evaluate": RunnerSpec(
        name="evaluate",
        run="rampmerge.sim.evaluate:run",
        validate="rampmerge.sim.evaluate:validate_run",
        prepare="rampmerge.sim.evaluate:prepare_runs",
        inputs="rampmerge.sweep.runners:evaluate_inputs",
        chunk=SUMO_CHUNK,
    ),
    # runs of tens of seconds: one per process (start-up is noise, and nothing is shared between runs)
    "v2x-merge": RunnerSpec(
        name="v2x-merge",
        run="rampmerge.studies.aoi_merge:run",
        validate="rampmerge.studies.aoi_merge:validate_run",
        inputs="rampmerge.sweep.runners:v2x_merge_inputs",
    ),
}

_registered: dict[str, RunnerSpec] = {}


def register_runner(spec: RunnerSpec) -> RunnerSpec:
    """Make ``spec`` available by name in this process (its functions are still resolved by import in the
    workers, so they must live in an importable module)."""
    if spec.name in BUILTIN_RUNNERS:
        raise ConfigError("runner", spec.name, "a name not taken by a built-in runner")
    _registered[spec.name] = spec
    return spec


def runner_names() -> list[str]:
    return sorted({*BUILTIN_RUNNERS, *_registered})


def get_runner(name: str) -> RunnerSpec:
    """The runner a sweep file names: a registered name, or an unregistered ``"module:function"`` (no hooks)."""
    if name in BUILTIN_RUNNERS:
        return BUILTIN_RUNNERS[name]
    if name in _registered:
        return _registered[name]
    if is_target(name):
        targets.refuse_unregistered("runner", name, runner_names())
        return RunnerSpec(name=name, run=name)
    raise ConfigError("runner", name, "one of " + ", ".join(runner_names()) + ", or a 'module:function' string")
