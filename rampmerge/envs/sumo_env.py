"""The SUMO-backed merge environment: :class:`rampmerge.envs.protocol.SlotEnv` on top of the traffic loop.

Numpy and the loop only (no torch): one :class:`rampmerge.sim.loop.Episode` per ``reset(seed)``, the paper's
scenario (``ExperimentConfig``) with ``merge.controller = "rl"`` and ``merge.on_violation = "remove"``
forced. Every ramp vehicle taken over at P is an agent and gets the lowest free slot (when all
``n_slots`` are busy it falls back to CACC-TP for its whole merge; with the default 8 slots and the paper's
densities, at most 7 ramp vehicles exist, so this never happens). Observations come from the loop's
belief provider: ground truth with the default ``beliefs.mode = "perfect"`` (training, as in the paper).

Per decision step: ``actuate`` with the slots' actions, then ``advance`` (SUMO step, Hard-C, handback).
A vehicle ends with

* ``success`` (terminated, r2): its rear axle reached O without a violation;
* ``collision`` / ``road_edge`` (terminated, r1): a Hard-C violation; the loop removes it from SUMO;
* ``timeout`` (truncated, r3): ``vehicle_timeout_s`` under RL control, or the episode's end; the vehicle is
  removed from SUMO.

Steps with no agent in any slot are simulated without a decision. The episode is over at
``sim.duration_s`` or, with ``end_when_merged``, once every ramp vehicle has finished.

``env.belief_mixture`` trains on V2X beliefs: each episode runs under one belief condition drawn from it
(:mod:`rampmerge.envs.belief_mixture`); without it, under the scenario's ``beliefs``.

``env.observation`` picks the observation set ("paper" or "extended", :mod:`rampmerge.control.mdp`);
``env.level_start_share`` is the share of episodes whose platoon start is rewritten so that a main-road
vehicle reaches P level with the first ramp vehicle (:mod:`rampmerge.envs.level_start`). The first ramp
vehicle's last transition carries two flags in its ``terms`` (no reward terms, not in ``total``):
``start_first`` = 1 and ``start_level`` = 1 if a main-road vehicle was within 5 m of it in x at its takeover
(measured, whether the start was rewritten or not), else 0; the trainer logs their share per iteration.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rampmerge import detmath
from rampmerge.config import ExperimentConfig, MergeConfig
from rampmerge.config_io import require
from rampmerge.control import mdp, reward
from rampmerge.control.takeover import MergeControl, MergeVehicle
from rampmerge.envs.belief_mixture import condition_config, draw_condition, parse_condition
from rampmerge.envs.level_start import START_OFFSET_M, level_at_takeover, level_start_specs
from rampmerge.envs.protocol import StepResult
from rampmerge.nets.frame import load_frame
from rampmerge.nets.geometry import MAIN_ADJUST, RAMP
from rampmerge.seeding import level_start_rng, split_seed
from rampmerge.sim.loop import Episode, draw_traffic, resolve_net
from rampmerge.sim.wiring import make_takeover

#: Flags in a first ramp vehicle's last ``terms`` (not reward terms): it was the first, it started level.
START_FIRST, START_LEVEL = "start_first", "start_level"


@dataclass(frozen=True)
class SumoEnvConfig:
    """The RL view of the SUMO scenario."""

    n_slots: int = 8
    """Agent slots (the most RL vehicles at once)."""
    vehicle_timeout_s: float = 30.0
    """A vehicle still under RL control after this long is truncated and removed (s)."""
    end_when_merged: bool = True
    """End the episode once every ramp vehicle has finished (saves simulating main-road traffic alone)."""
    observation_gap_scale_m: float = mdp.ObservationConfig.gap_scale_m
    """dx divisor of the observation (m); exported with the policy so the loop normalises the same way."""
    observation: mdp.ObservationSet = "paper"
    """Observation set: "paper" (the paper's 9 entries) or "extended" (26: the neighbours' lateral offset,
    lateral speed and lane, and a second neighbour ahead and behind; :mod:`rampmerge.control.mdp`)."""
    level_start_share: float = 0.0
    """Share of episodes (0 .. 1) whose start is rewritten so that main.0 reaches P level with ramp.0, within
    +-5 m at the takeover (:mod:`rampmerge.envs.level_start`); platoon starts only. 0: the paper's start, unchanged."""
    belief_mixture: tuple[str, ...] = ()
    """Training on V2X beliefs: belief conditions ("perfect" or "<scheme>/<interferers>", e.g.
    "enhanced/20"; :mod:`rampmerge.envs.belief_mixture`), one drawn uniformly per episode from its own seeded
    stream. Empty: every episode under the scenario's ``beliefs`` and ``v2x``."""
    reward: reward.RewardConfig = field(default_factory=reward.RewardConfig)

    def __post_init__(self) -> None:
        for text in self.belief_mixture:
            parse_condition(text)
        require(self.n_slots >= 1, "env.n_slots", self.n_slots, ">= 1")
        require(self.vehicle_timeout_s > 0, "env.vehicle_timeout_s", self.vehicle_timeout_s, "> 0")
        require(self.observation_gap_scale_m > 0, "env.observation_gap_scale_m", self.observation_gap_scale_m, "> 0")
        require(
            self.observation in mdp.OBSERVATION_TYPES,
            "env.observation",
            self.observation,
            " or ".join(mdp.observation_sets()),
        )
        require(0.0 <= self.level_start_share <= 1.0, "env.level_start_share", self.level_start_share, "0 .. 1")

    def observation_config(self, scenario: ExperimentConfig) -> mdp.ObservationConfig:
        """The observation the env builds for ``scenario`` (its set and divisors; exported with the policy)."""
        return mdp.ObservationConfig(
            wheelbase_m=scenario.merge.wheelbase_m,
            gap_scale_m=self.observation_gap_scale_m,
            geometry=scenario.geometry,
            observation_set=self.observation,
        )


def training_scenario(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` with RL takeover and removal on violation (the policy comes from the trainer)."""
    merge = dataclasses.replace(config.merge, controller="rl", policy=config.merge.policy or "(trainer)")
    merge = dataclasses.replace(merge, on_violation="remove")
    return dataclasses.replace(config, merge=merge)


def _comfort_rates(mv: MergeVehicle, step_s: float) -> dict[str, float]:
    """The step's lateral jerk and steering rate of a vehicle (0 at its first step) and its yaw rate over the
    step just driven (the heading before it is ``prev_heading_rad``), for the comfort terms."""
    yaw_rate = (float(mv.state.heading_rad[0]) - mv.prev_heading_rad) / step_s
    if len(mv.steers) < 2:
        return {"lateral_jerk_mps3": 0.0, "steer_rate_rad_per_s": 0.0, "yaw_rate_radps": yaw_rate}
    return {
        "lateral_jerk_mps3": (mv.lateral_accels[-1] - mv.lateral_accels[-2]) / step_s,
        "steer_rate_rad_per_s": (mv.steers[-1] - mv.steers[-2]) / step_s,
        "yaw_rate_radps": yaw_rate,
    }


class SumoMergeEnv:
    """SUMO merge environment with ``n_slots`` agent slots (see the module docstring)."""

    obs_dim = mdp.OBS_DIM

    def __init__(self, config: ExperimentConfig | None = None, env_config: SumoEnvConfig | None = None) -> None:
        self.config = training_scenario(config or ExperimentConfig())
        self.env_config = env_config or SumoEnvConfig()
        self.n_slots = self.env_config.n_slots
        self._net = resolve_net(self.config)
        self._observation = self.env_config.observation_config(self.config)
        self.obs_dim = self._observation.dim
        self._first_id = ""
        self._first_level = False
        self._frame = None
        self._conditions = tuple(parse_condition(text) for text in self.env_config.belief_mixture)
        self.condition = ""
        """The belief condition of the running episode ("" without a mixture)."""
        g, m = self.config.geometry, self.config.merge
        self._geo = g  # the reward reads L_m, L_a and R_w from the scenario's one ramp description
        steer = np.radians(m.max_steer_deg)
        v = self.config.vehicle
        self._limits = reward.ActionLimits(-v.decel_mps2, v.accel_mps2, -steer, steer)
        self._episode: Episode | None = None
        self._slots: list[MergeVehicle | None] = [None] * self.n_slots
        self._pending: list[str] = []
        self.env_steps = 0
        self.sim_steps = 0

    @property
    def merge(self) -> MergeConfig:
        return self.config.merge

    @property
    def episode(self) -> Episode | None:
        """The running episode, for rendering and inspection only (observations never read its truth)."""
        return self._episode

    def slot_vehicle_ids(self) -> tuple[str, ...]:
        """The vehicle id in each slot ("" for an empty slot), as of the last ``reset`` or ``step``."""
        return tuple("" if mv is None else mv.vehicle_id for mv in self._slots)

    # -- slots ---------------------------------------------------------------------------------------------
    def _takeover(self) -> MergeControl:
        """The episode's takeover: the trainer supplies the actions, and a vehicle gets RL only if a slot is free."""
        takeover = make_takeover(self.config, load_policy=False, admit_rl=self._claim_slot)
        takeover.use_observation(self._observation)
        return takeover

    def _claim_slot(self, vehicle_id: str) -> bool:
        taken = sum(s is not None for s in self._slots) + len(self._pending)
        if taken >= self.n_slots:
            return False
        self._pending.append(vehicle_id)
        return True

    def _fill_slots(self) -> None:
        ep = self._episode
        tk = ep.referee
        for vid in self._pending:
            if vid in tk.active:
                self._slots[self._slots.index(None)] = tk.active[vid]
                if not self._first_id:
                    self._first_id = vid
                    ego = ep.truth.get(vid)
                    main_x = [s.x_m for v, s in ep.truth.items() if ep.origin_of.get(v) == "main"]
                    self._first_level = ego is not None and level_at_takeover(ego.x_m, np.array(main_x))
        self._pending = []

    def _specs(self, seed: int, episode_seeds) -> list | None:
        """The episode's traffic: the seeded draw, rewritten to a level start for ``level_start_share`` of the
        episodes (platoon starts only; None leaves the draw to the loop)."""
        share = self.env_config.level_start_share
        if share <= 0.0 or self.config.traffic.mode != "platoon":
            return None
        rng = level_start_rng(seed)
        if rng.random() >= share:
            return None
        if self._frame is None:
            self._frame = load_frame(self._net)
        frame = self._frame
        specs = draw_traffic(self.config, episode_seeds, frame)
        lengths = {"main": frame.first_lane_length_m(MAIN_ADJUST), "ramp": frame.first_lane_length_m(RAMP)}
        offset = float(rng.uniform(-START_OFFSET_M, START_OFFSET_M))
        g = self.config.geometry
        return level_start_specs(specs, offset, lengths, g.adjusting_length_m, self.config.traffic, self.config.vehicle)

    def _valid(self) -> NDArray[np.bool_]:
        return np.array([s is not None for s in self._slots])

    def _observe_all(self) -> NDArray[np.float64]:
        obs = np.zeros((self.n_slots, self.obs_dim))
        ep = self._episode
        for i, mv in enumerate(self._slots):
            if mv is not None:
                obs[i] = ep.takeover.observe(mv, ep.merge_beliefs(ep.provider.beliefs_of(mv.vehicle_id)))[0]
        return obs

    def _ramp_done(self) -> bool:
        ep = self._episode
        n_ramp = sum(s.origin == "ramp" for s in ep.specs) - ep.result.not_inserted
        return len(ep.referee.outcomes) >= n_ramp

    def _episode_over(self) -> bool:
        ep = self._episode
        return ep.over or (self.env_config.end_when_merged and self._ramp_done())

    def _advance(self) -> None:
        self._episode.advance()
        self.sim_steps += 1
        self._fill_slots()

    def _skip_to_decision(self) -> None:
        """Simulate steps without a decision until some slot holds a vehicle or the episode is over."""
        while not self._valid().any() and not self._episode_over():
            self._episode.actuate({})
            self._advance()

    # -- protocol ------------------------------------------------------------------------------------------
    def close(self) -> None:
        if self._episode is not None:
            self._episode.__exit__(None, None, None)
            self._episode = None

    def reset(self, seed: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        self.close()
        self._slots = [None] * self.n_slots
        self._pending = []
        self._first_id, self._first_level = "", False
        seeds = split_seed(seed)
        config = self.config
        if self._conditions:  # the draw has its own stream: the traffic and level start stay as without it
            condition = draw_condition(self._conditions, seed)
            config, self.condition = condition_config(config, condition), condition.name
        ep = Episode(config, seeds, self._net, specs=self._specs(seed, seeds), takeover=self._takeover())
        self._episode = ep.__enter__()
        self._advance()
        self._skip_to_decision()
        return self._observe_all(), self._valid()

    def step(self, actions: NDArray[np.float64]) -> StepResult:
        ep = self._episode
        tk = ep.takeover
        s = self.n_slots
        actions = np.asarray(actions, dtype=np.float64).reshape(s, 2)
        acting = [(i, mv) for i, mv in enumerate(self._slots) if mv is not None]
        ep.actuate({mv.vehicle_id: (float(actions[i, 0]), float(actions[i, 1])) for i, mv in acting})
        self.env_steps += 1
        self._advance()
        rewards = np.zeros(s)
        terminated = np.zeros(s, dtype=bool)
        truncated = np.zeros(s, dtype=bool)
        outcome = [""] * s
        terms: list[dict[str, float]] = [{} for _ in range(s)]
        next_obs = np.zeros((s, self.obs_dim))
        episode_over = self._episode_over()
        rc = self.env_config.reward
        for i, mv in acting:
            vid = mv.vehicle_id
            timed_out = episode_over or ep.time_s - mv.since_s >= self.env_config.vehicle_timeout_s
            if vid in ep.referee.active and timed_out:
                ep.release(vid, "timeout")
            believed = ep.merge_beliefs(ep.provider.beliefs_of(vid))
            obs, leader, follower = tk.observe(mv, believed)
            next_obs[i] = obs
            st = mv.state
            x, y, phi = float(st.x_m[0]), float(st.y_m[0]), float(st.heading_rad[0])
            y_front = y + self.merge.wheelbase_m * detmath.sin(phi)
            result = ep.referee.outcomes.get(vid, "")
            if result in ("collision", "road_edge"):
                t = reward.failure_terms(x, y, y_front, rc)
                terminated[i] = True
            elif result == "success":
                t = reward.success_terms(y, phi, mv.accels, mv.steers, rc)
                terminated[i] = True
            else:
                t = reward.running_terms(
                    x_m=x,
                    y_rear_m=y,
                    y_front_m=y_front,
                    speed_mps=float(st.speed_mps[0]),
                    heading_rad=phi,
                    prev_heading_rad=mv.prev_heading_rad,
                    accel_mps2=mv.last_accel_mps2,
                    steer_rad=mv.steers[-1],
                    leader=leader,
                    follower=follower,
                    cfg=rc,
                    geo=self._geo,
                    limits=self._limits,
                    **_comfort_rates(mv, self.config.sim.step_length_s),
                )
                truncated[i] = result == "timeout"
            outcome[i] = result
            rewards[i] = t["total"]
            terms[i] = t
            if result and vid == self._first_id:
                terms[i] = {**t, START_FIRST: 1.0, START_LEVEL: float(self._first_level)}
            if result:
                self._slots[i] = None
        if not episode_over:
            self._skip_to_decision()
            episode_over = self._episode_over()
        if episode_over:
            # vehicles that got a slot in this very step never acted: free them without a transition
            self._slots = [None] * s
        return StepResult(
            next_obs=next_obs,
            reward=rewards,
            terminated=terminated,
            truncated=truncated,
            outcome=tuple(outcome),
            obs=self._observe_all(),
            valid=self._valid(),
            episode_over=episode_over,
            terms=tuple(terms),
        )
