"""The command line's argument types and config assembly, shared by the sub-commands of :mod:`rampmerge.cli`.

Each type check raises the one-line :class:`~rampmerge.errors.ConfigError` (or argparse's error) naming the flag.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import TYPE_CHECKING

from rampmerge.atomic import writable_folder
from rampmerge.errors import ConfigError

if TYPE_CHECKING:
    from rampmerge.config import ExperimentConfig, SimConfig


def seed_arg(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ConfigError("--seed", text, "an integer 0 .. 2**63-1") from None
    if not 0 <= value < 2**63:
        raise ConfigError("--seed", value, "an integer 0 .. 2**63-1")
    return value


def out_dir(text: str) -> Path:
    """``--out`` checked before any work (:func:`rampmerge.atomic.writable_folder`)."""
    return writable_folder(text, "--out")


def config_table(args: argparse.Namespace) -> dict[str, object]:
    """The table of ``--config`` (empty: the embedded default) with the ``--set key=value`` overrides; the caller
    builds (and so validates) its config from it, like from the file."""
    from rampmerge.config_io import apply_overrides, load_toml

    return apply_overrides(load_toml(args.config) if args.config else {}, args.set)


def experiment_config(args: argparse.Namespace) -> ExperimentConfig:
    """``--config`` (or the embedded default) with the ``--set key=value`` overrides, validated like the file."""
    from rampmerge.config import config_from_dict

    return config_from_dict(config_table(args))


def run_sim_options(args: argparse.Namespace, sim: SimConfig) -> dict[str, object]:
    """The ``sim`` fields ``rampmerge run``'s own flags set (``--gui``, ``--delay``, ``--start``,
    ``--sumo-output``, ``--sumo-option``), each checked under its flag's name."""
    from rampmerge.sumo_tools import SUMO_OUTPUT_FILES, parse_sumo_option

    changes: dict[str, object] = {}
    if args.gui:
        changes["gui"] = True
    if args.delay is not None:
        if not args.gui:
            raise ConfigError("--delay", args.delay, "only with --gui")
        if not 0.0 <= args.delay <= 60000.0:
            raise ConfigError("--delay", args.delay, "0 .. 60000 (ms)")
        changes["gui_delay_ms"] = args.delay
    if args.start:
        if not args.gui:
            raise ConfigError("--start", True, "only with --gui")
        changes["gui_start"] = True
    if args.sumo_output is not None:
        names = [name.strip() for name in args.sumo_output.split(",")]
        if not all(name in SUMO_OUTPUT_FILES for name in names) or len(set(names)) != len(names):
            raise ConfigError(
                "--sumo-output", args.sumo_output, "a comma-separated list of " + ",".join(SUMO_OUTPUT_FILES)
            )
        changes["sumo_outputs"] = tuple(names)
    for text in args.sumo_option:
        parse_sumo_option(text, "--sumo-option")
    if args.sumo_option:
        changes["sumo_options"] = (*sim.sumo_options, *args.sumo_option)
    return changes


def threads_arg(text: str) -> int:
    """``--threads``: 1 .. the machine's CPUs (torch.set_num_threads refuses 0; more threads than CPUs only
    make the updates slower)."""
    cpus = os.cpu_count() or 1
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= cpus:
        raise argparse.ArgumentTypeError(f"{text!r} is invalid; allowed: an integer in [1, {cpus}] (the CPUs here)")
    return value


SET_HELP = "override one config field, e.g. sim.duration_s=5 (a TOML value; repeatable; validated like the file)"
