"""Net files rampmerge writes are shareable (0644); a net_file SUMO could not have written is a one-line error."""

from __future__ import annotations

import re
import stat
from pathlib import Path

import pytest

from rampmerge.errors import ConfigError
from rampmerge.nets.build import build_net, ensure_net
from rampmerge.nets.check import check_net_matches
from rampmerge.nets.frame import load_frame
from rampmerge.nets.geometry import RampGeometry

COMMITTED = Path(__file__).resolve().parents[1] / "sumo_nets" / "ramp.net.xml"
OTHER = RampGeometry(merging_length_m=150.0)


def test_built_and_cached_nets_are_0644_like_every_other_output(tmp_path):
    net = ensure_net(OTHER, tmp_path / "cache")  # the cache's path: netconvert writes into a mkstemp file (0600)
    named = build_net(RampGeometry(), tmp_path / "named", stem="ramp")
    files = sorted(net.parent.iterdir()) + sorted(named.parent.iterdir())
    assert [p.name for p in files] == [
        *(f"{net.name.removesuffix('.net.xml')}.{kind}.xml" for kind in ("con", "edg", "net", "nod")),
        "ramp.con.xml",
        "ramp.edg.xml",
        "ramp.net.xml",
        "ramp.nod.xml",
    ], "a temporary file was left behind"
    for path in files:
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path.name
    assert named.read_bytes() == COMMITTED.read_bytes()  # the atomic writes changed no byte


def _lane(lane_id: str, attribute: str, value: str | None):
    """Set (or, with None, remove) one attribute of one lane of the committed net."""

    def mutate(text: str) -> str:
        pattern = rf'(<lane id="{re.escape(lane_id)}"[^>]*?) {attribute}="[^"]*"'
        replacement = r"\1" if value is None else rf'\1 {attribute}="{value}"'
        changed, n = re.subn(pattern, replacement, text)
        assert n == 1
        return changed

    return mutate


DEGENERATE = {
    "empty file": (lambda _: "", "a well-formed SUMO network"),
    "valid XML, no lanes": (lambda _: '<?xml version="1.0"?>\n<net version="1.20"/>\n', "a rampmerge network with"),
    "lanes stripped": (lambda t: re.sub(r"<lane [^>]*/>", "", t), "a rampmerge network with"),
    "lane without a shape": (_lane("ramp_0", "shape", None), "lane ramp_0: "),
    "lane with an empty shape": (_lane("merge_zone_0", "shape", ""), "lane merge_zone_0: a shape of 0 point"),
    "lane of one point": (_lane("ramp_0", "shape", "1.0,2.0"), "lane ramp_0: a shape of 1 point"),
    "shape not numbers": (_lane("ramp_0", "shape", "1,x 2,3"), "lane ramp_0: could not convert"),
    "internal lane without a shape": (_lane(":O_0_0", "shape", None), "lane :O_0_0: "),
    "lane without an index": (_lane("main_out_0", "index", None), "lane main_out_0: "),
    "text speed": (_lane("ramp_0", "speed", "fast"), "lane ramp_0: could not convert"),
    "nan length": (_lane("ramp_0", "length", "nan"), "lane ramp_0: a number that is not finite"),
    "inf coordinate": (_lane("merge_zone_0", "shape", "inf,2 3,4"), "a number that is not finite"),
    "negative width": (_lane("ramp_0", "width", "-3"), "a width <= 0"),
    "lane id off SUMO's naming": (lambda t: t.replace('id="main_adjust_0"', 'id="main_adjust_7"'), "main_adjust_0"),
    "no acceleration lane": (
        lambda t: t.replace('id="merge_zone_0" index="0"', 'id="merge_zone_9" index="9"'),
        "merge_zone has lane merge_zone_0",
    ),
}


@pytest.mark.parametrize("name", list(DEGENERATE))
def test_a_degenerate_net_file_is_a_config_error_naming_net_file(tmp_path, name):
    mutate, reason = DEGENERATE[name]
    path = tmp_path / "bad.net.xml"
    path.write_text(mutate(COMMITTED.read_text()))
    with pytest.raises(ConfigError) as info:
        check_net_matches(load_frame(path), RampGeometry(), path)
    assert info.value.field == "net_file"
    assert reason in info.value.allowed, info.value.allowed
    assert "\n" not in str(info.value)


def test_the_committed_net_still_loads():
    frame = load_frame(COMMITTED)
    check_net_matches(frame, RampGeometry(), COMMITTED)
    assert frame.acceleration_lane_id == "merge_zone_0"
