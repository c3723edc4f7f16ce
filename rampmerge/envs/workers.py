"""Several SUMO merge environments in worker processes, seen by the trainer as one env with more slots.

libsumo runs one simulation per process, so each worker is a spawned process owning one
:class:`~rampmerge.envs.sumo_env.SumoMergeEnv`; the trainer's rollout steps all workers at once (they run in
parallel while the parent evaluates the actor). Slots are concatenated: worker w owns slots
[w S, (w + 1) S). Each worker resets its own episodes when they end (autoreset), so ``episode_over`` is
never set; per-vehicle transitions are unaffected (slot semantics are per vehicle).

Seeds: after ``reset(seed)``, worker w's k-th episode has root seed
:func:`rampmerge.seeding.worker_episode_seed` ``(seed, w, k)`` = ``TRAINING_SEED_BASE + SeedSequence([seed, w,
k]).generate_state(1)``. All training episode seeds are thus >= 2**40, and the evaluation seeds (``rampmerge
evaluate``: 1_000_000 + i) are below it: disjoint by construction. The single-process path (``workers = 1``)
uses the same seed mapping.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from rampmerge.envs.protocol import StepResult
from rampmerge.procs import context as worker_context
from rampmerge.seeding import worker_episode_seed


class _AutoReset:
    """One env that resets itself with :func:`~rampmerge.seeding.worker_episode_seed` when its episode ends."""

    def __init__(self, env: Any, worker: int) -> None:
        self.env = env
        self.worker = worker
        self.seed = 0
        self.k = 0
        self.n_slots = env.n_slots
        self.obs_dim = env.obs_dim

    def reset(self, seed: int) -> tuple[NDArray, NDArray]:
        self.seed, self.k = seed, 0
        return self.env.reset(worker_episode_seed(seed, self.worker, 0))

    def step(self, actions: NDArray) -> StepResult:
        res = self.env.step(actions)
        if res.episode_over:
            self.k += 1
            obs, valid = self.env.reset(worker_episode_seed(self.seed, self.worker, self.k))
            res = StepResult(
                res.next_obs, res.reward, res.terminated, res.truncated, res.outcome, obs, valid, False, res.terms
            )
        return res


def concat_results(parts: list[StepResult]) -> StepResult:
    """The workers' step results as one, slots in worker order (worker w owns slots [w S, (w + 1) S)); the
    Ray workers (:mod:`rampmerge.envs.ray_workers`) concatenate theirs here too."""
    return StepResult(
        next_obs=np.concatenate([p.next_obs for p in parts]),
        reward=np.concatenate([p.reward for p in parts]),
        terminated=np.concatenate([p.terminated for p in parts]),
        truncated=np.concatenate([p.truncated for p in parts]),
        outcome=sum((p.outcome for p in parts), ()),
        obs=np.concatenate([p.obs for p in parts]),
        valid=np.concatenate([p.valid for p in parts]),
        episode_over=False,
        terms=sum((p.terms for p in parts), ()),
    )


def _worker(conn: Any, factory: Callable[[], Any], worker: int) -> None:
    env = _AutoReset(factory(), worker)
    try:
        conn.send((env.n_slots, env.obs_dim))
        while True:
            cmd, arg = conn.recv()
            if cmd == "reset":
                conn.send(env.reset(arg))
            elif cmd == "step":
                conn.send(env.step(arg))
            else:
                env.env.close()
                conn.send(None)
                return
    except (EOFError, BrokenPipeError):
        # the trainer is gone (killed, or crashed): its end of the pipe closed, so this worker ends with it at
        # its next message, quietly (its SUMO session ends with the process)
        return


class ParallelMergeEnv:
    """``workers`` envs from ``factory`` (a picklable, module-level callable) in spawned processes."""

    def __init__(self, factory: Callable[[], Any], workers: int) -> None:
        # workers that never import the user's main (rampmerge.procs): a script without a main guard works; a
        # factory defined in that script makes them import it after all, and then the script needs its guard
        ctx = worker_context
        self._conns = []
        self._procs = []
        for w in range(workers):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=_worker, args=(child, factory, w), daemon=True)
            proc.start()
            self._conns.append(parent)
            self._procs.append(proc)
        shapes = [c.recv() for c in self._conns]
        self._per = shapes[0][0]
        self.n_slots = self._per * workers
        self.obs_dim = shapes[0][1]

    def reset(self, seed: int) -> tuple[NDArray, NDArray]:
        for c in self._conns:
            c.send(("reset", seed))
        parts = [c.recv() for c in self._conns]
        return np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])

    def step(self, actions: NDArray) -> StepResult:
        actions = np.asarray(actions).reshape(self.n_slots, 2)
        for w, c in enumerate(self._conns):
            c.send(("step", actions[w * self._per : (w + 1) * self._per]))
        return concat_results([c.recv() for c in self._conns])

    def close(self) -> None:
        for c in self._conns:
            c.send(("close", None))
            c.recv()
        for p in self._procs:
            p.join(timeout=10)
