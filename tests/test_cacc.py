"""Leader choice and follow requests on beliefs (pure, no SUMO)."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from rampmerge.beliefs.state import Belief, BeliefSet
from rampmerge.control.cacc import follow_request, free_flow_speed_mps


def belief(vid: str, projected: float, speed: float = 15.0, road: str = "MAIN") -> Belief:
    return Belief(vid, projected, projected, 0.0, speed, 0.0, road, 4.5, 0.0, 0.0)


def test_nearest_ahead_across_roads_and_gap_convention():
    beliefs = BeliefSet.of([belief("m1", -100.0), belief("r1", -120.0, 14.0, "MERGE"), belief("m2", -200.0)])
    req = follow_request("m2", -200.0, 2.5, beliefs)
    # leader r1 (on the ramp): gap = -120 - 4.5 - (-200) - 2.5 = 73.0
    assert req is not None
    assert req.leader_id == "r1"
    assert req.gap_m == 73.0
    assert req.leader_speed_mps == 14.0


def test_no_one_ahead_is_free_flow():
    beliefs = BeliefSet.of([belief("a", -50.0), belief("b", -60.0)])
    assert follow_request("a", -50.0, 2.5, beliefs) is None
    assert follow_request("b", -60.0, 2.5, beliefs).leader_id == "a"


def test_own_entry_is_skipped_even_with_ties():
    beliefs = BeliefSet.of([belief("a", -50.0), belief("b", -50.0), belief("c", -10.0)])
    assert follow_request("a", -50.0, 2.5, beliefs).leader_id == "c"


@given(st.lists(st.floats(-500, 100, allow_nan=False), min_size=1, max_size=30, unique=True), st.floats(-500, 100))
def test_leader_is_the_minimum_strictly_ahead(positions, ego):
    beliefs = BeliefSet.of([belief(f"v{i}", p) for i, p in enumerate(positions)])
    req = follow_request("ego", ego, 0.0, beliefs)
    ahead = [p for p in positions if p > ego]
    if not ahead:
        assert req is None
    else:
        assert req.gap_m == min(ahead) - 4.5 - ego


def test_free_flow_rule():
    assert free_flow_speed_mps(15.0, 3.0, 0.1, 20.0, 25.0) == 15.3
    assert free_flow_speed_mps(19.9, 3.0, 0.1, 20.0, 25.0) == 20.0
    assert free_flow_speed_mps(19.9, 3.0, 0.1, 30.0, 20.0) == 20.0
