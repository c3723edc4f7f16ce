"""One run at a glance (``rampmerge plot RUN_DIR``): one PNG with x-t of every vehicle and the merge events, y-t of
the merging vehicles, speed, gap, time to collision and, when the run logged its beliefs (``--log-beliefs``), the
age of information of each vehicle's belief about its leader.

:func:`load_run` reads a finished run folder (``rampmerge run --out``), :func:`time_to_collision` and
:func:`leader_aoi` derive the two series the tables do not hold, :func:`run_figure` draws (a pure function of the
tables, so a test can count its panels) and :func:`plot_run` writes the PNG atomically.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from rampmerge.errors import ConfigError

if TYPE_CHECKING:
    import pandas as pd

TTC_VIEW_S = 20.0
"""Upper end of the TTC panel's axis (s): a larger TTC is no conflict worth seeing."""

MERGING_ORIGIN = "ramp"
"""``origin`` of the vehicles that merge (trajectories.csv)."""

NEEDED_COLUMNS = ("time_s", "vehicle_id", "origin", "x_m", "y_m", "speed_mps", "leader_id", "gap_m")
"""trajectories.csv columns the plot reads."""


@dataclass(frozen=True)
class RunTables:
    """The tables of one finished run folder (``beliefs`` is ``None`` without ``--log-beliefs``)."""

    folder: Path
    trajectories: pd.DataFrame
    events: pd.DataFrame
    beliefs: pd.DataFrame | None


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


def leader_aoi(trajectories: pd.DataFrame, beliefs: pd.DataFrame) -> pd.DataFrame:
    """Per vehicle and logged time: the AoI of its belief about its current leader (columns ``time_s``,
    ``vehicle_id``, ``aoi_ms``)."""
    t = trajectories.dropna(subset=["leader_id"]).assign(key=_time_key(trajectories["time_s"]))
    b = beliefs.assign(key=_time_key(beliefs["time_s"])).rename(
        columns={"observer": "vehicle_id", "target": "leader_id"}
    )
    joined = t[["key", "time_s", "vehicle_id", "leader_id"]].merge(
        b[["key", "vehicle_id", "leader_id", "aoi_ms"]], on=["key", "vehicle_id", "leader_id"], how="inner"
    )
    return joined[["time_s", "vehicle_id", "aoi_ms"]].reset_index(drop=True)


def _per_vehicle(ax: Any, frame: pd.DataFrame, column: str, colors: dict[str, Any], **kwargs: Any) -> None:
    for vid, group in frame.groupby("vehicle_id", sort=True):
        ax.plot(group["time_s"], group[column], color=colors.get(str(vid), "0.5"), linewidth=0.8, **kwargs)


def run_figure(run: RunTables) -> Any:
    """The figure of one run: a column of panels sharing the time axis (5, or 6 with logged beliefs)."""
    from rampmerge.figures import pyplot

    plt = pyplot()
    traj = run.trajectories
    origins = traj.groupby("vehicle_id", sort=True)["origin"].first()
    palette = {"main": "tab:blue", MERGING_ORIGIN: "tab:orange"}
    colors = {str(vid): palette.get(str(origin), "0.5") for vid, origin in origins.items()}
    n_panels = 5 + (run.beliefs is not None)
    fig, axes = plt.subplots(n_panels, 1, sharex=True, figsize=(9, 2.1 * n_panels), squeeze=False)
    axes = axes[:, 0]

    ax = axes[0]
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
    handles = [plt.Line2D([], [], color=c, label=o) for o, c in palette.items()]
    if len(merges):
        handles.append(plt.Line2D([], [], color="k", marker="v", linestyle="", label="merge"))
    if len(collisions):
        handles.append(plt.Line2D([], [], color="tab:red", linestyle="--", label="collision"))
    ax.legend(handles=handles, loc="upper left", fontsize="small", ncol=len(handles))
    ax.set_ylabel("x (m)")
    ax.set_title(f"{run.folder.name}: {traj['vehicle_id'].nunique()} vehicles, {len(merges)} merges")

    _per_vehicle(axes[1], traj[traj["origin"] == MERGING_ORIGIN], "y_m", colors)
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
        _per_vehicle(axes[5], leader_aoi(traj, run.beliefs), "aoi_ms", colors)
        axes[5].set_ylabel("AoI of leader\nbelief (ms)")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
    axes[-1].set_xlabel("time (s)")
    fig.align_ylabels(axes)
    fig.tight_layout()
    return fig


def plot_run(folder: str | Path, out: str | Path | None = None) -> Path:
    """Write the run's PNG (default ``RUN_DIR/run.png``) atomically; the path written."""
    from rampmerge.figures import save_png
    from rampmerge.sim.runner import RUN_PLOT_FILE

    run = load_run(folder)
    target = Path(out) if out is not None else run.folder / RUN_PLOT_FILE
    save_png(run_figure(run), target, metadata={"Software": None})
    return target
