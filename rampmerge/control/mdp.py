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

The observation sets (``ObservationConfig.observation_set``), one :class:`ObservationType` each, registered by
name in :data:`OBSERVATION_TYPES` (:func:`register_observation`; each type owns its entries, their divisors and
how its columns are built):

* ``"paper"``: the 9 entries above (:data:`OBS_NAMES`).
* ``"extended"``: the same 9 first, then for the nearest leader and follower their lateral offset
  dy = y_other - y_ego, lateral speed vy = v_other sin(Phi_other) and lane (the nearest lane centre's index:
  -1 the acceleration lane, 0 the rightmost main lane, ...), then the second-nearest vehicle ahead and behind
  with dx, dv, dy, vy, lane, and last the ego's applied steering angle delta (:data:`EXTENDED_OBS_NAMES`, 26
  entries; with a steering-rate limit delta is part of the state). Why: the paper's state has no lateral
  information about the others, so a vehicle level with the ego in the main lane and one level with it in
  the acceleration lane look the same (every collision of the shipped policy was that case, docs/rl.md).
  An absent neighbour has dx = +-range, dv = dy = vy = 0 and the ego's own lane.

Adding a set: build an :class:`ObservationType` (its entries with their divisors, and a ``columns`` function of a
:class:`Neighbourhood`) and pass it to :func:`register_observation` (tests/toys/toy_observation.py does it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, fields

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.config_io import require
from rampmerge.control.kinematics import Kinematics, NeighbourIndex, find_neighbours, lane_index
from rampmerge.nets.geometry import RampGeometry

FloatArray = NDArray[np.float64]

ObservationSet = str
"""The name of a registered observation set (a key of :data:`OBSERVATION_TYPES`)."""


@dataclass(frozen=True)
class ObservationType:
    """One observation set: its entries in order, each with the :class:`ObservationConfig` divisor that normalises
    it, and how its columns are built from a :class:`Neighbourhood` (as highway-env's ObservationType)."""

    name: str
    entries: tuple[tuple[str, str | None], ...]
    """(entry name, the :class:`ObservationConfig` attribute it is divided by; None: unscaled), in order."""
    columns: Callable[[Neighbourhood], list[FloatArray]]
    """The entries' physical values, one (n,) array per entry, in :attr:`entries` order."""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.entries)

    @property
    def dim(self) -> int:
        return len(self.entries)

    def scales(self, cfg: ObservationConfig) -> FloatArray:
        """Divisors per entry, read from ``cfg``."""
        return np.array([1.0 if divisor is None else getattr(cfg, divisor) for _, divisor in self.entries])


OBSERVATION_TYPES: dict[str, ObservationType] = {}
"""The observation sets by name; "paper" and "extended" are registered below, others by
:func:`register_observation`."""


def register_observation(observation_type: ObservationType) -> ObservationType:
    """Make ``observation_type`` selectable as ``observation_set`` (a name taken by another type is an error)."""
    known = OBSERVATION_TYPES.get(observation_type.name)
    if known is not None and known is not observation_type:
        raise ValueError(f"observation set {observation_type.name!r} is registered already")
    OBSERVATION_TYPES[observation_type.name] = observation_type
    return observation_type


def unregister_observation(name: str) -> None:
    """Withdraw a set given to :func:`register_observation` (the shipped "paper" and "extended" stay)."""
    if name in OBSERVATION_SETS:
        raise ValueError(f"observation set {name!r} ships with rampmerge and stays registered")
    OBSERVATION_TYPES.pop(name, None)


def observation_sets() -> tuple[str, ...]:
    """The names of the registered observation sets."""
    return tuple(OBSERVATION_TYPES)


def observation_type(observation_set: str) -> ObservationType:
    return OBSERVATION_TYPES[observation_set]


def observation_names(observation_set: str) -> tuple[str, ...]:
    """The entries of an observation set, in order."""
    return observation_type(observation_set).names


def observation_dim(observation_set: str) -> int:
    return observation_type(observation_set).dim


@dataclass(frozen=True)
class ObservationDivisors:
    """The sensing range and the divisors of the observation: the one list of them. A run's
    :class:`ObservationConfig` and a policy file's :class:`ObservationSpec` both carry these fields."""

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


DIVISOR_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ObservationDivisors))


@dataclass(frozen=True)
class ObservationConfig(ObservationDivisors):
    """Neighbour search and normalisation constants of the observation, and the ramp it observes."""

    wheelbase_m: float = 4.5
    """L in y_f = y_r + L sin(Phi) (paper: the wheelbase, 4.5 m)."""
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: x is divided by its L_m, y by its R_w (:attr:`x_scale_m`, :attr:`y_scale_m`)."""
    observation_set: ObservationSet = "paper"
    """"paper" (9 entries) or "extended" (26: the neighbours' lateral state, a second neighbour each side, delta)."""
    fixed_x_scale_m: float | None = None
    """x divisor fixed by a policy file (the L_m it was trained on); None: the geometry's L_m."""
    fixed_y_scale_m: float | None = None
    """y divisor fixed by a policy file (the R_w it was trained on); None: the geometry's R_w."""

    def __post_init__(self) -> None:
        for name in ("wheelbase_m", *DIVISOR_FIELDS):
            require(getattr(self, name) > 0, f"observation.{name}", getattr(self, name), "> 0")
        for name in ("fixed_x_scale_m", "fixed_y_scale_m"):
            value = getattr(self, name)
            require(value is None or value > 0, f"observation.{name}", value, "> 0 or unset")
        require(
            self.observation_set in OBSERVATION_TYPES,
            "env.observation",
            self.observation_set,
            " or ".join(observation_sets()),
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
        return observation_type(self.observation_set).scales(self)

    def spec(self) -> ObservationSpec:
        """What a policy file records of this observation (every divisor, the set, the range)."""
        return ObservationSpec(
            observation_set=self.observation_set, **{name: getattr(self, name) for name in SPEC_FIELDS}
        )


@dataclass(frozen=True)
class ObservationSpec(ObservationDivisors):
    """The observation a policy was trained on, as its file records it (:mod:`rampmerge.control.policy_numpy`):
    the set and every divisor, so a run feeds the policy exactly what it learnt on, whatever the config says."""

    observation_set: ObservationSet = "paper"
    x_scale_m: float = 175.0
    """The L_m of the training ramp (the paper's 175 m for every file before format 3)."""
    y_scale_m: float = 3.75
    """The R_w of the training ramp (the paper's 3.75 m for every file before format 3)."""

    def config(self, wheelbase_m: float, geometry: RampGeometry) -> ObservationConfig:
        """The observation config that reproduces this spec on ``geometry`` (x, y divisors fixed)."""
        fixed = {"x_scale_m": "fixed_x_scale_m", "y_scale_m": "fixed_y_scale_m"}
        return ObservationConfig(
            wheelbase_m=wheelbase_m,
            geometry=geometry,
            observation_set=self.observation_set,
            **{fixed.get(name, name): getattr(self, name) for name in SPEC_FIELDS},
        )

    @property
    def dim(self) -> int:
        return observation_dim(self.observation_set)


SPEC_FIELDS: tuple[str, ...] = tuple(f.name for f in fields(ObservationSpec) if f.name != "observation_set")
"""The divisors (and the sensing range) of :class:`ObservationSpec`, in its order: a format-3 policy file stores
each as ``observation_<name>`` (:mod:`rampmerge.control.policy_numpy`)."""


@dataclass(frozen=True)
class Neighbourhood:
    """What an :class:`ObservationType` builds its columns from: the egos, the others, the neighbour indices and
    the quantities several sets share (computed once per observation)."""

    egos: Kinematics
    others: Kinematics
    cfg: ObservationConfig
    nb: NeighbourIndex
    steer_rad: ArrayLike = 0.0
    """The egos' applied steering angles (rad)."""

    @property
    def front_y_m(self) -> FloatArray:
        """y_f = y_r + L sin(Phi)."""
        return self.egos.y_m + self.cfg.wheelbase_m * detmath.sin(self.egos.heading_rad)

    def pick(self, index: NDArray[np.int64], values: FloatArray, absent: FloatArray | float) -> FloatArray:
        """``values[index]`` per ego, ``absent`` where the index is -1."""
        has = index >= 0
        if len(self.others) == 0:
            return np.broadcast_to(np.asarray(absent, dtype=np.float64), (len(self.egos),)).copy()
        return np.where(has, values[np.where(has, index, 0)], absent)

    def relative(self, index: NDArray[np.int64], absent_dx: float) -> tuple[FloatArray, FloatArray]:
        """(dx, dv) of the neighbour ``index``: dx clipped to the range, an absent one at ``absent_dx``, dv 0."""
        r = self.cfg.sensing_range_m
        other_vx = self.others.longitudinal_speed_mps if len(self.others) > 0 else np.zeros(0)
        dx = self.pick(index, self.others.x_m, np.nan) - self.egos.x_m
        dv = self.egos.longitudinal_speed_mps - self.pick(index, other_vx, np.nan)
        has = index >= 0
        return np.clip(np.where(has, dx, absent_dx), -r, r), np.where(has, dv, 0.0)

    def lateral(self, index: NDArray[np.int64]) -> list[FloatArray]:
        """[dy, vy, lane] of the neighbour ``index``: an absent one has dy = vy = 0 and the ego's own lane."""
        others, has_others = self.others, len(self.others) > 0
        lane_width_m = self.cfg.geometry.lane_width_m
        has = index >= 0
        dy = np.where(has, self.pick(index, others.y_m, np.nan) - self.egos.y_m, 0.0)
        vy = self.pick(index, others.speed_mps * detmath.sin(others.heading_rad) if has_others else np.zeros(0), 0.0)
        ego_lane = lane_index(self.egos.y_m, lane_width_m)
        lane = self.pick(index, lane_index(others.y_m, lane_width_m) if has_others else np.zeros(0), ego_lane)
        return [dy, vy, lane]


def _paper_columns(h: Neighbourhood) -> list[FloatArray]:
    r = h.cfg.sensing_range_m
    e = h.egos
    return [
        e.x_m,
        e.y_m,
        h.front_y_m,
        e.speed_mps,
        e.heading_rad,
        *h.relative(h.nb.leader, r),
        *h.relative(h.nb.follower, -r),
    ]


def _extended_columns(h: Neighbourhood) -> list[FloatArray]:
    r, nb = h.cfg.sensing_range_m, h.nb
    return [
        *_paper_columns(h),
        *h.lateral(nb.leader),
        *h.lateral(nb.follower),
        *h.relative(nb.leader2, r),
        *h.lateral(nb.leader2),
        *h.relative(nb.follower2, -r),
        *h.lateral(nb.follower2),
        np.broadcast_to(np.asarray(h.steer_rad, dtype=np.float64), (len(h.egos),)),
    ]


_PAPER_ENTRIES: tuple[tuple[str, str | None], ...] = (
    ("x", "x_scale_m"),
    ("y_r", "y_scale_m"),
    ("y_f", "y_scale_m"),
    ("v", "speed_scale_mps"),
    ("phi", "heading_scale_rad"),
    ("dx_prev", "gap_scale_m"),
    ("dv_prev", "rel_speed_scale_mps"),
    ("dx_foll", "gap_scale_m"),
    ("dv_foll", "rel_speed_scale_mps"),
)


def _lateral_entries(suffix: str) -> tuple[tuple[str, str | None], ...]:
    return ((f"dy_{suffix}", "y_scale_m"), (f"vy_{suffix}", "lateral_speed_scale_mps"), (f"lane_{suffix}", None))


def _second_entries(suffix: str) -> tuple[tuple[str, str | None], ...]:
    return ((f"dx_{suffix}", "gap_scale_m"), (f"dv_{suffix}", "rel_speed_scale_mps"), *_lateral_entries(suffix))


PAPER = register_observation(ObservationType("paper", _PAPER_ENTRIES, _paper_columns))
EXTENDED = register_observation(
    ObservationType(
        "extended",
        (
            *_PAPER_ENTRIES,
            *_lateral_entries("prev"),
            *_lateral_entries("foll"),
            *_second_entries("prev2"),
            *_second_entries("foll2"),
            ("delta", "heading_scale_rad"),
        ),
        _extended_columns,
    )
)
OBS_NAMES = PAPER.names
OBS_DIM = PAPER.dim
EXTENDED_OBS_NAMES = EXTENDED.names
EXTENDED_OBS_DIM = EXTENDED.dim
OBSERVATION_SETS = ("paper", "extended")
"""The sets rampmerge ships (:func:`observation_sets` also lists those registered since)."""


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
    kind = observation_type(cfg.observation_set)
    obs = np.stack(kind.columns(Neighbourhood(egos, others, cfg, nb, steer_rad)), axis=-1)
    if normalise:
        obs = obs / kind.scales(cfg)
    return obs, nb
