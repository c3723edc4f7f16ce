"""What the CPU-independent maths (rampmerge.detmath, no BLAS in the policy) costs, each part against a baseline
measured in the same run.

* **Functions** (this process): detmath's array functions against numpy's own (SIMD) ones on 64 and 10 000 values,
  the scalar flavour against ``math``, and the numpy policy's forward pass (sequential dense layers, detmath tanh
  and softplus) against a BLAS one, on a batch of 8 vehicles. Median of 5 repeats each.
* **Loop and evaluation**: a git worktree of a baseline revision in a temporary folder and this tree run the same
  work in fresh processes, alternating: coupled V2X episodes of 40 s with the lateral policy (ESB-SPS, 40
  interferers: every maths path of the loop, the sidelink kernels included) and ground-truth episodes of the full
  policy behind the predictive shield (``run_episode``, after imports and the kernels' load), and ``rampmerge
  evaluate`` of the full policy (2 jobs; whole commands). Each ratio is new / old.
"""

from __future__ import annotations

import contextlib
import math
import os
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from rampmerge.campaigns.bench.timing import alternate, json_child, median_seconds, ratio, timed

REPO_ROOT = Path(__file__).resolve().parents[3]
DEFAULT_BASELINE = "688c6c5"  # the last commit before detmath
TARGET_RATIO = 1.05

# The loop part's child: it runs in either tree (the baseline's has no rampmerge.campaigns), so it is code.
CHILD = r"""
import json, sys, time
from rampmerge.config import config_from_dict
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import run_episode
from rampmerge.sim.runner import resolve_net
from rampmerge.v2x.sidelink import SidelinkEngine  # the kernels load with the engine, outside the timing
episodes, root = int(sys.argv[1]), sys.argv[2]
cases = {
    "coupled-lateral": {"merge": {"controller": "rl", "policy": root + "/models/ppo_merge_lateral.npz"},
                        "beliefs": {"mode": "v2x", "interferers": 40}, "v2x": {"mac": {"scheme": "enhanced"}}},
    "truth-full-shield": {"merge": {"controller": "rl", "policy": root + "/models/ppo_merge.npz",
                                    "shield": "predictive"}},
}
out = {}
for name, case in cases.items():
    config = config_from_dict({"sim": {"duration_s": 40.0}, **case})
    net = resolve_net(config)
    run_episode(config, split_seed(999), net)  # warm: kernels compiled or loaded, first-call costs paid
    t0 = time.perf_counter()
    for seed in range(1000, 1000 + episodes):
        run_episode(config, split_seed(seed), net)
    out[name] = time.perf_counter() - t0
print(json.dumps(out))
"""


class BaselineError(ValueError):
    """The baseline revision is not one of this clone."""


def function_ratios() -> list[tuple[str, float, float]]:
    """(what, detmath's seconds per call, the baseline's seconds per call) for each function measured."""
    from rampmerge import detmath
    from rampmerge.control.policy_numpy import NumpyPolicy
    from rampmerge.detmath import scalar

    rng = np.random.default_rng(0)
    rows = []
    for n, loops in ((64, 2000), (10_000, 50)):
        x = rng.uniform(-3.0, 3.0, n)
        for name, ours, theirs in (
            ("sin", detmath.sin, np.sin),
            ("tanh", detmath.tanh, np.tanh),
            ("log10", detmath.log10, np.log10),
        ):
            arg = np.abs(x) + 0.1 if name == "log10" else x
            new = median_seconds(lambda f=ours, a=arg, k=loops: [f(a) for _ in range(k)])
            old = median_seconds(lambda f=theirs, a=arg, k=loops: [f(a) for _ in range(k)])
            rows.append((f"{name} on {n} values", new / loops, old / loops))
        new = median_seconds(lambda a=x, k=loops: [detmath.atan2(a, a[::-1]) for _ in range(k)])
        old = median_seconds(lambda a=x, k=loops: [np.arctan2(a, a[::-1]) for _ in range(k)])
        rows.append((f"atan2 on {n} values", new / loops, old / loops))
    values = rng.uniform(-3.0, 3.0, 2000).tolist()
    new = median_seconds(lambda: [scalar.sin(v) for v in values])
    old = median_seconds(lambda: [math.sin(v) for v in values])
    rows.append(("scalar sin (one float)", new / len(values), old / len(values)))
    policy = NumpyPolicy.load(REPO_ROOT / "models" / "ppo_merge.npz")
    obs = rng.uniform(-1.0, 1.0, (8, policy.obs_dim))

    def blas_forward() -> np.ndarray:  # the same layers through BLAS matrix products and numpy's SIMD functions
        h = obs
        for i, (w, b) in enumerate(zip(policy.weights, policy.biases, strict=True)):
            h = h @ w.T + b
            if i < len(policy.weights) - 1:
                h = np.tanh(h)
        return np.logaddexp(0.0, h) + 1.0

    new = median_seconds(lambda: [policy.concentrations(obs) for _ in range(500)])
    old = median_seconds(lambda: [blas_forward() for _ in range(500)])
    rows.append(("policy forward, 8 vehicles", new / 500, old / 500))
    return rows


def function_lines(rows: list[tuple[str, float, float]]) -> list[str]:
    """The function part's table."""
    lines = ["detmath against numpy / math / BLAS, this process (median of 5):"]
    for name, new, old in rows:
        lines.append(f"  {name:28s} {new * 1e6:9.2f} us vs {old * 1e6:9.2f} us   x{ratio(new, old):5.2f}")
    return lines


def _tree_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)  # before the editable install's finder: the tree's own rampmerge
    return env


def loop_seconds(tree: Path, episodes: int) -> dict[str, float]:
    """Wall seconds of each loop case's ``episodes`` in a fresh process on ``tree``'s code."""
    return json_child([sys.executable, "-c", CHILD, str(episodes), str(tree)], _tree_env(tree), cwd=tree)


def evaluate_seconds(tree: Path, seeds: int) -> float:
    """Wall seconds of the whole ``rampmerge evaluate`` command of the full policy on ``tree``'s code."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "rampmerge.cli", "evaluate", "--policy", str(tree / "models" / "ppo_merge.npz")]
        cmd += ["--seeds", str(seeds), "--jobs", "2", "--quiet", "--out", str(Path(tmp) / "eval")]
        return timed(lambda: subprocess.run(cmd, cwd=tree, env=_tree_env(tree), check=True, stdout=subprocess.DEVNULL))[
            0
        ]


@contextlib.contextmanager
def baseline_worktree(revision: str, root: Path = REPO_ROOT) -> Iterator[Path]:
    """A detached git worktree of ``revision`` in a temporary folder, removed on exit."""
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        made = subprocess.run(
            ["git", "worktree", "add", "--detach", str(base), revision], cwd=root, capture_output=True, text=True
        )
        if made.returncode != 0:
            raise BaselineError(f"{revision!r} is not a revision of this clone ({made.stderr.strip()})")
        try:
            yield base
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=root, capture_output=True)


def tree_samples(baseline: Path, episodes: int, seeds: int, repeats: int) -> dict[str, dict[str, list[float]]]:
    """Seconds per case ("old": ``baseline``, "new": this tree), the two alternating ``repeats`` times."""
    samples: dict[str, dict[str, list[float]]] = {"new": {}, "old": {}}

    def work(label: str, tree: Path) -> Callable[[int], None]:
        def run(_repeat: int) -> None:
            for case, seconds in loop_seconds(tree, episodes).items():
                samples[label].setdefault(case, []).append(seconds)
            samples[label].setdefault("evaluate", []).append(evaluate_seconds(tree, seeds))

        return run

    alternate({"old": work("old", baseline), "new": work("new", REPO_ROOT)}, repeats)
    return samples


def tree_lines(samples: dict[str, dict[str, list[float]]], revision: str, episodes: int, seeds: int,
               repeats: int) -> list[str]:  # fmt: skip
    """The loop part's table: each case's medians and ratio new / old, and the worst ratio against the target."""
    lines = [f"\nthis tree against {revision} (fresh processes, alternating, median of {repeats}):"]
    worst = 0.0
    for case in samples["new"]:
        new, old = statistics.median(samples["new"][case]), statistics.median(samples["old"][case])
        worst = max(worst, ratio(new, old))
        what = f"{episodes} episodes of 40 s" if case != "evaluate" else f"evaluate, {seeds} seeds, 2 jobs"
        lines.append(f"  {case:18s} ({what}): {new:7.2f} s vs {old:7.2f} s   ratio {ratio(new, old):.3f}")
    lines.append(f"worst ratio {worst:.3f} (target <= {TARGET_RATIO})")
    return lines
