"""The merge layouts (geometry.layout): each built by netconvert and checked against its description, the taper's
narrowing in the drivable area (Hard-C, the kinematic test bed, SUMO's own lane changing judged on it), drawn by
render, and one Gymnasium / PettingZoo id per road family."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.config import config_from_dict
from rampmerge.control.collision import RoadArea, box_corners, road_edge_violation
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.families import ENV_NAMES, FAMILIES
from rampmerge.nets.build import build_net
from rampmerge.nets.check import first_difference
from rampmerge.nets.frame import load_frame
from rampmerge.nets.geometry import RampGeometry
from rampmerge.render.frame import ROAD_RGB, _road, view_of
from rampmerge.sim.evaluate import _off_the_taper
from rampmerge.sim.loop import TRAJECTORY_COLUMNS
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig

W = 3.75  # the paper's lane width
TAPER = RampGeometry(layout="taper")
LANE_DROP = RampGeometry(layout="lane-drop")


def test_a_layout_outside_the_list_is_refused_naming_the_field() -> None:
    with pytest.raises(
        ConfigError, match=r"^geometry\.layout: .cloverleaf. is invalid; allowed: parallel, taper, lane-drop$"
    ):
        config_from_dict({"geometry": {"layout": "cloverleaf"}})


def test_the_lane_drop_is_built_beside_the_main_road_and_refused_as_a_ramp(tmp_path) -> None:
    net = build_net(LANE_DROP, tmp_path)
    frame = load_frame(net)
    assert first_difference(frame, LANE_DROP) is None
    ramp = frame.lanes["ramp_0"]
    # the dropped lane runs straight at y = -R_w from the main road's start, beside it
    assert ramp.start_xy == pytest.approx((LANE_DROP.x_main_start_m, -W), abs=0.02)
    assert ramp.end_xy[1] == pytest.approx(-W, abs=0.02)
    assert "ramp" in (first_difference(frame, RampGeometry()) or "")  # not the paper's angled ramp
    # the merge zone and the lane's end at O are the parallel layout's
    assert frame.lanes["merge_zone_0"].end_xy[0] == pytest.approx(-4.0, abs=0.05)


def test_a_taper_narrows_the_merge_lane_linearly_from_p_to_o() -> None:
    assert TAPER.accel_edge_y_m(TAPER.x_p_m) == -1.5 * W
    assert TAPER.accel_edge_y_m(TAPER.x_p_m + 87.5) == pytest.approx(-W)  # half way: half the lane left
    assert TAPER.accel_edge_y_m(0.0) == -0.5 * W  # closed at O
    assert RampGeometry().accel_edge_y_m(-10.0) == -1.5 * W
    road, paper = RoadArea(TAPER), RoadArea(RampGeometry())
    # (x, y) points: the lane centre half way, the outer border half way, the main lane past O
    x, y = np.array([-87.5, -87.5, 10.0]), np.array([-W + 0.01, -1.4 * W, 0.0])
    assert road.points_on_road(x, y).tolist() == [True, False, True]
    assert paper.points_on_road(x, y).tolist() == [True, True, True]


@pytest.mark.parametrize("check", ["footprint", "corners"])
def test_a_vehicle_that_keeps_to_the_taper_lanes_centre_leaves_the_road_where_the_taper_reaches_it(check) -> None:
    # a 2 m wide car on the lane centre: its right side (y = -4.75 m) meets the edge -5.625 + 3.75 s at s = 0.233,
    # 40.8 m after P; its centre there is 2.25 m further back than its front corner
    def off(x_centre: float, geometry: RampGeometry) -> bool:
        corners = box_corners(x_centre, -W, 0.0, 4.5, 2.0)
        return bool(road_edge_violation(corners, RoadArea(geometry), check))

    x_p = TAPER.x_p_m
    assert not off(x_p + 40.8 - 2.25 - 0.3, TAPER)
    assert off(x_p + 40.8 - 2.25 + 0.3, TAPER)
    assert not off(x_p + 100.0, RampGeometry())
    # the taper's box reaches neither the main lane past O nor the ramp's tail before P
    assert not off(x_p - 2.0, TAPER) or off(x_p - 2.0, RampGeometry())
    assert not bool(road_edge_violation(box_corners(3.0, 0.0, 0.0, 4.5, 2.0), RoadArea(TAPER), check))
    assert not bool(road_edge_violation(box_corners(-1.0, -0.55, 0.0, 4.5, 1.8), RoadArea(TAPER), check))


def test_the_kinematic_test_bed_ends_a_lane_keeper_at_the_tapers_edge_not_at_o() -> None:
    def last_x(geometry: RampGeometry) -> tuple[str, float]:
        env = KinematicMergeEnv(KinematicMergeConfig(n_slots=1, merging_vehicles=1, geometry=geometry))
        env.reset(0)
        for _ in range(400):
            x = float(env._state.x_m[0])
            step = env.step(np.zeros((1, 2)))
            if step.outcome[0]:
                return step.outcome[0], x
        raise AssertionError("no outcome")

    taper_outcome, taper_x = last_x(TAPER)
    paper_outcome, paper_x = last_x(RampGeometry())
    assert (taper_outcome, paper_outcome) == ("road_edge", "road_edge")  # no steering: off at the edge or at O
    assert TAPER.x_p_m + 30.0 < taper_x < TAPER.x_p_m + 45.0
    assert paper_x > -10.0  # the rear axle, when the front corners pass O


def _rows(vehicle: str, points: list[tuple[float, str, float, float]]) -> list[tuple]:
    col = {name: i for i, name in enumerate(TRAJECTORY_COLUMNS)}
    rows = []
    for t, lane, x, y in points:
        row = [0.0] * len(TRAJECTORY_COLUMNS)
        row[col["time_s"]], row[col["vehicle_id"]], row[col["origin"]] = t, vehicle, "ramp"
        row[col["lane_id"]], row[col["x_m"]], row[col["y_m"]], row[col["heading_rad"]] = lane, x, y, 0.0
        rows.append(tuple(row))
    return rows


def test_sumo_lane_changing_is_judged_on_the_tapers_drivable_area() -> None:
    late = _rows("ramp.0", [(0.0, "merge_zone_0", -150.0, -W), (1.0, "merge_zone_0", -100.0, -W)])
    early = _rows("ramp.1", [(0.0, "merge_zone_0", -160.0, -W), (1.0, "merge_zone_1", -100.0, 0.0)])
    crashed = _rows("ramp.2", [(0.0, "merge_zone_0", -100.0, -W)])
    outcomes = {"ramp.0": "success", "ramp.1": "success", "ramp.2": "collision"}
    taper = config_from_dict({"geometry": {"layout": "taper"}})
    judged = _off_the_taper(taper, late + early + crashed, outcomes)
    assert judged == {"ramp.0": "road_edge", "ramp.1": "success", "ramp.2": "collision"}
    assert _off_the_taper(config_from_dict({}), late + early + crashed, outcomes) == outcomes


def test_render_draws_the_taper_and_the_lane_drop() -> None:
    def pixel(geometry: RampGeometry, x: float, y: float) -> tuple[int, ...]:
        view = view_of(geometry, 960, 240)
        r, c = view.pixel_of(x, y)
        return tuple(int(v) for v in _road(geometry, view)[r, c])

    assert pixel(RampGeometry(), -20.0, -1.3 * W) == ROAD_RGB
    assert pixel(TAPER, -20.0, -1.3 * W) != ROAD_RGB  # the taper has closed there
    assert pixel(TAPER, -160.0, -1.3 * W) == ROAD_RGB
    assert pixel(LANE_DROP, -300.0, -W) == ROAD_RGB  # the dropped lane beside the main road
    assert pixel(RampGeometry(), -300.0, -W) != ROAD_RGB


def test_the_scripted_v2x_scenario_drives_the_dropped_lane_beside_the_main_road() -> None:
    scn = MergeScenario(MergeScenarioConfig(geometry=LANE_DROP, interferers=0), np.random.default_rng(0))
    on_ramp = scn.road == 1
    assert on_ramp.any()
    _, ys = scn._road_xy(np.full((1, scn.n_scenario), 50.0))
    assert ys[0, on_ramp] == pytest.approx(-W)


def test_every_family_has_an_id_and_its_tables() -> None:
    gymnasium = pytest.importorskip("gymnasium")
    import rampmerge.envs as envs

    assert set(ENV_NAMES) == set(FAMILIES)
    for family, env_id in ENV_NAMES.items():
        assert envs.ENV_IDS[env_id] == FAMILIES[family]
        assert env_id in gymnasium.registry
        assert gymnasium.registry[env_id].kwargs.get("family", {}) == FAMILIES[family]
    with pytest.raises(ConfigError, match=r"^env_id: .rampmerge/Nowhere-v0. is invalid; allowed: rampmerge/Merge-v0"):
        envs.parallel_env("rampmerge/Nowhere-v0")
