"""The twin campaign (rampmerge.campaigns.v2x_training, experiments/rl/v2x_training.py): the twins differ in
their beliefs only, and the twin table's paired differences and cost ratios are computed as stated (hand-made
results)."""

from __future__ import annotations

import runpy
import types
from pathlib import Path

import pandas as pd
import pytest

pytest.importorskip("torch")

from rampmerge.campaigns import v2x_training
from rampmerge.config_io import from_mapping
from rampmerge.envs.belief_mixture import PAPER_MIXTURE
from rampmerge.rl.train_sumo import TrainConfig

SCRIPT = Path(__file__).resolve().parents[2] / "experiments" / "rl" / "v2x_training.py"


def _script():
    """The script's globals, run from its file (it is not on the import path; ``main`` is not run)."""
    return types.SimpleNamespace(**runpy.run_path(str(SCRIPT)))


@pytest.mark.parametrize("kind", list(v2x_training.KINDS))
def test_the_twins_differ_in_their_beliefs_only(kind):
    cfgs = {
        c: from_mapping(TrainConfig, v2x_training.training_mapping(kind, c, 1, False)) for c in v2x_training.CONDITIONS
    }
    truth, v2x, mixture = (cfgs[c] for c in v2x_training.CONDITIONS)
    assert truth.scenario.beliefs.mode == "perfect" and truth.env.belief_mixture == ()
    assert (v2x.scenario.beliefs.mode, v2x.scenario.beliefs.interferers, v2x.scenario.v2x.mac.scheme) == (
        "v2x",
        20,
        "enhanced",
    )
    assert mixture.env.belief_mixture == PAPER_MIXTURE
    for other in (v2x, mixture):
        assert other.ppo == truth.ppo and other.workers == truth.workers
        assert other.scenario.merge == truth.scenario.merge and other.env.reward == truth.env.reward
    assert truth.ppo.seed == 1 and truth.ppo.init_policy == v2x_training.KINDS[kind][1]


def _seeds(success: list[int], collision: list[int]) -> pd.DataFrame:
    df = pd.DataFrame({"seed": range(len(success)), "success": success, "collision": collision, "merging_vehicles": 4})
    df["success_share"] = df["success"] / df["merging_vehicles"]
    return df.set_index("seed")


def test_twin_rows_pair_by_evaluation_seed_and_pool_the_training_seeds():
    results = {
        ("lateral", "truth", 0): ({}, _seeds([4, 3, 4], [0, 1, 0])),
        ("lateral", "v2x-enhanced", 0): ({}, _seeds([4, 4, 4], [0, 0, 0])),
        ("lateral", "truth", 1): ({}, _seeds([2, 4, 4], [2, 0, 0])),
        ("lateral", "v2x-enhanced", 1): ({}, _seeds([2, 4, 3], [2, 0, 1])),
        ("lateral", "shipped", -1): ({}, _seeds([4, 4, 4], [0, 0, 0])),
    }
    policies = pd.DataFrame(
        {
            "kind": ["lateral"] * 4,
            "trained_on": ["truth", "v2x-enhanced", "truth", "v2x-enhanced"],
            "train_seed": [0, 0, 1, 1],
            "train_wall_s_per_iteration": [5.0, 12.0, 6.0, 15.0],
        }
    )
    twins = v2x_training.twin_rows(results, policies).set_index("train_seed")
    # seed 0: differences 0, +1/4, 0; seed 1: 0, 0, -1/4; pooled: the six
    assert twins.loc[0, "success_share_diff_vs_truth_twin"] == pytest.approx(0.25 / 3)
    assert twins.loc[1, "success_share_diff_vs_truth_twin"] == pytest.approx(-0.25 / 3)
    assert twins.loc["pooled", "success_share_diff_vs_truth_twin"] == pytest.approx(0.0)
    assert twins.loc["pooled", "paired_seeds"] == 6
    assert twins.loc[0, "collision_share_diff_vs_truth_twin"] == pytest.approx(-0.25 / 3)
    assert twins.loc[0, "iteration_cost_vs_twin"] == pytest.approx(12 / 5)
    assert twins.loc["pooled", "iteration_cost_vs_twin"] == pytest.approx(13.5 / 5.5)


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--kinds", "wide"], "--kinds"),
        (["--conditions", "v2x-enhanced"], "--conditions"),
        (["--conditions", "truth,truth"], "--conditions"),
        (["--train-seeds", "a"], "--train-seeds"),
        (["--seeds", "0"], "--seeds"),
        (["--jobs", "0"], "--jobs"),
        (["--eval-beliefs", "sensors"], "--eval-beliefs"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(argv, field, tmp_path, capsys):
    assert _script().main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and field in err
    assert not (tmp_path / "out").exists()
