"""Channel and BLER: hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.errors import ConfigError
from rampmerge.v2x.bler import R05_12RB, R07_10RB, BlerTable, load_bler_csv, resolve_bler_table
from rampmerge.v2x.channel import breakpoint_m, noise_dbm, path_loss_db, rsrp_per_re_dbm, shadowing_db
from rampmerge.v2x.config import ChannelConfig


def test_breakpoint_uses_effective_antenna_height():
    assert breakpoint_m(ChannelConfig()) == pytest.approx(4 * 0.5 * 0.5 * 5.9e9 / 299_792_458.0)
    assert breakpoint_m(ChannelConfig(environment_height_m=0.0)) == pytest.approx(4 * 1.5 * 1.5 * 5.9e9 / 299_792_458.0)


def test_path_loss_hand_values():
    cfg = ChannelConfig(environment_height_m=0.0)  # breakpoint ~177 m
    near = 22.7 * math.log10(150) + 27.0 + 20 * math.log10(5.9)
    far = 40 * math.log10(300) + 7.56 - 2 * 17.3 * math.log10(1.5) + 2.7 * math.log10(5.9)
    assert path_loss_db(150.0, cfg) == pytest.approx(near)
    assert path_loss_db(300.0, cfg) == pytest.approx(far)


def test_path_loss_free_space_floor_and_clamp():
    cfg = ChannelConfig()
    fs = 20 * math.log10(3.0) + 20 * math.log10(5.9) + 32.45
    assert path_loss_db(0.0, cfg) == pytest.approx(max(fs, 22.7 * math.log10(3) + 27 + 20 * math.log10(5.9)))
    d = np.linspace(3, 1000, 500)
    free = 20 * np.log10(d) + 20 * np.log10(5.9) + 32.45
    assert np.all(path_loss_db(d, cfg) >= free - 1e-9)
    assert np.all(np.diff(path_loss_db(d, cfg)) >= -1e-9)


def test_noise_and_rsrp_per_resource_element():
    cfg = ChannelConfig()
    assert noise_dbm(cfg, 14) == pytest.approx(-174 + 10 * math.log10(14 * 180e3) + 9)
    assert rsrp_per_re_dbm(np.array(-80.0), 14) == pytest.approx(-80 - 10 * math.log10(168))


def test_shadowing_symmetric_sigma_and_correlated():
    cfg = ChannelConfig()
    a = np.arange(2000)
    s_ab = shadowing_db(7, a, a + 5000, np.full(2000, 10.0), cfg)
    s_ba = shadowing_db(7, a + 5000, a, np.full(2000, 10.0), cfg)
    assert np.array_equal(s_ab, s_ba)
    assert abs(s_ab.std() - 3.0) < 0.2
    near = shadowing_db(7, a, a + 5000, np.full(2000, 11.0), cfg)
    far = shadowing_db(7, a, a + 5000, np.full(2000, 100.0), cfg)
    assert np.corrcoef(s_ab, near)[0, 1] > 0.9
    assert abs(np.corrcoef(s_ab, far)[0, 1]) < 0.1


def test_bler_interpolates_in_log_domain_and_clips():
    assert R05_12RB.at(4.0) == pytest.approx(0.3)
    assert R05_12RB.at(5.0) == pytest.approx(math.sqrt(0.3 * 0.09))
    assert R05_12RB.at(-5.0) == 1.0
    assert R05_12RB.at(12.5) == 0.0
    assert R07_10RB.at(16.0) == pytest.approx(0.001)
    assert resolve_bler_table("auto", 12) is R05_12RB
    assert resolve_bler_table("auto", 10) is R07_10RB
    with pytest.raises(ConfigError):
        resolve_bler_table("auto", 11)


def test_bler_csv_roundtrip_and_errors(tmp_path):
    p = tmp_path / "t.csv"
    p.write_text("sinr_db,bler\n0,1\n10,0.01\n")
    t = load_bler_csv(p)
    assert t.at(5.0) == pytest.approx(0.1)
    with pytest.raises(ConfigError, match="bler_table"):
        load_bler_csv(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text("sinr_db,bler\n0,0.1\n10,0.5\n")
    with pytest.raises(ConfigError):
        load_bler_csv(bad)


@pytest.mark.parametrize(
    ("sinr_db", "bler", "field"),
    [
        ((0.0, math.nan), (1.0, 0.1), "sinr_db"),  # nan fails every comparison, so it passed the order check
        ((math.nan, 10.0), (1.0, 0.1), "sinr_db"),
        ((0.0, math.inf), (1.0, 0.1), "sinr_db"),
        ((-math.inf, 10.0), (1.0, 0.1), "sinr_db"),
        ((0.0, 10.0), (1.0, math.nan), "bler"),
        ((0.0, 10.0), (math.nan, 0.1), "bler"),
    ],
)
def test_bler_table_refuses_nan_and_infinite_values(sinr_db, bler, field):
    with pytest.raises(ConfigError) as info:
        BlerTable("t", sinr_db, bler)
    assert info.value.field == f"bler_table t {field}"


@pytest.mark.parametrize(
    "content",
    [
        b"sinr_db,bler\n0,1\nnan,0.1\n",
        b"sinr_db,bler\n0,1\ninf,0.1\n",
        b"sinr_db,bler\n0,nan\n10,0.1\n",
        b"sinr_db,bler\n0,1\n1e999,0.1\n",
        b"sinr_db,bler\n0,1\n\xff\xfe,0.1\n",  # not UTF-8
        b"\xff\xfe\x00s\x00i\x00n\x00r\x00",  # UTF-16
        b"sinr_db,bler\n0,1\n10\n",  # a short row
        b"",
        b"sinr_db,bler\n0,1\n" + b"1" * 200_000 + b",0.1\n",  # a field beyond csv's size limit
    ],
)
def test_bler_csv_with_bad_content_is_one_config_error(tmp_path, content):
    path = tmp_path / "t.csv"
    path.write_bytes(content)
    with pytest.raises(ConfigError) as info:
        load_bler_csv(path)
    assert info.value.field.startswith("bler_table")
    assert "\n" not in str(info.value)


def test_bler_csv_with_a_byte_order_mark_loads(tmp_path):
    path = tmp_path / "t.csv"
    path.write_bytes(b"\xef\xbb\xbfsinr_db,bler\n0,1\n10,0.01\n")
    assert load_bler_csv(path).sinr_db == (0.0, 10.0)
