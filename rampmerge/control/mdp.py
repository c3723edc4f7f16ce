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
:class:`~rampmerge.nets.geometry.RampGeometry`; ``normalise=False`` returns physical units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge.config_io import require
from rampmerge.nets.geometry import RampGeometry

OBS_DIM = 9
OBS_NAMES: tuple[str, ...] = ("x", "y_r", "y_f", "v", "phi", "dx_prev", "dv_prev", "dx_foll", "dv_foll")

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
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: x is divided by its L_m, y by its R_w (:attr:`x_scale_m`, :attr:`y_scale_m`)."""

    def __post_init__(self) -> None:
        for name in (
            "wheelbase_m",
            "sensing_range_m",
            "gap_scale_m",
            "speed_scale_mps",
            "heading_scale_rad",
            "rel_speed_scale_mps",
        ):
            require(getattr(self, name) > 0, f"observation.{name}", getattr(self, name), "> 0")

    @property
    def x_scale_m(self) -> float:
        """x / L_m: the merging area [-L_m, 0] maps to [-1, 0]."""
        return self.geometry.merging_length_m

    @property
    def y_scale_m(self) -> float:
        """y / R_w: the acceleration-lane centre maps to -1, the main-lane centre to 0."""
        return self.geometry.lane_width_m

    def scales(self) -> FloatArray:
        """Divisors per observation entry, in :data:`OBS_NAMES` order."""
        r = self.gap_scale_m
        v = self.rel_speed_scale_mps
        return np.array(
            [self.x_scale_m, self.y_scale_m, self.y_scale_m, self.speed_scale_mps, self.heading_scale_rad, r, v, r, v]
        )


@dataclass(frozen=True)
class Kinematics:
    """Rear-axle x, y (m), speed (m/s) and heading (rad) of n vehicles, arrays of shape (n,)."""

    x_m: FloatArray
    y_m: FloatArray
    speed_mps: FloatArray
    heading_rad: FloatArray

    @classmethod
    def of(cls, x_m: ArrayLike, y_m: ArrayLike, speed_mps: ArrayLike, heading_rad: ArrayLike = 0.0) -> Kinematics:
        arrays = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (x_m, y_m, speed_mps, heading_rad))
        )
        return cls(*(a.copy() for a in arrays))

    def __len__(self) -> int:
        return int(self.x_m.shape[0])

    @property
    def longitudinal_speed_mps(self) -> FloatArray:
        return self.speed_mps * np.cos(self.heading_rad)


@dataclass(frozen=True)
class NeighbourIndex:
    """Index into ``others`` of each ego's nearest vehicle ahead / behind, -1 where none."""

    leader: NDArray[np.int64]
    follower: NDArray[np.int64]


def find_neighbours(
    egos: Kinematics, others: Kinematics, self_index: ArrayLike | None = None, sensing_range_m: float = np.inf
) -> NeighbourIndex:
    """Nearest vehicle strictly ahead (leader) and at-or-behind (follower) in x, per ego.

    ``self_index[i]`` is ego i's own index in ``others`` (excluded), or -1 when ``others`` does not contain it.
    Ties in x go to the lower index.
    """
    n, m = len(egos), len(others)
    if m == 0:
        none = np.full(n, -1, dtype=np.int64)
        return NeighbourIndex(none, none.copy())
    dx = others.x_m[None, :] - egos.x_m[:, None]  # (n, m)
    usable = np.abs(dx) <= sensing_range_m
    if self_index is not None:
        idx = np.asarray(self_index, dtype=np.int64)
        rows = np.nonzero(idx >= 0)[0]
        usable[rows, idx[rows]] = False
    ahead = usable & (dx > 0)
    behind = usable & (dx <= 0)
    lead_key = np.where(ahead, dx, np.inf)
    foll_key = np.where(behind, -dx, np.inf)
    leader = np.where(ahead.any(axis=1), np.argmin(lead_key, axis=1), -1)
    follower = np.where(behind.any(axis=1), np.argmin(foll_key, axis=1), -1)
    return NeighbourIndex(leader.astype(np.int64), follower.astype(np.int64))


def build_observation(
    egos: Kinematics,
    others: Kinematics,
    cfg: ObservationConfig,
    self_index: ArrayLike | None = None,
    normalise: bool = True,
) -> tuple[FloatArray, NeighbourIndex]:
    """Observations (n, 9) of the egos among ``others``, and the neighbour indices used."""
    nb = find_neighbours(egos, others, self_index, cfg.sensing_range_m)
    r = cfg.sensing_range_m
    y_f = egos.y_m + cfg.wheelbase_m * np.sin(egos.heading_rad)
    ego_vx = egos.longitudinal_speed_mps
    other_vx = others.longitudinal_speed_mps if len(others) else np.zeros(0)

    def relative(index: NDArray[np.int64], absent_dx: float) -> tuple[FloatArray, FloatArray]:
        has = index >= 0
        safe = np.where(has, index, 0)
        if len(others):
            dx = np.where(has, others.x_m[safe] - egos.x_m, absent_dx)
            dv = np.where(has, ego_vx - other_vx[safe], 0.0)
        else:
            dx = np.full(len(egos), absent_dx)
            dv = np.zeros(len(egos))
        return np.clip(dx, -r, r), dv

    dx_p, dv_p = relative(nb.leader, r)
    dx_f, dv_f = relative(nb.follower, -r)
    obs = np.stack([egos.x_m, egos.y_m, y_f, egos.speed_mps, egos.heading_rad, dx_p, dv_p, dx_f, dv_f], axis=-1)
    if normalise:
        obs = obs / cfg.scales()
    return obs, nb
