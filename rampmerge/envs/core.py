"""One :class:`~rampmerge.envs.sumo_env.SumoMergeEnv` in its own spawned process: the core of every public env.

libsumo runs one simulation per process, so each env instance (a Gymnasium env, a PettingZoo env, one member of a
``gymnasium.vector.AsyncVectorEnv``) owns a worker process that owns the SUMO session; the env talks to it over a
pipe. Commands: ``reset(seed)``, ``step(actions)``, ``snapshot()`` (ground truth for rendering only: the agents'
observations come from the belief provider, never from it) and ``close``. A worker whose parent is gone ends at its
next message; the parent's :meth:`MergeCore.close` (also called by ``__del__``) ends it explicitly.

A daemonic process (a ``gymnasium.vector.AsyncVectorEnv`` worker) may not start children; it is a process of its
own already, so there the env runs in-process, and a second one in the same process is refused.
"""

from __future__ import annotations

import contextlib
import dataclasses
import multiprocessing as mp
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rampmerge.config import ExperimentConfig, experiment_config_of, load_config
from rampmerge.envs.protocol import StepResult
from rampmerge.envs.sumo_env import SumoEnvConfig, SumoMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.families import tables_over
from rampmerge.procs import context as worker_context
from rampmerge.seeding import env_episode_seed

MAX_EMPTY_SCENARIOS = 100
"""``reset`` gives up after this many scenarios in a row without a merging vehicle under RL control."""


class ScenarioSeeds:
    """The scenario seeds an env's resets walk through (:func:`rampmerge.seeding.env_episode_seed`).

    ``reset(seed=s)`` restarts at episode 0 of ``s``; a reset without a seed moves to the next episode (the very
    first root is drawn from the env's own generator); a scenario in which no merging vehicle comes under RL
    control is skipped for the next one, at most :data:`MAX_EMPTY_SCENARIOS` in a row.
    """

    def __init__(self) -> None:
        self._root: int | None = None
        self._episode = 0

    def roots(self, seed: int | None, rng: np.random.Generator) -> Iterator[int]:
        """The scenario roots to try for one reset, in order; the caller stops at the first that has an agent."""
        if seed is not None:
            self._root, self._episode = int(seed), 0
        elif self._root is None:
            self._root, self._episode = int(rng.integers(2**31)), 0
        else:
            self._episode += 1
        for _ in range(MAX_EMPTY_SCENARIOS):
            yield env_episode_seed(self._root, self._episode)
            self._episode += 1
        raise RuntimeError(f"no merging vehicle came under RL control in {MAX_EMPTY_SCENARIOS} scenarios in a row")


WORKER_START_TIMEOUT_S = 120.0
"""How long the parent waits for a new worker's first message (s); a spawn imports numpy and the loop."""


@dataclass(frozen=True)
class Decision:
    """What the core hands back after ``reset`` or ``step``: the slots' vehicles at the next decision."""

    obs: NDArray[np.float64]
    """[S, D] observations for the next decision."""
    valid: NDArray[np.bool_]
    """[S] slots that hold a controlled vehicle."""
    slot_ids: tuple[str, ...]
    """[S] the vehicle id in each slot ("" when empty)."""


def _snapshot(env: SumoMergeEnv) -> dict[str, Any]:
    ep = env.episode
    vehicle = env.config.vehicle
    snap: dict[str, Any] = {"geometry": env.config.geometry, "time_s": float("nan"), "vehicles": []}
    if ep is None:
        return snap
    active = ep.referee.active if ep.referee is not None else {}
    snap["time_s"] = float(ep.time_s)
    snap["vehicles"] = [
        {
            "vehicle_id": vid,
            "x_m": float(s.x_m),
            "y_m": float(s.y_m),
            "heading_rad": float(s.heading_rad),
            "length_m": vehicle.length_m,
            "width_m": vehicle.width_m,
            "control_mode": active[vid].mode if vid in active else "cacc",
        }
        for vid, s in sorted(ep.truth.items())
    ]
    return snap


def _handle(env: SumoMergeEnv, cmd: str, arg: Any) -> Any:
    """One command on ``env`` (in the worker, or in-process in a daemonic process)."""
    if cmd == "reset":
        obs, valid = env.reset(arg)
        return Decision(obs, valid, env.slot_vehicle_ids())
    if cmd == "step":
        res = env.step(arg)
        return res, Decision(res.obs, res.valid, env.slot_vehicle_ids())
    if cmd == "snapshot":
        return _snapshot(env)
    raise ValueError(f"unknown command {cmd!r}")


def _worker(conn: Any, config: ExperimentConfig, env_config: SumoEnvConfig) -> None:
    try:
        env = SumoMergeEnv(config, env_config)
    except Exception as exc:  # reported to the parent, which raises it
        conn.send((False, exc))
        return
    conn.send((True, None))
    try:
        while True:
            cmd, arg = conn.recv()
            if cmd == "close":
                env.close()
                conn.send((True, None))
                return
            try:
                reply = _handle(env, cmd, arg)
            except Exception as exc:  # the parent raises it; the worker stays usable for a reset or close
                conn.send((False, exc))
                continue
            conn.send((True, reply))
    except (EOFError, BrokenPipeError, KeyboardInterrupt):
        # the parent is gone: end quietly (the SUMO session ends with the process)
        return


_local_owner: list[object] = []
"""The in-process core of this (daemonic) process, if any: libsumo allows one simulation per process."""


class MergeCore:
    """A process-isolated SUMO merge environment (see the module docstring)."""

    def __init__(self, config: ExperimentConfig, env_config: SumoEnvConfig) -> None:
        self.config = config
        self.env_config = env_config
        self.n_slots = env_config.n_slots
        self.obs_dim = env_config.observation_config(config).dim
        self._conn: Any = None
        self._proc: Any = None
        self._local: SumoMergeEnv | None = None
        if mp.current_process().daemon:
            # a daemonic process (an AsyncVectorEnv worker, a pool worker) may not start children; it is a
            # process of its own already, so the env runs here, one per process
            if _local_owner:
                raise RuntimeError(
                    "libsumo runs one simulation per process, and this daemonic process cannot spawn a worker: "
                    "close the other merge env of this process first"
                )
            self._local = SumoMergeEnv(config, env_config)
            _local_owner.append(self)
            return
        # a worker that never imports the user's main: rampmerge.procs (scripts without a main guard, stdin)
        parent, child = worker_context.Pipe()
        proc = worker_context.Process(target=_worker, args=(child, config, env_config), daemon=True)
        proc.start()
        child.close()
        self._conn, self._proc = parent, proc
        if not parent.poll(WORKER_START_TIMEOUT_S):
            self.close()
            raise RuntimeError(f"the SUMO env worker did not start within {WORKER_START_TIMEOUT_S:g} s")
        self._receive()

    @property
    def closed(self) -> bool:
        return self._conn is None and self._local is None

    def _receive(self) -> Any:
        try:
            ok, payload = self._conn.recv()
        except EOFError:
            self.close()
            raise RuntimeError("the SUMO env worker ended unexpectedly") from None
        if not ok:
            raise payload
        return payload

    def _call(self, cmd: str, arg: Any = None) -> Any:
        if self.closed:
            raise RuntimeError("the merge env is closed")
        if self._local is not None:
            return _handle(self._local, cmd, arg)
        self._conn.send((cmd, arg))
        return self._receive()

    def reset(self, seed: int) -> Decision:
        """Start the scenario of root seed ``seed``; returns the first decision."""
        return self._call("reset", int(seed))

    def step(self, actions: NDArray[np.float64]) -> tuple[StepResult, Decision]:
        """One decision step with ``actions`` [S, 2] (rows of empty slots are ignored)."""
        return self._call("step", np.asarray(actions, dtype=np.float64).reshape(self.n_slots, 2))

    def snapshot(self) -> dict[str, Any]:
        """Ground truth now, for rendering only: ``geometry``, ``time_s`` and ``vehicles`` (one dict each)."""
        return self._call("snapshot")

    def close(self) -> None:
        """End the worker and its SUMO session (idempotent)."""
        if self._local is not None:
            self._local.close()
            self._local = None
            _local_owner.clear()
        conn, proc = self._conn, self._proc
        self._conn = self._proc = None
        if conn is not None:
            try:
                conn.send(("close", None))
                if conn.poll(10.0):
                    conn.recv()
            except (EOFError, BrokenPipeError, OSError):
                pass
            conn.close()
        if proc is not None:
            proc.join(timeout=10.0)
            if proc.is_alive():
                proc.kill()
                proc.join(timeout=5.0)

    def __del__(self) -> None:
        with contextlib.suppress(Exception):  # at interpreter shutdown, modules may already be gone
            self.close()


ScenarioLike = ExperimentConfig | Mapping[str, Any] | str | Path | None
"""What an env's ``config`` may be: a config, its mapping (the TOML's tables), a TOML path, or None (the paper's)."""


def resolve_scenario(
    config: ScenarioLike, lateral_only: bool = False, family: Mapping[str, Any] | None = None
) -> ExperimentConfig:
    """The env's scenario from ``config``; ``lateral_only`` forces ``merge.lateral_only`` (CACC keeps a).

    ``family``: the config tables of a road family (:data:`rampmerge.families.FAMILIES`), under a mapping ``config``'s
    (None: the family alone); a config object or a TOML path is a whole scenario and is taken as it is."""
    if family and (config is None or isinstance(config, Mapping)):
        config = tables_over(family, config or {})
    if isinstance(config, str | Path):
        scenario = load_config(config)
    elif config is None or isinstance(config, ExperimentConfig | Mapping):
        scenario = experiment_config_of(config)
    else:
        raise ConfigError("config", type(config).__name__, "an ExperimentConfig, a mapping or a TOML path")
    if lateral_only and not scenario.merge.lateral_only:
        scenario = dataclasses.replace(scenario, merge=dataclasses.replace(scenario.merge, lateral_only=True))
    return scenario
