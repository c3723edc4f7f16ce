"""A top-down frame of the ramp merge, drawn with numpy alone: the road from the scenario description
(:class:`~rampmerge.nets.geometry.RampGeometry`), every vehicle as a rotated rectangle filled with the colour
of its control mode, and, optionally, ghosts (where some vehicle *believes* the others are) as outlines.

The view is the paper frame (x along the main road, O at x = 0, y = 0 on the main-lane centre, the
acceleration lane at y = -lane_width) scaled uniformly (one metre is as many pixels across as along, so the
ramp keeps its angle). :func:`draw_frame` fits the whole net into the image, centred (:func:`view_of` gives
that mapping, so a caller or a test can find the pixel of any point); :func:`draw_view` draws any
:class:`View`, such as the window that follows a vehicle in the annotated frame of :mod:`rampmerge.render.scene`.

Pixel (row, col) covers the square of side 1 / ``px_per_m`` whose top-left corner is (col, row) in pixel
coordinates; a polygon covers the pixels whose centres lie inside it. A vehicle too small to cover any pixel
centre still colours the pixel of its centre, so nothing on the road disappears at a small image size.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from rampmerge.detmath import scalar
from rampmerge.nets.geometry import RampGeometry

BACKGROUND_RGB = (34, 60, 38)
"""Off the road (dark green)."""
ROAD_RGB = (90, 90, 90)
"""Asphalt."""
MARKING_RGB = (230, 230, 230)
"""Lane dividers (dashed) and the stop of the acceleration lane at O."""
GHOST_RGB = (255, 255, 255)
"""Outline of a believed vehicle."""
UNKNOWN_MODE_RGB = (200, 200, 200)
"""A control mode without a colour of its own."""

MODE_RGB: dict[str, tuple[int, int, int]] = {
    "cacc": (52, 120, 246),  # blue: SUMO's CACC on V2X beliefs
    "free": (40, 200, 120),  # green: no leader, free driving
    "acc-sensor": (255, 160, 30),  # orange: degraded to ACC on the radar
    "cacc-tp": (200, 80, 230),  # violet: the merge takeover's two-point steering
    "rl": (240, 60, 60),  # red: the learned merge policy
    "sumo-lc": (250, 220, 50),  # yellow: SUMO's own lane change
}
"""Fill colour per ``control_mode`` of trajectories.csv."""

MARGIN_PX = 4
"""Free pixels around the net."""


@dataclass(frozen=True)
class View:
    """Paper frame -> pixels: ``col = (x - x_left_m) * px_per_m``, ``row = (y_top_m - y) * px_per_m``."""

    px_per_m: float
    x_left_m: float
    y_top_m: float
    width_px: int
    height_px: int

    def to_px(self, x_m: np.ndarray | float, y_m: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coordinates (col, row) of paper-frame points."""
        return (np.asarray(x_m) - self.x_left_m) * self.px_per_m, (self.y_top_m - np.asarray(y_m)) * self.px_per_m

    def pixel_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """(row, col) of the pixel that holds the point."""
        col, row = self.to_px(x_m, y_m)
        return math.floor(float(row)), math.floor(float(col))


def net_extent(geometry: RampGeometry) -> tuple[float, float, float, float]:
    """(x_min, x_max, y_min, y_max) of the whole net's pavement."""
    w = geometry.lane_width_m
    rx, ry = geometry.ramp_start_xy()
    a = math.radians(geometry.ramp_heading_deg)
    x_min = min(geometry.x_main_start_m, rx - 0.5 * w * scalar.sin(a))
    x_max = geometry.downstream_length_m
    y_min = ry - 0.5 * w * scalar.cos(a)
    y_max = (geometry.main_lanes - 0.5) * w
    return x_min, x_max, y_min, y_max


def view_of(geometry: RampGeometry, width_px: int, height_px: int) -> View:
    """The uniform scale that fits the net into the image with :data:`MARGIN_PX` around it, centred."""
    x_min, x_max, y_min, y_max = net_extent(geometry)
    usable_w = max(width_px - 2 * MARGIN_PX, 1)
    usable_h = max(height_px - 2 * MARGIN_PX, 1)
    scale = min(usable_w / (x_max - x_min), usable_h / (y_max - y_min))
    x_left = x_min - (width_px / scale - (x_max - x_min)) / 2.0
    y_top = y_max + (height_px / scale - (y_max - y_min)) / 2.0
    return View(scale, x_left, y_top, width_px, height_px)


def _polygon_mask(view: View, corners_m: np.ndarray) -> tuple[slice, slice, np.ndarray] | None:
    """Pixels whose centres lie in a convex polygon (corners in paper metres, any winding): the bounding box's
    slices and the mask inside it, or ``None`` when the polygon lies outside the image."""
    cols, rows = view.to_px(corners_m[:, 0], corners_m[:, 1])
    c0 = max(math.floor(cols.min()), 0)
    c1 = min(math.ceil(cols.max()), view.width_px)
    r0 = max(math.floor(rows.min()), 0)
    r1 = min(math.ceil(rows.max()), view.height_px)
    if c0 >= c1 or r0 >= r1:
        return None
    pc = np.arange(c0, c1) + 0.5
    pr = (np.arange(r0, r1) + 0.5)[:, None]
    # orientation-free half-plane test: a centre is inside when every edge's cross product has one sign
    pos = np.ones((r1 - r0, c1 - c0), dtype=bool)
    neg = np.ones_like(pos)
    n = len(cols)
    for k in range(n):
        ax, ay, bx, by = cols[k], rows[k], cols[(k + 1) % n], rows[(k + 1) % n]
        cross = (bx - ax) * (pr - ay) - (by - ay) * (pc - ax)
        pos &= cross >= 0
        neg &= cross <= 0
    return slice(r0, r1), slice(c0, c1), pos | neg


def _fill(image: np.ndarray, view: View, corners_m: np.ndarray, rgb: tuple[int, int, int]) -> bool:
    hit = _polygon_mask(view, corners_m)
    if hit is None or not hit[2].any():
        return False
    rs, cs, mask = hit
    image[rs, cs][mask] = rgb
    return True


def _outline(image: np.ndarray, view: View, corners_m: np.ndarray, rgb: tuple[int, int, int]) -> bool:
    hit = _polygon_mask(view, corners_m)
    if hit is None or not hit[2].any():
        return False
    rs, cs, mask = hit
    padded = np.pad(mask, 1)
    inner = mask & padded[:-2, 1:-1] & padded[2:, 1:-1] & padded[1:-1, :-2] & padded[1:-1, 2:]
    image[rs, cs][mask & ~inner] = rgb
    return True


def _rect(x0: float, x1: float, y0: float, y1: float) -> np.ndarray:
    return np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], dtype=float)


def _strip(ax: float, ay: float, bx: float, by: float, half_width_m: float) -> np.ndarray:
    """Rectangle of half width ``half_width_m`` around the segment a -> b."""
    length = scalar.hypot(bx - ax, by - ay)
    nx, ny = -(by - ay) / length * half_width_m, (bx - ax) / length * half_width_m
    return np.array([(ax + nx, ay + ny), (bx + nx, by + ny), (bx - nx, by - ny), (ax - nx, ay - ny)])


def vehicle_corners(x_m: float, y_m: float, heading_rad: float, length_m: float, width_m: float) -> np.ndarray:
    """The four corners of a vehicle whose front bumper's centre is (x_m, y_m) (trajectories.csv's position)."""
    c, s = scalar.cos(heading_rad), scalar.sin(heading_rad)
    rear_x, rear_y = x_m - length_m * c, y_m - length_m * s
    hx, hy = -s * width_m / 2.0, c * width_m / 2.0
    return np.array(
        [(x_m + hx, y_m + hy), (x_m - hx, y_m - hy), (rear_x - hx, rear_y - hy), (rear_x + hx, rear_y + hy)]
    )


def _dashes(image: np.ndarray, view: View, x0: float, x1: float, y: float, solid: bool = False) -> None:
    """A one-pixel lane marking along y between x0 and x1 (dashes 3 m every 12 m unless ``solid``)."""
    row = view.pixel_of(x0, y)[0]
    if not 0 <= row < view.height_px:
        return
    cols = np.arange(max(int(view.to_px(x0, y)[0]), 0), min(int(view.to_px(x1, y)[0]) + 1, view.width_px))
    if not solid:
        x_of_col = view.x_left_m + (cols + 0.5) / view.px_per_m
        cols = cols[np.mod(x_of_col - x0, 12.0) < 3.0]
    image[row, cols] = MARKING_RGB


@lru_cache(maxsize=8)
def _road(geometry: RampGeometry, view: View) -> np.ndarray:
    """The background with the road, cached: every frame of a run drawn through one view starts from the same
    picture."""
    image = np.empty((view.height_px, view.width_px, 3), dtype=np.uint8)
    image[:] = BACKGROUND_RGB
    w = geometry.lane_width_m
    x_start, x_end = geometry.x_main_start_m, geometry.downstream_length_m
    _fill(image, view, _rect(x_start, x_end, -0.5 * w, (geometry.main_lanes - 0.5) * w), ROAD_RGB)
    if geometry.layout == "taper":  # the merge lane narrows to nothing at O
        taper = np.array([(geometry.x_p_m, -1.5 * w), (0.0, -0.5 * w), (geometry.x_p_m, -0.5 * w)], dtype=float)
        _fill(image, view, taper, ROAD_RGB)
    else:
        _fill(image, view, _rect(geometry.x_p_m, 0.0, -1.5 * w, -0.5 * w), ROAD_RGB)
    rx, ry = geometry.ramp_start_xy()
    _fill(image, view, _strip(rx, ry, geometry.x_p_m, -w, 0.5 * w), ROAD_RGB)
    for lane in range(1, geometry.main_lanes):
        _dashes(image, view, x_start, x_end, (lane - 0.5) * w)
    if geometry.layout == "lane-drop":  # the dropped lane's solid line up to P: no lane change before it
        _dashes(image, view, rx, geometry.x_p_m, -0.5 * w, solid=True)
    _dashes(image, view, geometry.x_p_m, 0.0, -0.5 * w)
    image.setflags(write=False)
    return image


def _vehicle_polygon(vehicle: Mapping) -> np.ndarray:
    return vehicle_corners(
        float(vehicle["x_m"]),
        float(vehicle["y_m"]),
        float(vehicle.get("heading_rad", 0.0)),
        float(vehicle["length_m"]),
        float(vehicle["width_m"]),
    )


def mode_rgb(mode: str) -> tuple[int, int, int]:
    """The fill colour of a control mode (:data:`UNKNOWN_MODE_RGB` for a mode without one)."""
    return MODE_RGB.get(mode, UNKNOWN_MODE_RGB)


def draw_frame(
    geometry: RampGeometry,
    vehicles: Sequence[Mapping],
    width_px: int = 800,
    height_px: int = 200,
    ghosts: Sequence[Mapping] = (),
) -> np.ndarray:
    """One top-down frame of the whole net (:func:`view_of`), (height_px, width_px, 3) uint8 RGB.

    ``vehicles``: mappings with ``x_m``, ``y_m`` (front bumper, paper frame), ``heading_rad`` (0 along +x,
    counter-clockwise; default 0), ``length_m``, ``width_m`` and ``control_mode`` (the fill colour,
    :data:`MODE_RGB`). ``ghosts``: the same keys but ``control_mode``, drawn as :data:`GHOST_RGB` outlines
    on top of the vehicles (a stale belief shows as an outline away from its vehicle).
    """
    if width_px < 16 or height_px < 8:
        from rampmerge.errors import ConfigError

        raise ConfigError("render size", f"{width_px}x{height_px}", "at least 16x8 pixels")
    return draw_view(geometry, view_of(geometry, width_px, height_px), vehicles, ghosts)


def draw_view(
    geometry: RampGeometry, view: View, vehicles: Sequence[Mapping], ghosts: Sequence[Mapping] = ()
) -> np.ndarray:
    """The road, the vehicles and the ghosts of :func:`draw_frame` through any ``view``,
    (view.height_px, view.width_px, 3) uint8 RGB."""
    image = _road(geometry, view).copy()
    for vehicle in vehicles:
        corners = _vehicle_polygon(vehicle)
        rgb = mode_rgb(str(vehicle.get("control_mode", "")))
        if not _fill(image, view, corners, rgb):
            row, col = view.pixel_of(*corners.mean(axis=0))
            if 0 <= row < view.height_px and 0 <= col < view.width_px:
                image[row, col] = rgb
    for ghost in ghosts:
        _outline(image, view, _vehicle_polygon(ghost), GHOST_RGB)
    return image


def palette_rgb() -> tuple[tuple[int, int, int], ...]:
    """Every colour :func:`draw_frame` paints (a GIF writer's fixed palette)."""
    colours = [BACKGROUND_RGB, ROAD_RGB, MARKING_RGB, GHOST_RGB, UNKNOWN_MODE_RGB, *MODE_RGB.values()]
    return tuple(dict.fromkeys(colours))
