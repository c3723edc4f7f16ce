"""A vehicle off every lane under V2X beliefs: the sidelink still gets a ROAD code for its packets.

Found by the V2X evaluation table: on seed 7 000 072 the lateral policy behind the predictive shield, with
enhanced-V2X beliefs and 20 interferers, runs two ramp vehicles over the road edge; evaluation drives on
(``merge.on_violation = "continue"``), and the provider raised KeyError: 'OFFROAD' building their packets. An
off-road vehicle now keeps sending the road it was last on (``V2xBeliefProvider._road_code``)."""

from __future__ import annotations

import dataclasses

from rampmerge.config import ExperimentConfig
from rampmerge.sim.evaluate import evaluate_seed, evaluation_config


def test_road_edge_under_v2x_is_an_outcome_not_a_crash():
    base = ExperimentConfig()
    beliefs = dataclasses.replace(base.beliefs, mode="v2x", interferers=20)
    v2x = dataclasses.replace(base.v2x, mac=dataclasses.replace(base.v2x.mac, scheme="enhanced"))
    config = dataclasses.replace(base, beliefs=beliefs, v2x=v2x)
    config = evaluation_config(config, "rl", "models/ppo_merge_lateral.npz", None, "predictive")
    row = evaluate_seed(config, 7_000_072)
    assert row["road_edge"] >= 1
    assert row["success"] + row["collision"] + row["road_edge"] + row["timeout"] == row["merging_vehicles"]
