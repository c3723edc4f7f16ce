"""The SUMO merge environments of a training run as Ray actors, seen by the trainer as one env with more slots.

The Ray twin of :class:`~rampmerge.envs.workers.ParallelMergeEnv`: actor w owns one
:class:`~rampmerge.envs.sumo_env.SumoMergeEnv` (one libsumo per actor process) wrapped in the same
:class:`~rampmerge.envs.workers._AutoReset` with worker index w, so its k-th episode has the root seed
:func:`rampmerge.seeding.worker_episode_seed` ``(seed, w, k)`` wherever it runs, and the concatenated slots are
those of the local workers. The learner stays in the driver: it sends each actor its slots' actions and gets back
their :class:`~rampmerge.envs.protocol.StepResult`. Same seeds and worker count give the same weights as the local
backend (tested on a multi-node cluster).

What reaches the actors: the code through the job's runtime env, the scenario as a config mapping whose
by-path inputs (the built net, a ``net_file``, a BLER CSV) travel by content (:mod:`rampmerge.sweep.ray_cluster`).
An actor whose node is lost is not restarted (its episode state is gone): the iteration fails with the
one-line error and a rerun resumes from the last checkpoint.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rampmerge.config import ExperimentConfig
from rampmerge.envs.protocol import StepResult
from rampmerge.envs.workers import _AutoReset, concat_results
from rampmerge.errors import RampmergeError


class EnvWorker:
    """One actor: an autoresetting SUMO merge env built from a shipped scenario."""

    def __init__(
        self, scenario: Mapping[str, Any], env_config: Any, worker: int, shipped: Mapping[str, Any], blobs: Any
    ) -> None:
        import ray

        from rampmerge.config import config_from_dict
        from rampmerge.envs.sumo_env import SumoMergeEnv
        from rampmerge.sweep.ray_cluster import localize, materialize

        digests = sorted({digest for digest, _name in shipped.values()})
        data = dict(zip(digests, ray.get([blobs[d] for d in digests]), strict=True))
        config = config_from_dict(localize(scenario, materialize(shipped, data)))
        self.env = _AutoReset(SumoMergeEnv(config, env_config), worker)

    def shape(self) -> tuple[int, int]:
        return self.env.n_slots, self.env.obs_dim

    def reset(self, seed: int) -> tuple[NDArray, NDArray]:
        return self.env.reset(seed)

    def step(self, actions: NDArray) -> StepResult:
        return self.env.step(actions)

    def close(self) -> None:
        self.env.env.close()


class RayMergeEnv:
    """``workers`` SUMO merge envs as Ray actors (one CPU each) on the cluster at ``address`` (None: a local
    Ray instance of ``workers`` CPUs, started here and shut down by :meth:`close`)."""

    def __init__(self, scenario: ExperimentConfig, env_config: Any, workers: int, address: str | None = None) -> None:
        from rampmerge.sweep.ray_cluster import connect, experiment_inputs, read_inputs, require_ray, ship_config

        ray = self._ray = require_ray()
        self._started_here = connect(address, workers)
        self._actors: list[Any] = []
        try:
            mapping = scenario.to_dict()
            shipped, blobs = read_inputs(experiment_inputs(mapping))
            refs = {digest: ray.put(data) for digest, data in blobs.items()}
            actor = ray.remote(num_cpus=1, max_restarts=0)(EnvWorker)
            payload = ship_config(mapping, shipped)
            self._actors = [actor.remote(payload, env_config, w, shipped, refs) for w in range(workers)]
            shapes = self._get([a.shape.remote() for a in self._actors])
        except BaseException:
            self.close()
            raise
        self._per = shapes[0][0]
        self.n_slots = self._per * workers
        self.obs_dim = shapes[0][1]

    def _get(self, refs: list[Any]) -> list[Any]:
        try:
            return self._ray.get(refs)
        except self._ray.exceptions.RayError as exc:  # an actor died (its node was lost, SUMO crashed)
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise RampmergeError(
                f"a Ray env worker died ({type(exc).__name__}: {first[:300]}); rerun to resume from the checkpoint"
            ) from None

    def reset(self, seed: int) -> tuple[NDArray, NDArray]:
        parts = self._get([a.reset.remote(seed) for a in self._actors])
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def step(self, actions: NDArray) -> StepResult:
        actions = np.asarray(actions).reshape(self.n_slots, 2)
        per = self._per
        return concat_results(
            self._get([a.step.remote(actions[w * per : (w + 1) * per]) for w, a in enumerate(self._actors)])
        )

    def close(self) -> None:
        ray = self._ray
        try:
            if self._actors:
                ray.get([a.close.remote() for a in self._actors], timeout=30)
        except ray.exceptions.RayError:
            pass  # a dead actor has no SUMO left to close
        finally:
            for a in self._actors:
                ray.kill(a)
            self._actors = []
            if self._started_here:
                self._started_here = False
                ray.shutdown()
