"""Lateral half of the CACC-TP baseline: the two-point visual control model of steering. Pure numpy.

Salvucci & Gray (2004), "A two-point visual control model of steering", Perception 33(10): the driver
watches a near point (a few metres ahead, for lane position) and a far point (for the road ahead) and
changes the steering angle at the rate

    d delta / dt = k_f d theta_far / dt + k_n d theta_near / dt + k_I theta_near

where theta_near, theta_far are the visual angles of the two points relative to the heading. Integrated
with dT (a discrete step: delta += k_f dtheta_far + k_n dtheta_near + k_I theta_near dT) and clipped to
+-15 degrees. The points lie on the target lane centre line (:meth:`TwoPointConfig.target_y_m`): the
acceleration-lane centre (y = -R_w of the config's ramp) up to ``lane_change_start_x_m`` (P plus
``lane_change_start_after_p_m``), a half-cosine blend of
``lane_change_length_m`` into the main-lane centre (y = 0), then the main lane. Defaults: the blend starts
at P and reaches the main lane 60 m later, so the far point sees the main lane from the handover on (the
paper notes that CACC-TP steers hard at once). The viewpoint is the front axle.

Gains. Salvucci & Gray fitted k_f = 20, k_n = 9, k_I = 10 for the *steering-wheel* angle of their
simulator vehicle; the bicycle model takes the *road-wheel* angle, and a typical steering ratio of ~15
scales those down. Our defaults (k_f = 1.0, k_n = 0.6, k_I = 0.5 1/s) are tuned so that the closed loop
with the kinematic bicycle model at 15-20 m/s reaches the main-lane centre well before O without leaving
the road, with the overshoot the paper reports for CACC-TP (see tests/control/test_two_point.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.config_io import require
from rampmerge.nets.geometry import RampGeometry

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class TwoPointConfig:
    """Two-point steering model parameters and the target path."""

    near_distance_m: float = 5.0
    """Look-ahead of the near point along x from the front axle (m)."""
    far_distance_m: float = 20.0
    """Look-ahead of the far point along x from the front axle (m) (issue: ~20 m)."""
    k_far: float = 1.0
    """k_f: gain on the far-point angle rate (rad of steer per rad of visual angle)."""
    k_near: float = 0.6
    """k_n: gain on the near-point angle rate."""
    k_integral: float = 0.5
    """k_I: gain on the near-point angle (1/s)."""
    step_s: float = 0.1
    """dT of the integration (paper: 0.1 s)."""
    max_steer_deg: float = 15.0
    """|delta| limit (paper: 15 degrees)."""
    lane_change_start_after_p_m: float = 0.0
    """Where the target line leaves the acceleration-lane centre, in m downstream of P (negative: before P)."""
    lane_change_length_m: float = 60.0
    """Length of the half-cosine blend into the main-lane centre (m); 0 makes the target a step."""
    geometry: RampGeometry = field(default_factory=RampGeometry)
    """The ramp: the acceleration-lane centre is at y = -R_w, the main-lane centre at y = 0, P at x = -L_m."""

    def __post_init__(self) -> None:
        require(self.near_distance_m > 0, "two_point.near_distance_m", self.near_distance_m, "> 0")
        require(
            self.far_distance_m > self.near_distance_m,
            "two_point.far_distance_m",
            self.far_distance_m,
            f"> two_point.near_distance_m ({self.near_distance_m})",
        )
        for name in ("k_far", "k_near", "k_integral"):
            require(getattr(self, name) >= 0, f"two_point.{name}", getattr(self, name), ">= 0")
        require(self.step_s > 0, "two_point.step_s", self.step_s, "> 0")
        require(0 < self.max_steer_deg < 60, "two_point.max_steer_deg", self.max_steer_deg, "0 < deg < 60")
        require(self.lane_change_length_m >= 0, "two_point.lane_change_length_m", self.lane_change_length_m, ">= 0")

    @property
    def lane_change_start_x_m(self) -> float:
        """Paper x where the target line leaves the acceleration-lane centre."""
        return self.geometry.x_p_m + self.lane_change_start_after_p_m

    def target_y_m(self, x_m: ArrayLike) -> FloatArray:
        """y of the target lane centre line at x."""
        x = np.asarray(x_m, dtype=np.float64)
        start, length = self.lane_change_start_x_m, self.lane_change_length_m
        y_accel = -self.geometry.lane_width_m
        if length == 0:
            return np.where(x < start, y_accel, 0.0)
        u = np.clip((x - start) / length, 0.0, 1.0)
        return y_accel * 0.5 * (1.0 + detmath.cos(math.pi * u))


@dataclass(frozen=True)
class TwoPointState:
    """Memory of the model per vehicle: last visual angles and the steering angle (rad), arrays of shape (n,)."""

    theta_near_rad: FloatArray
    theta_far_rad: FloatArray
    steer_rad: FloatArray


def _wrap(angle: FloatArray) -> FloatArray:
    return (angle + math.pi) % (2 * math.pi) - math.pi


def visual_angles(
    x_m: ArrayLike, y_m: ArrayLike, heading_rad: ArrayLike, wheelbase_m: float, cfg: TwoPointConfig
) -> tuple[FloatArray, FloatArray]:
    """(theta_near, theta_far): directions of the two points seen from the front axle, relative to the heading."""
    phi = np.atleast_1d(np.asarray(heading_rad, dtype=np.float64))
    ex = np.atleast_1d(np.asarray(x_m, dtype=np.float64)) + wheelbase_m * detmath.cos(phi)
    ey = np.atleast_1d(np.asarray(y_m, dtype=np.float64)) + wheelbase_m * detmath.sin(phi)
    out = []
    for d in (cfg.near_distance_m, cfg.far_distance_m):
        px = ex + d
        py = cfg.target_y_m(px)
        out.append(_wrap(detmath.atan2(py - ey, px - ex) - phi))
    return out[0], out[1]


def initial_state(
    x_m: ArrayLike,
    y_m: ArrayLike,
    heading_rad: ArrayLike,
    wheelbase_m: float,
    cfg: TwoPointConfig,
    steer_rad: ArrayLike = 0.0,
) -> TwoPointState:
    """State at handover: the current angles (so the first angle rates are zero) and the current steer."""
    near, far = visual_angles(x_m, y_m, heading_rad, wheelbase_m, cfg)
    steer = np.broadcast_to(np.asarray(steer_rad, dtype=np.float64), near.shape).copy()
    return TwoPointState(near, far, steer)


def steer(
    state: TwoPointState,
    x_m: ArrayLike,
    y_m: ArrayLike,
    heading_rad: ArrayLike,
    wheelbase_m: float,
    cfg: TwoPointConfig,
) -> tuple[FloatArray, TwoPointState]:
    """One dT of the two-point model: the new steering angle (rad) and the updated state."""
    near, far = visual_angles(x_m, y_m, heading_rad, wheelbase_m, cfg)
    d_steer = (
        cfg.k_far * _wrap(far - state.theta_far_rad)
        + cfg.k_near * _wrap(near - state.theta_near_rad)
        + cfg.k_integral * near * cfg.step_s
    )
    limit = math.radians(cfg.max_steer_deg)
    new_steer = np.clip(state.steer_rad + d_steer, -limit, limit)
    return new_steer, TwoPointState(near, far, new_steer)
