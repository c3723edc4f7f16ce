"""The MDP's observation, built from plain arrays (ground truth or V2X beliefs alike). Pure numpy.

State (paper section "State Space"), 9 numbers per merging vehicle:

    S_ego  = [x, y_r, y_f, v, Phi]         y_f = y_r + L sin(Phi)
    S_prev = [dx_prev, dv_prev]            nearest vehicle strictly ahead in x
    S_foll = [dx_foll, dv_foll]            nearest vehicle behind (or level) in x

    dx = x_other - x_ego   (positive ahead, negative behind)
    dv = v cos(Phi) - v_other cos(Phi_other)   (the paper's definition: ego minus other, longitudinal)

All positions are rear-axle reference points in the paper frame (x = 0 at O, y = 0 on the main-lane
centre); convert SUMO's front-bumper positions with :func:`rampmerge.control.bicycle.rear_axle_from_front_bumper`
first. Neighbours are searched among all vehicles passed in (main road and other merging vehicles) whose
|dx| is within ``sensing_range_m``; with none, dx = +range (ahead) or -range (behind) and dv = 0, i.e. a
vehicle at the edge of the range at the same speed. dx is clipped to +-range.

Normalisation divides each entry by the constant in :class:`ObservationConfig` (so the merge area maps
to roughly [-1, 1]); x and y are scaled by the ramp's L_m and R_w, read from the config's
:class:`~rampmerge.nets.geometry.RampGeometry` (or fixed by a policy file: a policy keeps the divisors it
was trained with, :class:`ObservationSpec`); ``normalise=False`` returns physical units.

Two observation sets (``ObservationConfig.observation_set``):

* ``"paper"``: the 9 entries above (:data:`OBS_NAMES`).
* ``"extended"``: the same 9 first, then for the nearest leader and follower their lateral offset
  dy = y_other - y_ego, lateral speed vy = v_other sin(Phi_other) and lane (the nearest lane centre's index:
  -1 the acceleration lane, 0 the rightmost main lane, ...), then the second-nearest vehicle ahead and behind
  with dx, dv, dy, vy, lane, and last the ego's applied steering angle delta (:data:`EXTENDED_OBS_NAMES`, 26
  entries; with a steering-rate limit delta is part of the state). Why: the paper's state has no lateral
  information about the others, so a vehicle level with the ego in the main lane and one level with it in
  the acceleration lane look the same (every collision of the shipped policy was that case, docs/rl.md).
  An absent neighbour has dx = +-range, dv = dy = vy = 0 and the ego's own lane.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.config_io import require
from rampmerge.nets.geometry import RampGeometry

OBS_DIM = 9
OBS_NAMES: tuple[str, ...] = ("x", "y_r", "y_f", "v", "phi", "dx_prev", "dv_prev", "dx_foll", "dv_foll")
ObservationSet = Literal["paper", "extended"]
OBSERVATION_SETS: tuple[str, ...] = ("paper", "extended")
_NEIGHBOUR_LATERAL = ("dy", "vy", "lane")
EXTENDED_OBS_NAMES: tuple[str, ...] = (
    *OBS_NAMES,
    *(f"{q}_prev" for q in _NEIGHBOUR_LATERAL),
    *(f"{q}_foll" for q in _NEIGHBOUR_LATERAL),
    *(f"{q}_prev2" for q in ("dx", "dv", *_NEIGHBOUR_LATERAL)),
    *(f"{q}_foll2" for q in ("dx", "dv", *_NEIGHBOUR_LATERAL)),
    "delta",
)
EXTENDED_OBS_DIM = len(EXTENDED_OBS_NAMES)


def observation_names(observation_set: str) -> tuple[str, ...]:
    """The entries of an observation set, in order."""
    return EXTENDED_OBS_NAMES if observation_set == "extended" else OBS_NAMES


def observation_dim(observation_set: str) -> int:
    return len(observation_names(observation_set))


FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class ObservationConfig:
    """Neighbour search and normalisation constants of the observation, and the ramp it observes."""

    wheelbase_m: float = 4.5
    """L in y_f = y_r + L sin(Phi) (paper: the wheelbase, 4.5 m)."""
    sensing_range_m: float = 100.0
    """Neighbours farther than this in x count as absent; dx is clipped to it (m)."""
    gap_scale_m: float = 100.0
    """dx / this (m). A policy is trained for one value and carries it in its ``.npz``
    (:mod:`rampmerge.control.policy_numpy`), so the loop feeds it the observation it was trained on."""
    speed_scale_mps: float = 25.0
    """v / v_max."""
    heading_scale_rad: float = 0.2617993877991494
    """Phi / 15 degrees."""
    rel_speed_scale_mps: float = 10.0
    """dv / 10 m/s."""
    lateral_speed_scale_mps: float = 2.0
    """vy / 2 m/s (extended set only): a lane change at 1-2 m/s maps to about 1."""
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: x is divided by its L_m, y by its R_w (:attr:`x_scale_m`, :attr:`y_scale_m`)."""
    observation_set: ObservationSet = "paper"
    """"paper" (9 entries) or "extended" (26: the neighbours' lateral state, a second neighbour each side, delta)."""
    fixed_x_scale_m: float | None = None
    """x divisor fixed by a policy file (the L_m it was trained on); None: the geometry's L_m."""
    fixed_y_scale_m: float | None = None
    """y divisor fixed by a policy file (the R_w it was trained on); None: the geometry's R_w."""

    def __post_init__(self) -> None:
        for name in (
            "wheelbase_m",
            "sensing_range_m",
            "gap_scale_m",
            "speed_scale_mps",
            "heading_scale_rad",
            "rel_speed_scale_mps",
            "lateral_speed_scale_mps",
        ):
            require(getattr(self, name) > 0, f"observation.{name}", getattr(self, name), "> 0")
        for name in ("fixed_x_scale_m", "fixed_y_scale_m"):
            value = getattr(self, name)
            require(value is None or value > 0, f"observation.{name}", value, "> 0 or unset")
        require(
            self.observation_set in OBSERVATION_SETS,
            "env.observation",
            self.observation_set,
            " or ".join(OBSERVATION_SETS),
        )

    @property
    def x_scale_m(self) -> float:
        """x / L_m: the merging area [-L_m, 0] maps to [-1, 0]."""
        return self.fixed_x_scale_m or self.geometry.merging_length_m

    @property
    def y_scale_m(self) -> float:
        """y / R_w: the acceleration-lane centre maps to -1, the main-lane centre to 0."""
        return self.fixed_y_scale_m or self.geometry.lane_width_m

    @property
    def dim(self) -> int:
        return observation_dim(self.observation_set)

    def scales(self) -> FloatArray:
        """Divisors per observation entry, in :func:`observation_names` order."""
        r = self.gap_scale_m
        v = self.rel_speed_scale_mps
        y, vy = self.y_scale_m, self.lateral_speed_scale_mps
        paper = [self.x_scale_m, y, y, self.speed_scale_mps, self.heading_scale_rad, r, v, r, v]
        if self.observation_set == "paper":
            return np.array(paper)
        return np.array([*paper, y, vy, 1.0, y, vy, 1.0, r, v, y, vy, 1.0, r, v, y, vy, 1.0, self.heading_scale_rad])

    def spec(self) -> ObservationSpec:
        """What a policy file records of this observation (every divisor, the set, the range)."""
        return ObservationSpec(
            observation_set=self.observation_set,
            sensing_range_m=self.sensing_range_m,
            gap_scale_m=self.gap_scale_m,
            speed_scale_mps=self.speed_scale_mps,
            heading_scale_rad=self.heading_scale_rad,
            rel_speed_scale_mps=self.rel_speed_scale_mps,
            lateral_speed_scale_mps=self.lateral_speed_scale_mps,
            x_scale_m=self.x_scale_m,
            y_scale_m=self.y_scale_m,
        )


@dataclass(frozen=True)
class ObservationSpec:
    """The observation a policy was trained on, as its file records it (:mod:`rampmerge.control.policy_numpy`):
    the set and every divisor, so a run feeds the policy exactly what it learnt on, whatever the config says."""

    observation_set: ObservationSet = "paper"
    sensing_range_m: float = 100.0
    gap_scale_m: float = 100.0
    speed_scale_mps: float = 25.0
    heading_scale_rad: float = 0.2617993877991494
    rel_speed_scale_mps: float = 10.0
    lateral_speed_scale_mps: float = 2.0
    x_scale_m: float = 175.0
    """The L_m of the training ramp (the paper's 175 m for every file before format 3)."""
    y_scale_m: float = 3.75
    """The R_w of the training ramp (the paper's 3.75 m for every file before format 3)."""

    def config(self, wheelbase_m: float, geometry: RampGeometry) -> ObservationConfig:
        """The observation config that reproduces this spec on ``geometry`` (x, y divisors fixed)."""
        return ObservationConfig(
            wheelbase_m=wheelbase_m,
            sensing_range_m=self.sensing_range_m,
            gap_scale_m=self.gap_scale_m,
            speed_scale_mps=self.speed_scale_mps,
            heading_scale_rad=self.heading_scale_rad,
            rel_speed_scale_mps=self.rel_speed_scale_mps,
            lateral_speed_scale_mps=self.lateral_speed_scale_mps,
            geometry=geometry,
            observation_set=self.observation_set,
            fixed_x_scale_m=self.x_scale_m,
            fixed_y_scale_m=self.y_scale_m,
        )

    @property
    def dim(self) -> int:
        return observation_dim(self.observation_set)


@dataclass(frozen=True)
class Kinematics:
    """Rear-axle x, y (m), speed (m/s) and heading (rad) of n vehicles, arrays of shape (n,), and the age of
    information of each entry."""

    x_m: FloatArray
    y_m: FloatArray
    speed_mps: FloatArray
    heading_rad: FloatArray
    age_s: FloatArray | None = None
    """How old each entry is (s; a belief's ``at_s - generated_s``, 0 for ground truth). Left out it is zeros: the
    observation ignores it, the backup shield's AoI inflation (:mod:`rampmerge.control.shield`) reads it."""

    def __post_init__(self) -> None:
        if self.age_s is None:
            object.__setattr__(self, "age_s", np.zeros_like(np.asarray(self.x_m, dtype=np.float64)))

    @classmethod
    def of(
        cls,
        x_m: ArrayLike,
        y_m: ArrayLike,
        speed_mps: ArrayLike,
        heading_rad: ArrayLike = 0.0,
        age_s: ArrayLike = 0.0,
    ) -> Kinematics:
        arrays = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (x_m, y_m, speed_mps, heading_rad, age_s))
        )
        return cls(*(a.copy() for a in arrays))

    def subset(self, mask: NDArray[np.bool_]) -> Kinematics:
        """The entries where ``mask`` holds (ages included)."""
        return Kinematics(
            self.x_m[mask], self.y_m[mask], self.speed_mps[mask], self.heading_rad[mask], self.age_s[mask]
        )

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    @property
    def longitudinal_speed_mps(self) -> FloatArray:
        return self.speed_mps * detmath.cos(self.heading_rad)


@dataclass(frozen=True)
class NeighbourIndex:
    """Index into ``others`` of each ego's nearest vehicle ahead / behind, -1 where none; ``leader2`` and
    ``follower2`` are the second-nearest ones."""

    leader: NDArray[np.int64]
    follower: NDArray[np.int64]
    leader2: NDArray[np.int64] | None = None
    follower2: NDArray[np.int64] | None = None


def _nearest_two(usable: NDArray[np.bool_], key: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Per row, the index of the smallest and second-smallest ``key`` among ``usable`` (-1 where none); ties go
    to the lower index (a stable sort)."""
    masked = np.where(usable, key, np.inf)
    order = np.argsort(masked, axis=1, kind="stable")
    count = usable.sum(axis=1)
    first = np.where(count >= 1, order[:, 0], -1)
    second = np.where(count >= 2, order[:, 1], -1) if order.shape[1] > 1 else np.full(len(first), -1)
    return first.astype(np.int64), second.astype(np.int64)


def find_neighbours(
    egos: Kinematics, others: Kinematics, self_index: ArrayLike | None = None, sensing_range_m: float = np.inf
) -> NeighbourIndex:
    """Nearest (and second-nearest) vehicle strictly ahead (leader) and at-or-behind (follower) in x, per ego.

    ``self_index[i]`` is ego i's own index in ``others`` (excluded), or -1 when ``others`` does not contain it.
    Ties in x go to the lower index.
    """
    n, m = len(egos), len(others)
    if m == 0:
        none = np.full(n, -1, dtype=np.int64)
        return NeighbourIndex(none, none.copy(), none.copy(), none.copy())
    dx = others.x_m[None, :] - egos.x_m[:, None]  # (n, m)
    usable = np.abs(dx) <= sensing_range_m
    if self_index is not None:
        idx = np.asarray(self_index, dtype=np.int64)
        rows = np.nonzero(idx >= 0)[0]
        usable[rows, idx[rows]] = False
    leader, leader2 = _nearest_two(usable & (dx > 0), dx)
    follower, follower2 = _nearest_two(usable & (dx <= 0), -dx)
    return NeighbourIndex(leader, follower, leader2, follower2)


def lane_index(y_m: FloatArray, lane_width_m: float) -> FloatArray:
    """The index of the nearest lane centre (y = k R_w): -1 the acceleration lane, 0 the rightmost main lane."""
    return np.maximum(np.round(np.asarray(y_m) / lane_width_m), -1.0)


def build_observation(
    egos: Kinematics,
    others: Kinematics,
    cfg: ObservationConfig,
    self_index: ArrayLike | None = None,
    normalise: bool = True,
    steer_rad: ArrayLike = 0.0,
) -> tuple[FloatArray, NeighbourIndex]:
    """Observations (n, ``cfg.dim``) of the egos among ``others``, and the neighbour indices used;
    ``steer_rad``: the egos' applied steering angles (the extended set's last entry, divided by 15 degrees)."""
    nb = find_neighbours(egos, others, self_index, cfg.sensing_range_m)
    r = cfg.sensing_range_m
    y_f = egos.y_m + cfg.wheelbase_m * detmath.sin(egos.heading_rad)
    ego_vx = egos.longitudinal_speed_mps
    has_others = len(others) > 0
    other_vx = others.longitudinal_speed_mps if has_others else np.zeros(0)
    ego_lane = lane_index(egos.y_m, cfg.geometry.lane_width_m)

    def pick(index: NDArray[np.int64], values: FloatArray, absent: FloatArray | float) -> FloatArray:
        has = index >= 0
        if not has_others:
            return np.broadcast_to(np.asarray(absent, dtype=np.float64), (len(egos),)).copy()
        return np.where(has, values[np.where(has, index, 0)], absent)

    def relative(index: NDArray[np.int64], absent_dx: float) -> tuple[FloatArray, FloatArray]:
        dx = pick(index, others.x_m, np.nan) - egos.x_m
        dv = ego_vx - pick(index, other_vx, np.nan)
        has = index >= 0
        return np.clip(np.where(has, dx, absent_dx), -r, r), np.where(has, dv, 0.0)

    def lateral(index: NDArray[np.int64]) -> list[FloatArray]:
        has = index >= 0
        dy = np.where(has, pick(index, others.y_m, np.nan) - egos.y_m, 0.0)
        vy = pick(index, others.speed_mps * detmath.sin(others.heading_rad) if has_others else np.zeros(0), 0.0)
        lane = pick(index, lane_index(others.y_m, cfg.geometry.lane_width_m) if has_others else np.zeros(0), ego_lane)
        return [dy, vy, lane]

    dx_p, dv_p = relative(nb.leader, r)
    dx_f, dv_f = relative(nb.follower, -r)
    columns = [egos.x_m, egos.y_m, y_f, egos.speed_mps, egos.heading_rad, dx_p, dv_p, dx_f, dv_f]
    if cfg.observation_set == "extended":
        columns += lateral(nb.leader) + lateral(nb.follower)
        columns += [*relative(nb.leader2, r), *lateral(nb.leader2)]
        columns += [*relative(nb.follower2, -r), *lateral(nb.follower2)]
        columns.append(np.broadcast_to(np.asarray(steer_rad, dtype=np.float64), (len(egos),)))
    obs = np.stack(columns, axis=-1)
    if normalise:
        obs = obs / cfg.scales()
    return obs, nb
