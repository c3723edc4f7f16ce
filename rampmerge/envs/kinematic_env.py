"""A SUMO-free kinematic merge environment implementing :class:`rampmerge.envs.protocol.SlotEnv` (numpy only).

A legitimate fast test bed, *not* the paper's scenario: merging vehicles appear at P on the acceleration-lane
centre and drive on the kinematic bicycle model under the policy; main-lane vehicles are scripted at one
constant speed (they do not react, unlike SUMO's CACC vehicles); the reward, the observation and the Hard-C
checks are the real modules (:mod:`rampmerge.control.reward`, :mod:`~rampmerge.control.mdp`,
:mod:`~rampmerge.control.collision`). It exists so that the PPO pipeline can be tested and smoke-trained in
seconds; training on SUMO runs through the same protocol (:mod:`rampmerge.envs.sumo_env`).

A merging vehicle succeeds when its rear axle reaches O (x >= 0; with wheelbase = length the whole body
is then past O) without a collision or road-edge violation; it fails on either violation (failure wins if
both happen in one step); it is truncated after ``vehicle_timeout_s`` or at the end of the episode.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rampmerge.config_io import require
from rampmerge.control import bicycle, collision, kinematics, mdp, reward
from rampmerge.envs.protocol import StepResult
from rampmerge.nets.geometry import RampGeometry


@dataclass(frozen=True)
class KinematicMergeConfig:
    """Scenario of the kinematic test bed (defaults: the paper's geometry and vehicle, light main traffic)."""

    n_slots: int = 4
    """Agent slots (the most merging vehicles controlled at once)."""
    merging_vehicles: int = 4
    """Merging vehicles per episode; they enter at P one after another."""
    spawn_interval_s: float = 2.0
    """Time between two merging vehicles entering at P (s)."""
    initial_speed_min_mps: float = 15.0
    """Merging vehicles' speed at P ~ U(min, max) (authors' code: 15 +- 3 m/s)."""
    initial_speed_max_mps: float = 18.0
    main_vehicles: int = 0
    """Main-lane vehicles (scripted, constant speed); 0 gives an empty main lane."""
    main_speed_min_mps: float = 15.0
    """Their common speed ~ U(min, max) per episode."""
    main_speed_max_mps: float = 18.0
    main_gap_min_m: float = 30.0
    """Gap between consecutive main-lane vehicles ~ U(min, max) (m), rear axle to rear axle."""
    main_gap_max_m: float = 60.0
    main_first_x_m: float = -120.0
    """Rear-axle x of the most downstream main-lane vehicle at t = 0 (m); the others trail it."""
    vehicle_timeout_s: float = 25.0
    """A merging vehicle still under control after this long is truncated (s)."""
    episode_s: float = 40.0
    """Episode length (s)."""
    bicycle: bicycle.BicycleConfig = field(default_factory=bicycle.BicycleConfig)
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: vehicles enter at P on the acceleration-lane centre; the road area, the reward and the
    observation all read it."""
    ramp_tail_m: float = collision.RoadArea.ramp_tail_m
    """The acceleration lane counts as drivable this far before P (m), as in :class:`collision.RoadArea`."""
    road_edge_check: collision.RoadEdgeCheck = "footprint"
    reward: reward.RewardConfig = field(default_factory=reward.RewardConfig)
    observation: mdp.ObservationConfig | None = None
    """None: the observation's defaults on :attr:`geometry`; one given must have that ``geometry`` (the observation
    scales x and y by the ramp it observes)."""

    def __post_init__(self) -> None:
        require(self.n_slots >= 1, "kinematic_env.n_slots", self.n_slots, ">= 1")
        require(self.merging_vehicles >= 1, "kinematic_env.merging_vehicles", self.merging_vehicles, ">= 1")
        require(self.main_vehicles >= 0, "kinematic_env.main_vehicles", self.main_vehicles, ">= 0")
        require(self.spawn_interval_s > 0, "kinematic_env.spawn_interval_s", self.spawn_interval_s, "> 0")
        require(
            self.initial_speed_max_mps >= self.initial_speed_min_mps >= 0,
            "kinematic_env.initial_speed_max_mps",
            self.initial_speed_max_mps,
            ">= initial_speed_min_mps >= 0",
        )
        require(self.main_gap_min_m > 0, "kinematic_env.main_gap_min_m", self.main_gap_min_m, "> 0")
        require(self.vehicle_timeout_s > 0, "kinematic_env.vehicle_timeout_s", self.vehicle_timeout_s, "> 0")
        require(self.episode_s > 0, "kinematic_env.episode_s", self.episode_s, "> 0")
        if self.observation is None:
            # frozen: set once here, so that after construction the observation is never None
            object.__setattr__(self, "observation", mdp.ObservationConfig(geometry=self.geometry))
        require(
            self.observation.geometry == self.geometry,
            "kinematic_env.observation.geometry",
            self.observation.geometry,
            "kinematic_env.geometry (one ramp for the scenario and its observation)",
        )

    @property
    def road(self) -> collision.RoadArea:
        """The drivable area of the Hard-C road-edge check."""
        return collision.RoadArea(self.geometry, self.ramp_tail_m)


class KinematicMergeEnv:
    """The test bed (see the module docstring). Owns its generator, re-seeded by :meth:`reset`."""

    obs_dim = mdp.OBS_DIM

    def __init__(self, config: KinematicMergeConfig | None = None) -> None:
        self.config = config or KinematicMergeConfig()
        self.n_slots = self.config.n_slots
        self.obs_dim = self.config.observation.dim
        c = self.config
        self._road = c.road
        self._limits = reward.ActionLimits(
            c.bicycle.min_accel_mps2, c.bicycle.max_accel_mps2, -c.bicycle.max_steer_rad, c.bicycle.max_steer_rad
        )
        self._rng = np.random.default_rng(0)
        self.reset(0)

    # -- state -------------------------------------------------------------------------------------------
    def reset(self, seed: int) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
        c = self.config
        self._rng = np.random.default_rng(seed)
        self._time_s = 0.0
        s = self.n_slots
        self._active = np.zeros(s, dtype=bool)
        self._state = bicycle.BicycleState.of(np.zeros(s), np.zeros(s), np.zeros(s))
        self._age_s = np.zeros(s)
        self._accels: list[list[float]] = [[] for _ in range(s)]
        self._steers: list[list[float]] = [[] for _ in range(s)]
        self._spawned = 0
        self._next_spawn_s = 0.0
        n_main = c.main_vehicles
        gaps = self._rng.uniform(c.main_gap_min_m, c.main_gap_max_m, size=max(n_main - 1, 0))
        self._main_x = c.main_first_x_m - np.concatenate([[0.0], np.cumsum(gaps)])[:n_main]
        self._main_speed = float(self._rng.uniform(c.main_speed_min_mps, c.main_speed_max_mps))
        self._spawn()
        return self._observe(), self._active.copy()

    def _spawn(self) -> None:
        c = self.config
        while self._spawned < c.merging_vehicles and self._time_s + 1e-9 >= self._next_spawn_s:
            free = np.nonzero(~self._active)[0]
            if free.size == 0:
                return  # wait for a slot
            i = int(free[0])
            speed = float(self._rng.uniform(c.initial_speed_min_mps, c.initial_speed_max_mps))
            st = self._state
            for arr, value in (
                (st.x_m, c.geometry.x_p_m),
                (st.y_m, -c.geometry.lane_width_m),
                (st.speed_mps, speed),
                (st.heading_rad, 0.0),
                (st.steer_rad, 0.0),
            ):
                arr[i] = value
            self._active[i] = True
            self._age_s[i] = 0.0
            self._accels[i] = []
            self._steers[i] = []
            self._spawned += 1
            self._next_spawn_s += c.spawn_interval_s

    def _all_kinematics(self, ego_mask: NDArray[np.bool_]) -> tuple[kinematics.Kinematics, NDArray[np.int64]]:
        """Main vehicles then the egos in ``ego_mask``; returns also each slot's index in it (-1 if absent)."""
        idx = np.nonzero(ego_mask)[0]
        st = self._state
        n_main = self._main_x.size
        others = kinematics.Kinematics.of(
            np.concatenate([self._main_x, st.x_m[idx]]),
            np.concatenate([np.zeros(n_main), st.y_m[idx]]),
            np.concatenate([np.full(n_main, self._main_speed), st.speed_mps[idx]]),
            np.concatenate([np.zeros(n_main), st.heading_rad[idx]]),
        )
        self_index = np.full(self.n_slots, -1, dtype=np.int64)
        self_index[idx] = n_main + np.arange(idx.size)
        return others, self_index

    def _observe(self, mask: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        mask = self._active if mask is None else mask
        st = self._state
        egos = kinematics.Kinematics.of(st.x_m, st.y_m, st.speed_mps, st.heading_rad)
        others, self_index = self._all_kinematics(mask)
        obs, _ = mdp.build_observation(egos, others, self.config.observation, self_index)
        obs[~mask] = 0.0
        return obs

    def _corners(self, x: NDArray, y: NDArray, phi: NDArray) -> NDArray[np.float64]:
        b = self.config.bicycle
        cx, cy = bicycle.body_centre_from_rear_axle(x, y, phi, b.wheelbase_m)
        return collision.box_corners(cx, cy, phi, b.length_m, b.width_m)

    # -- step --------------------------------------------------------------------------------------------
    def step(self, actions: NDArray[np.float64]) -> StepResult:
        c = self.config
        s = self.n_slots
        acting = self._active.copy()
        actions = np.asarray(actions, dtype=np.float64).reshape(s, 2)
        accel = np.where(acting, actions[:, 0], 0.0)
        steer_cmd = np.where(acting, actions[:, 1], 0.0)
        prev_heading = self._state.heading_rad.copy()
        new = bicycle.step(self._state, accel, steer_cmd, c.bicycle)
        applied_accel = np.clip(accel, c.bicycle.min_accel_mps2, c.bicycle.max_accel_mps2)
        self._state = new
        self._main_x = self._main_x + self._main_speed * c.bicycle.step_s
        self._time_s += c.bicycle.step_s
        self._age_s[acting] += c.bicycle.step_s

        # Hard-C checks on the post-step poses.
        ego_corners = self._corners(new.x_m, new.y_m, new.heading_rad)
        main_corners = self._corners(self._main_x, np.zeros_like(self._main_x), np.zeros_like(self._main_x))
        off_road = collision.road_edge_violation(ego_corners, self._road, c.road_edge_check) & acting
        collided = np.zeros(s, dtype=bool)
        for i in np.nonzero(acting)[0]:
            others = [main_corners]
            peers = np.nonzero(acting & (np.arange(s) != i))[0]
            if peers.size:
                others.append(ego_corners[peers])
            collided[i] = bool(collision.vehicles_collide(ego_corners[i], np.concatenate(others, axis=0)).any())
        success = acting & ~collided & ~off_road & (new.x_m >= 0.0)
        episode_over_time = self._time_s + 1e-9 >= c.episode_s
        timeout = acting & ~collided & ~off_road & ~success & (self._age_s + 1e-9 >= c.vehicle_timeout_s)
        truncated = timeout | (acting & ~collided & ~off_road & ~success & episode_over_time)

        # Rewards and the acting vehicles' next observations.
        next_obs = self._observe(acting)
        others, self_index = self._all_kinematics(acting)
        egos = kinematics.Kinematics.of(new.x_m, new.y_m, new.speed_mps, new.heading_rad)
        nb = kinematics.find_neighbours(egos, others, self_index, c.observation.sensing_range_m)
        y_front = bicycle.front_axle_y(new.y_m, new.heading_rad, c.bicycle.wheelbase_m)
        rewards = np.zeros(s)
        terms: list[dict[str, float]] = [{} for _ in range(s)]
        outcome = [""] * s
        for i in np.nonzero(acting)[0]:
            self._accels[i].append(float(applied_accel[i]))
            self._steers[i].append(float(new.steer_rad[i]))
            if collided[i] or off_road[i]:
                t = reward.failure_terms(float(new.x_m[i]), float(new.y_m[i]), float(y_front[i]), c.reward)
                outcome[i] = "collision" if collided[i] else "road_edge"
            elif success[i]:
                t = reward.success_terms(
                    float(new.y_m[i]), float(new.heading_rad[i]), self._accels[i], self._steers[i], c.reward
                )
                outcome[i] = "success"
            else:

                def neighbour(j: int) -> reward.Neighbour | None:
                    if j < 0:
                        return None
                    return reward.Neighbour(
                        float(others.x_m[j]), float(others.speed_mps[j]), float(others.heading_rad[j])
                    )

                t = reward.running_terms(
                    x_m=float(new.x_m[i]),
                    y_rear_m=float(new.y_m[i]),
                    y_front_m=float(y_front[i]),
                    speed_mps=float(new.speed_mps[i]),
                    heading_rad=float(new.heading_rad[i]),
                    prev_heading_rad=float(prev_heading[i]),
                    accel_mps2=float(applied_accel[i]),
                    steer_rad=float(new.steer_rad[i]),
                    leader=neighbour(int(nb.leader[i])),
                    follower=neighbour(int(nb.follower[i])),
                    cfg=c.reward,
                    geo=c.geometry,
                    limits=self._limits,
                )
                if truncated[i]:
                    outcome[i] = "timeout"
            rewards[i] = t["total"]
            terms[i] = t
        terminated = acting & (collided | off_road | success)
        finished = terminated | truncated
        self._active &= ~finished
        episode_over = bool(episode_over_time or (self._spawned >= c.merging_vehicles and not self._active.any()))
        if not episode_over:
            self._spawn()
        obs = self._observe()
        valid = self._active.copy() if not episode_over else np.zeros(s, dtype=bool)
        return StepResult(
            next_obs=next_obs,
            reward=rewards,
            terminated=terminated,
            truncated=truncated,
            outcome=tuple(outcome),
            obs=obs,
            valid=valid,
            episode_over=episode_over,
            terms=tuple(terms),
        )
