"""Cheap test-only runners (SUMO is not the point of these tests), resolved by import in the workers."""

from __future__ import annotations

import os
import signal
import time
from pathlib import Path
from typing import Any

from rampmerge.errors import ConfigError
from rampmerge.sweep.runners import RunnerSpec, register_runner

DEFAULTS: dict[str, Any] = {"x": 1.0, "fail_seed": -1, "fail_how": "raise", "sleep_s": 0.0}
FAIL_HOWS = ("raise", "kill", "hang", "config")


def validate_toy(config: dict[str, Any]) -> dict[str, Any]:
    for key in config:
        if key not in DEFAULTS:
            raise ConfigError(key, config[key], "one of the known fields: " + ", ".join(sorted(DEFAULTS)))
    resolved = {**DEFAULTS, **config}
    if not isinstance(resolved["x"], (int, float)) or resolved["x"] < 0:
        raise ConfigError("x", resolved["x"], ">= 0")
    if resolved["fail_how"] not in FAIL_HOWS:
        raise ConfigError("fail_how", resolved["fail_how"], "one of " + ", ".join(FAIL_HOWS))
    resolved["x"] = float(resolved["x"])
    return resolved


def run_toy(config: dict[str, Any], seed: int, out_dir: Path) -> dict[str, Any]:
    config = {**DEFAULTS, **config}
    (out_dir / "pid.txt").write_text(f"{os.getpid()}\n")  # which worker process ran it (chunk tests)
    time.sleep(config["sleep_s"])
    if seed == config["fail_seed"]:
        if config["fail_how"] == "kill":  # a real process death, as a SUMO segfault would be
            os.kill(os.getpid(), signal.SIGKILL)
        if config["fail_how"] == "hang":
            time.sleep(600)
        if config["fail_how"] == "config":  # bad input that only the run finds (a config that validated)
            raise ConfigError("x", config["x"], f"a value that seed {seed} can run with")
        raise RuntimeError(f"toy failure for seed {seed}")
    (out_dir / "toy.txt").write_text(f"{config['x']} {seed}\n")
    return {"seed": seed, "value": config["x"] * seed + 0.1, "count": seed, "label": "toy"}


def run_sumo_missing_net(config: dict[str, Any], seed: int, out_dir: Path) -> dict[str, Any]:
    """Start a real SUMO session on a net file that does not exist: libsumo raises "Process Error" and SUMO
    says why on the process's stderr (as for any SUMO start failure)."""
    from rampmerge.config import ExperimentConfig
    from rampmerge.sim.session import SumoSession

    with SumoSession(ExperimentConfig(), out_dir / "missing.net.xml", None, seed):  # type: ignore[arg-type]
        pass
    return {"value": 1.0}


def refusing_provider(context: Any) -> Any:
    """A belief provider (``beliefs.mode = "sweep_test_runners:refusing_provider"``) that refuses every run when
    the episode builds it: bad input that only a worker finds."""
    raise ConfigError("beliefs.mode", "sweep_test_runners:refusing_provider", "a provider that accepts this run")


def register() -> None:
    register_runner(
        RunnerSpec(name="toy", run="sweep_test_runners:run_toy", validate="sweep_test_runners:validate_toy")
    )
