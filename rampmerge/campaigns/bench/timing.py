"""The timing every benchmark shares: wall seconds of a call, the median over repeats, alternating repeats of a
workload against its baseline in the same run, and a call in a fresh interpreter (its first-call costs and peak
memory its own)."""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any, TypeVar

R = TypeVar("R")

# Runs F(*ARGS) of module M in a fresh interpreter and prints its JSON result as the last line of stdout.
_FRESH_CALL = "import json, sys; from {module} import {function} as f; print(json.dumps(f(*json.loads(sys.argv[1]))))"


def timed(work: Callable[[], R]) -> tuple[float, R]:
    """Wall seconds of one call of ``work`` and what it returned."""
    start = time.perf_counter()
    result = work()
    return time.perf_counter() - start, result


def median_seconds(work: Callable[[], object], repeats: int = 5) -> float:
    """Median wall seconds of ``repeats`` calls of ``work``."""
    return statistics.median(timed(work)[0] for _ in range(repeats))


def alternate(workloads: Mapping[str, Callable[[int], R]], repeats: int) -> dict[str, list[R]]:
    """Each workload called once per repeat (with the repeat's index), in the mapping's order, ``repeats`` times:
    a baseline and the new way alternate, so a change of the machine's load falls on both."""
    results: dict[str, list[R]] = {name: [] for name in workloads}
    for r in range(repeats):
        for name, work in workloads.items():
            results[name].append(work(r))
    return results


def ratio(new: float, baseline: float) -> float:
    """``new / baseline``: above 1 the new way is slower (for seconds) or faster (for rates)."""
    return new / baseline


def fresh_call(
    module: str, function: str, args: Sequence[Any], env: Mapping[str, str] | None = None, cwd: Path | None = None
) -> Any:
    """``module.function(*args)`` in a fresh interpreter (arguments and result through JSON; ``-P``: the working
    folder's files never shadow a module)."""
    argv = [sys.executable, "-P", "-c", _FRESH_CALL.format(module=module, function=function), json.dumps(list(args))]
    return json_child(argv, env, cwd)


def json_child(argv: Sequence[str], env: Mapping[str, str] | None = None, cwd: Path | None = None) -> Any:
    """Runs ``argv`` to the end and parses the last line of its stdout as JSON."""
    out = subprocess.run(list(argv), capture_output=True, text=True, check=True, env=dict(env or os.environ), cwd=cwd)
    return json.loads(out.stdout.strip().splitlines()[-1])
