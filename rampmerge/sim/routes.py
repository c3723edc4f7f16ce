"""Vehicles as a SUMO route file, so the bare ``sumo`` binary can run the same scenario (pure XML)."""

from __future__ import annotations

from lxml import etree

from rampmerge.nets.geometry import RampGeometry
from rampmerge.sim.vtypes import VTYPE_ID, vtype_attributes
from rampmerge.traffic import ROUTES, VehicleSpec
from rampmerge.traffic_config import VehicleConfig


def routes_xml(specs: list[VehicleSpec], vehicle: VehicleConfig, geometry: RampGeometry) -> etree._ElementTree:
    root = etree.Element("routes")
    etree.SubElement(root, "vType", attrib=vtype_attributes(vehicle, geometry))
    for origin, edges in ROUTES.items():
        etree.SubElement(root, "route", id=f"route_{origin}", edges=" ".join(edges))
    for spec in sorted(specs, key=lambda s: s.depart_s):  # SUMO wants route files sorted by departure
        etree.SubElement(
            root,
            "vehicle",
            id=spec.vehicle_id,
            type=VTYPE_ID,
            route=f"route_{spec.origin}",
            depart=repr(float(spec.depart_s)),
            departLane=str(spec.depart_lane),
            departPos=repr(float(spec.depart_pos_m)),
            departSpeed=repr(float(spec.depart_speed_mps)),
        )
    return etree.ElementTree(root)
