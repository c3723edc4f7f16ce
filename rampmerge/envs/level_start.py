"""The level start: a main-road vehicle level with the first ramp vehicle when it reaches P (numpy only).

Why: every collision of the shipped full policy was the first ramp vehicle steering into the main-road vehicle
that reached P level with it (docs/rl.md, "Safety shield"); the paper's start makes that case about one ramp
vehicle in 40, too rare for PPO to learn within the budget. ``env.level_start_share`` makes it frequent in
training.

:func:`level_start_specs` rewrites a platoon start (``traffic.mode = "platoon"``) so that ``main.0`` has
``ramp.0``'s speed and stands ``offset_m`` ahead of it in distance to P (both adjusting areas end at P, and
both lead their road, so with the same vehicle type and no one ahead both drive the same free-flow profile
and reach P ``offset_m`` apart). The rest of the main platoon moves with ``main.0``, keeping its spacing, and
moves back further where ``main.1`` would no longer be insertion-safe behind the new ``main.0``; vehicles
pushed off the start of the adjusting area are dropped. Whether an episode really started level is measured
at the takeover (:func:`level_at_takeover`), not assumed.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from rampmerge.traffic import VehicleSpec, insertion_gap_m
from rampmerge.traffic_config import TrafficConfig, VehicleConfig

LEVEL_WINDOW_M = 5.0
"""A main-road vehicle within this distance (m, in x) of the first ramp vehicle at P makes a level start."""
START_OFFSET_M = 3.0
"""The rewritten start puts main.0 within this distance (m) of ramp.0's distance to P: narrower than the window,
because the two diverge by up to ~4 m before the takeover (ramp.0 brakes at the junction while main.0 does
not)."""


def level_start_specs(
    specs: list[VehicleSpec],
    offset_m: float,
    lane_lengths_m: dict[str, float],
    adjusting_length_m: float,
    traffic: TrafficConfig,
    vehicle: VehicleConfig,
) -> list[VehicleSpec]:
    """``specs`` with ``main.0`` level with ``ramp.0`` at P (``offset_m`` ahead of it; see the module docstring).

    ``lane_lengths_m``: each origin's first-lane length (the adjusting area ends where it ends, at P).
    Unchanged when either road has no vehicle."""
    ramp = [s for s in specs if s.origin == "ramp"]
    main = sorted((s for s in specs if s.origin == "main"), key=lambda s: -s.depart_pos_m)  # main.0 first
    if not ramp or not main:
        return list(specs)
    lead_ramp = max(ramp, key=lambda s: s.depart_pos_m)
    to_p_m = lane_lengths_m["ramp"] - lead_ramp.depart_pos_m
    offset_m = min(offset_m, to_p_m)  # main.0 cannot start beyond P
    end_m = lane_lengths_m["main"]
    start_m = max(0.0, end_m - adjusting_length_m) + vehicle.length_m  # the smallest front position
    positions = np.array([s.depart_pos_m for s in main])
    speeds = np.array([s.depart_speed_mps for s in main])
    positions += (end_m - (to_p_m - offset_m)) - positions[0]
    speeds[0] = lead_ramp.depart_speed_mps
    if len(main) > 1:
        need = (
            vehicle.length_m
            + vehicle.min_gap_m
            + traffic.insertion_margin_m
            + float(insertion_gap_m(speeds[1:2], speeds[0:1], vehicle, traffic.insertion_speed_margin_mps)[0])
        )
        positions[1:] -= max(0.0, need - (positions[0] - positions[1]))
    kept = positions >= start_m
    moved = {
        s.vehicle_id: dataclasses.replace(s, depart_pos_m=float(x), depart_speed_mps=float(v))
        for s, x, v, keep in zip(main, positions, speeds, kept, strict=True)
        if keep
    }
    return [moved.get(s.vehicle_id, s) for s in specs if s.origin != "main" or s.vehicle_id in moved]


def level_at_takeover(ego_x_m: float, main_x_m: np.ndarray, window_m: float = LEVEL_WINDOW_M) -> bool:
    """Whether a main-road vehicle's x (front bumpers, paper frame) lies within ``window_m`` of the ego's."""
    return bool(np.any(np.abs(np.asarray(main_x_m) - ego_x_m) <= window_m))
