"""The merge task as a single-agent Gymnasium env, ``rampmerge/Merge-v0``.

One episode is one merging vehicle: the first ramp vehicle taken over at P learns (``n_slots = 1``); every other
merging vehicle of the scenario is driven by CACC-TP (the takeover's fallback when no slot is free). ``reset``
starts a SUMO scenario and simulates until the learner exists; a scenario in which none ever comes under RL
control is replaced by the next one (:func:`rampmerge.seeding.env_episode_seed`). The episode ends when the
learner finishes: ``terminated`` at O (``success``) or on a Hard-C violation (``collision``, ``road_edge``),
``truncated`` on ``timeout`` (``vehicle_timeout_s`` under RL control, or the scenario's end); ``info["outcome"]``
names it.

Spaces. Observation: the 9 normalised floats of :mod:`rampmerge.control.mdp` (from the vehicle's beliefs: ground
truth with ``beliefs.mode = "perfect"``, stale V2X beliefs with ``"v2x"``), float32, unbounded (x and y are
scaled, not clipped). Action: ``(a [m/s^2], delta [rad])`` in ``[-decel, accel] x [-max_steer, max_steer]``, or
with ``lateral_only`` the steering angle alone (CACC keeps the acceleration); out-of-range actions are clipped.

Seeds. ``reset(seed=s)`` runs the scenario of root seed ``s`` (the traffic of ``rampmerge run --seed s``); each
later ``reset()`` runs :func:`~rampmerge.seeding.env_episode_seed` ``(s, e)`` for its ``e``-th episode, so the
same seed gives the same episodes. Rendering (``render_mode = "rgb_array"``) draws the ground truth with
:func:`rampmerge.render.scene.draw_scene` (default 1000 x 320 px: the whole road, and a window at 4 px/m that
follows the ego, the learner, framed in cyan; P, O, a scale bar and a legend of the colours); the observation
never sees it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from rampmerge.config import ExperimentConfig
from rampmerge.config_io import from_mapping
from rampmerge.control import mdp
from rampmerge.envs.core import MergeCore, ScenarioLike, ScenarioSeeds, resolve_scenario
from rampmerge.envs.sumo_env import SumoEnvConfig
from rampmerge.errors import ConfigError
from rampmerge.render.scene import DEFAULT_SIZE_PX, Legend, draw_scene

RENDER_MODES = ("rgb_array",)
"""The render modes of the merge envs (besides None)."""


def observation_space(observation_set: str = "paper") -> spaces.Box:
    """The observation entries of :mod:`rampmerge.control.mdp` (9 for the paper's set, 26 for ``env.observation =
    "extended"``), float32, unbounded."""
    return spaces.Box(-np.inf, np.inf, shape=(mdp.observation_dim(observation_set),), dtype=np.float32)


def action_space(scenario: ExperimentConfig) -> spaces.Box:
    """``(a [m/s^2], delta [rad])`` within the vehicle's limits, or ``(delta,)`` with ``merge.lateral_only``."""
    steer = float(np.radians(scenario.merge.max_steer_deg))
    if scenario.merge.lateral_only:
        return spaces.Box(np.float32(-steer), np.float32(steer), shape=(1,), dtype=np.float32)
    v = scenario.vehicle
    low = np.array([-v.decel_mps2, -steer], dtype=np.float32)
    high = np.array([v.accel_mps2, steer], dtype=np.float32)
    return spaces.Box(low, high, dtype=np.float32)


def full_action(action: Any, space: spaces.Box) -> NDArray[np.float64]:
    """One vehicle's action as the core's ``(a, delta)`` row: clipped to ``space``; a = 0 when lateral only."""
    a = np.clip(np.asarray(action, dtype=np.float64).reshape(space.shape), space.low, space.high)
    return np.array([0.0, a[0]]) if space.shape == (1,) else a


def resolve_env_config(env_config: SumoEnvConfig | Mapping[str, Any] | None, n_slots: int) -> SumoEnvConfig:
    """The core's env config (the ``[env]`` table of a training TOML) with ``n_slots`` set."""
    if env_config is None:
        env_config = SumoEnvConfig()
    elif isinstance(env_config, Mapping):
        env_config = from_mapping(SumoEnvConfig, env_config, "env")
    elif not isinstance(env_config, SumoEnvConfig):
        raise ConfigError("env_config", type(env_config).__name__, "a SumoEnvConfig, a mapping or None")
    return dataclasses.replace(env_config, n_slots=n_slots)


def check_render_mode(render_mode: str | None) -> None:
    if render_mode is not None and render_mode not in RENDER_MODES:
        raise ConfigError("render_mode", render_mode, f"None or one of {', '.join(RENDER_MODES)}")


EGO_MODE = "rl"
"""The control mode of a learner: without named egos, the vehicles in it are the egos."""
RENDER_LEGEND = Legend(modes=("cacc", EGO_MODE, "cacc-tp"), ego="ego: a learner (RL)")
"""The legend of every rendered frame: CACC, the learner's RL and the CACC-TP fallback of a vehicle the learner
does not take, and the ego's frame."""


def draw(
    core: MergeCore, width_px: int | None, height_px: int | None, ego_ids: tuple[str, ...] | None = None
) -> NDArray[np.uint8]:
    """The scenario's ground truth now, drawn by :func:`rampmerge.render.scene.draw_scene`: the egos (default:
    every vehicle under RL control) framed, the detail window following the first of them, the legend
    :data:`RENDER_LEGEND` in every frame."""
    snap = core.snapshot()
    vehicles = snap["vehicles"]
    if ego_ids is None:
        ego_ids = tuple(v["vehicle_id"] for v in vehicles if v["control_mode"] == EGO_MODE)
    egos = [v for v in vehicles if v["vehicle_id"] in ego_ids]
    time_s = float(snap["time_s"])
    return draw_scene(
        snap["geometry"],
        vehicles,
        width_px or DEFAULT_SIZE_PX[0],
        height_px or DEFAULT_SIZE_PX[1],
        ego_ids=ego_ids,
        focus_xy=(egos[0]["x_m"], egos[0]["y_m"]) if egos else None,
        header="merge env: the ground truth",
        clock=f"t = {time_s:.1f} s" if np.isfinite(time_s) else "",
        legend=RENDER_LEGEND,
    )


class MergeEnv(gymnasium.Env[NDArray[np.float32], NDArray[np.float32]]):
    """Single-agent merge env over one process-isolated SUMO scenario (see the module docstring).

    ``config``: the scenario (an ``ExperimentConfig``, its mapping, a TOML path, or None for the paper's);
    ``lateral_only``: steer only (1-D action); ``render_mode``: None or ``"rgb_array"``; ``env_config``: the
    RL view (:class:`~rampmerge.envs.sumo_env.SumoEnvConfig` or its mapping; ``n_slots`` is forced to 1);
    ``width_px``, ``height_px``: the rendered frame's size (default
    :data:`~rampmerge.render.scene.DEFAULT_SIZE_PX`); ``family``: a road family's config tables, under a mapping
    ``config``'s (each Gymnasium id of :data:`rampmerge.envs.ENV_IDS` sets its own).
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 10}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
        config: ScenarioLike = None,
        lateral_only: bool = False,
        render_mode: str | None = None,
        env_config: SumoEnvConfig | Mapping[str, Any] | None = None,
        width_px: int | None = None,
        height_px: int | None = None,
        family: Mapping[str, Any] | None = None,
    ) -> None:
        check_render_mode(render_mode)
        self.scenario = resolve_scenario(config, lateral_only, family)
        self.env_config = resolve_env_config(env_config, n_slots=1)
        self.render_mode = render_mode
        self.width_px, self.height_px = width_px, height_px
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.scenario.sim.step_length_s)}
        self.observation_space = observation_space(self.env_config.observation)
        self.action_space = action_space(self.scenario)
        self._seeds = ScenarioSeeds()
        self._running = False
        self._ego_id = ""
        self._core: MergeCore | None = None
        self._core = MergeCore(self.scenario, self.env_config)

    def _obs(self, row: NDArray[np.float64]) -> NDArray[np.float32]:
        return np.asarray(row, dtype=np.float32).copy()

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        for root in self._seeds.roots(seed, self.np_random):
            decision = self._core.reset(root)
            if decision.valid[0]:
                self._running = True
                self._ego_id = decision.slot_ids[0]
                info = {"vehicle_id": decision.slot_ids[0], "scenario_seed": root}
                return self._obs(decision.obs[0]), info
        raise AssertionError("unreachable: ScenarioSeeds.roots raises when it runs out")

    def step(self, action: Any) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        if not self._running:
            raise RuntimeError("call reset() before step(), and again after the episode ended")
        res, _ = self._core.step(full_action(action, self.action_space)[None, :])
        outcome = res.outcome[0]
        terminated, truncated = bool(res.terminated[0]), bool(res.truncated[0])
        if res.episode_over and not outcome:  # defensive: the scenario ended under the learner
            truncated, outcome = True, "timeout"
        info: dict[str, Any] = {"terms": dict(res.terms[0])}
        if outcome:
            info["outcome"] = outcome
            self._running = False
        return self._obs(res.next_obs[0]), float(res.reward[0]), terminated, truncated, info

    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode is None:
            gymnasium.logger.warn("render() without a render_mode: pass render_mode='rgb_array' at construction")
            return None
        return draw(self._core, self.width_px, self.height_px, (self._ego_id,) if self._ego_id else None)

    def close(self) -> None:
        if self._core is not None:
            self._core.close()
        self._running = False
