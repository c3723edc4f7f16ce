"""The ``rampmerge`` command: parse, validate, report. No simulation logic lives here.

Heavy modules (libsumo, pandas, torch) are imported inside the command functions so that
``rampmerge --help`` answers at once.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import logging
import sys
from pathlib import Path

from rampmerge import __version__
from rampmerge.errors import ConfigError, RampmergeError

log = logging.getLogger("rampmerge")

#: Modules that each add sub-commands with ``add_parser(subparsers)``; each must import fast (no heavy deps
#: at module level).
SUBCOMMAND_MODULES = ("rampmerge.v2x.cli", "rampmerge.sweep.cli")


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise ConfigError("--seed", text, "an integer 0 .. 2**63-1") from None
    if not 0 <= value < 2**63:
        raise ConfigError("--seed", value, "an integer 0 .. 2**63-1")
    return value


def _out_dir(text: str) -> Path:
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise ConfigError("--out", text, "a folder (it exists as a file)")
    return path


def cmd_run(args: argparse.Namespace) -> int:
    from rampmerge.config import load_config
    from rampmerge.sim.runner import run_to_folder

    config = load_config(args.config)
    if args.gui:
        config = dataclasses.replace(config, sim=dataclasses.replace(config.sim, gui=True))
    seed = _seed(args.seed)
    out = _out_dir(args.out)
    summary = run_to_folder(config, seed, out, log_beliefs=args.log_beliefs)
    print(
        f"seed {seed}: {summary['n_vehicles']} vehicles, {summary['merges']}/{summary['n_merging_vehicles']} merged, "
        f"{summary['collisions']} collisions, {summary['emergency_brakes']} emergency brakes, "
        f"mean speed {summary['mean_speed_mps']:.2f} m/s, objective {summary['objective_total']:.1f}"
    )
    print(f"wrote {out}/{{trajectories,events,summary}}.csv, config.toml, manifest.json")
    return 0


def cmd_nets(args: argparse.Namespace) -> int:
    from rampmerge.config import load_config
    from rampmerge.nets.build import build_net

    config = load_config(args.config)
    out = _out_dir(args.out)
    net = build_net(config.geometry, out, stem=args.name)
    print(f"wrote {net}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rampmerge",
        description="On-ramp merging of automated vehicles over C-V2X Mode 4, on SUMO.",
    )
    parser.add_argument("--version", action="version", version=f"rampmerge {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run one headless episode and write its CSV tables")
    run.add_argument("--config", help="TOML config (default: the embedded paper scenario)")
    run.add_argument("--seed", required=True, help="root seed of the run (integer)")
    run.add_argument("--out", required=True, help="run folder to write")
    run.add_argument("--gui", action="store_true", help="watch the run in sumo-gui")
    run.add_argument(
        "--log-beliefs", action="store_true", help="also write beliefs.csv (one row per control instant and pair)"
    )
    run.set_defaults(func=cmd_run)

    nets = sub.add_parser("nets", help="generate the ramp network (plain XML + netconvert)")
    nets.add_argument("--config", help="TOML config whose [geometry] to build (default: the paper's)")
    nets.add_argument("--out", default="sumo_nets", help="folder for the XML files (default: sumo_nets)")
    nets.add_argument("--name", default="ramp", help="file stem (default: ramp)")
    nets.set_defaults(func=cmd_nets)

    for module_name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:  # a layer that has not landed (or an optional extra) adds nothing
            if exc.name is None or not (module_name == exc.name or module_name.startswith(exc.name + ".")):
                raise
            continue
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING, format="%(levelname)s %(name)s: %(message)s"
    )
    try:
        return args.func(args)
    except RampmergeError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
