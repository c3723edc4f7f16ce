"""Which follow requests ``cacc.virtual_leader_braking = "comfort"`` bounds (rampmerge.control.cacc.comfort_bounded):
a leader on the other road while both are before P, never a leader on the follower's own road."""

from __future__ import annotations

import pytest

from rampmerge.control.cacc import FollowRequest, comfort_bounded

X_P = -175.0


def request(road: str, front_m: float) -> FollowRequest:
    return FollowRequest(-5.5, 15.0, "other", road, front_m)


@pytest.mark.parametrize(
    ("ego_road", "ego_m", "leader_road", "leader_m", "bounded"),
    [
        ("MAIN", -300.0, "MERGE", -290.0, True),  # a ramp vehicle leads a main-road one, both before P
        ("MERGE", -300.0, "MAIN", -290.0, True),  # and the other way round
        ("MAIN", -300.0, "MAIN", -290.0, False),  # a physical leader keeps the full authority
        ("MERGE", -300.0, "MERGE", -290.0, False),
        ("MAIN", -180.0, "MERGING", -170.0, False),  # the leader is past P: it can be met
        ("MERGING", -170.0, "MAIN", -160.0, False),  # the follower is past P
        ("MAIN", -176.0, "MERGE", -175.5, True),  # both still before P
    ],
)
def test_only_a_virtual_leader_before_p_is_bounded(ego_road, ego_m, leader_road, leader_m, bounded):
    assert comfort_bounded(request(leader_road, leader_m), ego_road, ego_m, X_P) is bounded


def test_a_request_without_the_leaders_road_is_never_bounded():
    assert not comfort_bounded(FollowRequest(-5.5, 15.0, "other"), "MAIN", -300.0, X_P)
