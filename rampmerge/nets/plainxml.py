"""Write SUMO plain XML (nodes, edges, connections) for a :class:`RampGeometry`.

Pure: returns lxml trees; writing them and calling netconvert happens in :mod:`rampmerge.nets.build`.

Lane layout (SUMO numbers lanes from the right, index 0 = rightmost):
- ``main_adjust``: ``main_lanes`` lanes, lane 0 centre at paper y = 0.
- ``merge_zone``: ``main_lanes + 1`` lanes; lane 0 is the acceleration lane (centre y = -lane_width),
  lane k + 1 continues main lane k.
- ``main_out``: ``main_lanes`` lanes; the acceleration lane has no successor, so it ends at O (lane drop).
- ``ramp``: one lane, straight, at ``ramp_angle_deg`` to the main road (beside it, at 0 degrees, for a lane drop),
  ending on the acceleration lane's centre line at P. A taper's net is the parallel layout's (see
  :attr:`RampGeometry.layout`).
Main edges use spreadType "right": their shape is the left border of the carriageway, so every lane
centre lands on an exact multiple of the lane width. The ramp uses spreadType "center" (shape = lane
centre line).
"""

from __future__ import annotations

from lxml import etree

from rampmerge.nets.geometry import MAIN_ADJUST, MAIN_OUT, MERGE_ZONE, RAMP, SUMO_OFFSET_M, RampGeometry


def _xy(x: float, y: float) -> str:
    return f"{x + SUMO_OFFSET_M[0]:.3f},{y + SUMO_OFFSET_M[1]:.3f}"


def nodes_xml(g: RampGeometry) -> etree._ElementTree:
    left_border_y = (g.main_lanes - 0.5) * g.lane_width_m
    root = etree.Element("nodes")
    rx, ry = g.ramp_start_xy()
    for node_id, x, y, kind in (
        ("main_start", g.x_main_start_m, left_border_y, "dead_end"),
        ("ramp_start", rx, ry, "dead_end"),
        ("P", g.x_p_m, left_border_y, "priority"),
        ("O", 0.0, left_border_y, "priority"),
        ("main_end", g.downstream_length_m, left_border_y, "dead_end"),
    ):
        sx, sy = _xy(x, y).split(",")
        etree.SubElement(root, "node", id=node_id, x=sx, y=sy, type=kind)
    return etree.ElementTree(root)


def edges_xml(g: RampGeometry) -> etree._ElementTree:
    left_border_y = (g.main_lanes - 0.5) * g.lane_width_m
    rx, ry = g.ramp_start_xy()
    root = etree.Element("edges")
    common = {"speed": f"{g.speed_limit_mps:.3f}", "width": f"{g.lane_width_m:.3f}", "priority": "2"}
    for edge_id, src, dst, lanes, x0, x1 in (
        (MAIN_ADJUST, "main_start", "P", g.main_lanes, g.x_main_start_m, g.x_p_m),
        (MERGE_ZONE, "P", "O", g.main_lanes + 1, g.x_p_m, 0.0),
        (MAIN_OUT, "O", "main_end", g.main_lanes, 0.0, g.downstream_length_m),
    ):
        etree.SubElement(
            root,
            "edge",
            id=edge_id,
            attrib={"from": src, "to": dst},
            numLanes=str(lanes),
            spreadType="right",
            shape=f"{_xy(x0, left_border_y)} {_xy(x1, left_border_y)}",
            **common,
        )
    etree.SubElement(
        root,
        "edge",
        id=RAMP,
        attrib={"from": "ramp_start", "to": "P"},
        numLanes="1",
        spreadType="center",
        shape=f"{_xy(rx, ry)} {_xy(g.x_p_m, -g.lane_width_m)}",
        **{**common, "priority": "1"},
    )
    return etree.ElementTree(root)


def connections_xml(g: RampGeometry) -> etree._ElementTree:
    root = etree.Element("connections")
    for k in range(g.main_lanes):
        etree.SubElement(
            root, "connection", attrib={"from": MAIN_ADJUST, "to": MERGE_ZONE}, fromLane=str(k), toLane=str(k + 1)
        )
        etree.SubElement(
            root, "connection", attrib={"from": MERGE_ZONE, "to": MAIN_OUT}, fromLane=str(k + 1), toLane=str(k)
        )
    etree.SubElement(root, "connection", attrib={"from": RAMP, "to": MERGE_ZONE}, fromLane="0", toLane="0")
    return etree.ElementTree(root)
