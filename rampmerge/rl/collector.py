"""The slot protocol as a TorchRL env, so that a TorchRL collector can produce the PPO rollout.

:class:`SlotEnv` wraps a :class:`~rampmerge.rl.cursor.EnvCursor` (the env plus its episode stream) as an
:class:`~torchrl.envs.EnvBase` whose batch is the agent slots; :func:`collect_with_collector` drives it with
a :class:`~torchrl.collectors.Collector` (TorchRL 0.15's name for the former ``SyncDataCollector``) and
returns the same :class:`~rampmerge.rl.cursor.Rollout` as :func:`~rampmerge.rl.ppo.collect`, bit for bit.

Why the design is as it is:

* The protocol splits a step into the acting vehicle's transition (``next_obs``) and the next decision's
  input (``obs``, ``valid``). They differ not only in refilled slots: a vehicle that keeps driving sees its
  neighbours change when another one spawns or finishes (``next_obs`` is observed among the acting
  vehicles, ``obs`` among the active ones). So a partial ``_reset`` of the finished slots cannot supply the
  next decision input: every slot needs it. ``("next", "observation")`` keeps ``next_obs`` (TorchRL's
  meaning: the transition's next state, what GAE bootstraps from), and :meth:`SlotEnv._post_step_mdp_hooks`
  (the hook EnvBase runs after ``step_mdp`` in ``step_and_maybe_reset``, i.e. in collectors and in
  ``rollout``) overwrites the root ``observation``/``valid`` with the cursor's decision input. ``_reset``
  returns the same decision input, so TorchRL's partial reset of finished slots only clears their ``done``.
  ``_step`` refuses a root input that is not the cursor's (a caller that bypassed the hook).
* ``done`` is set exactly where a valid slot's vehicle finished; invalid slots are padding (``valid`` False)
  and stay not-done. ``("next", "valid")`` is the transition's ``valid`` (whether ``next_obs`` belongs to a
  vehicle), not the next decision's.
* :func:`~rampmerge.rl.ppo.collect` stores the env's float64 arrays, so bit parity needs them:
  ``observation_f64`` rides next to the actor's float32 ``observation`` and the reward spec is float64.
  ``outcome`` (index into :data:`~rampmerge.rl.protocol.OUTCOMES`, -1 for none) and ``vehicle_return`` (the
  finished vehicle's unscaled return) are next-only information; at the root they are cleared.
* Episode stream: ``_step`` moves to the next episode at ``episode_over``, as ``collect`` does. ``collect``
  skips an episode state with no valid slot lazily (only when it needs another frame), and the actor must
  not be sampled on such a state (it would draw from torch's generator). A full ``reset`` (no ``_reset``
  mask: the collector's construction, ``Collector.reset()``) does that skip; :func:`collect_with_collector`
  calls ``Collector.reset()`` when the cursor has no valid slot and more frames are needed. With one env step
  per batch (``frames_per_batch = n_slots``) the collector never steps beyond the batch that completes the
  frame count, so the cursor is left where ``collect`` leaves it and the next call continues identically.
  Stepping a state with no valid slot is refused (so a plain ``env.rollout()`` stops there with an error);
  ``Collector.reset()`` gives every slot a new ``traj_id`` (all are empty then). Only ``wall_s`` differs.
"""

from __future__ import annotations

import time

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.collectors import Collector
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase
from torchrl.envs.utils import ExplorationType

from rampmerge.rl.cursor import EnvCursor, Rollout
from rampmerge.rl.models import ACTION_KEY, LOG_PROB_KEY, OBS_KEY, NetworkConfig
from rampmerge.rl.protocol import OUTCOMES

#: The env's float64 observation (``observation`` is its float32 cast, the actor's input).
OBS_F64_KEY = "observation_f64"
VALID_KEY = "valid"
#: Index into OUTCOMES of a vehicle that finished in the step, -1 elsewhere (next-only).
OUTCOME_KEY = "outcome"
#: Unscaled return of a vehicle that finished in the step, 0 elsewhere (next-only).
RETURN_KEY = "vehicle_return"
_NO_OUTCOME = -1


class SlotEnv(EnvBase):
    """An :class:`EnvCursor` as a TorchRL env with batch ``[n_slots]`` (see the module docstring)."""

    def __init__(self, cursor: EnvCursor, network: NetworkConfig | None = None) -> None:
        """``network``: the actor's configuration, whose action bounds (m/s^2, rad) the action spec carries."""
        s = cursor.env.n_slots
        super().__init__(device="cpu", batch_size=torch.Size([s]))
        self.cursor = cursor
        net = network or NetworkConfig()
        d = cursor.env.obs_dim
        self.observation_spec = Composite(
            {
                OBS_KEY: Unbounded(shape=(s, d), dtype=torch.float32),
                OBS_F64_KEY: Unbounded(shape=(s, d), dtype=torch.float64),
                VALID_KEY: Categorical(2, shape=(s,), dtype=torch.bool),
                OUTCOME_KEY: Unbounded(shape=(s,), dtype=torch.int64),
                RETURN_KEY: Unbounded(shape=(s,), dtype=torch.float64),
            },
            shape=(s,),
        )
        low = torch.tensor(net.action_low, dtype=torch.float32).expand(s, 2)
        high = torch.tensor(net.action_high, dtype=torch.float32).expand(s, 2)
        self.action_spec = Bounded(low=low, high=high, shape=(s, 2), dtype=torch.float32)
        self.reward_spec = Unbounded(shape=(s, 1), dtype=torch.float64)
        self.done_spec = Composite(
            {k: Categorical(2, shape=(s, 1), dtype=torch.bool) for k in ("done", "terminated", "truncated")},
            shape=(s,),
        )

    # -- the decision input --------------------------------------------------------------------------------
    def _decision(self) -> dict[str, torch.Tensor]:
        """The cursor's next decision input (copied: the env may reuse its arrays)."""
        cur = self.cursor
        s = cur.env.n_slots
        return {
            OBS_KEY: torch.tensor(cur.obs, dtype=torch.float32),
            OBS_F64_KEY: torch.tensor(cur.obs, dtype=torch.float64),
            VALID_KEY: torch.tensor(cur.valid, dtype=torch.bool),
            OUTCOME_KEY: torch.full((s,), _NO_OUTCOME, dtype=torch.int64),
            RETURN_KEY: torch.zeros(s, dtype=torch.float64),
        }

    def _reset(self, tensordict: TensorDictBase | None, **kwargs: object) -> TensorDictBase:
        cur = self.cursor
        if tensordict is None or tensordict.get("_reset", None) is None:
            # A fresh start of collection: skip states with nothing to control, as collect() does before
            # it acts. A partial reset (finished slots mid-rollout) must not skip: collect() skips lazily.
            while not cur.valid.any():
                cur.next_episode()
        s = cur.env.n_slots
        not_done = {k: torch.zeros(s, 1, dtype=torch.bool) for k in ("done", "terminated", "truncated")}
        return TensorDict({**self._decision(), **not_done}, batch_size=self.batch_size)

    def _post_step_mdp_hooks(
        self, tensordict: TensorDictBase, tensordict_: TensorDictBase
    ) -> tuple[TensorDictBase, TensorDictBase]:
        # step_mdp promoted ("next", ...) (the acting vehicles' next_obs) to the root; the next decision
        # reads the cursor's obs/valid instead (new vehicles, changed neighbours). set() replaces the
        # entries, so the stored ("next", "observation") is untouched.
        for key, value in self._decision().items():
            tensordict_.set(key, value)
        return tensordict, tensordict_

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        cur = self.cursor
        obs, valid = cur.obs, cur.valid
        if not valid.any():
            raise RuntimeError("SlotEnv stepped with no valid slot: a full reset() skips such states first")
        if not np.array_equal(tensordict.get(OBS_F64_KEY).numpy(), obs):
            raise RuntimeError(
                "SlotEnv stepped from a stale decision input: drive it with step_and_maybe_reset "
                "(collectors, rollout), which runs _post_step_mdp_hooks"
            )
        action = tensordict.get(ACTION_KEY).detach().cpu().numpy().astype(np.float64)
        res = cur.env.step(action)
        reward = np.where(valid, res.reward, 0.0)
        terminated = res.terminated & valid
        truncated = res.truncated & valid
        finished = terminated | truncated
        cur.returns += reward
        outcome = np.full(cur.env.n_slots, _NO_OUTCOME, dtype=np.int64)
        for i in np.nonzero(finished)[0]:
            outcome[i] = OUTCOMES.index(res.outcome[i] or "timeout")
        vehicle_return = np.where(finished, cur.returns, 0.0)
        cur.returns[finished] = 0.0
        if res.episode_over:
            cur.next_episode()
        else:
            cur.obs, cur.valid = res.obs, res.valid

        def col(a: np.ndarray) -> torch.Tensor:
            return torch.tensor(a)[:, None]

        return TensorDict(
            {
                OBS_KEY: torch.tensor(res.next_obs, dtype=torch.float32),
                OBS_F64_KEY: torch.tensor(res.next_obs, dtype=torch.float64),
                VALID_KEY: torch.tensor(valid, dtype=torch.bool),
                OUTCOME_KEY: torch.tensor(outcome),
                RETURN_KEY: torch.tensor(vehicle_return, dtype=torch.float64),
                "reward": col(reward.astype(np.float64)),
                "terminated": col(terminated),
                "truncated": col(truncated),
                "done": col(finished),
            },
            batch_size=self.batch_size,
        )

    def _set_seed(self, seed: int | None) -> None:
        raise NotImplementedError("SlotEnv's episode seeds come from its cursor (root seed, episode counter)")


def run_collector(
    actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig | None = None
) -> TensorDictBase:
    """The collector's batches until ``frames`` valid transitions, concatenated: a TensorDict [S, T]."""
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    env = SlotEnv(cursor, network)
    # use_buffers=False: with preallocated buffers the collector calls the policy once at construction (to
    # find its output keys, outside the exploration context); collect() evaluates it only when it acts.
    collector = Collector(
        env,
        actor,
        frames_per_batch=env.batch_size.numel(),  # one env step per batch: no step beyond the last needed
        total_frames=-1,
        exploration_type=ExplorationType.RANDOM,
        use_buffers=False,
        auto_register_policy_transforms=False,
    )
    batches: list[TensorDictBase] = []
    n = 0
    try:
        it = iter(collector)
        while n < frames:
            batch = next(it)
            batches.append(batch)
            n += int(batch.get(VALID_KEY).sum())
            if n < frames and not cursor.valid.any():
                collector.reset()  # SlotEnv's full reset skips to an episode state with a valid slot
    finally:
        collector.shutdown()
    return torch.cat(batches, dim=-1)


def rollout_from_data(data: TensorDictBase, wall_s: float = 0.0) -> Rollout:
    """A collector TensorDict [S, T] as the slot-major :class:`Rollout` ([T, S, ...]) that ``collect`` builds."""

    def tm(key: str | tuple[str, str]) -> np.ndarray:
        a = data.get(key).numpy()
        if a.ndim == 3 and a.shape[-1] == 1:  # reward/done entries carry a trailing 1
            a = a[..., 0]
        return np.ascontiguousarray(np.swapaxes(a, 0, 1))

    arrays = {
        "observation": tm(OBS_F64_KEY),
        "action": tm(ACTION_KEY).astype(np.float64),
        "sample_log_prob": tm(LOG_PROB_KEY),
        "reward": tm(("next", "reward")),
        "next_observation": tm(("next", OBS_F64_KEY)),
        "terminated": tm(("next", "terminated")),
        "truncated": tm(("next", "truncated")),
    }
    outcome = tm(("next", OUTCOME_KEY))
    returns = tm(("next", RETURN_KEY))
    t_idx, s_idx = np.nonzero(outcome >= 0)  # time-major, slot order within a step: collect()'s order
    return Rollout(
        arrays=arrays,
        valid=tm(VALID_KEY),
        episode_returns=[float(returns[t, s]) for t, s in zip(t_idx, s_idx, strict=True)],
        outcomes=[OUTCOMES[outcome[t, s]] for t, s in zip(t_idx, s_idx, strict=True)],
        env_steps=int(data.shape[-1]),
        wall_s=wall_s,
    )


def collect_with_collector(
    actor: torch.nn.Module, cursor: EnvCursor, frames: int, network: NetworkConfig | None = None
) -> Rollout:
    """:func:`~rampmerge.rl.ppo.collect` through a TorchRL collector: the same Rollout and cursor state."""
    start = time.perf_counter()
    data = run_collector(actor, cursor, frames, network)
    return rollout_from_data(data, time.perf_counter() - start)
