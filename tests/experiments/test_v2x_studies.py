"""The ESB-SPS studies (rampmerge.campaigns.platform_figure, esb_regimes_figure; the scripts experiments/v2x/
fig_platform.py, fig_esb_regimes.py): their sweeps cover the planned cells, and their reductions compute paired
differences and signs as stated (hand-made runs tables)."""

from __future__ import annotations

import json

import pandas as pd
import pytest

from rampmerge.campaigns import esb_regimes_figure, platform_figure, v2x_study
from rampmerge.sweep.paired import paired_differences
from rampmerge.sweep.spec import parse_sweep, plan_runs
from rampmerge.v2x.profiles import SWITCH_NAMES


def test_platform_cases_are_default_each_switch_profile_and_all_but_one():
    cases = platform_figure.cases("all")
    assert cases["default"] == [] and cases["profile"] == list(SWITCH_NAMES)
    assert [c for c in cases if c.startswith("add:")] == [f"add:{n}" for n in SWITCH_NAMES]
    for n in SWITCH_NAMES:
        assert cases[f"add:{n}"] == [n]
        assert set(cases[f"drop:{n}"]) == set(SWITCH_NAMES) - {n}
    assert len(cases) == 2 + 2 * len(SWITCH_NAMES)


@pytest.mark.parametrize("quick", [False, True])
def test_every_study_sweep_plans_distinct_valid_runs(quick):
    """Each generated sweep passes the sweep's own checks (unknown keys, bad values, duplicate cells refused)."""
    p_reg = esb_regimes_figure.QUICK if quick else esb_regimes_figure.FULL
    p_plat = platform_figure.QUICK if quick else platform_figure.FULL
    specs = {
        **esb_regimes_figure.specs(p_reg),
        "switches": platform_figure.spec(p_plat),
        "choices": platform_figure.choices_spec(p_plat),
        "released": platform_figure.released_spec(p_plat),
    }
    for name, data in specs.items():
        plans = plan_runs(parse_sweep(data, name))
        assert len({p.run_id for p in plans}) == len(plans), name
    full = esb_regimes_figure.specs(esb_regimes_figure.FULL)
    assert full["threshold"]["grid"]["v2x.mac.rsrp_threshold_dbm"] == [-110.0, -105.0, -100.0, -95.0, -90.0]
    assert full["threshold"]["grid"]["interferers"] == [0, 20, 40, 60]
    assert full["layout"]["grid"]["v2x.mac.subchannels"] == [2, 3, 4, 5]
    assert full["layout"]["grid"]["v2x.mac.rri_ms"] == [20, 50, 100]


def _runs(cells: list[dict], values: dict[tuple, list[float]]) -> pd.DataFrame:
    """A runs table: for each cell and scheme, one row per seed with the given AOR values."""
    rows = []
    for cell in cells:
        for scheme in v2x_study.SCHEMES:
            for seed, v in enumerate(values[(json.dumps(cell, sort_keys=True), scheme)]):
                rows.append({**cell, "v2x.mac.scheme": scheme, "seed": seed, "aor_80ms_100m": v,
                             "peor_2m_100m": v / 2})  # fmt: skip
    return pd.DataFrame(rows)


def test_paired_reduction_and_sign_by_hand(tmp_path):
    cells = [{"interferers": 0}, {"interferers": 40}]
    key = lambda c: json.dumps(c, sort_keys=True)  # noqa: E731
    values = {
        (key(cells[0]), "standard"): [0.10, 0.20, 0.30],
        (key(cells[0]), "enhanced"): [0.08, 0.17, 0.28],  # -0.02, -0.03, -0.02: fresher
        (key(cells[0]), "enhanced-resource"): [0.10, 0.20, 0.30],  # identical
        (key(cells[1]), "standard"): [0.10, 0.10, 0.10],
        (key(cells[1]), "enhanced"): [0.20, 0.25, 0.22],  # +0.10, +0.15, +0.12: staler
        (key(cells[1]), "enhanced-resource"): [0.12, 0.08, 0.10],  # +0.02, -0.02, 0: spans 0
    }
    folder = tmp_path / "sweep"
    folder.mkdir()
    _runs(cells, values).to_csv(folder / "runs.csv", index=False)
    runs = v2x_study.read_runs(folder)
    metrics = v2x_study.paired_metrics(runs)
    table = paired_differences(runs, "scheme", "standard", v2x_study.READINGS, ["interferers"], metrics)
    table = table.rename(columns={"treatment": "reading"})
    aor = table[table["metric"] == "aor_80ms_100m"].set_index(["reading", "interferers"])
    assert aor.loc[("enhanced", 0), "mean"] == pytest.approx(-0.07 / 3)
    assert aor.loc[("enhanced", 40), "mean"] == pytest.approx(0.37 / 3)
    assert aor.loc[("enhanced-resource", 40), "mean"] == pytest.approx(0.0, abs=1e-12)
    signs = {k: v2x_study.significant(r) for k, r in aor.iterrows()}
    assert signs == {("enhanced", 0): "-", ("enhanced", 40): "+", ("enhanced-resource", 0): "0",
                     ("enhanced-resource", 40): "0"}  # fmt: skip
    v2x_study.write_table(table, tmp_path / "t.csv")
    assert (tmp_path / "t.csv").read_text().splitlines()[0].endswith(",sign")


def test_platform_case_labels_are_read_back_from_the_runs_table():
    labels = platform_figure.cases("quick")
    runs = pd.DataFrame({"v2x.switches": [json.dumps(sw) for sw in labels.values()]})
    assert platform_figure._case_of_runs(runs, labels) == list(labels)


def test_lines_cells_are_named_by_the_factor_they_change():
    """The runs table holds every cell key's resolved value: the paper's density in cells that do not change it."""
    from rampmerge.v2x.scenarios import MergeScenarioConfig

    paper = MergeScenarioConfig()
    assert (paper.density_min_veh_per_km, paper.density_max_veh_per_km) == esb_regimes_figure.PAPER_DENSITY
    nan = float("nan")
    common = {"scenario.density_min_veh_per_km": 28.0, "scenario.density_max_veh_per_km": 35.0,
              "scenario.interferer_box_m": nan, "v2x.channel.environment_height_m": 1.0}  # fmt: skip
    name = esb_regimes_figure._line_name
    assert name(common) == "paper"
    assert name({**common, "v2x.channel.environment_height_m": 0.0}) == "h_E 0 m"
    assert name({**common, "scenario.interferer_box_m": "[-575.0, -175.0, -55.0, 5.0]"}) == "authors' box"
    low = {**common, "scenario.density_min_veh_per_km": 14.0, "scenario.density_max_veh_per_km": 17.5}
    assert name(low) == "density 14-17.5/km"


def test_released_selection_study_differs_only_in_the_selection_switches():
    spec = platform_figure.released_spec(platform_figure.FULL)
    released, stock = (set(c["v2x.switches"]) for c in spec["cases"])
    assert released == set(SWITCH_NAMES)
    assert released - stock == set(platform_figure.mac_selection_switches())
    assert {"no-step-5", "last-period-sensing", "counter-expiry"} <= released - stock
    assert "sinr-x4" in stock and "truth-neighbours" in stock
