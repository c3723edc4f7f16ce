"""The SUMO vehicle type of every vehicle, as an additional-file XML tree (pure)."""

from __future__ import annotations

from lxml import etree

from rampmerge.nets.geometry import RampGeometry
from rampmerge.traffic_config import VehicleConfig

VTYPE_ID = "cacc"


def vtype_attributes(vehicle: VehicleConfig, geometry: RampGeometry) -> dict[str, str]:
    """SUMO attributes: native CACC car following, SL2015 sublane lane changing (its ``lc*`` parameters from the
    config), no random draws.

    ``speedFactor`` = v_d / lane limit with ``speedDev`` 0, because SUMO's CACC cruises at
    lane limit x speedFactor and would otherwise draw a per-vehicle factor behind the seed's back.
    """
    attrs = {
        "id": VTYPE_ID,
        "vClass": "passenger",
        "carFollowModel": "CACC",
        "laneChangeModel": "SL2015",
        "length": repr(vehicle.length_m),
        "width": repr(vehicle.width_m),
        "minGap": repr(vehicle.min_gap_m),
        "accel": repr(vehicle.accel_mps2),
        "decel": repr(vehicle.decel_mps2),
        "emergencyDecel": repr(vehicle.emergency_decel_mps2),
        "apparentDecel": repr(vehicle.decel_mps2),
        "maxSpeed": repr(vehicle.max_speed_mps),
        "speedFactor": repr(vehicle.desired_speed_mps / geometry.speed_limit_mps),
        "speedDev": "0",
        "tau": repr(vehicle.headway_s),
        "emissionClass": vehicle.emission_class,
        "lcStrategic": repr(vehicle.lc_strategic),
        "lcCooperative": repr(vehicle.lc_cooperative),
        "lcSpeedGain": repr(vehicle.lc_speed_gain),
        "lcKeepRight": repr(vehicle.lc_keep_right),
        "lcAssertive": repr(vehicle.lc_assertive),
    }
    attrs.update(vehicle.gains.sumo_attributes())
    return attrs


def vtype_xml(vehicle: VehicleConfig, geometry: RampGeometry) -> etree._ElementTree:
    root = etree.Element("additional")
    etree.SubElement(root, "vType", attrib=vtype_attributes(vehicle, geometry))
    return etree.ElementTree(root)
