"""The scenario table (rampmerge.campaigns.eval_scenarios, experiments/rl/eval_scenarios.py): its paired columns by
hand, the families' configs, and its bad input."""

from __future__ import annotations

import math
import runpy
import types
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.campaigns import eval_scenarios
from rampmerge.campaigns.evaluation import per_seed
from rampmerge.families import FAMILIES

SCRIPT = Path(__file__).resolve().parents[2] / "experiments" / "rl" / "eval_scenarios.py"


def _cell(successes: list[int], vehicles: list[int], objective: list[float]) -> tuple[dict, object, float]:
    rows = [
        {"seed": i, "success": s, "merging_vehicles": n, "objective_total": o}
        for i, (s, n, o) in enumerate(zip(successes, vehicles, objective, strict=True))
    ]
    total_success, total = sum(successes), sum(vehicles)
    agg = {"merging_vehicles": float(total), "objective_per_vehicle": sum(objective) / total}
    agg["objective_per_vehicle_ci_half"] = 1.0
    for outcome in ("success", "collision", "road_edge", "timeout"):
        k = total_success if outcome == "success" else (total - total_success if outcome == "collision" else 0)
        agg.update({f"{outcome}_rate": k / total, f"{outcome}_ci_low": 0.0, f"{outcome}_ci_high": 1.0})
    return agg, per_seed(rows), 2.0


def test_rows_pair_with_cacc_tp_on_the_same_family_and_compare_the_policy_with_its_paper_road():
    results = {
        ("paper", "cacc-tp"): _cell([4, 5], [4, 5], [40.0, 50.0]),
        ("paper", "rl-lateral"): _cell([4, 5], [4, 5], [44.0, 50.0]),
        ("taper", "cacc-tp"): _cell([4, 6], [4, 6], [40.0, 60.0]),
        ("taper", "rl-lateral"): _cell([3, 6], [4, 6], [48.0, 66.0]),
    }
    row = eval_scenarios._row("taper", "rl-lateral", results)
    # per seed: success share -0.25, 0; objective per vehicle +2, +1
    assert row["success_share_diff_vs_cacc_tp"] == pytest.approx(-0.125)
    assert row["objective_per_vehicle_diff_vs_cacc_tp"] == pytest.approx(1.5)
    assert row["paired_seeds"] == 2
    assert row["success_vs_paper"] == pytest.approx(0.9 - 1.0)
    alone = eval_scenarios._row("taper", "rl-lateral", {("taper", "rl-lateral"): results[("taper", "rl-lateral")]})
    assert math.isnan(alone["success_share_diff_vs_cacc_tp"]) and math.isnan(alone["success_vs_paper"])
    table = eval_scenarios.markdown(pd.DataFrame([eval_scenarios._row(f, c, results) for f, c in results]))
    assert table.count("\n") == 2 + len(results)
    assert "| taper | rl-lateral | 10 | 0.9000 [0.0000, 1.0000] |" in table


def test_each_cell_drives_its_familys_road_under_its_controller():
    row = eval_scenarios.CONTROLLERS[-1]
    config = eval_scenarios.family_config("lane-drop", row, "models/ppo_merge_lateral.npz")
    assert (config.geometry.layout, config.merge.controller, config.merge.on_violation) == (
        "lane-drop",
        "rl",
        "continue",
    )
    cacc_tp = eval_scenarios.CONTROLLERS[0]
    assert eval_scenarios.family_config("multilane", cacc_tp, "").geometry.main_lanes == 3
    assert eval_scenarios.family_config("paper", cacc_tp, "").geometry == type(config.geometry)()
    assert set(eval_scenarios.families(",".join(FAMILIES))) == set(FAMILIES)


@pytest.mark.parametrize(
    ("argv", "flag"),
    [(["--families", "roundabout"], "--families"), (["--only", "rl-full"], "--only"), (["--seeds", "0"], "--seeds")],
)
def test_bad_input_is_one_line_and_exit_2(argv, flag, capsys, tmp_path):
    script = types.SimpleNamespace(**runpy.run_path(str(SCRIPT)))
    assert script.main([*argv, "--out", str(tmp_path / "x"), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
    assert not (tmp_path / "x").exists()
