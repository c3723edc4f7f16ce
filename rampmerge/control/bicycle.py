"""Kinematic bicycle model (paper section "Kinematic Bicycle Mode", after Polack et al. 2017). Pure numpy.

Reference point: the **rear axle centre** (x, y) in the paper frame; the heading Phi is the body angle
(rad, counter-clockwise from +x). With the paper's explicit Euler step of length dT:

    x   += v cos(Phi) dT
    y   += v sin(Phi) dT
    v    = clip(v + a dT, v_min, v_max)
    Phi += v tan(delta) dT / L          ("tan", our default)   or   v delta dT / L   ("linear", as printed)

The paper prints ``v delta / L``; ``v tan(delta) / L`` is the exact kinematic form for a rear-axle
reference point. Below 15 degrees the two differ by at most 2.3 % (tan(0.262) = 0.268), so the choice
barely matters, and both are shipped (:attr:`BicycleConfig.steering_law`). x, y and Phi use the speed
*before* the update, as the paper's equation does.

SUMO reports the **front-bumper centre** of a vehicle. With overhangs split evenly between front and rear
(length l, wheelbase L, overhang (l - L) / 2 at each end), the front bumper lies (l + L) / 2 ahead of
the rear axle and the body centre L / 2 ahead of it; with the default L = l = 4.5 m the rear axle is the
rear bumper and the front axle the front bumper. Every function is vectorised over vehicles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from rampmerge import detmath
from rampmerge.config_io import require

SteeringLaw = Literal["tan", "linear"]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class BicycleConfig:
    """Vehicle and actuator limits of the kinematic bicycle model (paper defaults)."""

    wheelbase_m: float = 4.5
    """L: wheelbase (paper: "L is wheel base" and the vehicle is a rectangle of length L, so 4.5 m)."""
    length_m: float = 4.5
    """Body length l (paper: 4.5 m); with ``wheelbase_m`` it fixes the front/rear overhangs."""
    width_m: float = 2.0
    """Body width W (paper: 2.0 m)."""
    step_s: float = 0.1
    """dT (paper: 100 ms)."""
    min_speed_mps: float = 0.0
    """v_min (paper: 0 m/s)."""
    max_speed_mps: float = 25.0
    """v_max (paper: 25 m/s)."""
    min_accel_mps2: float = -3.0
    """a_min (paper: -3.0 m/s^2); commands are clipped to [a_min, a_max]."""
    max_accel_mps2: float = 3.0
    """a_max (paper: 3.0 m/s^2)."""
    max_steer_deg: float = 15.0
    """|delta| limit (paper: 15 degrees); commands are clipped to [-max, max]."""
    max_steer_rate_deg_per_s: float | None = None
    """Steering-rate limit |d delta / dt| (deg/s); ``None`` (the paper) applies the commanded angle at once.
    A real actuator manages roughly 30-60 deg/s of road-wheel angle."""
    steering_law: SteeringLaw = "tan"
    """Heading update: "tan" (v tan(delta) / L, exact kinematics) or "linear" (v delta / L, as printed)."""

    def __post_init__(self) -> None:
        for name in ("wheelbase_m", "length_m", "width_m", "step_s", "max_speed_mps", "max_accel_mps2"):
            value = getattr(self, name)
            require(value > 0, f"bicycle.{name}", value, "> 0")
        require(self.wheelbase_m <= self.length_m, "bicycle.wheelbase_m", self.wheelbase_m, "<= bicycle.length_m")
        require(
            0 <= self.min_speed_mps < self.max_speed_mps,
            "bicycle.min_speed_mps",
            self.min_speed_mps,
            f"0 .. < bicycle.max_speed_mps ({self.max_speed_mps})",
        )
        require(self.min_accel_mps2 < 0, "bicycle.min_accel_mps2", self.min_accel_mps2, "< 0")
        require(0 < self.max_steer_deg < 60, "bicycle.max_steer_deg", self.max_steer_deg, "0 < deg < 60")
        if self.max_steer_rate_deg_per_s is not None:
            require(
                self.max_steer_rate_deg_per_s > 0,
                "bicycle.max_steer_rate_deg_per_s",
                self.max_steer_rate_deg_per_s,
                "> 0 or absent",
            )

    @property
    def max_steer_rad(self) -> float:
        return math.radians(self.max_steer_deg)


@dataclass(frozen=True)
class BicycleState:
    """Rear-axle pose, speed and the steering angle last applied, one entry per vehicle (arrays of shape (n,))."""

    x_m: FloatArray
    y_m: FloatArray
    speed_mps: FloatArray
    heading_rad: FloatArray
    steer_rad: FloatArray

    @classmethod
    def of(
        cls,
        x_m: ArrayLike,
        y_m: ArrayLike,
        speed_mps: ArrayLike,
        heading_rad: ArrayLike = 0.0,
        steer_rad: ArrayLike = 0.0,
    ) -> BicycleState:
        """Broadcast scalars or arrays into a state of float64 arrays."""
        arrays = np.broadcast_arrays(
            *(np.atleast_1d(np.asarray(a, dtype=np.float64)) for a in (x_m, y_m, speed_mps, heading_rad, steer_rad))
        )
        return cls(*(a.copy() for a in arrays))


def applied_steer_rad(command_rad: ArrayLike, previous_rad: ArrayLike, config: BicycleConfig) -> FloatArray:
    """The steering angle the actuator reaches this step: rate-limited, then clipped to +-max_steer."""
    command = np.asarray(command_rad, dtype=np.float64)
    previous = np.asarray(previous_rad, dtype=np.float64)
    if config.max_steer_rate_deg_per_s is not None:
        max_change = math.radians(config.max_steer_rate_deg_per_s) * config.step_s
        command = previous + np.clip(command - previous, -max_change, max_change)
    return np.clip(command, -config.max_steer_rad, config.max_steer_rad)


def yaw_rate_radps(speed_mps: ArrayLike, steer_rad: ArrayLike, config: BicycleConfig) -> FloatArray:
    """dPhi/dt = v tan(delta) / L ("tan") or v delta / L ("linear")."""
    steer = np.asarray(steer_rad, dtype=np.float64)
    curvature = detmath.tan(steer) if config.steering_law == "tan" else steer
    return np.asarray(speed_mps, dtype=np.float64) * curvature / config.wheelbase_m


def step(state: BicycleState, accel_mps2: ArrayLike, steer_rad: ArrayLike, config: BicycleConfig) -> BicycleState:
    """One dT step of the paper's kinematic bicycle model (commands clipped to the configured limits)."""
    accel = np.clip(np.asarray(accel_mps2, dtype=np.float64), config.min_accel_mps2, config.max_accel_mps2)
    steer = applied_steer_rad(steer_rad, state.steer_rad, config)
    dt = config.step_s
    v = state.speed_mps
    return BicycleState(
        x_m=state.x_m + v * detmath.cos(state.heading_rad) * dt,
        y_m=state.y_m + v * detmath.sin(state.heading_rad) * dt,
        speed_mps=np.clip(v + accel * dt, config.min_speed_mps, config.max_speed_mps),
        heading_rad=state.heading_rad + yaw_rate_radps(v, steer, config) * dt,
        steer_rad=np.broadcast_to(steer, v.shape).astype(np.float64),
    )


def front_axle_y(y_rear_m: ArrayLike, heading_rad: ArrayLike, wheelbase_m: float) -> FloatArray:
    """y_f = y_r + L sin(Phi), the paper's front-wheel y."""
    return np.asarray(y_rear_m, dtype=np.float64) + wheelbase_m * detmath.sin(np.asarray(heading_rad, dtype=np.float64))


def _forward_offset_m(length_m: float, wheelbase_m: float) -> float:
    # Rear axle -> front bumper with overhangs split evenly: L + (l - L) / 2.
    return 0.5 * (length_m + wheelbase_m)


def front_bumper_from_rear_axle(
    x_m: ArrayLike, y_m: ArrayLike, heading_rad: ArrayLike, length_m: float = 4.5, wheelbase_m: float = 4.5
) -> tuple[FloatArray, FloatArray]:
    """SUMO's reported position (front-bumper centre) of a rear-axle pose."""
    d = _forward_offset_m(length_m, wheelbase_m)
    phi = np.asarray(heading_rad, dtype=np.float64)
    return np.asarray(x_m, dtype=np.float64) + d * detmath.cos(phi), np.asarray(
        y_m, dtype=np.float64
    ) + d * detmath.sin(phi)


def rear_axle_from_front_bumper(
    x_m: ArrayLike, y_m: ArrayLike, heading_rad: ArrayLike, length_m: float = 4.5, wheelbase_m: float = 4.5
) -> tuple[FloatArray, FloatArray]:
    """Inverse of :func:`front_bumper_from_rear_axle`."""
    d = _forward_offset_m(length_m, wheelbase_m)
    phi = np.asarray(heading_rad, dtype=np.float64)
    return np.asarray(x_m, dtype=np.float64) - d * detmath.cos(phi), np.asarray(
        y_m, dtype=np.float64
    ) - d * detmath.sin(phi)


def body_centre_from_rear_axle(
    x_m: ArrayLike, y_m: ArrayLike, heading_rad: ArrayLike, wheelbase_m: float = 4.5
) -> tuple[FloatArray, FloatArray]:
    """Centre of the body rectangle (L / 2 ahead of the rear axle with even overhangs): the collision box centre."""
    phi = np.asarray(heading_rad, dtype=np.float64)
    half = 0.5 * wheelbase_m
    return np.asarray(x_m, dtype=np.float64) + half * detmath.cos(phi), np.asarray(
        y_m, dtype=np.float64
    ) + half * detmath.sin(phi)


def lateral_accel_mps2(speed_mps: ArrayLike, steer_rad: ArrayLike, config: BicycleConfig) -> FloatArray:
    """Lateral (centripetal) acceleration v * dPhi/dt = v^2 tan(delta) / L (m/s^2): a comfort metric.

    15 degrees at 20 m/s gives 400 * 0.268 / 4.5 = 23.8 m/s^2, far beyond the ~2-4 m/s^2 passengers accept and
    beyond tyre grip (~9 m/s^2), which the kinematic model does not know about.
    """
    return np.asarray(speed_mps, dtype=np.float64) * yaw_rate_radps(speed_mps, steer_rad, config)


def lateral_jerk_mps3(lateral_accel: ArrayLike, step_s: float) -> FloatArray:
    """Finite-difference lateral jerk along the last axis (time); one entry fewer than the input."""
    return np.diff(np.asarray(lateral_accel, dtype=np.float64), axis=-1) / step_s
