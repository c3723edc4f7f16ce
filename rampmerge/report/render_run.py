"""A finished run as an animated GIF (``rampmerge render RUN_DIR --out episode.gif``).

Every frame is :func:`rampmerge.render.scene.draw_scene` of one step of ``trajectories.csv`` (the geometry and
the vehicles' size from the run's ``config.toml``): the header names the run (controller, seed, beliefs) and the
clock; the whole road above, with P and O and a scale bar; below, a window at 4 px/m (the default 1000 x 320
frame; a 4.5 m car is 18 px long) that shows the merge zone, or follows the observer; a legend of the colours.
When the run logged its beliefs (``--log-beliefs``) it also draws the *ghosts*: where one chosen vehicle (the
observer, framed; default the first ramp vehicle) believes the others are at its latest control instant, drawn
as outlines, those older than :data:`STALE_AOI_MS` labelled with their age of information. With perfect beliefs
the ghosts sit exactly on the vehicles; with ``beliefs.mode = "v2x"`` a stale belief shows as an outline away from
its vehicle.

Pillow writes the GIF (frames on one fixed palette, so no quantisation per frame) into memory; the file is
written atomically.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rampmerge.errors import ConfigError

STALE_AOI_MS = 200.0
"""Ghosts whose belief is older than this (two control periods) get their AoI written next to them."""

TRAJECTORY_COLUMNS = ("time_s", "vehicle_id", "origin", "x_m", "y_m", "heading_rad", "control_mode")
"""trajectories.csv columns the renderer reads."""

GHOST_COLUMNS = ("time_s", "observer", "target", "aoi_ms", "believed_x_m", "believed_y_m")
"""beliefs.csv columns the ghosts need (``believed_*`` are logged since the renderer exists)."""


@dataclass(frozen=True)
class RenderResult:
    """What :func:`render_run` wrote."""

    path: Path
    frames: int
    observer: str | None
    """The vehicle whose beliefs the ghosts show; ``None`` without ghosts."""
    ghosts_note: str
    """Why there are ghosts or not, for the command's one line."""


def _gif_duration_ms(step_s: float, every: int, fps: float | None) -> int:
    """Frame duration: real time by default; GIF counts in 10 ms and viewers slow anything under 20 ms."""
    seconds = step_s * every if fps is None else 1.0 / fps
    return max(20, round(seconds * 100.0) * 10)


def render_run(
    run_dir: str | Path,
    out: str | Path,
    every: int = 1,
    fps: float | None = None,
    observer: str | None = None,
    width_px: int | None = None,
    height_px: int | None = None,
) -> RenderResult:
    """Draw a finished run folder into a GIF at ``out`` (one frame every ``every`` steps), each frame
    :func:`rampmerge.render.scene.draw_scene` (default size :data:`~rampmerge.render.scene.DEFAULT_SIZE_PX`):
    the header says the run (controller, seed, beliefs), the detail window follows the observer (with ghosts)
    or shows the merge zone (without)."""
    from PIL import Image

    from rampmerge.atomic import write_bytes_atomic
    from rampmerge.config import load_config
    from rampmerge.render.scene import DEFAULT_SIZE_PX, Legend, draw_scene, palette_rgb
    from rampmerge.report.run_plot import load_run, run_labels

    width_px, height_px = width_px or DEFAULT_SIZE_PX[0], height_px or DEFAULT_SIZE_PX[1]
    tables = load_run(run_dir)
    folder = tables.folder
    if not (folder / "config.toml").is_file():
        raise ConfigError("RUN_DIR", str(run_dir), "a finished run folder (config.toml, from `rampmerge run`)")
    config = load_config(folder / "config.toml")
    geometry = config.geometry
    length_m, width_m = config.vehicle.length_m, config.vehicle.width_m
    traj = tables.trajectories
    missing = [c for c in TRAJECTORY_COLUMNS if c not in traj.columns]
    if missing:
        raise ConfigError("RUN_DIR", str(run_dir), f"a run whose trajectories.csv has {', '.join(missing)}")
    if traj.empty:
        raise ConfigError("RUN_DIR", str(run_dir), "a run with at least one trajectory row")

    # one frame per step
    order, steps, starts, ends = _time_groups(traj["time_s"])
    ids = traj["vehicle_id"].to_numpy(str)[order]
    xs = traj["x_m"].to_numpy(float)[order]
    ys = traj["y_m"].to_numpy(float)[order]
    hs = np.nan_to_num(traj["heading_rad"].to_numpy(float)[order])
    modes = traj["control_mode"].fillna("").astype(str).to_numpy()[order]
    chosen = np.arange(0, len(steps), every)
    step_s = float(np.median(np.diff(steps))) / 1e6 if len(steps) > 1 else config.sim.step_length_s

    ghosts_of, observer_id, note = _ghost_source(tables.beliefs, traj, observer, geometry)
    focus = _focus_track(ids, xs, ys, steps, starts, ends, observer_id)
    legend = Legend(
        modes=tuple(m for m in dict.fromkeys(modes) if m),
        ego=f"{observer_id}: the observer" if observer_id else "",
        ghosts=f"where {observer_id} believes a vehicle is (AoI ms if > {STALE_AOI_MS:.0f})" if observer_id else "",
    )
    caption = run_labels(folder).short()
    palette = list(palette_rgb())
    codes = np.array([(r << 16) | (g << 8) | b for r, g, b in palette], dtype=np.int64)
    sort = np.argsort(codes)
    flat_palette = [c for rgb in palette for c in rgb] + [0] * (3 * (256 - len(palette)))

    images = []
    for k in chosen:
        sl = slice(starts[k], ends[k])
        vehicles = [
            {"vehicle_id": v, "x_m": x, "y_m": y, "heading_rad": h, "length_m": length_m, "width_m": width_m,
             "control_mode": m}
            for v, x, y, h, m in zip(ids[sl], xs[sl], ys[sl], hs[sl], modes[sl], strict=True)
        ]  # fmt: skip
        ghosts, labels = ghosts_of(steps[k]) if ghosts_of is not None else ([], [])
        for g in ghosts:
            g["length_m"], g["width_m"] = length_m, width_m
        rgb = draw_scene(
            geometry,
            vehicles,
            width_px,
            height_px,
            ghosts=ghosts,
            ghost_labels=labels,
            ego_ids=(observer_id,) if observer_id else (),
            focus_xy=focus[k] if focus is not None else None,
            header=caption,
            clock=f"t = {steps[k] / 1e6:.1f} s",
            legend=legend,
        )
        code = (rgb[..., 0].astype(np.int64) << 16) | (rgb[..., 1].astype(np.int64) << 8) | rgb[..., 2]
        pos = np.clip(np.searchsorted(codes[sort], code), 0, len(codes) - 1)
        image = Image.fromarray(sort[pos].astype(np.uint8), mode="P")
        image.putpalette(flat_palette)
        images.append(image)

    buffer = io.BytesIO()
    images[0].save(
        buffer,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=_gif_duration_ms(step_s, every, fps),
        loop=0,
    )
    path = Path(out)
    write_bytes_atomic(path, buffer.getvalue())
    return RenderResult(path, len(images), observer_id, note)


def _focus_track(ids, xs, ys, steps, starts, ends, vehicle: str | None) -> list[tuple[float, float]] | None:
    """Where the detail window looks at each step: ``vehicle``'s position, held at its first position before it
    enters and at its last after it leaves; ``None`` without a vehicle (the window shows the merge zone)."""
    if vehicle is None:
        return None
    mine = np.flatnonzero(ids == vehicle)
    if not mine.size:
        return None
    step_of_row = np.searchsorted(starts, mine, side="right") - 1
    at = steps[step_of_row].astype(float)
    fx = np.interp(steps.astype(float), at, xs[mine])
    fy = np.interp(steps.astype(float), at, ys[mine])
    return list(zip(fx.tolist(), fy.tolist(), strict=True))


def _time_groups(time_s: object) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Rows grouped by time: (the stable order that sorts them by time, each distinct time in integer
    microseconds (exact keys), the first and one-past-last sorted row of each time)."""
    t_us = (np.asarray(time_s, dtype=float) * 1e6).round().astype(np.int64)
    order = np.argsort(t_us, kind="stable")
    keys, starts = np.unique(t_us[order], return_index=True)
    return order, keys, starts, np.append(starts[1:], len(t_us))


def _ghost_source(beliefs, traj, observer: str | None, geometry):
    """(function of a step's time in us -> (ghost mappings, AoI labels), observer id, note)."""
    if beliefs is None:
        if observer is not None:
            raise ConfigError("--observer", observer, "a run logged with --log-beliefs (RUN_DIR has no beliefs.csv)")
        return None, None, "no beliefs.csv: no ghosts (rampmerge run --log-beliefs logs them)"
    missing = [c for c in GHOST_COLUMNS if c not in beliefs.columns]
    if missing:
        if observer is not None:
            raise ConfigError("--observer", observer, "a beliefs.csv with believed_x_m, believed_y_m (rerun the run)")
        return None, None, "beliefs.csv without believed positions (an older run): no ghosts"
    observers = beliefs["observer"].astype(str)
    if observer is None:
        ramp = traj.loc[traj["origin"] == "ramp", "vehicle_id"].astype(str)
        candidates = [v for v in dict.fromkeys(ramp) if (observers == v).any()]
        if not candidates:
            candidates = list(dict.fromkeys(observers))
        if not candidates:
            return None, None, "beliefs.csv is empty: no ghosts"
        observer = candidates[0]
    elif not (observers == observer).any():
        shown = ", ".join(list(dict.fromkeys(observers))[:5])
        raise ConfigError("--observer", observer, f"an observer of beliefs.csv ({shown}, ...)")
    mine = beliefs[observers == observer]
    mine = mine[np.isfinite(mine["believed_x_m"].to_numpy(float))]
    order, instants, first, last = _time_groups(mine["time_s"])
    bx = mine["believed_x_m"].to_numpy(float)[order]
    by = mine["believed_y_m"].to_numpy(float)[order]
    aoi = mine["aoi_ms"].to_numpy(float)[order]
    # believed headings are not logged: a ghost takes the heading of the road at its believed position
    on_ramp = (bx < geometry.x_p_m) & (by < -1.5 * geometry.lane_width_m)
    bh = np.where(on_ramp, math.radians(geometry.ramp_heading_deg), 0.0)

    def ghosts_at(t_us: int):
        k = int(np.searchsorted(instants, t_us, side="right")) - 1
        if k < 0:
            return [], []
        sl = slice(first[k], last[k])
        ghosts, labels = [], []
        for x, y, h, a in zip(bx[sl], by[sl], bh[sl], aoi[sl], strict=True):
            ghosts.append({"x_m": x, "y_m": y, "heading_rad": h})
            if a > STALE_AOI_MS:
                labels.append(((x, y), f"{a:.0f}"))
        return ghosts, labels

    return ghosts_at, observer, f"ghosts: believed positions as seen by {observer}"
