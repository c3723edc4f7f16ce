"""The SUMO session: the only module that calls libsumo (and, for sumo-gui, TraCI).

libsumo runs one simulation per process and is not thread-safe; :class:`SumoSession` refuses a second
live instance in the same process. Parallel work means processes (spawn).

Time convention: SUMO inserts and moves vehicles inside ``simulationStep``; after the step, libsumo's clock
already shows the next step's time. States read after a step are labelled with the step they belong to
(``time_s = clock - step_length``), as SUMO's own fcd-output does, so vehicles inserted at t = 0 are seen
at t = 0 exactly where they were drawn.

Watching (``sim.gui``): libsumo runs no GUI, so the session then starts ``sumo-gui`` through the ``traci``
package, whose module-level API has the same names (``start``, ``simulationStep``, ``vehicle.subscribe``, ...);
the rest of the session does not know which of the two it drives. sumo-gui needs a display
(:func:`require_display`) and quits at the end of the episode (``--quit-on-end``) so the run completes.

SUMO's own outputs (``sim.sumo_outputs``) are written by SUMO into the ``output_dir`` the session is given
(the run's folder; for ``rampmerge run`` its temporary folder until the run is complete). An FCD point is
SUMO's front bumper in SUMO's coordinates: the paper's frame of ``trajectories.csv`` is SUMO's shifted by
``-nets.geometry.SUMO_OFFSET_M`` (:func:`rampmerge.nets.frame.to_paper_xy`), and FCD speeds and angles are
SUMO's (angle in degrees clockwise from north).
"""

from __future__ import annotations

import logging
import math
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from rampmerge.beliefs.state import VehicleState
from rampmerge.config import ExperimentConfig
from rampmerge.errors import ConfigError, SumoError
from rampmerge.nets.frame import NetFrame, heading_rad, to_paper_xy
from rampmerge.nets.geometry import SUMO_OFFSET_M
from rampmerge.sim.vtypes import VTYPE_ID, vtype_xml
from rampmerge.sumo_tools import INSTALL_HINT, SUMO_OUTPUT_FILES, check_versions, parse_sumo_option, sumo_binary
from rampmerge.traffic import ROUTES, VehicleSpec

log = logging.getLogger(__name__)

_live_session: SumoSession | None = None

#: Road label of a vehicle SUMO could not map onto any lane (only after ``moveToXY`` far off the road).
OFF_ROAD = "OFFROAD"

#: SUMO's default lane-change mode (a taken-over vehicle gets it back at O) and "no lane changes of SUMO's own"
#: (while its own controller steers it from P to O).
SUMO_DEFAULT_LANE_CHANGE_MODE = 1621
NO_LANE_CHANGE_MODE = 0


def _libsumo():
    try:
        import libsumo
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SumoError(f"libsumo is not importable ({exc}); {INSTALL_HINT}") from exc
    return libsumo


def _traci():
    try:
        import traci
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise SumoError(
            f"traci is not importable ({exc}); sumo-gui runs through it: pip install traci==1.28.0"
        ) from exc
    return traci


def require_display(field: str) -> None:
    """Refuse (:class:`ConfigError` naming ``field``) where sumo-gui could not open a window: on Linux and the
    BSDs without ``DISPLAY`` or ``WAYLAND_DISPLAY``. Called before anything starts, so no folder is made."""
    if sys.platform in ("win32", "darwin"):
        return
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ConfigError(field, True, "only with a display (DISPLAY or WAYLAND_DISPLAY is not set here)")


@dataclass(frozen=True, slots=True)
class CollisionRecord:
    time_s: float
    collider: str
    victim: str
    kind: str
    lane_id: str
    pos_m: float


class SumoSession:
    """One libsumo simulation of one episode."""

    def __init__(
        self, config: ExperimentConfig, net_path: Path, frame: NetFrame, sumo_seed: int, output_dir: Path | None = None
    ) -> None:
        if config.sim.sumo_outputs and output_dir is None:
            raise ConfigError(
                "sim.sumo_outputs",
                list(config.sim.sumo_outputs),
                "[] here: only rampmerge run and the sweep's episode runner have a run folder for SUMO's outputs",
            )
        self._config = config
        self._output_dir = output_dir
        self._net_path = net_path
        self._frame = frame
        self._sumo_seed = sumo_seed
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._ls = None
        self._step_length = config.sim.step_length_s
        self._subscribed: set[str] = set()

    def argv(self, additional_file: Path) -> list[str]:
        sim = self._config.sim
        binary = "sumo-gui" if sim.gui else "sumo"
        argv = [
            str(sumo_binary(binary)),
            "--net-file", str(self._net_path),
            "--additional-files", str(additional_file),
            "--step-length", repr(sim.step_length_s),
            "--seed", str(self._sumo_seed),
            "--lateral-resolution", repr(sim.lateral_resolution_m),
            "--collision.action", sim.collision_action,
            "--collision.check-junctions", "true",
            "--begin", "0",
            "--no-step-log", "true",
            "--no-warnings", "true",
            "--duration-log.disable", "true",
        ]  # fmt: skip
        for name in sim.sumo_outputs:
            option, file_name = SUMO_OUTPUT_FILES[name]
            argv += [f"--{option}", str(self._output_dir / file_name)]
        if sim.gui:
            argv += ["--delay", repr(sim.gui_delay_ms), "--start", str(sim.gui_start).lower(), "--quit-on-end", "true"]
        for text in sim.sumo_options:
            key, value = parse_sumo_option(text, "sim.sumo_options")
            argv += [f"--{key}", value]
        return argv

    def __enter__(self) -> SumoSession:
        global _live_session
        if _live_session is not None:
            raise SumoError("a SUMO session is already running in this process (libsumo allows one per process)")
        check_versions()
        if self._config.sim.gui:
            require_display("sim.gui")
        ls = _traci() if self._config.sim.gui else _libsumo()
        self._tmp = tempfile.TemporaryDirectory(prefix="rampmerge-")
        add_file = Path(self._tmp.name) / "vtypes.add.xml"
        vtype_xml(self._config.vehicle, self._config.geometry).write(
            str(add_file), xml_declaration=True, encoding="UTF-8"
        )
        try:
            ls.start(self.argv(add_file))
        except Exception as exc:  # libsumo raises its own TraCIException/FatalError types
            self._tmp.cleanup()
            raise SumoError(f"SUMO failed to start: {exc}") from exc
        self._ls = ls
        _live_session = self
        for origin, edges in ROUTES.items():
            ls.route.add(f"route_{origin}", list(edges))
        return self

    def __exit__(self, *exc_info: object) -> None:
        global _live_session
        if self._ls is not None:
            self._ls.close()
            self._ls = None
        _live_session = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    # -- traffic -----------------------------------------------------------------------------------------
    def add_vehicle(self, spec: VehicleSpec) -> None:
        self._ls.vehicle.add(
            spec.vehicle_id,
            f"route_{spec.origin}",
            typeID=VTYPE_ID,
            depart=repr(float(spec.depart_s)),
            departLane=str(spec.depart_lane),
            departPos=repr(float(spec.depart_pos_m)),
            departSpeed=repr(float(spec.depart_speed_mps)),
        )

    # -- stepping ----------------------------------------------------------------------------------------
    def step(self) -> None:
        ls = self._ls
        ls.simulationStep()
        tc = ls.constants
        for vid in ls.simulation.getDepartedIDList():
            ls.vehicle.subscribe(
                vid,
                (
                    tc.VAR_LANE_ID,
                    tc.VAR_LANE_INDEX,
                    tc.VAR_LANEPOSITION,
                    tc.VAR_POSITION,
                    tc.VAR_SPEED,
                    tc.VAR_ACCELERATION,
                    tc.VAR_ANGLE,
                    tc.VAR_FUELCONSUMPTION,
                    tc.VAR_CO2EMISSION,
                ),
            )

    @property
    def time_s(self) -> float:
        """Time of the step whose states are visible now (see module docstring)."""
        return round(self._ls.simulation.getTime() - self._step_length, 9)

    def states(self) -> dict[str, VehicleState]:
        """Ground truth of every vehicle in the network, keyed by id, in SUMO's (deterministic) order."""
        tc = self._ls.constants
        frame = self._frame
        out: dict[str, VehicleState] = {}
        for vid, r in self._ls.vehicle.getAllSubscriptionResults().items():
            lane_id = r[tc.VAR_LANE_ID]
            lane_pos = r[tc.VAR_LANEPOSITION]
            x, y = to_paper_xy(*r[tc.VAR_POSITION])
            on_lane = lane_id in frame.lanes
            out[vid] = VehicleState(
                vid,
                lane_id,
                r[tc.VAR_LANE_INDEX],
                lane_pos,
                # a vehicle placed by moveToXY where SUMO finds no lane has lane "": its x stands in
                frame.projected_m(lane_id, lane_pos) if on_lane else x,
                x,
                y,
                r[tc.VAR_SPEED],
                r[tc.VAR_ACCELERATION],
                heading_rad(r[tc.VAR_ANGLE]),
                frame.road_label(lane_id) if on_lane else OFF_ROAD,
                r[tc.VAR_FUELCONSUMPTION],
                r[tc.VAR_CO2EMISSION],
            )
        return out

    def arrived_ids(self) -> tuple[str, ...]:
        return tuple(self._ls.simulation.getArrivedIDList())

    def pending_count(self) -> int:
        return len(self._ls.simulation.getPendingVehicles())

    def collisions(self) -> list[CollisionRecord]:
        t = self.time_s
        return [
            CollisionRecord(t, c.collider, c.victim, c.type, c.lane, c.pos) for c in self._ls.simulation.getCollisions()
        ]

    # -- control -----------------------------------------------------------------------------------------
    def follow_speed(
        self,
        vehicle_id: str,
        speed_mps: float,
        gap_m: float,
        leader_speed_mps: float,
        leader_max_decel_mps2: float,
        leader_id: str,
    ) -> float:
        """SUMO's own car-following answer (CACC) for a given, possibly believed, leader.

        SUMO's CACC updates per-vehicle mode state in the first call of a step, as native SUMO's own first call
        (its nearest leader) does: with several leaders, ask about them in SUMO's order (nearest first).
        An empty or departed ``leader_id`` means "no CAV leader" to CACC, which then falls back to ACC.
        """
        return self._ls.vehicle.getFollowSpeed(
            vehicle_id, speed_mps, gap_m, leader_speed_mps, leader_max_decel_mps2, leader_id
        )

    def stop_speed(self, vehicle_id: str, speed_mps: float, gap_m: float) -> float:
        """SUMO's car-following answer for stopping within ``gap_m`` (the end of a lane that does not continue)."""
        return self._ls.vehicle.getStopSpeed(vehicle_id, speed_mps, gap_m)

    def allowed_speed(self, vehicle_id: str) -> float:
        return self._ls.vehicle.getAllowedSpeed(vehicle_id)

    def set_speed(self, vehicle_id: str, speed_mps: float) -> None:
        self._ls.vehicle.setSpeed(vehicle_id, speed_mps)

    def set_acc_fallback(self, vehicle_id: str, on: bool) -> None:
        """Force SUMO's CACC into its ACC law (communications override "leader is no CAV") or back to normal.

        Used when a vehicle degrades to its on-board sensor: it then follows like SUMO's CACC does behind a
        non-CACC leader (a test pins that the two answers agree).
        """
        self._ls.vehicle.setParameter(vehicle_id, "carFollowModel.caccCommunicationsOverrideMode", "2" if on else "0")

    def set_speed_mode(self, vehicle_id: str, speed_mode: int) -> None:
        self._ls.vehicle.setSpeedMode(vehicle_id, speed_mode)

    def set_lane_change_mode(self, vehicle_id: str, mode: int) -> None:
        """SUMO's lane-change mode bitset (:data:`NO_LANE_CHANGE_MODE`, :data:`SUMO_DEFAULT_LANE_CHANGE_MODE`)."""
        self._ls.vehicle.setLaneChangeMode(vehicle_id, mode)

    def change_lane(self, vehicle_id: str, lane_index: int, duration_s: float) -> None:
        """Ask SUMO for a lane change to ``lane_index`` of the vehicle's edge, for ``duration_s``; under SUMO's default
        lane-change mode it changes only where it respects the others' speed and brake gaps."""
        self._ls.vehicle.changeLane(vehicle_id, lane_index, duration_s)

    def move_to_xy(self, vehicle_id: str, x_m: float, y_m: float, heading_rad: float) -> None:
        """Place a vehicle's front bumper at paper (x, y) with heading Phi for SUMO's next step.

        ``keepRoute=2`` maps the vehicle onto the nearest lane of the whole net without snapping its
        position, so SUMO keeps its (sublane) occupancy and other vehicles see it as leader or follower;
        SUMO then reports the displacement over the step as its speed. SUMO's angle is clockwise from north.
        """
        angle_deg = 90.0 - math.degrees(heading_rad)
        self._ls.vehicle.moveToXY(
            vehicle_id, "", -1, x_m + SUMO_OFFSET_M[0], y_m + SUMO_OFFSET_M[1], angle=angle_deg, keepRoute=2
        )

    def remove_vehicle(self, vehicle_id: str) -> None:
        """Take a vehicle out of the simulation (RL training: failure termination)."""
        # unsubscribe first: libsumo 1.28 fails the next step on a subscription to a removed vehicle
        self._ls.vehicle.unsubscribe(vehicle_id)
        self._ls.vehicle.remove(vehicle_id)
