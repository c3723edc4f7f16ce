"""The command line without rough edges: SUMO's own lane changing in ``evaluate``, the default policy, no NaN in a
printed interval, ``sweep --seeds/--set``, every written file named, quiet third-party logs and no progress bar in
a log, count intervals within their range, one name per meaning in the progress columns.

The refusals (a flag against a ``--set``, ``--policy`` without ``rl``, a typo's "did you mean") are rows of
tests/test_bad_input.py; this file checks what the accepted commands do.
"""

from __future__ import annotations

import argparse
import logging
import math
import re
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.cli import main
from rampmerge.cli_args import SHIPPED_POLICY, refuse_contradiction
from rampmerge.errors import ConfigError
from rampmerge.render.scene import DEFAULT_SIZE_PX
from rampmerge.report import cli as report_cli

REPO = Path(__file__).resolve().parents[1]
DEMO_SWEEP = REPO / "experiments" / "demo_sweep_quick.toml"


def written(out: Path, line: str) -> set[str]:
    """The names a ``wrote DIR/a, b, c/`` line lists (``{x,y}.csv`` expanded), folders with their slash."""
    listed = line.removeprefix(f"wrote {out}/")
    names: set[str] = set()
    for part in listed.split(", "):
        if found := re.fullmatch(r"\{(.*)\}(\..*)", part):
            names.update(f"{stem}{found.group(2)}" for stem in found.group(1).split(","))
        else:
            names.add(part)
    return names


def on_disk(out: Path) -> set[str]:
    """What a command left in ``out``, as a wrote line names it (hidden lock files are not results)."""
    return {p.name + ("/" if p.is_dir() else "") for p in out.iterdir() if not p.name.startswith(".")}


def wrote_line(stdout: str) -> str:
    lines = [line for line in stdout.splitlines() if line.startswith("wrote ")]
    assert len(lines) == 1, stdout
    return lines[0]


def test_evaluate_runs_sumo_lane_changing_and_says_n_1_for_one_seed(tmp_path, capsys):
    out = tmp_path / "ev"
    argv = ["evaluate", "--controller", "sumo-lc", "--set", "merge.controller=sumo-lc", "--seeds", "1", "--quiet"]
    assert main([*argv, "--out", str(out)]) == 0  # a --set that agrees with the flag is accepted
    printed = capsys.readouterr().out
    assert printed.startswith("sumo-lc on 1 seeds"), printed
    assert "nan" not in printed.lower() and "n = 1" in printed, printed
    assert "policy" not in printed.splitlines()[0]
    table = pd.read_csv(out / "evaluation.csv")
    assert table["controller"][0] == "sumo-lc" and table["shielded_vehicles"][0] == 0
    assert written(out, wrote_line(printed)) == on_disk(out) == {"evaluation.csv", "evaluation_episodes.csv", "runs/"}


def test_evaluate_rl_without_policy_runs_the_shipped_lateral_policy_and_says_so(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["evaluate", "--seeds", "1", "--quiet", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert printed.splitlines()[0].startswith(f"policy {SHIPPED_POLICY} (the shipped lateral policy"), printed
    table = pd.read_csv(out / "evaluation.csv")
    assert table["controller"][0] == "rl" and table["policy"][0] == SHIPPED_POLICY
    assert "nan" not in printed.lower()


def test_the_evaluation_report_never_prints_nan():
    from rampmerge.campaigns.evaluation import report_lines

    rates = {f"{k}{p}": v for k in ("success", "collision", "road_edge", "timeout") for p, v in
             (("_rate", 0.5), ("_ci_low", 0.1), ("_ci_high", 0.9))}  # fmt: skip
    base = {"merging_vehicles": 4.0, "episodes": 1.0, "sumo_collisions": 0.0, "shielded_vehicles": 0.0,
            "shielded_steps": 0.0, "backup_unsafe_steps": 0.0, **rates}  # fmt: skip
    one_seed = {**base, "objective_per_vehicle": 83.7, "objective_per_vehicle_ci_half": math.nan,
                "max_abs_lateral_accel_mps2": math.nan, "max_abs_lateral_jerk_mps3": math.nan}  # fmt: skip
    text = "\n".join(report_lines(one_seed, "sumo-lc", 1, "perfect", "none"))
    assert "nan" not in text.lower() and "83.7 (n = 1 seed, no interval)" in text, text
    two_seeds = {**one_seed, "objective_per_vehicle_ci_half": 2.5, "max_abs_lateral_accel_mps2": 1.25}
    text = "\n".join(report_lines(two_seeds, "rl", 2, "perfect", "backup"))
    assert "83.7 +- 2.5" in text and "1.2 m/s^2" in text and "backup unsafe" in text, text
    nobody = {**one_seed, "merging_vehicles": 0.0, "objective_per_vehicle": math.nan}
    nobody.update({key: math.nan for key in rates})
    text = "\n".join(report_lines(nobody, "rl", 1, "perfect", "none"))
    assert "nan" not in text.lower() and "no merging vehicles" in text, text


def test_compare_prints_n_instead_of_a_nan_interval():
    from rampmerge.report.cli import _interval

    assert _interval(math.nan, math.nan, 1) == "n = 1"
    assert _interval(-1.0, 2.5, 3) == "[-1, 2.5]"


@pytest.mark.parametrize(
    ("flag", "set_to"),
    [(5, "5"), (5.0, "5"), (True, "true"), (("fcd", "tripinfo"), '["fcd", "tripinfo"]'), ("v2x", "v2x")],
)
def test_a_set_that_agrees_with_its_flag_is_accepted(flag, set_to):
    refuse_contradiction([f"a.b={set_to}"], "--flag", flag, "a.b")
    refuse_contradiction(["a.c=1"], "--flag", flag, "a.b")  # another field: nothing to contradict


@pytest.mark.parametrize(("flag", "set_to"), [(5, "6"), (1, "true"), (("fcd",), '["tripinfo"]'), ("v2x", "x")])
def test_a_set_that_contradicts_its_flag_is_one_line_naming_both(flag, set_to):
    with pytest.raises(ConfigError) as refused:
        refuse_contradiction([f"a.b={set_to}"], "--flag", flag, "a.b")
    assert refused.value.field == "--flag" and "--set a.b=" in str(refused.value)
    assert "\n" not in str(refused.value)


def test_run_names_beliefs_csv_among_the_files_written(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--set", "sim.duration_s=1", "--seed", "3", "--log-beliefs", "--out", str(out)]) == 0
    names = written(out, wrote_line(capsys.readouterr().out))
    assert "beliefs.csv" in names and names == on_disk(out), names


def test_sweep_seeds_and_set_override_the_file_and_name_every_file(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["sweep", str(DEMO_SWEEP), "--seeds", "1", "--set", "sim.duration_s=1", "--jobs", "1", "--out", str(out)]
    assert main(argv) == 0
    captured = capsys.readouterr()
    runs = pd.read_csv(out / "runs.csv")
    assert list(runs["seed"]) == [1, 1]  # the first of the file's seeds 1, 2, 3, in each of its two cells
    assert set(runs["sim.duration_s"]) == {1.0}
    assert (out / "sweep.toml").read_text().startswith("# run with --seeds 1 --set sim.duration_s=1 ")
    assert written(out, wrote_line(captured.out)) == on_disk(out)
    assert "sweep:" not in captured.err  # no progress bar when stderr is not a terminal


def test_sweep_seeds_keep_the_first_n_and_set_goes_under_the_grid():
    from rampmerge.sweep.spec import parse_sweep, plan_runs, with_overrides

    spec = parse_sweep({"seeds": {"count": 5, "start": 7}, "base": {"sim": {"duration_s": 3.0}},
                        "grid": {"traffic": {"density_max_veh_per_km": [30.0, 35.0]}}})  # fmt: skip
    overrides = ["sim.duration_s=1", "vehicle.headway_s=1.5"]
    quick = with_overrides(spec, 2, overrides)
    assert quick.seeds == (7, 8) and quick.grid == spec.grid
    assert quick.base == {"sim": {"duration_s": 1}, "vehicle": {"headway_s": 1.5}}
    full = {plan.run_id for plan in plan_runs(with_overrides(spec, None, overrides))}
    quick_runs = {plan.run_id for plan in plan_runs(quick)}
    assert len(quick_runs) == 4 and quick_runs < full  # the whole sweep's first runs: it resumes from them
    for seeds in (0, 6):
        with pytest.raises(ConfigError, match="--seeds"):
            with_overrides(spec, seeds)
    for key in ("traffic.density_max_veh_per_km", "traffic"):
        with pytest.raises(ConfigError, match="--set"):
            with_overrides(spec, None, [f"{key}=1"])


def test_count_intervals_stay_within_their_range_and_measurements_stay_as_they_are():
    from rampmerge.stats import describe
    from rampmerge.sweep.spec import parse_sweep, plan_runs
    from rampmerge.sweep.tables import aggregate_rows

    spec = parse_sweep({"seeds": [1, 2], "runner": "episode"})
    plans = plan_runs(spec)
    metrics = ({"emergency_brakes": 0, "objective_total": 0.0, "merged": False},
               {"emergency_brakes": 9, "objective_total": 9.0, "merged": True})  # fmt: skip
    _, rows = aggregate_rows(spec, plans, [(p, {"metrics": m}) for p, m in zip(plans, metrics, strict=True)])
    by_metric = {row["metric"]: row for row in rows}
    t_interval = describe([0.0, 9.0])
    assert t_interval["ci95_low"] < 0 and t_interval["ci95_high"] > 9  # what an unclipped count would get
    count = by_metric["emergency_brakes"]
    assert count["ci95_low"] == 0.0 and count["ci95_high"] == t_interval["ci95_high"]
    assert count["ci95_half_width"] == t_interval["ci95_half_width"] and count["mean"] == 4.5
    share = by_metric["merged"]
    assert (share["ci95_low"], share["ci95_high"]) == (0.0, 1.0)
    measured = by_metric["objective_total"]
    assert {k: measured[k] for k in t_interval} == t_interval


def test_train_quiets_torchrl_unless_verbose_and_draws_no_bar_in_a_log(tmp_path, capsys, monkeypatch):
    pytest.importorskip("torchrl")
    import rampmerge.rl.train_sumo as train_sumo

    seen: list[bool] = []

    def fake_train(cfg, out, on_iteration=None, **kwargs):  # the CLI around training, not training itself
        seen.append(logging.getLogger("torchrl").isEnabledFor(logging.INFO))
        row = {"iteration": 1.0, "env_steps": 10.0, "mean_episode_reward": -1.0, "success_rate": 0.0,
               "collision_rate": 0.0, "road_edge_rate": 1.0, "env_steps_per_s": 5.0}  # fmt: skip
        on_iteration(row)
        return out / train_sumo.POLICY_NAME

    monkeypatch.setattr(train_sumo, "train_from_config", fake_train)
    assert main(["train", "--iterations", "1", "--out", str(tmp_path / "a")]) == 0
    captured = capsys.readouterr()
    assert seen == [False] and "\r" not in captured.err, captured.err
    assert wrote_line(captured.out).endswith("progress.csv, checkpoint.pt, policy.npz, train_config.toml")
    assert main(["-v", "train", "--iterations", "1", "--out", str(tmp_path / "b")]) == 0
    assert seen == [False, True]


def test_the_level_start_progress_column_is_not_named_like_the_config_key():
    pytest.importorskip("torch")
    from rampmerge.rl.ppo import level_start_columns
    from rampmerge.rl.ppo_io import current_columns

    columns = level_start_columns([(True, "success"), (False, "collision")])
    assert columns == {"level_start_episode_share": 0.5, "level_start_collision_rate": 0.0}
    assert list(current_columns({"iteration": 1.0, "level_start_share": 0.5})) == [
        "iteration",
        "level_start_episode_share",
    ]
    for log in sorted((REPO / "models").glob("*progress.csv")):
        header = log.read_text().splitlines()[0].split(",")
        assert "level_start_share" not in header, log
        if "level_start_collision_rate" in header:
            assert "level_start_episode_share" in header, log


def test_v2x_pdr_names_its_config_among_the_files_written(tmp_path, capsys):
    out = tmp_path / "pdr"
    argv = ["v2x", "pdr", "--density", "0.03", "--length-m", "1000", "--duration", "0.6", "--warmup", "0.4"]
    assert main([*argv, "--quiet", "--out", str(out)]) == 0
    names = written(out, wrote_line(capsys.readouterr().out))
    assert names == on_disk(out) == {"pdr.csv", "pdr_config.json"}


def test_render_help_states_the_default_frame_size_render_uses():
    # the help keeps the size as a literal, so that ``--help`` does not import numpy; this ties it to the scene's
    parser = argparse.ArgumentParser()
    report_cli.add_parser(parser.add_subparsers())
    render = next(
        action.choices["render"] for action in parser._actions if isinstance(action, argparse._SubParsersAction)
    )
    size = next(action for action in render._actions if "--size" in action.option_strings)
    assert f"default {DEFAULT_SIZE_PX[0]}x{DEFAULT_SIZE_PX[1]}:" in size.help
