"""The RL figures tell the two policies apart: an rl run of the lateral policy file is the rl-lateral controller,
and CACC-TP's duplicate run (the sweeps grid over both policy paths) is dropped."""

from __future__ import annotations

import pandas as pd

from rampmerge.campaigns import rl_figures


def test_runs_are_labelled_by_policy_and_cacc_tp_duplicates_dropped():
    runs = pd.DataFrame(
        {
            "run_id": ["a", "b", "c", "d"],
            "seed": [1, 1, 1, 1],
            "merge.controller": ["rl", "rl", "cacc-tp", "cacc-tp"],
            "merge.policy": ["models/ppo_merge.npz", rl_figures.LATERAL_POLICY] * 2,
        }
    )
    out = rl_figures.label_controllers(runs)
    assert out["merge.controller"].tolist() == ["rl", "rl-lateral", "cacc-tp"]
    assert out["run_id"].tolist() == ["a", "b", "c"]
    assert set(out["merge.controller"]) == set(rl_figures.CONTROLLERS)
    plain = runs.drop(columns="merge.policy")
    assert rl_figures.label_controllers(plain).equals(plain)  # a sweep without the policy grid is left as it was
