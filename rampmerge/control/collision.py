"""The paper's hard constraints (Hard-C): vehicle-vehicle overlap and road-edge violation. Pure numpy.

Vehicle-vehicle: rectangle-rectangle overlap by the separating axis theorem (Huynh 2009). Two convex
polygons are disjoint iff their projections onto some edge normal of either polygon are disjoint; for two
rectangles that is four candidate axes. Touching (projections sharing one point) counts as *no* collision,
so two vehicles exactly bumper to bumper do not collide.

Road edge, in the paper frame of :mod:`rampmerge.nets.geometry` (R_w the lane width):

* the main lane(s) band y in [-R_w / 2, R_w / 2 + (lanes - 1) R_w] is drivable everywhere;
* the acceleration-lane band y in [-1.5 R_w, -0.5 R_w] is drivable only for x in
  [x_P - ramp_tail_m, x_O] = [-L_m - tail, 0]: past O (the lane drop) it is off the road.

* with ``geometry.layout = "taper"`` the acceleration-lane band's right edge rises linearly from -1.5 R_w at P to
  -0.5 R_w at O (:meth:`RampGeometry.accel_edge_y_m`): the triangle below it is off the road, one more box,
  turned along the taper's edge.

``ramp_tail_m`` (default 5 m) keeps the acceleration lane drivable a little before P, so a vehicle handed
over at P with its rear overhang behind P is not a violation (the real ramp joins there at an angle).

Two checks are shipped (:data:`RoadEdgeCheck`): ``"corners"`` (the issue's wording: any of the four
corners outside the drivable area) and ``"footprint"`` (our default: the rectangle overlaps the
off-road area, by SAT against the off-road regions modelled as large axis-aligned boxes). They agree
everywhere except at the lane drop's re-entrant corner (x = 0, y = -R_w / 2), where a box can cut the
corner with all four of its corners on the road; ``footprint`` catches that, ``corners`` does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.config_io import require
from rampmerge.nets.geometry import RampGeometry

RoadEdgeCheck = Literal["footprint", "corners"]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

#: Half extent (m) of the boxes that stand for the unbounded off-road half-planes.
_FAR_M = 1.0e4


def box_corners(
    centre_x_m: ArrayLike, centre_y_m: ArrayLike, heading_rad: ArrayLike, length_m: ArrayLike, width_m: ArrayLike
) -> FloatArray:
    """Corners of oriented rectangles, shape (..., 4, 2), counter-clockwise from front-left."""
    cx, cy, phi, length, width = np.broadcast_arrays(
        *(np.asarray(a, dtype=np.float64) for a in (centre_x_m, centre_y_m, heading_rad, length_m, width_m))
    )
    c, s = detmath.cos(phi), detmath.sin(phi)
    hl, hw = 0.5 * length, 0.5 * width
    local = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # (+-l/2, +-w/2) signs
    lx = local[:, 0] * hl[..., None]
    ly = local[:, 1] * hw[..., None]
    x = cx[..., None] + lx * c[..., None] - ly * s[..., None]
    y = cy[..., None] + lx * s[..., None] + ly * c[..., None]
    return np.stack([x, y], axis=-1)


def boxes_from_front_bumper(
    x_m: ArrayLike, y_m: ArrayLike, heading_rad: ArrayLike, length_m: float, width_m: float
) -> FloatArray:
    """Body rectangles (..., 4, 2) of vehicles given by their front bumper's centre (SUMO's reference point, and
    trajectories.csv's position): the body's centre lies half a length behind it along the heading."""
    x, y, phi = (np.asarray(a, dtype=np.float64) for a in (x_m, y_m, heading_rad))
    half = 0.5 * length_m
    return box_corners(x - half * detmath.cos(phi), y - half * detmath.sin(phi), phi, length_m, width_m)


def _edge_normals(corners: FloatArray) -> FloatArray:
    """The two distinct edge normals (unit) of rectangles given by corners (..., 4, 2): shape (..., 2, 2)."""
    e0 = corners[..., 1, :] - corners[..., 0, :]
    e1 = corners[..., 2, :] - corners[..., 1, :]
    edges = np.stack([e0, e1], axis=-2)
    normals = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    return normals / detmath.hypot(normals[..., 0], normals[..., 1])[..., None]


def polygons_overlap(corners_a: ArrayLike, corners_b: ArrayLike) -> BoolArray:
    """SAT overlap of rectangles ``a`` (..., 4, 2) and ``b`` (..., 4, 2), broadcast over leading axes.

    True iff the interiors intersect (touching edges or corners is not an overlap).
    """
    a = np.asarray(corners_a, dtype=np.float64)
    b = np.asarray(corners_b, dtype=np.float64)
    a, b = np.broadcast_arrays(a, b)
    axes = np.concatenate([_edge_normals(a), _edge_normals(b)], axis=-2)  # (..., 4, 2)
    # (..., axis, corner), written out: einsum's inner loops fuse a * b + c on FMA CPUs
    proj_a = axes[..., :, None, 0] * a[..., None, :, 0] + axes[..., :, None, 1] * a[..., None, :, 1]
    proj_b = axes[..., :, None, 0] * b[..., None, :, 0] + axes[..., :, None, 1] * b[..., None, :, 1]
    # Tolerance: rounding of the projections must not turn exactly touching boxes into overlapping ones.
    tol = 1e-9 * (1.0 + np.maximum(np.abs(proj_a).max(axis=-1), np.abs(proj_b).max(axis=-1)))
    separated = (proj_a.max(axis=-1) <= proj_b.min(axis=-1) + tol) | (proj_b.max(axis=-1) <= proj_a.min(axis=-1) + tol)
    return ~np.any(separated, axis=-1)


def vehicles_collide(ego_corners: ArrayLike, other_corners: ArrayLike) -> BoolArray:
    """One ego rectangle (4, 2) against many (n, 4, 2): shape (n,) of bool."""
    ego = np.asarray(ego_corners, dtype=np.float64)
    others = np.asarray(other_corners, dtype=np.float64).reshape(-1, 4, 2)
    if others.shape[0] == 0:
        return np.zeros(0, dtype=bool)
    return polygons_overlap(ego[None, :, :], others)


@dataclass(frozen=True)
class RoadArea:
    """Drivable area of the merging area in the paper frame (see the module docstring)."""

    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: R_w, the number of main lanes (the acceleration lane adjoins the rightmost one, y = 0) and
    L_m (P lies at x = -L_m, O, the lane drop, at x = 0)."""
    ramp_tail_m: float = 5.0
    """The acceleration lane counts as drivable this far before P (m): the ramp joins there."""

    def __post_init__(self) -> None:
        require(self.ramp_tail_m >= 0, "road.ramp_tail_m", self.ramp_tail_m, ">= 0")

    @property
    def main_band_m(self) -> tuple[float, float]:
        w = self.geometry.lane_width_m
        return (-0.5 * w, 0.5 * w + (self.geometry.main_lanes - 1) * w)

    @property
    def accel_band_m(self) -> tuple[float, float]:
        w = self.geometry.lane_width_m
        return (-1.5 * w, -0.5 * w)

    @property
    def accel_x_range_m(self) -> tuple[float, float]:
        return (self.geometry.x_p_m - self.ramp_tail_m, 0.0)

    def points_on_road(self, x_m: ArrayLike, y_m: ArrayLike) -> BoolArray:
        """Whether points lie in the drivable area (boundaries count as on the road)."""
        x = np.asarray(x_m, dtype=np.float64)
        y = np.asarray(y_m, dtype=np.float64)
        lo, hi = self.main_band_m
        _, ahi = self.accel_band_m
        xlo, xhi = self.accel_x_range_m
        in_main = (y >= lo) & (y <= hi)
        # the band's right edge: -1.5 R_w, or on a taper the narrowing edge (never below -1.5 R_w)
        in_accel = (y >= self.geometry.accel_edge_y_m(x)) & (y <= ahi) & (x >= xlo) & (x <= xhi)
        return in_main | in_accel

    def offroad_boxes(self) -> FloatArray:
        """Corners (k, 4, 2) of axis-aligned boxes whose union is the off-road area (near the merging area)."""
        _, hi = self.main_band_m
        alo, ahi = self.accel_band_m
        xlo, xhi = self.accel_x_range_m
        far = _FAR_M

        def aabb(x0: float, x1: float, y0: float, y1: float) -> list[list[float]]:
            return [[x1, y1], [x0, y1], [x0, y0], [x1, y0]]

        boxes = [
            aabb(-far, far, hi, hi + far),  # beyond the left edge of the main road
            aabb(-far, far, alo - far, alo),  # beyond the right edge of the acceleration lane
            aabb(xhi, far, alo - 1.0, ahi),  # acceleration-lane band past O (lane drop)
            aabb(-far, xlo, alo - 1.0, ahi),  # acceleration-lane band before P (and its tail)
        ]
        if self.geometry.layout == "taper":
            boxes.append(self._taper_box())
        return np.array(boxes, dtype=np.float64)

    def _taper_box(self) -> list[list[float]]:
        """The rectangle on the outer side of the taper's edge, from (x_P, -1.5 R_w) to (x_O, -0.5 R_w): two R_w deep,
        so it covers the triangle between that edge and the lane's outer border (whose far corner is less than R_w
        from it). Its ends are square to the edge, so it reaches neither the main lane past O (there it lies below
        the edge's continuation) nor the ramp's tail before P (there it lies below -1.5 R_w)."""
        g = self.geometry
        w = g.lane_width_m
        a = (g.x_p_m, -1.5 * w)
        b = (0.0, -0.5 * w)
        run = math.hypot(b[0] - a[0], b[1] - a[1])
        # outward normal: to the right of the direction a -> b, away from the road
        nx, ny = (b[1] - a[1]) / run * 2.0 * w, -(b[0] - a[0]) / run * 2.0 * w
        return [[b[0], b[1]], [a[0], a[1]], [a[0] + nx, a[1] + ny], [b[0] + nx, b[1] + ny]]


def road_edge_violation(corners: ArrayLike, road: RoadArea, check: RoadEdgeCheck = "footprint") -> BoolArray:
    """Whether vehicles (..., 4, 2) leave the drivable area: shape (...)."""
    c = np.asarray(corners, dtype=np.float64)
    if check == "corners":
        return ~np.all(road.points_on_road(c[..., 0], c[..., 1]), axis=-1)
    boxes = road.offroad_boxes()  # (k, 4, 2)
    overlap = polygons_overlap(c[..., None, :, :], boxes)  # (..., k)
    return np.any(overlap, axis=-1)
