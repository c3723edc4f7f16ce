"""Every seed of the project, and how it is derived: the one place that splits a root seed.

A run has one root seed (the ``--seed`` of a command, a sweep's ``seeds`` entry, ``PPOConfig.seed``). Everything
random below it is a *fixed child* of a numpy ``SeedSequence``: child ``i`` of ``(entropy, spawn_key)`` is
``SeedSequence(entropy, spawn_key=(*spawn_key, i))``, which is exactly what ``SeedSequence.spawn`` hands out as
its ``i``-th child, but without spawn's counter, so asking twice gives the same stream. Each consumer has its own
index, so adding a consumer never changes the draws of the others, and two runs that differ only in, say, the MAC
scheme see the same traffic and the same channel (common random numbers).

The tree (``SS(x)`` is ``SeedSequence(x)``; ``s / i`` is fixed child ``i`` of ``s``):

========================================  ==========================================  ===============================
consumer                                  derivation                                  why
========================================  ==========================================  ===============================
SUMO ``--seed`` (``sim.session``)         ``SS(root) / 0``, first uint32 >> 1         SUMO takes a 31-bit integer
traffic draws (``sim.loop``)              ``SS(root) / 1`` -> ``default_rng``         the initial platoons / inflow
V2X belief provider (``sim.v2x_beliefs``) ``SS(root) / 2`` = ``v2x``                  one subtree for all of V2X
- its sidelink engine                     ``v2x / 0`` (:data:`V2X_ENGINE`)            per-vehicle streams, see below
- vehicles' control phases                ``v2x / 1`` (:data:`V2X_PHASES`)            one draw per vehicle, in order
- interferers' mobility                   ``v2x / 2`` (:data:`V2X_INTERFERERS`)       random-direction model
sidelink engine, vehicle ``uid``          ``engine / uid / 0`` (:data:`SIDELINK_MAC`) MAC decisions and phase; a
  (``v2x.sidelink``)                      ``engine / uid / 1`` key (channel)          vehicle's draws do not depend
                                                                                      on who else is on the air
sidelink engine, link shadowing           ``engine / 2**30`` key                      one key for every link; the
                                                                                      index can never be a uid
``rampmerge v2x pdr`` (``v2x.cli``)       ``SS(seed) / 0`` highway, ``/ 1`` engine    :func:`pdr_streams`
``v2x-merge`` runner (``studies.aoi_merge``)  ``SS([seed, interferers]) / 0`` mobility,   :func:`aoi_merge_streams`;
                                          ``/ 1`` engine, ``/ 2`` control phases      fig-aor's common random
                                                                                      numbers across schemes
PPO: torch (``rl.ppo``)                   ``torch.manual_seed(PPOConfig.seed)``       actor/critic init, sampling;
                                                                                      saved and restored with the
                                                                                      checkpoint
PPO: env reset of cursor episode ``e``    ``SS([seed, e])``, first uint32             :func:`cursor_episode_seed`;
  (``envs.cursor``)                                                                   resumable from ``e`` alone
kinematic test env (``envs``)             ``default_rng(reset seed)``                 it owns its generator
SUMO env worker ``w``, its ``k``-th       ``2**40 + SS([reset seed, w, k])``,         :func:`worker_episode_seed`;
  episode (``envs.workers``)              first uint32, then :func:`split_seed`       >= 2**40: never an
                                                                                      evaluation seed
Gymnasium / PettingZoo env (``envs``),    ``reset seed`` itself for ``e = 0``, then   :func:`env_episode_seed`;
  its ``e``-th scenario after ``reset``     ``2**40 + SS([reset seed, e])``, first      episode 0 is the scenario of
                                          uint32, then :func:`split_seed`             ``rampmerge run --seed``
SUMO env level start (``envs``)           ``SS(root) / 3`` -> ``default_rng``         :func:`level_start_rng`; the
                                                                                      traffic draws stay as they were
SUMO env belief mixture (``envs``)        ``SS(root) / 4`` -> ``default_rng``         :func:`belief_mixture_rng`;
                                                                                      one draw per episode
evaluation (``sim.evaluate``)             root seeds ``1_000_000 + i``                held out from training
========================================  ==========================================  ===============================

``tests/test_seeding.py`` writes each derivation's formula out and compares it bit for bit. :class:`RunSeeds`
takes children 0..2 of ``SS(root)``; child 3 is the level start's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

STREAMS = ("sumo", "traffic", "v2x")
"""The run's streams, by fixed child index of ``SeedSequence(root)``."""

V2X_ENGINE, V2X_PHASES, V2X_INTERFERERS = 0, 1, 2
"""Children of the run's ``v2x`` stream: sidelink engine, control phases, interferer mobility."""

SIDELINK_MAC, SIDELINK_CHANNEL = 0, 1
"""Per-vehicle purposes under a sidelink engine's seed (child ``uid``, then the purpose)."""

SIDELINK_SHADOW_INDEX = 1 << 30
"""Child of the engine's seed for link shadowing; far above any vehicle uid."""

TRAINING_SEED_BASE = 2**40
"""Every SUMO training episode's root seed is at least this (evaluation seeds stay below it)."""


def child_seed(parent: np.random.SeedSequence, index: int) -> np.random.SeedSequence:
    """Fixed child ``index`` of ``parent``: ``parent.spawn``'s ``index``-th child, the same however often asked."""
    return np.random.SeedSequence(parent.entropy, spawn_key=(*parent.spawn_key, index))


def _first_uint32(seed: np.random.SeedSequence) -> int:
    return int(seed.generate_state(1)[0])


@dataclass(frozen=True)
class RunSeeds:
    """The streams of one episode (see the table in the module docstring)."""

    root: int
    sumo_seed: int
    """SUMO's ``--seed`` (SUMO takes a 31-bit integer)."""
    traffic: np.random.SeedSequence
    v2x: np.random.SeedSequence

    def traffic_rng(self) -> np.random.Generator:
        return np.random.default_rng(self.traffic)


def split_seed(root: int) -> RunSeeds:
    """Split ``root`` into the run's streams (same root, same streams)."""
    base = np.random.SeedSequence(root)
    sumo, traffic, v2x = (child_seed(base, i) for i in range(len(STREAMS)))
    sumo_seed = int(sumo.generate_state(1, dtype=np.uint32)[0] >> 1)
    return RunSeeds(root, sumo_seed, traffic, v2x)


def vehicle_seed(engine_seed: np.random.SeedSequence, uid: int, purpose: int) -> np.random.SeedSequence:
    """The sidelink stream of vehicle ``uid`` for ``purpose`` (:data:`SIDELINK_MAC` or :data:`SIDELINK_CHANNEL`)."""
    return child_seed(child_seed(engine_seed, uid), purpose)


def shadow_seed(engine_seed: np.random.SeedSequence) -> np.random.SeedSequence:
    """The sidelink engine's link-shadowing stream."""
    return child_seed(engine_seed, SIDELINK_SHADOW_INDEX)


def pdr_streams(seed: int) -> tuple[np.random.SeedSequence, np.random.SeedSequence]:
    """``rampmerge v2x pdr``: (highway mobility, sidelink engine)."""
    base = np.random.SeedSequence(seed)
    return child_seed(base, 0), child_seed(base, 1)


def aoi_merge_streams(
    seed: int, interferers: int
) -> tuple[np.random.SeedSequence, np.random.SeedSequence, np.random.SeedSequence]:
    """The ``v2x-merge`` runner: (scenario mobility, sidelink engine, control phases).

    The interferer count is part of the root, so each interferer level has its own traffic while every scheme at
    one level and seed shares it (fig-aor's paired differences rely on that)."""
    base = np.random.SeedSequence([seed, interferers])
    return child_seed(base, 0), child_seed(base, 1), child_seed(base, 2)


LEVEL_START = 3
"""Fixed child of ``SeedSequence(root)`` for the training env's level-start draw (one :class:`RunSeeds` leaves)."""


def level_start_rng(root: int) -> np.random.Generator:
    """The generator of a training episode's level-start draw (whether it starts level, and the offset)."""
    return np.random.default_rng(child_seed(np.random.SeedSequence(root), LEVEL_START))


BELIEF_MIXTURE = 4
"""Fixed child of ``SeedSequence(root)`` for the training env's draw of an episode's belief condition."""


def belief_mixture_rng(root: int) -> np.random.Generator:
    """The generator of a training episode's belief-condition draw (``env.belief_mixture``)."""
    return np.random.default_rng(child_seed(np.random.SeedSequence(root), BELIEF_MIXTURE))


def cursor_episode_seed(seed: int, episode: int) -> int:
    """The seed PPO's rollout passes to ``env.reset`` for its ``episode``-th episode (root ``PPOConfig.seed``)."""
    return _first_uint32(np.random.SeedSequence([seed, episode]))


def worker_episode_seed(seed: int, worker: int, k: int) -> int:
    """Root seed of SUMO env worker ``worker``'s ``k``-th episode after ``reset(seed)``; >= TRAINING_SEED_BASE."""
    return TRAINING_SEED_BASE + _first_uint32(np.random.SeedSequence([seed, worker, k]))


def env_episode_seed(seed: int, episode: int) -> int:
    """Root seed of the ``episode``-th scenario a :mod:`rampmerge.envs` env runs after ``reset(seed=seed)``.

    Episode 0 is ``seed`` itself (the traffic of ``rampmerge run --seed seed``); later ones (the next
    ``reset()`` without a seed, or a scenario in which no merging vehicle came under RL control) are
    ``TRAINING_SEED_BASE + SeedSequence([seed, episode])``'s first uint32."""
    if episode == 0:
        return seed
    return TRAINING_SEED_BASE + _first_uint32(np.random.SeedSequence([seed, episode]))
