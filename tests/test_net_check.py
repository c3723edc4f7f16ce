"""A ``net_file`` is checked against the geometry it runs with (rampmerge.nets.check), and refused at the CLI."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from rampmerge.errors import ConfigError
from rampmerge.nets.build import build_net
from rampmerge.nets.check import CUT_AT_O_M, CUT_AT_P_M, check_net_matches, first_difference
from rampmerge.nets.frame import NetFrame, load_frame
from rampmerge.nets.geometry import RampGeometry

SHORTER = RampGeometry(merging_length_m=150.0)


@pytest.fixture(scope="module")
def shorter_net(tmp_path_factory) -> Path:
    return build_net(SHORTER, tmp_path_factory.mktemp("shorter"))


def _with_lane(frame: NetFrame, lane_id: str, **changes) -> NetFrame:
    lanes = dict(frame.lanes)
    lanes[lane_id] = dataclasses.replace(lanes[lane_id], **changes)
    return dataclasses.replace(frame, lanes=lanes)


@pytest.mark.parametrize(
    "geometry",
    [
        RampGeometry(),
        SHORTER,
        RampGeometry(main_lanes=2, upstream_length_m=100.0),
        # the largest junction at P over the allowed ranges (2.90 m cut): steepest ramp, widest and most lanes
        RampGeometry(ramp_angle_deg=45.0, lane_width_m=6.0, main_lanes=4),
        RampGeometry(ramp_angle_deg=1.0, lane_width_m=2.0, adjusting_length_m=20.0, merging_length_m=20.0),
        RampGeometry(lane_width_m=3.333, ramp_angle_deg=7.3, speed_limit_mps=33.333, downstream_length_m=123.4),
    ],
    ids=["paper", "l_m_150", "two_lanes_upstream", "largest_junction", "smallest", "odd_numbers"],
)
def test_a_net_matches_the_geometry_it_was_built_from(tmp_path, geometry):
    frame = load_frame(build_net(geometry, tmp_path))
    assert first_difference(frame, geometry) is None
    # the junction cuts really are there (the tolerance is needed) and stay inside it
    accel = frame.lanes[frame.acceleration_lane_id]
    assert 1.0 < accel.start_xy[0] - geometry.x_p_m <= CUT_AT_P_M
    assert 1.0 < -accel.end_xy[0] <= CUT_AT_O_M


def test_another_merging_length_is_refused_at_the_merge_point(shorter_net):
    with pytest.raises(ConfigError, match=r"^net_file: .* a net built from this geometry \(the acceleration lane"):
        check_net_matches(load_frame(shorter_net), RampGeometry(), shorter_net)
    assert first_difference(load_frame(shorter_net), SHORTER) is None


@pytest.mark.parametrize(
    ("built", "needle"),
    [
        (RampGeometry(main_lanes=2), "edge main_adjust has 2 lanes, geometry.main_lanes = 1 gives 1"),
        (RampGeometry(lane_width_m=3.5), "lane main_adjust_0 is 3.50 m wide, geometry.lane_width_m is 3.75"),
        (RampGeometry(speed_limit_mps=30.0), "speed limit 30.00 m/s, geometry.speed_limit_mps is 25.0"),
        (RampGeometry(merging_length_m=173.0, adjusting_length_m=202.0), "acceleration lane merge_zone_0 starts"),
        (RampGeometry(merging_length_m=174.0), "main_adjust_0 starts at x = -374.00 m"),
        (RampGeometry(adjusting_length_m=199.0), "the geometry's main road starts at -375.00 m"),
        (RampGeometry(downstream_length_m=149.0), "main_out_0 ends at x = 149.00 m"),
        (RampGeometry(ramp_angle_deg=10.5), "lane ramp_0 starts at x = -371.65 m, the geometry's ramp starts"),
    ],
)
def test_a_net_of_another_geometry_is_refused(tmp_path, built, needle):
    difference = first_difference(load_frame(build_net(built, tmp_path)), RampGeometry())
    assert difference is not None and needle in difference


def test_lane_lengths_centre_lines_and_ramp_angle_are_checked(default_frame):
    g = RampGeometry()
    assert first_difference(default_frame, g) is None
    too_short = _with_lane(default_frame, "main_adjust_0", length_m=200.0 - CUT_AT_P_M - 0.1)
    assert "lane main_adjust_0 is 196.40 m long, the geometry allows 196.48 .. 200.02 m" in first_difference(
        too_short, g
    )
    too_long = _with_lane(default_frame, "main_out_0", length_m=150.5)
    assert "lane main_out_0 is 150.50 m long" in first_difference(too_long, g)
    main = default_frame.lanes["merge_zone_1"]
    shifted = _with_lane(default_frame, "merge_zone_1", start_xy=(main.start_xy[0], 0.5))
    assert "lane merge_zone_1 starts at y = 0.50 m, the geometry's lane centre is 0.00 m" in first_difference(
        shifted, g
    )
    ramp = default_frame.lanes["ramp_0"]
    bent = _with_lane(default_frame, "ramp_0", end_xy=(ramp.end_xy[0], ramp.end_xy[1] + 1.0))
    assert "lane ramp_0 runs at 10.29 degrees, geometry.ramp_angle_deg is 10.0" in first_difference(bent, g)


def _rampmerge(*args: str) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).parent / "rampmerge"
    return subprocess.run([str(exe), *args], capture_output=True, text=True, check=False)


def test_run_refuses_a_net_file_of_another_geometry_and_accepts_a_matching_one(tmp_path, shorter_net):
    short = "[sim]\nduration_s = 2.0\n"
    bad = tmp_path / "bad.toml"
    bad.write_text(f"net_file = '{shorter_net}'\n{short}")
    proc = _rampmerge("run", "--config", str(bad), "--seed", "1", "--out", str(tmp_path / "bad"))
    assert proc.returncode == 2
    assert proc.stderr.startswith("error: net_file: ") and proc.stderr.count("\n") == 1, proc.stderr
    assert "a net built from this geometry (the acceleration lane merge_zone_0 starts at x = -148.31 m" in proc.stderr
    assert not (tmp_path / "bad").exists()

    # the same geometry's net, built elsewhere, runs and gives the run of the geometry's own net
    matching = build_net(RampGeometry(), tmp_path / "nets")
    good = tmp_path / "good.toml"
    good.write_text(f"net_file = '{matching}'\n{short}")
    assert _rampmerge("run", "--config", str(good), "--seed", "1", "--out", str(tmp_path / "good")).returncode == 0
    plain = tmp_path / "plain.toml"
    plain.write_text(short)
    assert _rampmerge("run", "--config", str(plain), "--seed", "1", "--out", str(tmp_path / "plain")).returncode == 0
    for name in ("trajectories.csv", "events.csv"):  # summary.csv names the config (its hash differs)
        assert (tmp_path / "good" / name).read_bytes() == (tmp_path / "plain" / name).read_bytes(), name
