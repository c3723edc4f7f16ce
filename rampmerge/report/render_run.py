"""A finished run as an animated GIF (``rampmerge render RUN_DIR --out episode.gif``).

Every frame is :func:`rampmerge.render.frame.draw_frame` of one step of ``trajectories.csv`` (the geometry and
the vehicles' size from the run's ``config.toml``), and, when the run logged its beliefs (``--log-beliefs``),
the *ghosts*: where one chosen vehicle (the observer; default the first ramp vehicle) believes the others are
at its latest control instant, drawn as outlines, those older than :data:`STALE_AOI_MS` labelled with their age
of information. With perfect beliefs the ghosts sit exactly on the vehicles; with ``beliefs.mode = "v2x"`` a
stale belief shows as an outline away from its vehicle.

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

OBSERVER_RGB = (255, 255, 0)
"""The frame around the observer."""
TEXT_RGB = (240, 240, 240)
"""Labels (a shade off the ghosts' white, so the palette tells them apart)."""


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
    width_px: int = 800,
    height_px: int = 200,
) -> RenderResult:
    """Draw a finished run folder into a GIF at ``out`` (one frame every ``every`` steps)."""
    from PIL import Image, ImageDraw, ImageFont

    from rampmerge.atomic import write_bytes_atomic
    from rampmerge.config import load_config
    from rampmerge.render.frame import MODE_RGB, draw_frame, mode_rgb, palette_rgb, vehicle_corners, view_of
    from rampmerge.report.run_plot import load_run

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

    view = view_of(geometry, width_px, height_px)
    palette = list(dict.fromkeys([*palette_rgb(), OBSERVER_RGB, TEXT_RGB]))
    codes = np.array([(r << 16) | (g << 8) | b for r, g, b in palette], dtype=np.int64)
    sort = np.argsort(codes)
    flat_palette = [c for rgb in palette for c in rgb] + [0] * (3 * (256 - len(palette)))
    font = ImageFont.load_default_imagefont()
    text_index = palette.index(TEXT_RGB)
    observer_index = palette.index(OBSERVER_RGB)
    legend = [m for m in MODE_RGB if m in set(modes)] + sorted(set(modes) - set(MODE_RGB) - {""})

    images = []
    for k in chosen:
        sl = slice(starts[k], ends[k])
        vehicles = [
            {"x_m": x, "y_m": y, "heading_rad": h, "length_m": length_m, "width_m": width_m, "control_mode": m}
            for x, y, h, m in zip(xs[sl], ys[sl], hs[sl], modes[sl], strict=True)
        ]
        ghosts, labels = ghosts_of(steps[k]) if ghosts_of is not None else ([], [])
        for g in ghosts:
            g["length_m"], g["width_m"] = length_m, width_m
        rgb = draw_frame(geometry, vehicles, width_px, height_px, ghosts)
        code = (rgb[..., 0].astype(np.int64) << 16) | (rgb[..., 1].astype(np.int64) << 8) | rgb[..., 2]
        pos = np.clip(np.searchsorted(codes[sort], code), 0, len(codes) - 1)
        index = sort[pos].astype(np.uint8)
        image = Image.fromarray(index, mode="P")
        image.putpalette(flat_palette)
        draw = ImageDraw.Draw(image)
        clock = f"t = {steps[k] / 1e6:5.1f} s"
        draw.text((3, 2), clock, fill=text_index, font=font)
        if observer_id is not None:
            x_text = 3 + int(draw.textlength(clock, font=font)) + 12
            draw.text((x_text, 2), f"outlines: where {observer_id} believes the others are", fill=text_index, font=font)
            where = np.flatnonzero(ids[sl] == observer_id)
            if where.size:
                i = starts[k] + where[0]
                corners = vehicle_corners(xs[i], ys[i], hs[i], length_m, width_m)
                cols, rows = view.to_px(corners[:, 0], corners[:, 1])
                box = (cols.min() - 2, rows.min() - 2, cols.max() + 2, rows.max() + 2)
                draw.rectangle(box, outline=observer_index)
        for (gx, gy), text in labels:
            col, row = view.to_px(gx, gy)
            draw.text((float(col) - 6, float(row) + 3), text, fill=text_index, font=font)
        x_text = 3
        for m in legend:
            swatch = palette.index(mode_rgb(m)) if mode_rgb(m) in palette else text_index
            draw.rectangle((x_text, height_px - 10, x_text + 6, height_px - 4), fill=swatch)
            draw.text((x_text + 9, height_px - 13), m, fill=text_index, font=font)
            x_text += 9 + int(draw.textlength(m, font=font)) + 8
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
    bh = np.where(on_ramp, math.radians(geometry.ramp_angle_deg), 0.0)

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
