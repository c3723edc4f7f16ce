"""The traffic loop against the bare ``sumo`` binary and native libsumo on the same vehicles, perfect beliefs and
V2X-coupled.

20 episodes of 40 s at the paper's densities (the script's defaults). Ours: ``run_episode`` in this process after
imports (every vehicle commanded every step, trajectories kept in memory, no CSV writing), once with perfect
beliefs and once V2X-coupled (ESB-SPS, 40 interference vehicles, RRI 20 ms, belief logging off). The coupled loop
runs in a fresh process: its first repeat includes importing numba and loading (or, on a fresh install,
compiling) the sidelink kernels, which is also timed on its own; the median is over every repeat. Baselines: the
same vehicles from a route file, each episode a whole ``sumo`` process (start-up included, no Python), and the
same vehicles in-process with SUMO deciding everything (the loop's own overhead).
"""

from __future__ import annotations

import dataclasses
import importlib
import statistics
import subprocess
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from rampmerge.campaigns.bench.timing import alternate, fresh_call, ratio, timed
from rampmerge.config import BeliefConfig, ExperimentConfig, SimConfig, with_scheme
from rampmerge.nets.frame import load_frame
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import draw_traffic, resolve_net, run_episode
from rampmerge.sim.routes import routes_xml
from rampmerge.sumo_tools import sumo_binary

if TYPE_CHECKING:
    import pandas

EPISODE_S = 40.0
FIRST_SEED = 1000


def bench_config() -> ExperimentConfig:
    """The paper's scenario with 40 s episodes."""
    return ExperimentConfig(sim=SimConfig(duration_s=EPISODE_S))


def coupled_config(config: ExperimentConfig) -> ExperimentConfig:
    """``config`` on V2X beliefs: ESB-SPS, 40 interference vehicles."""
    return with_scheme(dataclasses.replace(config, beliefs=BeliefConfig(mode="v2x", interferers=40)), "enhanced")


def time_loop(config: ExperimentConfig, seeds: list[int], net: Path) -> float:
    """Wall seconds of ``run_episode`` over ``seeds``."""

    def episodes() -> None:
        for seed in seeds:
            run_episode(config, split_seed(seed), net)

    return timed(episodes)[0]


def time_native_libsumo(config: ExperimentConfig, seeds: list[int], net: Path) -> float:
    """The same vehicles in-process with SUMO deciding everything (no commands): the loop's own overhead."""
    from rampmerge.sim.session import SumoSession

    frame = load_frame(net)
    n_steps = round(config.sim.duration_s / config.sim.step_length_s) + 1

    def episodes() -> None:
        for seed in seeds:
            run_seeds = split_seed(seed)
            with SumoSession(config, net, frame, run_seeds.sumo_seed) as session:
                for spec in draw_traffic(config, run_seeds, frame):
                    session.add_vehicle(spec)
                for _ in range(n_steps):
                    session.step()

    return timed(episodes)[0]


def time_bare_sumo(config: ExperimentConfig, seeds: list[int], net: Path, folder: Path) -> float:
    """The same vehicles from route files written into ``folder``, each episode a whole ``sumo`` process."""
    frame = load_frame(net)
    argvs = []
    for seed in seeds:
        run_seeds = split_seed(seed)
        route_file = folder / f"s{seed}.rou.xml"
        routes_xml(draw_traffic(config, run_seeds, frame), config.vehicle, config.geometry).write(str(route_file))
        argvs.append(
            [
                str(sumo_binary("sumo")),
                "--net-file", str(net),
                "--route-files", str(route_file),
                "--step-length", repr(config.sim.step_length_s),
                "--seed", str(run_seeds.sumo_seed),
                "--lateral-resolution", repr(config.sim.lateral_resolution_m),
                "--collision.action", config.sim.collision_action,
                "--begin", "0",
                "--end", repr(config.sim.duration_s + config.sim.step_length_s),
                "--no-step-log", "true",
                "--no-warnings", "true",
                "--duration-log.disable", "true",
            ]
        )  # fmt: skip

    def processes() -> None:
        for argv in argvs:
            subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)

    return timed(processes)[0]


def time_coupled_fresh(episodes: int, repeats: int) -> dict:
    """In this (fresh) process: the kernels' first load, then ``repeats`` timed batches of the coupled loop."""
    # numba and the kernels load with the engine
    import_s, _ = timed(lambda: importlib.import_module("rampmerge.v2x.sidelink"))
    config = bench_config()
    net = resolve_net(config)
    seeds = list(range(FIRST_SEED, FIRST_SEED + episodes))
    first_episode_s = time_loop(coupled_config(config), seeds[:1], net)  # includes the kernels' load or compile
    later = time_loop(coupled_config(config), seeds[:1], net)
    timings = [first_episode_s - later + time_loop(coupled_config(config), seeds, net)]
    timings += [time_loop(coupled_config(config), seeds, net) for _ in range(repeats - 1)]
    return {"import_s": import_s, "kernel_load_s": import_s + first_episode_s - later, "timings": timings}


def run_loop_bench(episodes: int, repeats: int, coupled: bool, emit: Callable[[str], None],
                   on_batch: Callable[[], None] = lambda: None) -> pandas.DataFrame:  # fmt: skip
    """Times the three ways (and, with ``coupled``, the coupled loop in a fresh process), emits the report's
    lines, and returns the table of ``loop.csv`` (one row per way, its median and ratio to bare sumo)."""
    config = bench_config()
    net = resolve_net(config)
    seeds = list(range(FIRST_SEED, FIRST_SEED + episodes))

    def tick(seconds: float) -> float:
        on_batch()
        return seconds

    with tempfile.TemporaryDirectory() as tmp:
        runs = alternate(
            {
                "bare": lambda _r: tick(time_bare_sumo(config, seeds, net, Path(tmp))),
                "native": lambda _r: tick(time_native_libsumo(config, seeds, net)),
                "ours": lambda _r: tick(time_loop(config, seeds, net)),
            },
            repeats,
        )
    o, b, n = (statistics.median(runs[k]) for k in ("ours", "bare", "native"))
    emit(f"loop benchmark: {episodes} episodes x {config.sim.duration_s:.0f} s, median of {repeats}")
    emit(f"  bare sumo (whole processes): {b:8.3f} s   repeats {[round(x, 3) for x in runs['bare']]}")
    emit(f"  native libsumo in-process  : {n:8.3f} s   repeats {[round(x, 3) for x in runs['native']]}")
    emit(f"  rampmerge loop (perfect)   : {o:8.3f} s   repeats {[round(x, 3) for x in runs['ours']]}")
    emit(f"  ratio loop / bare sumo     : {ratio(o, b):8.2f}x   (target <= 3x)")
    emit(f"  ratio loop / native libsumo: {ratio(o, n):8.2f}x   (the Python loop's own cost)")
    rows = [
        {"what": "bare sumo binary", "episodes": episodes, "median_wall_s": b, "ratio_to_bare_sumo": 1.0},
        {"what": "native libsumo", "episodes": episodes, "median_wall_s": n, "ratio_to_bare_sumo": ratio(n, b)},
        {"what": "loop, perfect beliefs", "episodes": episodes, "median_wall_s": o, "ratio_to_bare_sumo": ratio(o, b)},
    ]
    if coupled:
        rri_ms = coupled_config(config).v2x.mac.rri_ms
        fresh = fresh_call(__name__, time_coupled_fresh.__name__, [episodes, repeats])
        timings = fresh["timings"]
        c = statistics.median(timings)
        emit(f"  coupled loop (ESB-SPS, 40 interferers, RRI {rri_ms} ms), fresh process: {c:8.3f} s   "
             f"repeats {[round(x, 3) for x in timings]}")  # fmt: skip
        emit(f"    of which the kernels' first load (numba import, cache load or compile), in the first repeat: "
             f"{fresh['kernel_load_s']:.2f} s")  # fmt: skip
        emit(f"  ratio coupled / bare sumo  : {ratio(c, b):8.2f}x   (target <= 5x)")
        emit(f"  coupled speed              : {episodes * config.sim.duration_s / c:8.1f}x real time   (target >= 60x)")
        rows.append({"what": "loop, V2X ESB-SPS, 40 interferers", "episodes": episodes, "median_wall_s": c,
                     "ratio_to_bare_sumo": ratio(c, b)})  # fmt: skip
    import pandas as pd

    table = pd.DataFrame(rows)
    table["simulated_s_per_wall_s"] = episodes * config.sim.duration_s / table["median_wall_s"]
    return table
