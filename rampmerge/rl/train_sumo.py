"""``rampmerge train``: PPO on the SUMO merge environment, configured by one TOML file.

The file has four parts, each validated like the rest of the config (unknown keys rejected):

    workers = 2          # env worker processes (one libsumo each); 1 runs the env in-process
    [ppo]                # rampmerge.rl.ppo.PPOConfig (iterations, frames_per_batch, lr, seed, network...)
    [env]                # rampmerge.envs.sumo_env.SumoEnvConfig (n_slots, vehicle_timeout_s, [env.reward])
    [scenario]           # rampmerge.config.ExperimentConfig: the traffic scenario (default: the paper's)

Outputs in ``--out``: ``progress.csv`` (one row per iteration; with ``ppo.logger = "tensorboard"`` or
``--logger tensorboard`` also TensorBoard event files in ``tensorboard/``), ``checkpoint.pt`` (after every iteration,
``torch.save(state_dict)``, loaded with ``weights_only=True``; a rerun resumes from it), ``policy.npz`` (the
exported actor, rewritten after every iteration) and ``train_config.toml`` (the resolved config). Every one is
written atomically, in the order checkpoint, progress, policy (see :func:`rampmerge.rl.ppo.train`), so a kill
at any instant leaves complete files that a rerun resumes from.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rampmerge.rl.cpu_kernels import pin_cpu_kernels

# Before anything imports torch (rampmerge.rl.ppo below): torch's CPU kernels and MKL's branch are read once, at
# their first use, and differ between CPUs in the last bits unless pinned; pinned, a training run gives the same
# bytes on any x86-64 CPU (rampmerge.rl.cpu_kernels has why and what; RAMPMERGE_CPU_KERNELS=native opts out).
pin_cpu_kernels()

from rampmerge.atomic import write_text_atomic  # noqa: E402
from rampmerge.config import ExperimentConfig  # noqa: E402
from rampmerge.config_io import require, to_mapping  # noqa: E402
from rampmerge.envs.sumo_env import SumoEnvConfig, SumoMergeEnv  # noqa: E402
from rampmerge.envs.workers import ParallelMergeEnv, _AutoReset  # noqa: E402
from rampmerge.rl.ppo import PPOConfig  # noqa: E402
from rampmerge.sweep.ray_cluster import check_backend  # noqa: E402

POLICY_NAME = "policy.npz"
CONFIG_NAME = "train_config.toml"


@dataclass(frozen=True)
class TrainConfig:
    """One training run on SUMO."""

    workers: int = 2
    """Env worker processes (one SUMO each); 1 runs the env in the trainer's process."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    env: SumoEnvConfig = field(default_factory=SumoEnvConfig)
    scenario: ExperimentConfig = field(default_factory=ExperimentConfig)

    def __post_init__(self) -> None:
        require(1 <= self.workers <= 64, "workers", self.workers, "1 .. 64")
        # 0 iterations would train nothing, yet the command would report progress.csv and checkpoint.pt
        require(self.ppo.iterations >= 1, "ppo.iterations", self.ppo.iterations, ">= 1")


def make_env(scenario: ExperimentConfig, env_config: SumoEnvConfig) -> SumoMergeEnv:
    return SumoMergeEnv(scenario, env_config)


def env_factory(cfg: TrainConfig, backend: str = "local", address: str | None = None) -> Any:
    """A callable building the trainer's env: a ParallelMergeEnv, the autoresetting env in-process (one local
    worker), or ``workers`` Ray actors (``backend = "ray"``, on the cluster at ``address``)."""
    if backend == "ray":
        from rampmerge.envs.ray_workers import RayMergeEnv

        return lambda: RayMergeEnv(cfg.scenario, cfg.env, cfg.workers, address)
    factory = functools.partial(make_env, cfg.scenario, cfg.env)
    if cfg.workers == 1:
        return lambda: _AutoReset(factory(), 0)
    return lambda: ParallelMergeEnv(factory, cfg.workers)


def train_from_config(
    cfg: TrainConfig,
    out_dir: Path,
    on_iteration=None,
    field: str = "--out",
    logger_field: str = "ppo.logger",
    backend: str = "local",
    address: str | None = None,
) -> Path:
    """Train (resuming from ``out_dir/checkpoint.pt`` if present) and export ``policy.npz``; returns its path.

    ``backend``: the env workers as local processes or Ray actors (on the cluster at ``address``; see
    :func:`env_factory`); the checkpoint does not depend on it, so a run may resume on the other backend.

    An unusable checkpoint in ``out_dir`` is a :class:`~rampmerge.errors.ConfigError` naming ``field`` (the
    command's ``--out``), raised before any file is written; so is ``ppo.logger = "tensorboard"`` without the
    package, naming ``logger_field``."""
    import tomli_w

    check_backend(backend, address)
    from rampmerge.rl import ppo, ppo_io
    from rampmerge.rl.cpu_kernels import warn_if_unpinned
    from rampmerge.rl.export import check_init_policy, export_actor_npz, policy_metadata
    from rampmerge.rl.policy_shape import network_for, observation_spec

    # the actor's width and action mode follow env.observation and merge.lateral_only (rampmerge.rl.policy_shape)
    network = network_for(cfg.ppo.network, cfg.scenario, cfg.env)
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, network=network))
    observation = observation_spec(cfg.scenario, cfg.env)
    rate_limit = cfg.scenario.merge.max_steer_rate_deg_per_s
    if cfg.ppo.init_policy:  # before any env starts or file is written
        check_init_policy(cfg.ppo.init_policy, network, observation)

    warn_if_unpinned()
    out_dir.mkdir(parents=True, exist_ok=True)
    policy = out_dir / POLICY_NAME

    def start() -> None:  # once the checkpoint (if any) is accepted
        ppo_io.remove_stale_temporaries(out_dir, (POLICY_NAME, CONFIG_NAME))
        write_text_atomic(out_dir / CONFIG_NAME, tomli_w.dumps(_plain(to_mapping(cfg))))

    made: list = []

    def factory():
        env = env_factory(cfg, backend, address)()
        made.append(env)
        return env

    try:
        trainer = ppo.train(
            factory,
            cfg.ppo,
            out_dir,
            resume=True,
            on_iteration=on_iteration,
            on_save=lambda t: export_actor_npz(t.actor, network, policy, observation, rate_limit),
            metadata=policy_metadata(network, observation, rate_limit),
            on_start=start,
            checkpoint_field=field,
            logger_field=logger_field,
        )
    finally:
        for env in made:
            close = getattr(env, "close", None) or getattr(getattr(env, "env", None), "close", None)
            if close is not None:
                close()
    export_actor_npz(trainer.actor, network, policy, observation, rate_limit)
    return policy


def _plain(value: Any) -> Any:
    """TOML cannot hold None: drop such keys."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    return value
