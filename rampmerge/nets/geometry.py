"""The ramp-merge geometry as a typed description, in the paper's frame: the one scenario description.

:class:`RampGeometry` is the only place that states the scenario's numbers (L_a = 200 m, L_m = 175 m,
R_w = 3.75 m, the 10 degree ramp, ...). Everything that needs them is built from one instance instead of
keeping defaults of its own: the net builder (:mod:`rampmerge.nets.plainxml`), the check of a given
``net_file`` (:mod:`rampmerge.nets.check`), the observation's x and y scales
(:class:`rampmerge.control.mdp.ObservationConfig`), the drivable area of Hard-C
(:class:`rampmerge.control.collision.RoadArea`), the reward (:mod:`rampmerge.control.reward`), the two-point
steering's target line (:class:`rampmerge.control.two_point.TwoPointConfig`), the scripted V2X scenario
(:class:`rampmerge.v2x.scenarios.MergeScenarioConfig`) and the kinematic test bed
(:class:`rampmerge.envs.kinematic_env.KinematicMergeConfig`). This module imports nothing but numpy,
:mod:`rampmerge.config_io` and :mod:`rampmerge.detmath`, so every layer may depend on it.

Paper frame (the RL reward relies on it): x runs along the main road with x = 0 at point O (end of the
acceleration lane) and point P (start of the acceleration lane) at x = -L_m; y = 0 on the main-lane
centre line (with several main lanes: the rightmost one, the lane merging vehicles enter); the
acceleration lane lies on the negative-y side at y = -lane_width.

SUMO coordinates are the paper frame shifted by :data:`SUMO_OFFSET_M` so that netconvert never sees
negative coordinates (it would shift them itself and the mapping would depend on its heuristics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from rampmerge.config_io import require
from rampmerge.detmath import scalar

#: SUMO (x, y) of the paper-frame origin. netconvert's --offset.disable-normalization keeps it exact.
SUMO_OFFSET_M: tuple[float, float] = (1000.0, 500.0)

MAIN_ADJUST = "main_adjust"  #: main road through the adjusting area (before P)
MERGE_ZONE = "merge_zone"  #: acceleration lane + main lane(s), from P to O
MAIN_OUT = "main_out"  #: main road after the lane drop at O
RAMP = "ramp"  #: merge road through the adjusting area, joins at P as the acceleration lane

#: The merge layouts (``geometry.layout``); docs/reference.md "Layouts" draws each.
LAYOUTS = ("parallel", "taper", "lane-drop")


@dataclass(frozen=True)
class RampGeometry:
    """Geometry of the on-ramp merge (paper Table 'Simulation Parameters of V2X' for defaults)."""

    adjusting_length_m: float = 200.0
    """L_a: length of the adjusting area, along each road, before P (paper: 200 m)."""
    merging_length_m: float = 175.0
    """L_m: length of the acceleration lane from P to O (paper: 175 m)."""
    lane_width_m: float = 3.75
    """R_w: width of every lane (paper: 3.75 m)."""
    ramp_angle_deg: float = 10.0
    """Angle between the merge road and the main road in the adjusting area (paper: not given)."""
    main_lanes: int = 1
    """Number of main-road lanes (paper: 1)."""
    downstream_length_m: float = 150.0
    """Main road after O (at least 100 m), so vehicles leave the merge area before leaving the net."""
    upstream_length_m: float = 0.0
    """Extra main road and ramp before the adjusting area (0: vehicles start inside the adjusting area)."""
    speed_limit_mps: float = 25.0
    """Lane speed limit; v_max of the paper is 25 m/s."""
    layout: str = "parallel"
    """How the merge road meets the main road (:data:`LAYOUTS`):

    * ``"parallel"`` (the paper's): the ramp joins at P as a full-width acceleration lane that ends at O;
    * ``"taper"``: a direct merge without a parallel lane. The merge road's lane narrows linearly from its full
      width at P to nothing at O (the merge zone is the taper, L_m long), so a merging vehicle must be in the main
      lane before the taper closes; SUMO's lanes have one width, so the narrowing is the drivable area's
      (:class:`rampmerge.control.collision.RoadArea`), and SUMO's acceleration lane stays full width up to O;
    * ``"lane-drop"``: the main road has one more lane upstream, on the right, which ends at O. It runs straight
      beside the main lane(s) through the adjusting area (``ramp_angle_deg`` does not apply) and is its own edge
      up to P, a solid line: its vehicles change lanes only in the merge zone, under the same takeover
      controllers as ramp vehicles."""

    def __post_init__(self) -> None:
        # Upper bounds from the scenario, not from memory: beyond C-V2X's ~1 km reach an adjusting area is no longer
        # one merge scenario, and real acceleration lanes are 150-400 m long.
        require(
            20.0 <= self.adjusting_length_m <= 2000.0,
            "geometry.adjusting_length_m",
            self.adjusting_length_m,
            "20 .. 2000",
        )
        require(
            20.0 <= self.merging_length_m <= 1000.0, "geometry.merging_length_m", self.merging_length_m, "20 .. 1000"
        )
        require(2.0 <= self.lane_width_m <= 6.0, "geometry.lane_width_m", self.lane_width_m, "2 .. 6")
        require(1.0 <= self.ramp_angle_deg <= 45.0, "geometry.ramp_angle_deg", self.ramp_angle_deg, "1 .. 45")
        require(1 <= self.main_lanes <= 4, "geometry.main_lanes", self.main_lanes, "1 .. 4")
        require(
            100.0 <= self.downstream_length_m <= 2000.0,
            "geometry.downstream_length_m",
            self.downstream_length_m,
            "100 .. 2000",
        )
        require(
            0.0 <= self.upstream_length_m <= 5000.0, "geometry.upstream_length_m", self.upstream_length_m, "0 .. 5000"
        )
        require(0.0 < self.speed_limit_mps <= 70.0, "geometry.speed_limit_mps", self.speed_limit_mps, "0 < v <= 70")
        require(self.layout in LAYOUTS, "geometry.layout", self.layout, ", ".join(LAYOUTS))

    @property
    def x_p_m(self) -> float:
        """Paper x of point P (start of the acceleration lane)."""
        return -self.merging_length_m

    @property
    def x_main_start_m(self) -> float:
        """Paper x where the main road begins."""
        return -self.merging_length_m - self.adjusting_length_m - self.upstream_length_m

    @property
    def ramp_length_m(self) -> float:
        """Length of the merge road before P (upstream part plus adjusting area)."""
        return self.adjusting_length_m + self.upstream_length_m

    @property
    def ramp_heading_deg(self) -> float:
        """The merge road's direction before P against the main road's (deg): the ramp angle, or 0 for a lane drop
        (its lane runs beside the main road)."""
        return 0.0 if self.layout == "lane-drop" else self.ramp_angle_deg

    def accel_edge_y_m(self, x_m: ArrayLike) -> float | np.ndarray:
        """Paper y of the drivable area's right edge on the merge lane at ``x_m`` (a number or an array): -1.5 R_w for
        a full-width acceleration lane; for a taper it rises linearly from there at P to the main lane's edge,
        -0.5 R_w, at O (and stays at -1.5 R_w before P)."""
        w = self.lane_width_m
        if self.layout != "taper":
            return -1.5 * w
        share = np.clip((np.asarray(x_m, dtype=np.float64) - self.x_p_m) / self.merging_length_m, 0.0, 1.0)
        return -1.5 * w + share * w

    def ramp_start_xy(self) -> tuple[float, float]:
        """Paper (x, y) of the merge road's first point; the road is straight up to P's acceleration lane."""
        a = math.radians(self.ramp_heading_deg)
        return (
            self.x_p_m - self.ramp_length_m * scalar.cos(a),
            -self.lane_width_m - self.ramp_length_m * scalar.sin(a),
        )
