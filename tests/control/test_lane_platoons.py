"""Per-lane virtual platoons (rampmerge.control.lane_platoons): which main lanes a believed vehicle is on, by hand,
and that a follower's leader is the nearest vehicle ahead sharing one of its lanes."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control.cacc import follow_request
from rampmerge.control.lane_platoons import covered_lanes, on_merge_lane, shares_a_lane

W = 3.75  # lane width: lane k spans y in [(k - 1/2) W, (k + 1/2) W)
CAR = 2.0  # vehicle width


def lanes_of(road: str, y_m: float, main_lanes: int = 3) -> tuple[int, int]:
    low, high = covered_lanes(np.array([road]), np.array([y_m]), CAR, W, main_lanes)
    return int(low[0]), int(high[0])


def test_a_vehicle_is_on_the_lanes_its_footprint_overlaps():
    assert lanes_of("MAIN", 0.0) == (0, 0)
    assert lanes_of("MAIN", 3.75) == (1, 1)
    assert lanes_of("MAIN", 7.5) == (2, 2)
    # the line between lanes 0 and 1 is at y = 1.875: a footprint y +- 1 crosses it for 0.875 < y < 2.875
    assert lanes_of("MAIN", 0.87) == (0, 0)
    assert lanes_of("MAIN", 1.0) == (0, 1)
    assert lanes_of("MAIN", 2.85) == (0, 1)
    assert lanes_of("MAIN", 2.88) == (1, 1)
    # past the outer lanes: counted on the nearest one
    assert lanes_of("MAIN", -3.0) == (0, 0)
    assert lanes_of("MAIN", 12.0) == (2, 2)
    assert lanes_of("MAIN", 12.0, main_lanes=1) == (0, 0)


def test_the_ramp_and_the_acceleration_lane_are_on_the_merge_lane_wherever_they_lie():
    assert lanes_of("MERGE", -16.9) == (0, 0)
    assert lanes_of("MERGING", -3.75) == (0, 0)
    assert lanes_of("MERGING", 1.5) == (0, 0)


def beliefs(rows: list[tuple[str, float, str, float]]) -> BeliefSet:
    ids, projected, roads, ys = zip(*rows, strict=True)
    return BeliefSet.from_columns(
        vehicle_id=np.array(ids), projected_m=np.array(projected), road=np.array(roads), y_m=np.array(ys),
        length_m=np.full(len(rows), 4.5), speed_mps=np.full(len(rows), 15.0),
    )  # fmt: skip


SCENE = beliefs(
    [
        ("ramp.0", -220.0, "MERGE", -17.0),  # on the ramp, just ahead of the main-road followers
        ("main.lane1.0", -200.0, "MAIN", 3.75),
        ("main.0", -180.0, "MAIN", 0.0),
        ("main.lane2.0", -150.0, "MAIN", 7.5),
    ]
)


def leader_of(ego_id: str, ego_projected_m: float, road: str, y_m: float) -> str | None:
    mates = shares_a_lane(road, y_m, SCENE.road, SCENE.y_m, CAR, W, 3)
    request = follow_request(ego_id, ego_projected_m, 2.5, SCENE, mates)
    return None if request is None else request.leader_id


def test_lane_1_and_2_never_follow_the_ramp_lane_0_does():
    assert leader_of("f0", -240.0, "MAIN", 0.0) == "ramp.0"  # the virtual platoon of the merge lane
    assert leader_of("f1", -240.0, "MAIN", 3.75) == "main.lane1.0"
    assert leader_of("f2", -240.0, "MAIN", 7.5) == "main.lane2.0"
    assert leader_of("r1", -240.0, "MERGE", -17.0) == "ramp.0"
    assert leader_of("r1", -219.0, "MERGE", -17.0) == "main.0"  # past ramp.0: lane 0's next, not lane 1's
    # changing from lane 0 to lane 1: on both, so the nearest of both lanes leads
    assert leader_of("c", -240.0, "MAIN", 2.0) == "ramp.0"
    assert leader_of("c", -210.0, "MAIN", 2.0) == "main.lane1.0"
    # the paper's rule (no mask): whoever is nearest ahead, whatever the lane
    assert follow_request("f2", -240.0, 2.5, SCENE).leader_id == "ramp.0"


@given(
    st.lists(st.tuples(st.sampled_from(["MAIN", "MERGE", "MERGING"]), st.floats(-20.0, 15.0)), min_size=1, max_size=8)
)
def test_with_one_main_lane_everyone_shares_the_lane_and_sharing_is_symmetric(rows):
    roads = np.array([r for r, _ in rows])
    ys = np.array([y for _, y in rows])
    for road, y in rows:
        assert shares_a_lane(road, y, roads, ys, CAR, W, 1).all()
    for i, (road, y) in enumerate(rows):
        mask = shares_a_lane(road, y, roads, ys, CAR, W, 3)
        assert mask[i]
        for j in np.flatnonzero(mask):
            assert shares_a_lane(roads[j], ys[j], roads[i : i + 1], ys[i : i + 1], CAR, W, 3)[0]


def test_a_merging_vehicle_sees_the_vehicles_on_the_merge_lane_only():
    mask = on_merge_lane(SCENE.road, SCENE.y_m, CAR, W, 3)
    assert SCENE.vehicle_id[mask].tolist() == ["ramp.0", "main.0"]
    # one changing from lane 1 into lane 0 already overlaps it
    assert on_merge_lane(np.array(["MAIN", "MAIN"]), np.array([2.8, 2.9]), CAR, W, 3).tolist() == [True, False]
