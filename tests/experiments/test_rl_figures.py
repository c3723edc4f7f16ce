"""Table maths of the RL figures (rampmerge.campaigns.*_figure, the scripts experiments/rl/fig_*.py) on hand-made
inputs; no SUMO, no training."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path
from types import ModuleType

import pandas as pd
import pytest

from rampmerge.campaigns import angles_figure, objective_figure, rl_figures, training_figure
from rampmerge.figures import FigureError, seed_list
from rampmerge.stats import wilson
from rampmerge.sweep.paired import paired_differences

SCRIPTS = Path(__file__).resolve().parents[2] / "experiments" / "rl"


def _script(name: str) -> ModuleType:
    """A figure script loaded from its file (the scripts are not a package)."""
    spec = importlib.util.spec_from_file_location(name, SCRIPTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


DENSITY = objective_figure.DENSITY


def _runs() -> pd.DataFrame:
    rows = []
    for controller, success, collision in (("rl", 1, 3), ("cacc-tp", 4, 0)):
        for seed, objective in ((1, 40.0), (2, 80.0)):
            rows.append({
                "run_id": f"{controller}{seed}", "seed": seed, "merge.controller": controller, DENSITY: 20.0,
                "n_vehicles": 8, "n_merging_vehicles": 4, "objective_total": objective,
                "objective_sum_accel_sq": objective / 2, "objective_sum_abs_jerk": objective / 4,
                "objective_sum_abs_yaw_rate": objective / 4, "fuel_g": 160.0, "co2_g": 480.0,
                "merge_successes": success, "merge_hard_collisions": collision, "merge_road_edge_violations": 0,
                "merge_timeouts": 0,
            })  # fmt: skip
    return pd.DataFrame(rows)


def test_objective_per_vehicle_and_rates():
    derived = objective_figure.per_run(_runs())
    assert derived["controller"].tolist() == ["rl", "rl", "cacc-tp", "cacc-tp"]
    assert derived["objective_per_vehicle"].tolist() == [10.0, 20.0, 10.0, 20.0]
    assert derived["accel_sq_per_vehicle"].tolist() == [5.0, 10.0, 5.0, 10.0]
    assert derived["fuel_g_per_vehicle"].tolist() == [20.0] * 4
    assert derived["success_rate"].tolist() == [0.25, 0.25, 1.0, 1.0]
    table = objective_figure.cell_table(derived)
    row = table[(table["controller"] == "rl") & (table["metric"] == "objective_per_vehicle")].iloc[0]
    # mean 15, std 5 * sqrt(2), half width t(0.975, 1) * std / sqrt(2) = 12.7062 * 5
    assert row["mean"] == 15.0
    assert row["ci95_half_width"] == pytest.approx(12.7062047 * 5.0, rel=1e-6)


def test_pooled_rates_and_wilson():
    rates = objective_figure.pooled_rates(_runs()).set_index("controller")
    assert rates.loc["rl", "merging_vehicles"] == 8
    assert rates.loc["rl", "collision_rate"] == 0.75
    assert rates.loc["cacc-tp", "success_rate"] == 1.0
    low, high = wilson(0, 10)
    assert low == 0.0 and high == pytest.approx(0.2775, abs=1e-4)  # the textbook Wilson bound for 0/10
    assert all(math.isnan(v) for v in wilson(0, 0))


def test_paired_differences_on_derived_runs():
    derived = objective_figure.per_run(_runs())
    paired = paired_differences(derived, "controller", "cacc-tp", ["rl"], [DENSITY], ["success_rate"])
    assert paired["mean"].tolist() == [-0.75] and paired["n"].tolist() == [2]


def test_missing_column_is_a_figure_error():
    with pytest.raises(FigureError, match="lacks column 'fuel_g'"):
        objective_figure.per_run(_runs().drop(columns="fuel_g"))


def _takeover() -> tuple[pd.DataFrame, pd.DataFrame]:
    rows = []
    for controller, seed, vid, headings in (
        ("rl", 1, "ramp.0", [0.1, 0.3, 0.2]),
        ("rl", 2, "ramp.0", [0.2, -0.1]),
        ("cacc-tp", 1, "ramp.0", [0.05, 0.05, 0.0]),
    ):
        for k, h in enumerate(headings):
            rows.append({"controller": controller, "seed": seed, "vehicle_id": vid, "time_s": 3.0 + 0.1 * k,
                         "step_index": k, "t_since_handover_s": 0.1 * k, "heading_rad": h,
                         "steering_rad": h / 10})  # fmt: skip
    outcomes = pd.DataFrame({"controller": ["rl", "rl", "cacc-tp"], "seed": [1, 2, 1], "vehicle_id": ["ramp.0"] * 3,
                             "outcome": ["collision", "success", "success"]})  # fmt: skip
    return pd.DataFrame(rows), outcomes


def test_angle_envelope_is_over_all_vehicles():
    takeover, outcomes = _takeover()
    env = angles_figure.envelope(takeover)
    rl = env[(env["controller"] == "rl") & (env["quantity"] == "heading_rad")].set_index("t_since_handover_s")
    assert rl["n"].tolist() == [2, 2, 1]
    assert rl["max"].tolist() == pytest.approx([0.2, 0.3, 0.2])
    assert rl["min"].tolist() == pytest.approx([0.1, -0.1, 0.2])
    vehicles = angles_figure.vehicle_table(takeover, outcomes)
    assert vehicles["max_abs_heading_rad"].tolist() == pytest.approx([0.3, 0.2, 0.05])
    # steering 0.02 -> -0.01 in one 0.1 s step: 0.3 rad/s
    assert vehicles["max_abs_steering_rate_rad_per_s"].iloc[1] == pytest.approx(0.3)


def test_vehicle_outcome_rule():
    events = pd.DataFrame({
        "time_s": [1.0, 2.0, 5.0, 1.5],
        "event": ["handover", "hard_violation", "handover", "handover"],
        "vehicle_id": ["ramp.0", "ramp.0", "ramp.0", "ramp.1"],
        "detail": ["cacc->rl", "collision", "rl->cacc", "cacc->rl"],
    })  # fmt: skip
    traj = pd.DataFrame({"vehicle_id": ["ramp.0", "ramp.1", "main.0"], "time_s": [1.0, 1.5, 1.0],
                         "control_mode": ["rl", "rl", "cacc"]})  # fmt: skip
    out = rl_figures.vehicle_outcomes(events, traj).set_index("vehicle_id")
    assert out.loc["ramp.0", "outcome"] == "collision"  # reached O but violated Hard-C on the way
    assert out.loc["ramp.0", "release_s"] == 5.0
    assert out.loc["ramp.1", "outcome"] == "timeout"
    assert "main.0" not in out.index


def test_training_band_and_seed_parsing(tmp_path: Path):
    for seed, rewards in ((0, [-10.0, -6.0]), (1, [-20.0, -2.0]), (2, [-15.0])):
        folder = tmp_path / f"seed_{seed}"
        folder.mkdir()
        pd.DataFrame({"iteration": [1.0, 2.0][: len(rewards)], "mean_episode_reward": rewards,
                      "success_rate": [0.0] * len(rewards), "collision_rate": [0.5] * len(rewards),
                      "road_edge_rate": [0.5] * len(rewards)}).to_csv(folder / "progress.csv", index=False)  # fmt: skip
    progress = pd.concat([training_figure.read_progress(tmp_path / f"seed_{s}" / "progress.csv", s, "trained")
                          for s in (0, 1, 2)])  # fmt: skip
    band = training_figure.band(progress)
    reward = band[band["metric"] == "mean_episode_reward"].set_index("iteration")
    assert reward.loc[1, "n_seeds"] == 3 and reward.loc[1, "mean"] == -15.0
    assert reward.loc[1, "min"] == -20.0 and reward.loc[1, "max"] == -10.0
    assert reward.loc[2, "n_seeds"] == 2 and reward.loc[2, "mean"] == -4.0
    assert seed_list("--seeds", "0, 1,2") == [0, 1, 2]
    for bad in ("0,0", "a", "", "-1"):
        with pytest.raises(FigureError, match="--seeds"):
            seed_list("--seeds", bad)


def test_bad_out_folder_exits_2(tmp_path: Path, capsys: pytest.CaptureFixture[str]):
    assert _script("fig_objective").main(["--out", str(tmp_path / "none"), "--tables-only"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "runs.csv does not exist" in err[0]
    assert _script("fig_training").main(["--out", str(tmp_path), "--seeds", "x"]) == 2
