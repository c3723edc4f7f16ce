"""PPO on TorchRL for the multi-agent merge: hyperparameters, rollout, update, checkpoints, progress CSV.

Reads top to bottom: :class:`PPOConfig` -> :func:`collect` (rollout on a :class:`~rampmerge.rl.protocol.MergeEnv`)
-> :func:`~rampmerge.rl.advantage.flatten_valid` + GAE -> :meth:`PPOTrainer.update` (ClipPPOLoss over
minibatches drawn without replacement from a replay buffer, Adam) -> :meth:`PPOTrainer.save`.

The rollout comes from :func:`collect` (a plain loop over the slot protocol: the environment exposes a
variable set of agents as slots with a validity mask and lives in numpy) or, with ``collector =
"torchrl"``, from a TorchRL ``Collector`` over the public TorchRL env
(:mod:`rampmerge.rl.torchrl_env`, :mod:`rampmerge.rl.collector`), bit-identical and slightly slower;
everything after it (GAE, loss, buffer, optimiser) is TorchRL's.
"""

from __future__ import annotations

import csv
import importlib.util
import io
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.data.replay_buffers.samplers import SamplerWithoutReplacement
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import ClipPPOLoss
from torchrl.record.loggers import Logger

from rampmerge.atomic import write_bytes_atomic, write_text_atomic
from rampmerge.config_io import require
from rampmerge.errors import ConfigError
from rampmerge.rl.advantage import compute_advantages, flatten_valid, make_gae
from rampmerge.rl.collector import collect_with_collector
from rampmerge.rl.cursor import EnvCursor, Rollout
from rampmerge.rl.export import load_actor_npz, load_checkpoint
from rampmerge.rl.models import LOG_PROB_KEY, OBS_KEY, NetworkConfig, build_actor, build_critic
from rampmerge.rl.protocol import MergeEnv

log = logging.getLogger(__name__)

CHECKPOINT_NAME = "checkpoint.pt"
PROGRESS_NAME = "progress.csv"

#: ``PPOConfig.logger`` values; TensorBoard's event files go into this folder of the run.
LOGGERS = ("csv", "tensorboard")
TENSORBOARD_DIR = "tensorboard"

#: What a checkpoint must hold to resume from it (besides ``progress`` and the metadata).
CHECKPOINT_KEYS = ("actor", "critic", "optimizer", "iteration", "env_steps", "episode", "torch_rng")


@dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters. Defaults from the authors' public code unless marked as a deviation."""

    gamma: float = 0.99
    """Discount (authors: 0.99)."""
    gae_lambda: float = 0.95
    """GAE lambda. Deviation: the paper uses the discounted return minus V (lambda = 1); 0.95 lowers variance."""
    clip_epsilon: float = 0.2
    """PPO clip (authors: 0.2)."""
    frames_per_batch: int = 8000
    """Valid transitions collected per update (authors: ~8000)."""
    minibatch_size: int = 256
    """Minibatch size (authors: 256)."""
    epochs: int = 10
    """Passes over the batch per update (the paper's N updates per buffer; CleanRL's 10)."""
    lr: float = 5e-5
    """Adam learning rate for actor and critic (authors: 5e-5)."""
    lr_schedule: str = "constant"
    """``"constant"`` (authors) or ``"linear"``: lr x (1 - i / iterations) at iteration i (CleanRL's annealing;
    a deviation that lets the last iterations of a fixed budget refine rather than move the policy)."""
    max_grad_norm: float = 0.5
    """Gradient-norm clip (CleanRL's 0.5)."""
    normalize_advantage: bool = True
    """Deviation: per-minibatch advantage normalisation (not in the paper)."""
    entropy_coeff: float = 1e-3
    """Deviation: small entropy bonus (the paper has none); 0 disables it."""
    critic_coeff: float = 0.5
    """Weight of the value loss (squared error, the paper's Loss_V)."""
    reward_scale: float = 0.01
    """Deviation: rewards are multiplied by this for learning (returns of order -800 .. 150 would otherwise
    make the value loss dominate the clipped gradient); logged episode rewards stay unscaled."""
    collector: str = "slots"
    """Who runs the rollout: ``"slots"`` (:func:`collect`, our loop over the slot protocol) or ``"torchrl"``
    (a TorchRL ``Collector`` over the public env :class:`rampmerge.rl.torchrl_env.MergeTorchEnv`). Both give
    the same rollout bit for bit (tested), so the same training; the TorchRL path costs ~0.4 ms more per env
    step (``make bench``: experiments/bench/bench_train.py)."""
    logger: str = "csv"
    """Where the per-iteration progress row goes besides progress.csv (always written): ``"csv"`` (nowhere
    else) or ``"tensorboard"`` (also TorchRL's ``TensorboardLogger``, into ``OUT/tensorboard/``, one scalar per
    progress.csv column at step = iteration; needs the optional ``tensorboard`` package)."""
    iterations: int = 100
    """Updates per training run."""
    seed: int = 0
    """Root seed: torch's generator and the environment's episode seeds derive from it (see rampmerge.seeding)."""
    init_policy: str = ""
    """Fine-tuning (issue 14): start the actor from this exported policy (``.npz``, e.g. a shipped one) instead
    of random weights; "" = from scratch. Its action mode, observation set and every divisor must be this
    training's (checked before the env starts). The critic starts fresh (the file holds no critic: see
    ``critic_warmup_iterations``). A resumed run continues from its checkpoint and does not read it again."""
    critic_warmup_iterations: int = 0
    """The first iterations update the critic only (the actor's loss and entropy bonus are left out), so that a
    fresh critic learns the values of an ``init_policy`` before its advantages move the policy. 0: none."""
    network: NetworkConfig = field(default_factory=NetworkConfig)

    def __post_init__(self) -> None:
        require(0 < self.gamma <= 1, "ppo.gamma", self.gamma, "0 < gamma <= 1")
        require(0 <= self.gae_lambda <= 1, "ppo.gae_lambda", self.gae_lambda, "0 .. 1")
        require(self.clip_epsilon > 0, "ppo.clip_epsilon", self.clip_epsilon, "> 0")
        require(self.frames_per_batch >= 1, "ppo.frames_per_batch", self.frames_per_batch, ">= 1")
        require(self.minibatch_size >= 1, "ppo.minibatch_size", self.minibatch_size, ">= 1")
        require(self.epochs >= 1, "ppo.epochs", self.epochs, ">= 1")
        require(self.lr > 0, "ppo.lr", self.lr, "> 0")
        require(self.lr_schedule in ("constant", "linear"), "ppo.lr_schedule", self.lr_schedule, "constant or linear")
        require(self.entropy_coeff >= 0, "ppo.entropy_coeff", self.entropy_coeff, ">= 0")
        require(self.reward_scale > 0, "ppo.reward_scale", self.reward_scale, "> 0")
        require(self.iterations >= 0, "ppo.iterations", self.iterations, ">= 0")
        require(self.collector in ("slots", "torchrl"), "ppo.collector", self.collector, "slots or torchrl")
        require(self.logger in LOGGERS, "ppo.logger", self.logger, " or ".join(LOGGERS))
        require(
            0 <= self.critic_warmup_iterations <= max(self.iterations - 1, 0),
            "ppo.critic_warmup_iterations",
            self.critic_warmup_iterations,
            "0 .. iterations - 1 (at least one iteration must train the actor)",
        )


def env_action(action: np.ndarray) -> np.ndarray:
    """The [S, 2] (a, delta) the slot protocol takes: a lateral-only actor's [S, 1] delta gets a = 0 in front
    (the env's takeover ignores it and drives a from SUMO's CACC, ``merge.lateral_only``)."""
    if action.shape[-1] == 2:
        return action
    full = np.zeros((action.shape[0], 2))
    full[:, 1] = action[:, 0]
    return full


@torch.no_grad()
def collect(actor: torch.nn.Module, cursor: EnvCursor, frames: int) -> Rollout:
    """Run the stochastic policy until ``frames`` valid transitions are collected."""
    env = cursor.env
    keys = ("observation", "action", "sample_log_prob", "reward", "next_observation", "terminated", "truncated")
    buf: dict[str, list[np.ndarray]] = {k: [] for k in keys}
    valid_rows: list[np.ndarray] = []
    returns: list[float] = []
    outcomes: list[str] = []
    first_vehicles: list[tuple[bool, str]] = []
    n = 0
    steps = 0
    start = time.perf_counter()
    while n < frames:
        obs, valid = cursor.obs, cursor.valid
        if not valid.any():  # nothing to control in this episode state: move on
            cursor.next_episode()
            continue
        td = TensorDict({OBS_KEY: torch.as_tensor(obs, dtype=torch.float32)}, batch_size=[env.n_slots])
        with set_exploration_type(ExplorationType.RANDOM):
            td = actor(td)
        action = td["action"].numpy().astype(np.float64)
        res = env.step(env_action(action))
        steps += 1
        buf["observation"].append(obs)
        buf["action"].append(action)
        buf["sample_log_prob"].append(td[LOG_PROB_KEY].numpy())
        buf["reward"].append(np.where(valid, res.reward, 0.0))
        buf["next_observation"].append(res.next_obs)
        buf["terminated"].append(res.terminated & valid)
        buf["truncated"].append(res.truncated & valid)
        valid_rows.append(valid.copy())
        n += int(valid.sum())
        cursor.returns += np.where(valid, res.reward, 0.0)
        finished = valid & (res.terminated | res.truncated)
        for i in np.nonzero(finished)[0]:
            returns.append(float(cursor.returns[i]))
            outcomes.append(res.outcome[i] or "timeout")
            cursor.returns[i] = 0.0
            flags = res.terms[i] if res.terms else {}
            if flags.get("start_first"):
                first_vehicles.append((bool(flags.get("start_level")), outcomes[-1]))
        if res.episode_over:
            cursor.next_episode()
        else:
            cursor.obs, cursor.valid = res.obs, res.valid
    arrays = {k: np.stack(v) for k, v in buf.items()}
    wall_s = time.perf_counter() - start
    return Rollout(arrays, np.stack(valid_rows), returns, outcomes, steps, wall_s, first_vehicles)


def level_start_columns(first_vehicles: list[tuple[bool, str]]) -> dict[str, float]:
    """The level start's progress columns: the share of the iteration's finished first ramp vehicles (one per
    episode) that started level (``level_start_share``), and the collision rate of those that did
    (``level_start_collision_rate``); nan where there is none to count (an env without the flags, e.g. the
    kinematic test bed)."""
    level = [outcome for is_level, outcome in first_vehicles if is_level]
    share = len(level) / len(first_vehicles) if first_vehicles else np.nan
    collisions = level.count("collision") / len(level) if level else np.nan
    return {"level_start_share": float(share), "level_start_collision_rate": float(collisions)}


class PPOTrainer:
    """Actor, critic, GAE, ClipPPOLoss and Adam for one training run on ``env``."""

    def __init__(self, env: MergeEnv, cfg: PPOConfig, metadata: dict[str, float] | None = None) -> None:
        """``metadata``: numbers saved with every checkpoint (e.g. the observation's gap scale, which the
        exported actor must carry)."""
        self.cfg = cfg
        self.metadata = dict(metadata or {})
        torch.manual_seed(cfg.seed)  # the torch entry of rampmerge.seeding's table
        self.actor = build_actor(cfg.network)
        if cfg.init_policy:  # after build_actor, so the critic's initialisation (and torch's stream) is unchanged
            load_actor_npz(self.actor, cfg.init_policy, "ppo.init_policy")
        self.critic = build_critic(cfg.network)
        self.gae = make_gae(self.critic, cfg.gamma, cfg.gae_lambda)
        self.loss = ClipPPOLoss(
            self.actor,
            self.critic,
            clip_epsilon=cfg.clip_epsilon,
            entropy_bonus=cfg.entropy_coeff > 0,
            entropy_coeff=cfg.entropy_coeff,
            critic_coeff=cfg.critic_coeff,
            loss_critic_type="l2",
            normalize_advantage=cfg.normalize_advantage,
        )
        self.loss.set_keys(
            advantage="advantage",
            value_target="value_target",
            value="state_value",
            sample_log_prob=LOG_PROB_KEY,
            action="action",
            reward="reward",
            done="done",
            terminated="terminated",
        )
        self.optim = torch.optim.Adam(self.loss.parameters(), lr=cfg.lr)
        self.iteration = 0
        self.env_steps = 0
        self.progress: list[dict[str, float]] = []
        """The progress row of every iteration so far; saved in the checkpoint (progress.csv is written from it)."""
        self.cursor = EnvCursor(env, cfg.seed)

    def learning_rate(self) -> float:
        """The learning rate of the next update (see ``PPOConfig.lr_schedule``)."""
        cfg = self.cfg
        if cfg.lr_schedule == "constant" or cfg.iterations == 0:
            return cfg.lr
        return cfg.lr * max(1.0 - self.iteration / cfg.iterations, 0.0)

    # -- one iteration -----------------------------------------------------------------------------------
    def update(self, flat: TensorDict) -> dict[str, float]:
        """Epochs of minibatch ClipPPOLoss steps on a flat batch that already carries advantages."""
        cfg = self.cfg
        n = flat.batch_size[0]
        buffer = ReplayBuffer(
            storage=LazyTensorStorage(n),
            sampler=SamplerWithoutReplacement(),
            batch_size=min(cfg.minibatch_size, n),
        )
        buffer.extend(flat.exclude("slot", "step"))
        critic_only = self.iteration < cfg.critic_warmup_iterations
        stats: dict[str, list[float]] = {}
        for _ in range(cfg.epochs):
            for _ in range(max(n // cfg.minibatch_size, 1)):
                batch = buffer.sample()
                out = self.loss(batch)
                total = out["loss_critic"] if critic_only else out["loss_objective"] + out["loss_critic"]
                if "loss_entropy" in out.keys(include_nested=False) and not critic_only:
                    total = total + out["loss_entropy"]
                self.optim.zero_grad()
                total.backward()
                torch.nn.utils.clip_grad_norm_(self.loss.parameters(), cfg.max_grad_norm)
                self.optim.step()
                for key in ("loss_objective", "loss_critic", "entropy", "kl_approx", "clip_fraction"):
                    if key in out.keys(include_nested=False):
                        stats.setdefault(key, []).append(float(out[key].detach()))
        with torch.no_grad():
            target = flat["value_target"].squeeze(-1)
            value = self.critic(flat.select(OBS_KEY).clone())["state_value"].squeeze(-1)
            ev = 1.0 - torch.var(target - value) / (torch.var(target) + 1e-8)
        return {
            "policy_loss": float(np.mean(stats.get("loss_objective", [np.nan]))),
            "value_loss": float(np.mean(stats.get("loss_critic", [np.nan]))),
            "entropy": float(np.mean(stats.get("entropy", [np.nan]))),
            "approx_kl": float(np.mean(stats.get("kl_approx", [np.nan]))),
            "clip_fraction": float(np.mean(stats.get("clip_fraction", [np.nan]))),
            "explained_variance": float(ev),
        }

    def iterate(self) -> dict[str, float]:
        """Collect, compute per-agent GAE on the valid entries, update; the iteration's metrics."""
        start = time.perf_counter()
        for group in self.optim.param_groups:
            group["lr"] = self.learning_rate()
        if self.cfg.collector == "torchrl":
            rollout = collect_with_collector(self.actor, self.cursor, self.cfg.frames_per_batch, self.cfg.network)
        else:
            rollout = collect(self.actor, self.cursor, self.cfg.frames_per_batch)
        arrays = dict(rollout.arrays, reward=rollout.arrays["reward"] * self.cfg.reward_scale)
        flat = compute_advantages(flatten_valid(arrays, rollout.valid), self.gae)
        metrics = self.update(flat)
        self.iteration += 1
        n = int(flat.batch_size[0])
        self.env_steps += n
        outcomes = rollout.outcomes
        count = max(len(outcomes), 1)
        row = {
            "iteration": float(self.iteration),
            "env_steps": float(self.env_steps),
            "transitions": float(n),
            "episodes": float(len(outcomes)),
            "mean_episode_reward": float(np.mean(rollout.episode_returns)) if rollout.episode_returns else np.nan,
            "success_rate": outcomes.count("success") / count,
            "collision_rate": outcomes.count("collision") / count,
            "road_edge_rate": outcomes.count("road_edge") / count,
            "timeout_rate": outcomes.count("timeout") / count,
            **level_start_columns(rollout.first_vehicles),
            "env_steps_per_s": rollout.env_steps / max(rollout.wall_s, 1e-9),
            "lr": self.optim.param_groups[0]["lr"],
            **metrics,
            "wall_s": time.perf_counter() - start,
        }
        log.info("iteration %d: %s", self.iteration, row)
        self.progress.append(row)
        return row

    # -- checkpoints ---------------------------------------------------------------------------------------
    def state_dict(self) -> dict[str, object]:
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optim.state_dict(),
            "iteration": self.iteration,
            "env_steps": self.env_steps,
            "episode": self.cursor.episode,
            "torch_rng": torch.get_rng_state(),
            "progress": [dict(row) for row in self.progress],
            **self.metadata,
        }

    def save(self, path: str | Path) -> None:
        """Write the checkpoint atomically: a kill at any instant leaves the previous checkpoint or this one,
        never a truncated file (``torch.save`` to a path writes in place)."""
        buffer = io.BytesIO()
        torch.save(self.state_dict(), buffer)
        write_bytes_atomic(Path(path), buffer.getvalue())

    def load(self, path: str | Path, field: str = "checkpoint") -> bool:
        """Resume: weights, optimiser, counters, progress rows and torch's generator (episodes restart at the
        saved counter). A missing, truncated or foreign file is a :class:`ConfigError` naming ``field``."""
        return self.load_state(load_checkpoint(path, field), path, field)

    def load_state(self, state: dict[str, object], path: str | Path, field: str = "checkpoint") -> bool:
        """Resume from a loaded checkpoint; one that does not fit this config is a :class:`ConfigError`.

        Returns whether the checkpoint carried its progress rows (one written before they were saved in it
        does not: :func:`train` then reads them from progress.csv)."""
        missing = [key for key in CHECKPOINT_KEYS if key not in state]
        if missing:
            allowed = f"a checkpoint.pt written by rampmerge train (it has no {', '.join(missing)})"
            raise ConfigError(field, str(path), allowed)
        try:
            self.actor.load_state_dict(state["actor"])
            self.critic.load_state_dict(state["critic"])
            self.optim.load_state_dict(state["optimizer"])
            iteration = int(state["iteration"])
            env_steps = int(state["env_steps"])
            episode = int(state["episode"])
            torch.set_rng_state(state["torch_rng"])
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            reason = " ".join(str(exc).split())[:160]
            raise ConfigError(field, str(path), f"a checkpoint of this config's networks ({reason})") from None
        rows = state.get("progress")
        if rows is not None and not (
            isinstance(rows, list) and len(rows) <= iteration and all(isinstance(r, dict) for r in rows)
        ):
            allowed = f"a checkpoint whose progress holds a row per iteration ({iteration})"
            raise ConfigError(field, str(path), allowed)
        self.iteration = iteration
        self.env_steps = env_steps
        self.progress = [] if rows is None else [dict(r) for r in rows]
        self.cursor.episode = episode
        self.cursor.next_episode()
        return rows is not None


def progress_csv_text(rows: list[dict[str, float]]) -> str:
    """progress.csv of ``rows``: a header of the first row's keys, then one line per row (the csv module's
    ``\\r\\n`` line ends, as the file has always had)."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]))
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def read_progress_rows(path: Path, up_to_iteration: int, field: str) -> list[dict[str, float]]:
    """The rows of a progress.csv up to ``up_to_iteration``, for a checkpoint written before checkpoints carried
    their rows (the file was appended before the checkpoint was saved, so a kill in between left an extra row)."""
    if not path.is_file():
        return []
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = [{key: float(value) for key, value in row.items()} for row in csv.DictReader(fh)]
        kept = [row for row in rows if row["iteration"] <= up_to_iteration]
    except (OSError, UnicodeDecodeError, csv.Error, KeyError, TypeError, ValueError):
        raise ConfigError(field, str(path), "a progress.csv written by rampmerge train") from None
    return kept


def remove_stale_temporaries(folder: Path, names: tuple[str, ...]) -> None:
    """Remove what a killed atomic write of ``names`` left in ``folder`` (rampmerge.atomic's ``.NAME.*.tmp``)."""
    for name in names:
        for stale in folder.glob(f".{name}.*.tmp"):
            stale.unlink(missing_ok=True)


def tensorboard_available() -> bool:
    """Whether the optional ``tensorboard`` package (TorchRL's TensorboardLogger writes through it) is installed."""
    return importlib.util.find_spec("tensorboard") is not None


def check_logger(kind: str, field: str = "ppo.logger") -> None:
    """``"tensorboard"`` without the package installed is a :class:`ConfigError` naming ``field`` (callers check
    before they write anything)."""
    if kind != "csv" and not tensorboard_available():
        raise ConfigError(field, kind, "csv (tensorboard is not installed: pip install 'rampmerge[rl]')")


def make_logger(kind: str, out_dir: Path, field: str = "ppo.logger") -> Logger | None:
    """TorchRL's logger of ``kind`` writing into ``out_dir`` (None for ``"csv"``: progress.csv is written anyway);
    :func:`check_logger` first."""
    check_logger(kind, field)
    if kind == "csv":
        return None
    from torchrl.record.loggers import TensorboardLogger

    return TensorboardLogger(exp_name=TENSORBOARD_DIR, log_dir=str(out_dir))


def log_row(logger: Logger | None, row: dict[str, float]) -> None:
    """Every column of the progress row as a scalar at step = iteration (flushed: a kill keeps it)."""
    if logger is None:
        return
    step = int(row["iteration"])
    for name, value in row.items():
        logger.log_scalar(name, float(value), step=step)
    logger.experiment.flush()


def train(
    env_factory: Callable[[], MergeEnv],
    cfg: PPOConfig,
    out_dir: str | Path,
    resume: bool = True,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    on_save: Callable[[PPOTrainer], None] | None = None,
    metadata: dict[str, float] | None = None,
    on_start: Callable[[], None] | None = None,
    checkpoint_field: str = "checkpoint",
    logger_field: str = "ppo.logger",
) -> PPOTrainer:
    """Train for ``cfg.iterations`` updates, saving ``checkpoint.pt`` and ``progress.csv`` after each.

    With ``resume`` and an existing checkpoint in ``out_dir``, continues from it. ``on_iteration`` receives each
    row (the CLI drives its progress bar from it); ``on_save`` receives the trainer after each checkpoint (e.g.
    to export the actor); ``metadata`` is saved in every checkpoint; ``on_start`` is called once the checkpoint
    (if any) has been accepted, before the first iteration. An unusable checkpoint is a :class:`ConfigError`
    naming ``checkpoint_field``, raised before anything is written; so is ``cfg.logger = "tensorboard"``
    without the package (naming ``logger_field``). With it, each iteration's row also goes to TensorBoard
    (:func:`log_row`), after progress.csv.

    Kill safety: the checkpoint is the commit point and carries every progress row. Each iteration writes it
    atomically, then progress.csv atomically from its rows, then calls ``on_save``. A kill at any instant
    leaves the previous checkpoint or the new one, each complete, and a progress.csv of the checkpoint's rows
    or of all but its last; a resumed run rewrites progress.csv from the checkpoint before it goes on.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / CHECKPOINT_NAME
    progress = out / PROGRESS_NAME
    # the file is read before the environment starts, so a bad one is refused at once
    state = load_checkpoint(ckpt, checkpoint_field) if resume and ckpt.is_file() else None
    check_logger(cfg.logger, logger_field)  # before the env starts
    trainer = PPOTrainer(env_factory(), cfg, metadata)
    if state is not None:
        if not trainer.load_state(state, ckpt, checkpoint_field):  # from before checkpoints carried their rows
            trainer.progress = read_progress_rows(progress, trainer.iteration, checkpoint_field)
        log.info("resumed from %s at iteration %d", ckpt, trainer.iteration)
    remove_stale_temporaries(out, (CHECKPOINT_NAME, PROGRESS_NAME))
    if on_start is not None:
        on_start()
    if trainer.progress:  # the rows of the accepted checkpoint, whatever a kill left in the file
        write_text_atomic(progress, progress_csv_text(trainer.progress))
    logger = make_logger(cfg.logger, out, logger_field) if trainer.iteration < cfg.iterations else None
    try:
        while trainer.iteration < cfg.iterations:
            row = trainer.iterate()
            trainer.save(ckpt)
            write_text_atomic(progress, progress_csv_text(trainer.progress))
            log_row(logger, row)
            if on_save is not None:
                on_save(trainer)
            if on_iteration is not None:
                on_iteration(row)
    finally:
        if logger is not None:
            logger.experiment.close()
    return trainer
