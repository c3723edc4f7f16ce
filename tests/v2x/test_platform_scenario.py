"""Issue 15, the authors' platform: reception gain and MCS-20 BLER, the scripted scenario's options, the AOR/PEOR
metric switches of the v2x-merge runner. Hand-computed cases that fail without the switch, and bad values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.seeding import aoi_merge_streams
from rampmerge.studies.aoi_merge import (
    TRUTH_WINDOW_M,
    MergeAoiRun,
    control_instant_samples,
    summary_row,
    truth_refreshes,
    validate_run,
)
from rampmerge.sweep.spec import parse_sweep, plan_runs
from rampmerge.v2x.beliefs import VehicleStates
from rampmerge.v2x.bler import BUILTIN_TABLES, MCS20_8RB_AWGN, R05_12RB, resolve_bler_table
from rampmerge.v2x.channel import noise_dbm, path_loss_db
from rampmerge.v2x.config import ChannelConfig, ReceptionConfig, SidelinkConfig
from rampmerge.v2x.mobility import RandomDirection
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig
from rampmerge.v2x.sidelink import SidelinkEngine

AUTHORS_BOX_M = (-575.0, -175.0, -55.0, 5.0)


# ---------------------------------------------------------------------------------------------- BLER and gain
def test_mcs20_table_is_the_nist_row_and_auto_does_not_pick_it():
    assert BUILTIN_TABLES["mcs20-8rb-awgn"] is MCS20_8RB_AWGN
    assert resolve_bler_table("mcs20-8rb-awgn", 8) is MCS20_8RB_AWGN
    # NIST PuschAwgnSisoBlerCurve row 80 (MCS 20, first transmission), read at its own grid points
    assert MCS20_8RB_AWGN.at(10.8) == pytest.approx(0.4664)
    assert MCS20_8RB_AWGN.at(11.6) == pytest.approx(0.0016)
    assert MCS20_8RB_AWGN.at(9.79) == 1.0 and MCS20_8RB_AWGN.at(11.61) == 0.0
    # between points: log-linear, 10.9 dB is the geometric mean of the 10.8 and 11.0 dB values
    assert MCS20_8RB_AWGN.at(10.9) == pytest.approx(math.sqrt(0.4664 * 0.2152))
    with pytest.raises(ConfigError, match="'auto' needs 10 or 12 PSSCH RBs, got 8"):
        resolve_bler_table("auto", 8)


def test_sinr_gain_shifts_the_tables_axis_and_the_sci_threshold():
    from rampmerge.v2x.channel_kernels import P_SCI_SINR_DB
    from rampmerge.v2x.reception_kernels import bler_at

    rx = ReceptionConfig(rbs_per_subchannel=10, bler_table="mcs20-8rb-awgn", sci_sinr_threshold_db=-3.0)
    plain = SidelinkEngine(SidelinkConfig(reception=rx), np.random.SeedSequence(0))
    gained = SidelinkEngine(
        SidelinkConfig(reception=ReceptionConfig(**{**rx.__dict__, "sinr_gain_db": 6.0})), np.random.SeedSequence(0)
    )
    assert plain._params[P_SCI_SINR_DB] == -3.0 and gained._params[P_SCI_SINR_DB] == -9.0
    np.testing.assert_array_equal(plain._bler_sinr_db, np.asarray(MCS20_8RB_AWGN.sinr_db))
    for sinr_db in (3.0, 4.5, 4.9, 5.0, 5.4, 5.61, 10.0):
        # the engine's curve with +6 dB is the table at SINR + 6
        expect = float(MCS20_8RB_AWGN.at(sinr_db + 6.0))
        assert bler_at(sinr_db, gained._bler_sinr_db, gained._bler_log10) == pytest.approx(expect, abs=1e-12)
    assert bler_at(5.0, plain._bler_sinr_db, plain._bler_log10) == 1.0  # without the gain: never decoded


def _two_vehicles_delivered(gain_db: float) -> int:
    """Two vehicles at rest whose SNR is 4 dB below the r05 table's start (BLER 1) for 2 s; packets delivered."""
    channel = ChannelConfig(shadowing_sigma_db=0.0)
    reception = ReceptionConfig(bler_table="r05-12rb", power_floor_dbm=-150.0, sinr_gain_db=gain_db)
    target_dbm = noise_dbm(channel, reception.rbs_per_subchannel) + R05_12RB.sinr_db[0] - 4.0
    grid_m = np.linspace(10.0, 5000.0, 200_001)
    prx_dbm = channel.tx_power_dbm - path_loss_db(grid_m, channel)
    gap_m = float(np.interp(-target_dbm, -prx_dbm, grid_m))

    def states(subframes: np.ndarray) -> VehicleStates:
        k = len(subframes)
        x = np.tile([0.0, gap_m], (k, 1))
        zero = np.zeros((k, 2))
        return VehicleStates(x, zero, zero, zero, np.zeros((k, 2), dtype=np.int64))

    eng = SidelinkEngine(SidelinkConfig(channel=channel, reception=reception), np.random.SeedSequence(1), ["a", "b"])
    return sum(eng.advance(t, states).generation_ms.size for t in range(100, 2001, 100))


def test_sinr_gain_decides_decoding_end_to_end():
    # SNR = -6 dB: BLER 1 as it is; with +20 dB the SINR (14 dB) is past the table's end: every packet decoded
    assert _two_vehicles_delivered(0.0) == 0
    assert _two_vehicles_delivered(20.0) > 150  # 2 vehicles x 100 packets, less the half-duplex overlaps


@pytest.mark.parametrize("gain", [-1.0, 20.5])
def test_sinr_gain_bad_values(gain):
    with pytest.raises(ConfigError, match=r"reception\.sinr_gain_db"):
        ReceptionConfig(sinr_gain_db=gain)
    with pytest.raises(ConfigError, match=r"v2x\.reception\.sinr_gain_db"):
        validate_run({"v2x": {"reception": {"sinr_gain_db": gain}}})


# ------------------------------------------------------------------------------------------ scripted scenario
def test_box_keeps_interferers_inside_and_still_during_pauses():
    scn = MergeScenario(
        MergeScenarioConfig(interferers=8, interferer_box_m=AUTHORS_BOX_M, interferer_pause_s=2.0, duration_s=30.0),
        np.random.default_rng(4),
    )
    assert scn.box == AUTHORS_BOX_M
    ms = np.arange(0, 32_000, 50)
    x, y, _ = scn.interferer_xy(ms)
    assert x.min() >= -575.0 and x.max() <= -175.0 and y.min() >= -55.0 and y.max() <= 5.0
    model = scn._interferers
    t_s = np.arange(0.0, 30.0, 0.05)
    px, py, _, speed = model.states(t_s)
    still = 0
    for i in range(model.n):
        for k in range(model._start_s.shape[1] - 1):
            end_s = model._start_s[i, k] + model._move_s[i, k]
            nxt_s = model._start_s[i, k + 1]
            assert nxt_s == pytest.approx(end_s + 2.0)  # a 2 s pause after every leg
            inside = (t_s >= end_s) & (t_s < nxt_s)
            if inside.any():
                still += int(inside.sum())
                assert np.ptp(px[inside, i]) == 0.0 and np.ptp(py[inside, i]) == 0.0
                assert np.all(speed[inside, i] == 0.0)
    assert still > 0
    # without pauses the same draws move on at once (the pause only delays the later legs)
    rng_a, rng_b = np.random.default_rng(9), np.random.default_rng(9)
    a = RandomDirection(3, AUTHORS_BOX_M, (1.0, 2.0), 5.0, 30.0, rng_a, pause_s=2.0)
    b = RandomDirection(3, AUTHORS_BOX_M, (1.0, 2.0), 5.0, 30.0, rng_b)
    np.testing.assert_array_equal(a._move_s, b._move_s)
    assert np.all(np.diff(a._start_s, axis=1) > np.diff(b._start_s, axis=1))
    first = a._move_s[:, 0] / 2  # halfway through the first leg both are at the same place
    for i in range(3):
        pa, pb = a.states(np.array([first[i]])), b.states(np.array([first[i]]))
        assert pa[0][0, i] == pytest.approx(pb[0][0, i]) and pa[1][0, i] == pytest.approx(pb[1][0, i])


def test_default_box_is_around_the_adjusting_area():
    scn = MergeScenario(MergeScenarioConfig(interferers=2), np.random.default_rng(0))
    assert scn.box[0] == pytest.approx(-375.0 - 5.0) and scn.box[1] == pytest.approx(-175.0 + 5.0)


def test_vehicles_per_road_gives_counts_in_range_in_the_authors_column():
    cfg = MergeScenarioConfig(vehicles_per_road=(6, 7))
    seen = set()
    for seed in range(12):
        scn = MergeScenario(cfg, np.random.default_rng(seed))
        for road in (0, 1):
            sigma = scn.sigma0_m[scn.road == road]
            n = sigma.size
            seen.add(n)
            assert 6 <= n <= 7
            spacing = 200.0 / (n - 1)
            assert np.all(np.abs(np.diff(sigma) - spacing) <= 3.0 + 1e-9)
            # the front vehicle: U(0, 5) m before the area, the main road's L_ramp - L_a further back
            shift = scn._ramp_len - 200.0 if road == 0 else 0.0
            assert -5.0 - shift <= sigma[-1] <= -shift
    assert seen == {6, 7}
    one = MergeScenario(MergeScenarioConfig(vehicles_per_road=(1, 1)), np.random.default_rng(0))
    assert one.n_scenario == 2


def test_poisson_traffic_is_not_a_column():
    scn = MergeScenario(MergeScenarioConfig(), np.random.default_rng(0))
    assert scn.n_scenario > 20  # ~1 km of road per side at 28-35 veh/km


@pytest.mark.parametrize(
    "key, value",
    [
        ("interferer_box_m", [-175.0, -575.0, -55.0, 5.0]),
        ("interferer_box_m", [-575.0, -175.0, 5.0, 5.0]),
        ("interferer_pause_s", -1.0),
        ("interferer_pause_s", 601.0),
        ("vehicles_per_road", [7, 6]),
        ("vehicles_per_road", [0, 3]),
        ("vehicles_per_road", [6, 201]),
    ],
)
def test_scenario_bad_values_name_the_field(key, value):
    with pytest.raises(ConfigError, match=rf"^scenario\.{key}: "):
        validate_run({"scenario": {key: value}})


def test_scenario_tuple_fields_check_their_length_and_types():
    with pytest.raises(ConfigError, match=r"scenario\.interferer_box_m: .*a list of 4 values"):
        validate_run({"scenario": {"interferer_box_m": [1.0, 2.0, 3.0]}})
    with pytest.raises(ConfigError, match=r"scenario\.vehicles_per_road: .*an integer"):
        validate_run({"scenario": {"vehicles_per_road": [6, 7.5]}})


# ------------------------------------------------------------------------------------------ the runner's keys
def test_run_keys_stay_and_are_refused_inside_scenario():
    resolved = validate_run({"interferers": 20, "duration_s": 10.0, "warmup_s": 1.0})
    assert (resolved["interferers"], resolved["duration_s"], resolved["warmup_s"]) == (20, 10.0, 1.0)
    assert not {"interferers", "duration_s", "warmup_s"} & set(resolved["scenario"])
    assert validate_run(resolved) == resolved  # the resolved config reads back (the sweep passes it to the run)
    run = MergeAoiRun(interferers=20, duration_s=10.0, warmup_s=1.0)
    assert (run.scenario_config().interferers, run.scenario_config().duration_s) == (20, 10.0)
    for key, value in (("interferers", 20), ("duration_s", 10.0), ("warmup_s", 1.0)):
        with pytest.raises(ConfigError, match=rf"^scenario\.{key}: .*the run's `{key}`"):
            validate_run({"scenario": {key: value}})
    with pytest.raises(ConfigError, match=r"scenario\.interferers"):
        MergeAoiRun(scenario=MergeScenarioConfig(interferers=3))


def test_sweep_sets_scenario_keys_and_the_run_hash_sees_them():
    spec = parse_sweep(
        {
            "runner": "v2x-merge",
            "seeds": [0],
            "base": {"scenario": {"vehicles_per_road": [6, 7]}, "stats_start_s": 5.0},  # TOML: scenario.x = ...
            "grid": {
                "scenario.interferer_box_m": [[-575, -175, -55, 5], [-400, -150, -60, 10]],
                "v2x.channel.environment_height_m": [0.0, 1.0],
                "threshold_inclusive": [False, True],
            },
        }
    )
    plans = plan_runs(spec)
    assert len({p.run_id for p in plans}) == len(plans) == 8
    first = plans[0].config
    assert first["scenario"]["interferer_box_m"] == [-575.0, -175.0, -55.0, 5.0]
    assert first["scenario"]["vehicles_per_road"] == [6, 7] and first["stats_start_s"] == 5.0
    assert first["v2x"]["channel"]["environment_height_m"] == 0.0 and first["threshold_inclusive"] is False
    assert {"truth_neighbours", "stats_start_s", "threshold_inclusive", "scenario"} <= set(validate_run({}))
    with pytest.raises(ConfigError, match=r"grid cell 0 .*scenario\.interferers"):
        plan_runs(parse_sweep({"runner": "v2x-merge", "seeds": [0], "grid": {"scenario.interferers": [5]}}))


@pytest.mark.parametrize(
    "config, field",
    [
        ({"stats_start_s": -1.0}, "stats_start_s"),
        ({"stats_start_s": 40.0}, "stats_start_s"),
        ({"threshold_inclusive": 1}, "threshold_inclusive"),
        ({"truth_neighbours": 1}, "truth_neighbours"),
        ({"truth_neighbours": 3}, "truth_neighbours"),
    ],
)
def test_metric_switch_bad_values(config, field):
    with pytest.raises(ConfigError, match=rf"^{field}: "):
        validate_run(config)


# ---------------------------------------------------------------------------------------- the metric switches
def test_inclusive_counting_on_hand_made_samples():
    samples = {
        "aoi_ms": np.array([40.0, 50.0, np.inf, 39.0]),
        "error_m": np.array([1.0, 0.5, np.inf, 2.0]),
        "distance_m": np.array([10.0, 10.0, 10.0, 60.0]),
    }
    grids = {"aoi_th_ms": (40.0,), "e_th_m": (1.0, 2.0), "d_m": (50.0, 100.0)}
    strict = summary_row(samples, MergeAoiRun(**grids))
    inclusive = summary_row(samples, MergeAoiRun(**grids, threshold_inclusive=True))
    # d = 50: the first three samples; AoI 40 counts only as >=
    assert strict["aor_40ms_50m"] == pytest.approx(2 / 3) and inclusive["aor_40ms_50m"] == 1.0
    assert strict["aor_40ms_100m"] == pytest.approx(2 / 4) and inclusive["aor_40ms_100m"] == pytest.approx(3 / 4)
    assert strict["peor_1m_50m"] == pytest.approx(1 / 3) and inclusive["peor_1m_50m"] == pytest.approx(2 / 3)
    assert strict["peor_2m_100m"] == pytest.approx(1 / 4) and inclusive["peor_2m_100m"] == pytest.approx(2 / 4)


def _static_scenario() -> MergeScenario:
    """Three vehicles per road at hand-placed road coordinates, standing still."""
    scn = MergeScenario(MergeScenarioConfig(vehicles_per_road=(3, 3)), np.random.default_rng(0))
    # main (0..2): -45 (on the air, lead-in 50), 170, 190; ramp (3..5): -20, 30, 260 (past P: off the air)
    scn.sigma0_m = np.array([-45.0, 170.0, 190.0, -20.0, 30.0, 260.0])
    scn.speed_mps = np.zeros(6)
    return scn


def test_truth_refreshes_are_the_nearest_same_road_pairs_on_the_air():
    scn = _static_scenario()
    phase = np.array([0, 10, 20, 30, 40, 50])
    link, t_ms, x_m, y_m = truth_refreshes(scn, phase, 1000, 1300)
    pairs = set(zip((link // 6).tolist(), (link % 6).tolist(), strict=True))
    # -45 and 170 are 215 m apart (> 200: no refresh); 260 on the ramp is past P
    assert TRUTH_WINDOW_M == 200.0
    assert pairs == {(1, 2), (2, 1), (3, 4), (4, 3)}
    assert link.size == 4 * 3  # each pair at each of the three ticks
    assert set(t_ms[link == 1 * 6 + 2].tolist()) == {1010, 1110, 1210}
    xs, ys = scn.scenario_xy(t_ms)
    np.testing.assert_array_equal(x_m, xs[np.arange(link.size), link % 6])
    np.testing.assert_array_equal(y_m, ys[np.arange(link.size), link % 6])


def _samples(**run_keys):
    base = {"interferers": 3, "duration_s": 3.0, "warmup_s": 1.0}
    run = MergeAoiRun(**{**base, **run_keys})
    return run, control_instant_samples(run, 2)


def test_truth_neighbours_zero_the_samples_of_exactly_those_pairs():
    plain_run, plain = _samples()
    run, truth = _samples(truth_neighbours=2)
    assert not np.any(plain["aoi_ms"] == 0.0)  # deliveries are at least T1 + app lag old
    zero = truth["aoi_ms"] == 0.0
    assert zero.any() and np.all(truth["error_m"][zero] == 0.0)
    n = 10**6
    keys = lambda s, m: set((s["observer"][m] * n + s["target"][m]) * n + s["time_ms"][m])  # noqa: E731
    # the refreshes the run made: its scenario and control phases, from the run's own streams
    mob, _, ctrl = aoi_merge_streams(2, run.interferers)
    scn = MergeScenario(run.scenario_config(), np.random.default_rng(mob))
    phase = np.random.default_rng(ctrl).integers(0, 100, scn.n_scenario)
    link, t_ms, _, _ = truth_refreshes(scn, phase, 1000, 4000)
    refreshed = set(((link // scn.n_scenario) * n + link % scn.n_scenario) * n + t_ms)
    assert keys(truth, zero) == refreshed & keys(truth, np.ones(zero.size, dtype=bool))
    # the other samples: the same instants as without the switch, and no older than the plain ones
    np.testing.assert_array_equal(truth["time_ms"], plain["time_ms"])
    assert np.all(truth["aoi_ms"] <= plain["aoi_ms"])
    assert summary_row(truth, run)["aor_40ms_100m"] < summary_row(plain, plain_run)["aor_40ms_100m"]


def test_stats_start_drops_exactly_the_early_samples():
    _, full = _samples()
    _, late = _samples(stats_start_s=1.5)
    keep = full["time_ms"] >= 1000 + 1500
    assert 0 < keep.sum() < keep.size and late["time_ms"].min() >= 2500
    for key in ("aoi_ms", "error_m", "distance_m", "observer", "target", "time_ms"):
        np.testing.assert_array_equal(late[key], full[key][keep])
