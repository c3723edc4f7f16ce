"""Metrics on hand-computed samples, the scenario, and the `v2x pdr` command."""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.v2x.cli import add_parser
from rampmerge.v2x.metrics import (
    aoi_over_rate,
    latest_delivery_index,
    link_average_aoi,
    position_error_over_rate,
)
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig


def test_aor_and_peor_hand_computed():
    aoi = np.array([30.0, 50.0, 90.0, np.inf])
    dist = np.array([10.0, 60.0, 120.0, 40.0])
    got = aoi_over_rate(aoi, dist, [40, 100], [50, 150])
    # d=50: samples 0 (30) and 3 (inf) -> over 40: 1/2, over 100: 1/2; d=150: all four -> 3/4 and 1/4.
    np.testing.assert_allclose(got, [[0.5, 0.5], [0.75, 0.25]])
    err = np.array([0.5, 2.0, 6.0, 1.5])
    np.testing.assert_allclose(position_error_over_rate(err, dist, [1.0], [5, 100]), [[np.nan], [2 / 3]])


def test_latest_delivery_index_and_link_aoi():
    link = np.array([0, 0, 1, 0])
    deliv = np.array([10, 30, 15, 50])
    got = latest_delivery_index(link, deliv, np.array([0, 0, 1, 1, 2]), np.array([9, 35, 14, 99, 99]))
    np.testing.assert_array_equal(got, [-1, 1, -1, 2, -1])
    # Periodic 20 ms generation, constant 8 ms latency, nothing lost: average AoI = 8 + 20/2 = 18.
    g = np.arange(0, 2000, 20)
    res = link_average_aoi(g, g + 8, 20, g.size)
    assert res.average_aoi_ms == pytest.approx(18.0)
    assert res.lower_bound_ms == pytest.approx(18.0) and res.independent_loss_ms == pytest.approx(18.0)


def test_merge_scenario_geometry_and_interferers_stay_in_box():
    scn = MergeScenario(MergeScenarioConfig(interferers=10, duration_s=20.0), np.random.default_rng(0))
    ms = np.arange(0, 22000, 50)
    x, y, _ = scn.interferer_xy(ms)
    x0, x1, y0, y1 = scn.box
    assert np.all((x >= x0 - 1e-9) & (x <= x1 + 1e-9) & (y >= y0 - 1e-9) & (y <= y1 + 1e-9))
    sx, sy = scn.scenario_xy(np.array([2000, 12000]))
    obs = scn.observed(np.array([2000]))[0]
    assert obs.sum() >= 5
    assert np.all((sx[0, obs] >= -375 - 1e-9) & (sx[0, obs] <= -175 + 1e-9))
    ramp = scn.road == 1
    np.testing.assert_allclose(sy[0, ~ramp], 0.0)
    assert np.all(sy[0, ramp] <= -3.75)


def parse(argv):
    ap = argparse.ArgumentParser()
    add_parser(ap.add_subparsers(required=True))
    return ap.parse_args(argv)


def test_pdr_cli_writes_identical_bytes_for_same_seed(tmp_path):
    argv = ["v2x", "pdr", "--density", "0.03", "--length-m", "1000", "--duration", "0.6", "--warmup", "0.4"]
    a, b = tmp_path / "a", tmp_path / "b"
    assert parse([*argv, "--out", str(a)]).func(parse([*argv, "--out", str(a)])) == 0
    args = parse([*argv, "--out", str(b)])
    assert args.func(args) == 0
    text = (a / "pdr.csv").read_text()
    assert text == (b / "pdr.csv").read_text()
    lines = text.splitlines()
    assert lines[0] == "distance_m,pdr,hd,below_threshold,propagation,collision,n_packets"
    assert len(lines) == 21
    first = [float(v) for v in lines[1].split(",")]
    assert first[1] > 0.8 and sum(first[1:6]) == pytest.approx(1.0, abs=1e-5)


@pytest.mark.parametrize(
    "extra",
    [
        ["--density", "-0.1"],
        ["--scheme", "nope"],
        ["--bler-table", "/does/not/exist.csv"],
        ["--t2", "150"],
        ["--rri-ms", "30"],
        ["--rbs-per-subchannel", "13"],
    ],
)
def test_pdr_cli_rejects_bad_flags_without_output(tmp_path, extra):
    out = tmp_path / "o"
    args = parse(["v2x", "pdr", "--duration", "0.2", "--out", str(out), *extra])
    with pytest.raises(ConfigError):
        args.func(args)
    assert not out.exists()


def test_pdr_vehicle_count_is_bounded_at_its_edge_before_any_memory_is_taken(tmp_path):
    """density x length beyond MAX_PDR_VEHICLES is refused by _build_pdr (100 000 vehicles died in a MemoryError)."""
    from rampmerge.v2x.cli import MAX_PDR_VEHICLES, _build_pdr

    edge = parse(["v2x", "pdr", "--density", "1", "--length-m", str(MAX_PDR_VEHICLES), "--out", str(tmp_path)])
    highway, _ = _build_pdr(edge)
    assert highway.vehicles == MAX_PDR_VEHICLES
    beyond = parse(["v2x", "pdr", "--density", "1", "--length-m", "100000", "--out", str(tmp_path / "o")])
    with pytest.raises(ConfigError) as info:
        beyond.func(beyond)
    assert info.value.field == "--density" and "100000" in info.value.allowed
    assert not (tmp_path / "o").exists()


def test_pdr_cli_progress_bar_counts_simulated_ms_on_a_terminal_only(tmp_path, capsys):
    import contextlib
    import io

    from rampmerge.cli import main

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    argv = ["v2x", "pdr", "--density", "0.03", "--length-m", "1000", "--duration", "0.25", "--warmup", "0.4"]
    terminal = Terminal()
    with contextlib.redirect_stderr(terminal):
        assert main([*argv, "--out", str(tmp_path / "a")]) == 0
    assert "v2x pdr: 100%" in terminal.getvalue() and "650/650" in terminal.getvalue()  # 0.4 + 0.25 s, whole ms
    quiet = Terminal()
    with contextlib.redirect_stderr(quiet):
        assert main([*argv, "--quiet", "--out", str(tmp_path / "b")]) == 0
    assert quiet.getvalue() == ""
    assert main([*argv, "--out", str(tmp_path / "c")]) == 0
    assert capsys.readouterr().err == ""  # stderr not a terminal (a log): no bar
    assert (tmp_path / "a" / "pdr.csv").read_bytes() == (tmp_path / "b" / "pdr.csv").read_bytes()
    assert (tmp_path / "a" / "pdr.csv").read_bytes() == (tmp_path / "c" / "pdr.csv").read_bytes()
