"""The merge task as a PettingZoo ``ParallelEnv``: every merging vehicle under takeover is an agent.

An agent is named by its vehicle id (``ramp.0`` leads the ramp's platoon); it appears in ``agents`` at the
decision after it is taken over at P, acts every step, and leaves once it finishes (``success`` at O, a Hard-C
violation, or ``timeout``), with ``infos[agent]["outcome"]``. Up to ``n_slots`` agents drive at once (default 16,
more than the paper's densities put on the ramp); a merging vehicle that finds every slot busy is driven by
CACC-TP and is no agent. ``reset`` and ``step`` simulate steps without any agent until one exists or the
scenario is over; an empty ``agents`` list ends the episode (``reset`` replaces a scenario in which no vehicle
ever came under RL control, as :class:`~rampmerge.envs.gym_env.MergeEnv` does).

``possible_agents``: PettingZoo asks for every agent the env could generate, fixed across resets. Agents here
join late (PettingZoo's generated-agents pattern), so the list is the upper bound of ramp vehicle ids the
scenario can draw: ``ramp.0 .. ramp.{n-1}`` with ``n = round(density_max * L_a)`` in platoon mode, or the
run's vehicle cap (``MAX_VEHICLES_PER_RUN``) with inflow. Most episodes draw fewer, so ``parallel_api_test``
warns that not all possible agents finished; that warning is expected.

A step's dicts hold the agents that acted (their transition) and the agents that joined in it (their first
observation, reward 0). Every live agent must have an action; an action for any other name is refused. Seeds,
spaces and rendering are those of :class:`~rampmerge.envs.gym_env.MergeEnv`, shared by all agents.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from rampmerge.config import ExperimentConfig
from rampmerge.config_io import require
from rampmerge.envs.core import Decision, MergeCore, ScenarioLike, ScenarioSeeds, resolve_scenario
from rampmerge.envs.gym_env import (
    RENDER_MODES,
    action_space,
    check_render_mode,
    draw,
    full_action,
    observation_space,
    resolve_env_config,
)
from rampmerge.envs.sumo_env import SumoEnvConfig
from rampmerge.traffic_config import MAX_VEHICLES_PER_RUN

DEFAULT_SLOTS = 16
"""Agents driving at once (the paper's densities put at most 7 vehicles on the ramp)."""


def ramp_agent_ids(scenario: ExperimentConfig) -> list[str]:
    """Every ramp vehicle id ``scenario`` can draw (see the module docstring)."""
    traffic = scenario.traffic
    if traffic.mode == "inflow":
        n = MAX_VEHICLES_PER_RUN
    else:
        n = round(traffic.density_max_veh_per_km * scenario.geometry.adjusting_length_m / 1000.0)
    return [f"ramp.{k}" for k in range(n)]


class MergeParallelEnv(ParallelEnv[str, NDArray[np.float32], NDArray[np.float32]]):
    """Multi-agent merge env over one process-isolated SUMO scenario (see the module docstring).

    Arguments as :class:`~rampmerge.envs.gym_env.MergeEnv`, plus ``n_slots`` (agents at once).
    """

    metadata = {"render_modes": list(RENDER_MODES), "name": "rampmerge_merge_v0"}  # noqa: RUF012

    def __init__(
        self,
        config: ScenarioLike = None,
        lateral_only: bool = False,
        render_mode: str | None = None,
        env_config: SumoEnvConfig | Mapping[str, Any] | None = None,
        n_slots: int = DEFAULT_SLOTS,
        width_px: int | None = None,
        height_px: int | None = None,
        family: Mapping[str, Any] | None = None,
    ) -> None:
        check_render_mode(render_mode)
        require(n_slots >= 1, "n_slots", n_slots, ">= 1")
        self.scenario = resolve_scenario(config, lateral_only, family)
        merge_road = self.scenario.traffic.merge_road
        require(merge_road, "traffic.merge_road", merge_road, "true (the ramp's vehicles are the agents)")
        self.env_config = resolve_env_config(env_config, n_slots=n_slots)
        self.render_mode = render_mode
        self.width_px, self.height_px = width_px, height_px
        self.possible_agents = ramp_agent_ids(self.scenario)
        self.agents: list[str] = []
        self._observation_space = observation_space(self.env_config.observation)
        self._action_space = action_space(self.scenario)
        self._seeds = ScenarioSeeds()
        self._rng = np.random.default_rng()
        self._slot_ids: tuple[str, ...] = ()
        self._core: MergeCore | None = None
        self._core = MergeCore(self.scenario, self.env_config)

    @functools.cache  # noqa: B019 (PettingZoo wants the same object per agent; one env, few calls)
    def observation_space(self, agent: str) -> Any:
        return self._observation_space

    @functools.cache  # noqa: B019
    def action_space(self, agent: str) -> Any:
        return self._action_space

    def _live(self, decision: Decision) -> list[str]:
        return [vid for vid, ok in zip(decision.slot_ids, decision.valid, strict=True) if ok]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, NDArray[np.float32]], dict[str, dict[str, Any]]]:
        for root in self._seeds.roots(seed, self._rng):
            decision = self._core.reset(root)
            self._slot_ids = decision.slot_ids
            self.agents = self._live(decision)
            if self.agents:
                obs = {vid: decision.obs[i].astype(np.float32) for i, vid in enumerate(decision.slot_ids) if vid}
                return obs, {vid: {"scenario_seed": root} for vid in self.agents}
        raise AssertionError("unreachable: ScenarioSeeds.roots raises when it runs out")

    def step(self, actions: Mapping[str, Any]) -> tuple[dict, dict, dict, dict, dict]:
        live = set(self.agents)
        missing, unknown = live - set(actions), set(actions) - live
        if missing or unknown:
            raise ValueError(
                f"actions must name exactly the live agents: missing {sorted(missing)}, not live {sorted(unknown)}"
            )
        rows = np.zeros((self.env_config.n_slots, 2))
        for i, vid in enumerate(self._slot_ids):
            if vid in live:
                rows[i] = full_action(actions[vid], self._action_space)
        res, decision = self._core.step(rows)
        obs: dict[str, NDArray[np.float32]] = {}
        rewards: dict[str, float] = {}
        terminated: dict[str, bool] = {}
        truncated: dict[str, bool] = {}
        infos: dict[str, dict[str, Any]] = {}
        for i, vid in enumerate(self._slot_ids):
            if vid not in live:
                continue
            outcome = res.outcome[i]
            obs[vid] = res.next_obs[i].astype(np.float32)
            rewards[vid] = float(res.reward[i])
            terminated[vid], truncated[vid] = bool(res.terminated[i]), bool(res.truncated[i])
            if res.episode_over and not outcome:  # defensive: the scenario ended under the agent
                truncated[vid], outcome = True, "timeout"
            infos[vid] = {"terms": dict(res.terms[i])}
            if outcome:
                infos[vid]["outcome"] = outcome
        self._slot_ids = decision.slot_ids
        self.agents = self._live(decision)
        for i, vid in enumerate(decision.slot_ids):
            if vid and vid not in live:  # joined in this step: its first observation
                obs[vid] = decision.obs[i].astype(np.float32)
                rewards[vid], terminated[vid], truncated[vid], infos[vid] = 0.0, False, False, {}
        return obs, rewards, terminated, truncated, infos

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            return None
        return draw(self._core, self.width_px, self.height_px)

    def close(self) -> None:
        if self._core is not None:
            self._core.close()
        self.agents = []
