"""What a merging vehicle's observation is built from: the vehicles' kinematics as arrays, and each ego's nearest
neighbours ahead and behind (numpy only; :mod:`rampmerge.control.mdp` turns them into observations, the shields
into predictions)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath

FloatArray = NDArray[np.float64]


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
