"""The evaluation table (rampmerge.campaigns.eval_table, experiments/rl/eval_table.py): the V2X rows' paired cost
against ground truth, by hand, and its bad input."""

from __future__ import annotations

import math
import runpy
import types
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.campaigns import eval_table
from rampmerge.campaigns.conditions import belief_config
from rampmerge.campaigns.evaluation import per_seed
from rampmerge.errors import RampmergeError

SCRIPT = Path(__file__).resolve().parents[2] / "experiments" / "rl" / "eval_table.py"


def _script():
    """The script's globals, run from its file (it is not on the import path; ``main`` is not run)."""
    return types.SimpleNamespace(**runpy.run_path(str(SCRIPT)))


def _seeds(successes: list[int], vehicles: list[int], objective: list[float]) -> pd.DataFrame:
    peaks = {"max_abs_lateral_accel_mps2": 1.0, "max_abs_lateral_jerk_mps3": 2.0}
    rows = [
        {"seed": i, "success": s, "merging_vehicles": n, "objective_total": o, **peaks}
        for i, (s, n, o) in enumerate(zip(successes, vehicles, objective, strict=True))
    ]
    return per_seed(rows)


def test_v2x_row_carries_the_paired_cost_against_ground_truth():
    truth = _seeds([4, 5, 6], [4, 5, 6], [40.0, 50.0, 60.0])
    v2x = _seeds([3, 5, 5], [4, 5, 6], [44.0, 50.0, 72.0])
    row = eval_table.table_row("rl-full", {"episodes": 3.0}, v2x, None, 1.0, "v2x-enhanced", truth)
    # success share per seed: -0.25, 0, -1/6; objective per vehicle: +1, 0, +2
    assert row["success_share_diff_vs_truth"] == pytest.approx((-0.25 - 1 / 6) / 3)
    assert row["objective_per_vehicle_diff_vs_truth"] == pytest.approx(1.0)
    assert row["paired_seeds_vs_truth"] == 3
    assert row["beliefs"] == "v2x-enhanced"
    own = eval_table.table_row("rl-full", {"episodes": 3.0}, truth, None, 1.0, "truth", truth)
    assert math.isnan(own["success_share_diff_vs_truth"])


def test_belief_conditions_configure_the_sidelink():
    cfg = belief_config("v2x-standard")
    assert (cfg.beliefs.mode, cfg.beliefs.interferers, cfg.v2x.mac.scheme) == ("v2x", 20, "standard")
    assert cfg.sim.safety_net is False  # ground truth never caps a command
    assert belief_config("truth").beliefs.mode == "perfect"


@pytest.mark.parametrize("value", ["v2x-magic", "truth,truth"])
def test_bad_beliefs_is_one_line_and_exit_2(value, capsys, tmp_path):
    assert _script().main(["--beliefs", value, "--out", str(tmp_path / "x"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--beliefs" in err
    assert not (tmp_path / "x").exists()


@pytest.mark.parametrize("content", [None, b"not a zip"])
def test_bad_lateral_policy_is_one_line_and_exit_2(content, capsys, tmp_path):
    policy = tmp_path / "policy.npz"
    if content is not None:
        policy.write_bytes(content)
    argv = ["--lateral-policy", str(policy), "--out", str(tmp_path / "x"), "--quick"]
    assert _script().main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: --lateral-policy: ")
    assert not (tmp_path / "x").exists()


def test_lateral_policy_replaces_the_lateral_rows_policy(monkeypatch, tmp_path):
    # the rl-lateral rows evaluate the named file, the full policy's rows keep theirs
    seen = []

    def fake_config(beliefs, controller, policy, _density, shield):
        seen.append(policy)
        raise RampmergeError("stop here")

    import rampmerge.sim.evaluate as evaluate

    monkeypatch.setattr(evaluate, "evaluation_config", fake_config)
    other = Path(__file__).resolve().parents[2] / "models" / "ppo_merge_lateral_extended.npz"
    argv = ["--lateral-policy", str(other), "--only", "rl-full,rl-lateral", "--out", str(tmp_path / "x"), "--quick"]
    assert _script().main(argv) == 2
    assert seen == [eval_table.FULL_POLICY]
    argv[3] = "rl-lateral"
    assert _script().main(argv) == 2
    assert seen[-1] == str(other)
