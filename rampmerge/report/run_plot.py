"""One run at a glance (``rampmerge plot RUN_DIR``): one PNG with x-t of every vehicle and the merge events (P and
O marked), y-t of the merging vehicles (the lanes marked), speed, gap, time to collision and, when the run logged
its beliefs (``--log-beliefs``), the age of information of each vehicle's belief about its leader. The title says
the run: controller, seed, beliefs (perfect, or V2X with its scheme, SB-SPS or ESB-SPS) and scenario.

:func:`load_run` reads a finished run folder (``rampmerge run --out``), :func:`run_labels` what its config and
manifest say, :func:`time_to_collision` and :func:`leader_aoi` derive the two series the tables do not hold,
:func:`run_figure` draws (a pure function of the tables, so a test can count its panels) and :func:`plot_run`
writes the PNG atomically.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import RampGeometry

if TYPE_CHECKING:
    import pandas as pd

TTC_VIEW_S = 20.0
"""Upper end of the TTC panel's axis (s): a larger TTC is no conflict worth seeing."""

MERGING_ORIGIN = "ramp"
"""``origin`` of the vehicles that merge (trajectories.csv)."""

NEEDED_COLUMNS = ("time_s", "vehicle_id", "origin", "x_m", "y_m", "speed_mps", "leader_id", "gap_m")
"""trajectories.csv columns the plot reads."""


SCHEME_NAMES = {
    "standard": "SB-SPS",
    "enhanced": "ESB-SPS, subframe reading",
    "enhanced-resource": "ESB-SPS, resource reading",
    "random": "random selection, no sensing",
}
"""The names a reader knows for each ``v2x.mac.scheme``."""

UNKNOWN = "unknown (no config.toml)"


@dataclass(frozen=True)
class RunTables:
    """The tables of one finished run folder (``beliefs`` is ``None`` without ``--log-beliefs``)."""

    folder: Path
    trajectories: pd.DataFrame
    events: pd.DataFrame
    beliefs: pd.DataFrame | None


@dataclass(frozen=True)
class RunLabels:
    """What a figure's title says about a run, in a reader's words."""

    controller: str
    """``merge.controller`` (with its shield and ``lateral only`` where set)."""
    seed: str
    beliefs: str
    """``perfect beliefs``, or ``V2X beliefs (SB-SPS, dead reckoning, 20 interferers)`` and the like."""
    scenario: str
    """The road (L_a, L_m, main lanes, or the net file), the traffic and the duration."""
    geometry: RampGeometry
    """The run's geometry (the paper's without a config.toml), for P and O."""
    control_period_s: float
    """The control period (the beliefs' stamping interval)."""

    def short(self) -> str:
        """One line: controller, seed and beliefs."""
        return f"controller {self.controller} | seed {self.seed} | {self.beliefs}"

    def title(self) -> str:
        """Two lines: :meth:`short`, then the scenario."""
        return f"{self.short()}\nscenario: {self.scenario}"


def _read_csv(path: Path, field: str, columns: tuple[str, ...]) -> pd.DataFrame:
    import pandas as pd

    try:
        frame = pd.read_csv(path, dtype={"vehicle_id": str, "leader_id": str, "observer": str, "target": str})
    except (OSError, ValueError, pd.errors.ParserError) as exc:
        raise ConfigError(field, str(path), f"a readable run table ({type(exc).__name__})") from None
    missing = [c for c in columns if c not in frame.columns]
    if missing:
        raise ConfigError(field, str(path), f"a run table with the columns {', '.join(missing)}")
    return frame


def load_run(folder: str | Path) -> RunTables:
    """The tables of a finished run; a folder without ``summary.csv`` (no run, or one that did not finish) is a
    :class:`ConfigError` naming ``RUN_DIR``."""
    path = Path(folder)
    if not (path / "summary.csv").is_file() or not (path / "trajectories.csv").is_file():
        raise ConfigError(
            "RUN_DIR", str(folder), "a finished run folder (summary.csv and trajectories.csv, from `rampmerge run`)"
        )
    trajectories = _read_csv(path / "trajectories.csv", "RUN_DIR", NEEDED_COLUMNS)
    events = _read_csv(path / "events.csv", "RUN_DIR", ("time_s", "event", "vehicle_id"))
    beliefs = None
    if (path / "beliefs.csv").is_file():
        beliefs = _read_csv(path / "beliefs.csv", "RUN_DIR", ("time_s", "observer", "target", "aoi_ms"))
    return RunTables(path, trajectories, events, beliefs)


def _table(mapping: dict, key: str) -> dict:
    value = mapping.get(key, {})
    return value if isinstance(value, dict) else {}


def _controller_label(merge: dict) -> str:
    name = str(merge.get("controller", "?"))
    shield = str(merge.get("shield", "none"))
    if shield != "none":
        name += f" + {shield} shield"
    return name + (", lateral only" if merge.get("lateral_only") else "")


def _beliefs_label(beliefs: dict, v2x: dict) -> str:
    mode = str(beliefs.get("mode", "perfect"))
    if mode == "perfect":
        return "perfect beliefs"
    if mode != "v2x":
        return f"{mode} beliefs"
    scheme = str(_table(v2x, "mac").get("scheme", "standard"))
    parts = [SCHEME_NAMES.get(scheme, scheme), str(beliefs.get("correction", "dead-reckoning")).replace("-", " ")]
    interferers = int(beliefs.get("interferers", 0))
    if interferers:
        parts.append(f"{interferers} interferers")
    return f"V2X beliefs ({', '.join(parts)})"


def _scenario_label(config: dict, geometry: RampGeometry) -> str:
    if config.get("net_file"):
        road = f"net {Path(str(config['net_file'])).name}"
    else:
        lanes = "1 main lane" if geometry.main_lanes == 1 else f"{geometry.main_lanes} main lanes"
        merge = {"parallel": "on-ramp", "taper": "taper on-ramp", "lane-drop": "lane drop"}[geometry.layout]
        zone = "taper" if geometry.layout == "taper" else "acceleration lane"
        road = (
            f"{merge}, adjusting area L_a {geometry.adjusting_length_m:g} m, {zone} "
            f"L_m {geometry.merging_length_m:g} m, {lanes}"
        )
    traffic = _table(config, "traffic")
    if traffic.get("mode", "platoon") == "platoon":
        low, high = traffic.get("density_min_veh_per_km", "?"), traffic.get("density_max_veh_per_km", "?")
        flow = f"platoon traffic {low:g}-{high:g} veh/km" if isinstance(low, float | int) else "platoon traffic"
    else:
        flow = f"{traffic['mode']} traffic {traffic.get('inflow_veh_per_h', '?')} veh/h"
    duration = _table(config, "sim").get("duration_s")
    return f"{road}; {flow}" + (f"; {duration:g} s" if isinstance(duration, float | int) else "")


def _seed_of(folder: Path) -> str:
    """The run's root seed: manifest.json, else summary.csv's ``seed`` column."""
    try:
        return str(json.loads((folder / "manifest.json").read_text())["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    import pandas as pd

    try:
        return str(int(pd.read_csv(folder / "summary.csv")["seed"].iloc[0]))
    except (OSError, ValueError, KeyError, IndexError, pd.errors.ParserError):
        return "?"


def run_labels(folder: str | Path) -> RunLabels:
    """What ``folder``'s config.toml and manifest.json (or summary.csv) say about the run; without a readable
    config.toml the controller, beliefs and scenario say :data:`UNKNOWN` and the geometry is the paper's."""
    path = Path(folder)
    seed = _seed_of(path)
    try:
        config = tomllib.loads((path / "config.toml").read_text())
        geometry = RampGeometry(**_table(config, "geometry"))
    except (OSError, ValueError, TypeError, ConfigError):
        return RunLabels(UNKNOWN, seed, UNKNOWN, UNKNOWN, RampGeometry(), 0.1)
    beliefs = _table(config, "beliefs")
    return RunLabels(
        _controller_label(_table(config, "merge")),
        seed,
        _beliefs_label(beliefs, _table(config, "v2x")),
        _scenario_label(config, geometry),
        geometry,
        float(beliefs.get("control_period_ms", 100)) / 1000.0,
    )


def _time_key(times: pd.Series) -> pd.Series:
    """Times as whole microseconds: a join key that float printing cannot break."""
    return (times.astype(float) * 1e6).round().astype("int64")


def time_to_collision(trajectories: pd.DataFrame) -> pd.DataFrame:
    """Per vehicle and step where it closes on its leader: ``ttc_s = gap_m / (speed - leader's speed)``.

    Columns ``time_s``, ``vehicle_id``, ``ttc_s``; steps without a leader, with a negative gap (the leader is on
    the other road, behind in the projection) or without closing speed are left out.
    """
    cols = ["time_s", "vehicle_id", "ttc_s"]
    t = trajectories.assign(key=_time_key(trajectories["time_s"]))
    leaders = t[["key", "vehicle_id", "speed_mps"]].rename(
        columns={"vehicle_id": "leader_id", "speed_mps": "leader_speed_mps"}
    )
    joined = t.dropna(subset=["leader_id", "gap_m"]).merge(leaders, on=["key", "leader_id"], how="inner")
    closing = joined["speed_mps"] - joined["leader_speed_mps"]
    keep = (closing > 0) & (joined["gap_m"] >= 0)
    out = joined.loc[keep, ["time_s", "vehicle_id"]].copy()
    out["ttc_s"] = joined.loc[keep, "gap_m"] / closing[keep]
    return out[cols].reset_index(drop=True)


def leader_aoi(trajectories: pd.DataFrame, beliefs: pd.DataFrame, period_s: float = 0.1) -> pd.DataFrame:
    """Per vehicle and step: the AoI of its belief about its current leader (columns ``time_s``, ``vehicle_id``,
    ``aoi_ms``), at its latest control instant within ``period_s`` before the step.

    Beliefs are stamped at each vehicle's own control instants (with V2X, a phase of its own: -0.089, 0.011, ...
    s), the trajectories at the simulation steps, so each step takes the vehicle's last belief row about that
    leader at most ``period_s`` earlier (an exact match where both share the instants, as with perfect beliefs).
    A belief never heard (infinite AoI) is left out."""
    import numpy as np
    import pandas as pd

    cols = ["time_s", "vehicle_id", "aoi_ms"]
    t = trajectories.dropna(subset=["leader_id"])
    t = t.assign(key=_time_key(t["time_s"]), leader_id=t["leader_id"].astype(str))[
        ["key", "time_s", "vehicle_id", "leader_id"]
    ]
    b = beliefs.rename(columns={"observer": "vehicle_id", "target": "leader_id"})
    b = b.assign(key=_time_key(b["time_s"]), leader_id=b["leader_id"].astype(str))
    b = b[np.isfinite(b["aoi_ms"].to_numpy(float))][["key", "vehicle_id", "leader_id", "aoi_ms"]]
    if t.empty or b.empty:
        return pd.DataFrame(columns=cols)
    joined = pd.merge_asof(
        t.sort_values("key"),
        b.sort_values("key"),
        on="key",
        by=["vehicle_id", "leader_id"],
        direction="backward",
        tolerance=round(period_s * 1e6),
    )
    joined = joined.dropna(subset=["aoi_ms"]).sort_values(["vehicle_id", "key"])
    return joined[cols].reset_index(drop=True)


def _per_vehicle(ax: Any, frame: pd.DataFrame, column: str, colors: dict[str, Any], **kwargs: Any) -> None:
    for vid, group in frame.groupby("vehicle_id", sort=True):
        ax.plot(group["time_s"], group[column], color=colors.get(str(vid), "0.5"), linewidth=0.8, **kwargs)


def _mark_level(ax: Any, value: float, text: str, va: str = "center") -> None:
    """A dotted horizontal line at ``value``, named at the panel's right edge (outside the data); its gid is
    ``level:<text>``."""
    ax.axhline(value, color="0.35", linewidth=0.8, linestyle=":", zorder=1, gid=f"level:{text}")
    ax.annotate(
        text, (1.0, value), xycoords=("axes fraction", "data"), xytext=(4, 0), textcoords="offset points",
        va=va, ha="left", fontsize="small", color="0.25", annotation_clip=False,
    )  # fmt: skip


def _xt_panel(ax: Any, run: RunTables, colors: dict[str, Any], palette: dict[str, Any], labels: RunLabels) -> int:
    """x-t of every vehicle, the merges, the collisions, P and O; the number of merges."""
    from matplotlib.lines import Line2D

    traj = run.trajectories
    _per_vehicle(ax, traj, "x_m", colors)
    merges = run.events[run.events["event"] == "merge"]
    if len(merges):
        at = traj.assign(key=_time_key(traj["time_s"]))
        ev = merges.assign(key=_time_key(merges["time_s"]))[["key", "vehicle_id"]]
        points = ev.merge(at[["key", "vehicle_id", "time_s", "x_m"]], on=["key", "vehicle_id"], how="inner")
        ax.scatter(points["time_s"], points["x_m"], marker="v", color="k", s=18, zorder=3, label="merge")
    collisions = run.events[run.events["event"] == "collision"]
    for time_s in collisions["time_s"]:
        ax.axvline(time_s, color="tab:red", linewidth=0.8, linestyle="--")
    _mark_level(ax, labels.geometry.x_p_m, "P")
    _mark_level(ax, 0.0, "O")
    names = {"main": "main road", MERGING_ORIGIN: "ramp (merging)"}
    handles = [Line2D([], [], color=c, label=names.get(o, o)) for o, c in palette.items()]
    if len(merges):
        handles.append(Line2D([], [], color="k", marker="v", linestyle="", label="merge"))
    if len(collisions):
        handles.append(Line2D([], [], color="tab:red", linestyle="--", label="collision"))
    handles.append(Line2D([], [], color="0.35", linestyle=":", label="P, O: acceleration\nlane start, end"))
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.05, 1.0), fontsize="small", frameon=False)
    ax.set_ylabel("x (m)")
    return len(merges)


def run_figure(run: RunTables, labels: RunLabels | None = None) -> Any:
    """The figure of one run: a column of panels sharing the time axis (5, or 6 with logged beliefs), titled with
    :meth:`RunLabels.title` (``labels`` default: :func:`run_labels` of the run's folder)."""
    from rampmerge.figures import pyplot

    plt = pyplot()
    labels = labels if labels is not None else run_labels(run.folder)
    traj = run.trajectories
    origins = traj.groupby("vehicle_id", sort=True)["origin"].first()
    palette = {"main": "tab:blue", MERGING_ORIGIN: "tab:orange"}
    colors = {str(vid): palette.get(str(origin), "0.5") for vid, origin in origins.items()}
    n_panels = 5 + (run.beliefs is not None)
    fig, axes = plt.subplots(
        n_panels, 1, sharex=True, figsize=(10, 2.0 * n_panels + 0.8), squeeze=False, layout="constrained"
    )
    axes = axes[:, 0]

    n_merges = _xt_panel(axes[0], run, colors, palette, labels)
    fig.suptitle(labels.title(), fontsize="medium")
    axes[0].set_title(f"{traj['vehicle_id'].nunique()} vehicles, {n_merges} merges", fontsize="small", loc="left")

    _per_vehicle(axes[1], traj[traj["origin"] == MERGING_ORIGIN], "y_m", colors)
    _mark_level(axes[1], 0.0, "main lane", va="bottom")
    _mark_level(axes[1], -labels.geometry.lane_width_m, "acceleration\nlane", va="top")
    axes[1].set_ylabel("y (m)\nmerging")
    _per_vehicle(axes[2], traj, "speed_mps", colors)
    axes[2].set_ylabel("speed (m/s)")
    gaps = traj.dropna(subset=["gap_m"])
    _per_vehicle(axes[3], gaps[gaps["gap_m"] >= 0], "gap_m", colors)
    axes[3].set_ylabel("gap to\nleader (m)")
    ttc = time_to_collision(traj)
    _per_vehicle(axes[4], ttc, "ttc_s", colors, marker=".", markersize=2, linestyle="")
    axes[4].set_ylim(0.0, TTC_VIEW_S)
    axes[4].set_ylabel("TTC (s)")
    if run.beliefs is not None:
        aoi = leader_aoi(traj, run.beliefs, labels.control_period_s)
        _per_vehicle(axes[5], aoi, "aoi_ms", colors, marker=".", markersize=2)
        axes[5].set_ylabel("AoI of leader\nbelief (ms)")
        if aoi.empty:
            axes[5].text(0.5, 0.5, "no belief about a leader", transform=axes[5].transAxes, ha="center")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.align_ylabels(axes)
    return fig


def plot_run(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write the run's PNG (default ``RUN_DIR/run.png``) atomically; the path written."""
    from rampmerge.figures import save_png
    from rampmerge.sim.runner import RUN_PLOT_FILE

    run = load_run(folder)
    target = Path(out) if out is not None else run.folder / RUN_PLOT_FILE
    save_png(run_figure(run), target, metadata={"Software": None})
    return target
