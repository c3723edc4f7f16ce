"""Benchmark: what the CPU-independent maths (rampmerge.detmath, no BLAS in the policy) costs.

    python experiments/bench/bench_detmath.py [--quick] [--baseline REV]

Two parts, each measured against a baseline in the same run:

* **Functions** (this process): detmath's array functions against numpy's own (SIMD) ones on 64 and 10 000
  values, the scalar flavour against ``math``, and the numpy policy's forward pass (sequential dense layers, detmath
  tanh and softplus) against the BLAS one it replaced, on a batch of 8 vehicles. Median of 5 repeats each.
* **Loop and evaluation** (``--baseline REV``, default the last commit before detmath): a git worktree of REV in a
  temporary folder and this tree run the same work in fresh processes, alternating, ``--repeats`` times (median):
  4 coupled V2X episodes of 40 s with the lateral policy (ESB-SPS, 40 interferers: every maths path of the loop,
  the sidelink kernels included) and 4 ground-truth episodes of the full policy behind the predictive shield
  (``run_episode``, after imports and the kernels' load), and ``rampmerge evaluate`` of the full policy on 8
  seeds (2 jobs; whole commands). Prints each ratio new / old; the target is <= 1.05.

Run: ``make bench`` (or this script; ``--quick``: 2 episodes, 1 repeat of the loop, 4 evaluation seeds).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_BASELINE = "688c6c5"
TARGET_RATIO = 1.05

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


def _median_time(fn, repeats: int = 5) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def function_ratios() -> list[tuple[str, float, float]]:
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
            new = _median_time(lambda f=ours, a=arg, k=loops: [f(a) for _ in range(k)])
            old = _median_time(lambda f=theirs, a=arg, k=loops: [f(a) for _ in range(k)])
            rows.append((f"{name} on {n} values", new / loops, old / loops))
        new = _median_time(lambda a=x, k=loops: [detmath.atan2(a, a[::-1]) for _ in range(k)])
        old = _median_time(lambda a=x, k=loops: [np.arctan2(a, a[::-1]) for _ in range(k)])
        rows.append((f"atan2 on {n} values", new / loops, old / loops))
    values = rng.uniform(-3.0, 3.0, 2000).tolist()
    new = _median_time(lambda: [scalar.sin(v) for v in values])
    old = _median_time(lambda: [math.sin(v) for v in values])
    rows.append(("scalar sin (one float)", new / len(values), old / len(values)))
    policy = NumpyPolicy.load(ROOT / "models" / "ppo_merge.npz")
    obs = rng.uniform(-1.0, 1.0, (8, policy.obs_dim))

    def blas_forward() -> np.ndarray:  # the forward pass before detmath
        h = obs
        for i, (w, b) in enumerate(zip(policy.weights, policy.biases, strict=True)):
            h = h @ w.T + b
            if i < len(policy.weights) - 1:
                h = np.tanh(h)
        return np.logaddexp(0.0, h) + 1.0

    new = _median_time(lambda: [policy.concentrations(obs) for _ in range(500)])
    old = _median_time(lambda: [blas_forward() for _ in range(500)])
    rows.append(("policy forward, 8 vehicles", new / 500, old / 500))
    return rows


def _tree_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree)  # before the editable install's finder: the tree's own rampmerge
    return env


def loop_seconds(tree: Path, episodes: int) -> dict[str, float]:
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(episodes), str(tree)],
        cwd=tree,
        env=_tree_env(tree),
        check=True,
        capture_output=True,
        text=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def evaluate_seconds(tree: Path, seeds: int) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "rampmerge.cli", "evaluate", "--policy", str(tree / "models" / "ppo_merge.npz")]
        cmd += ["--seeds", str(seeds), "--jobs", "2", "--quiet", "--out", str(Path(tmp) / "eval")]
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=tree, env=_tree_env(tree), check=True, stdout=subprocess.DEVNULL)
        return time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="2 episodes, 1 repeat, 4 evaluation seeds")
    ap.add_argument("--baseline", default=DEFAULT_BASELINE, help=f"git revision to compare with ({DEFAULT_BASELINE})")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats of the loop part (default 3)")
    ap.add_argument("--no-loop", action="store_true", help="the function part only")
    args = ap.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    episodes, seeds = (2, 4) if args.quick else (4, 8)

    print("detmath against numpy / math / BLAS, this process (median of 5):")
    for name, new, old in function_ratios():
        print(f"  {name:28s} {new * 1e6:9.2f} us vs {old * 1e6:9.2f} us   x{new / old:5.2f}")
    if args.no_loop:
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "baseline"
        made = subprocess.run(
            ["git", "worktree", "add", "--detach", str(base), args.baseline], cwd=ROOT, capture_output=True, text=True
        )
        if made.returncode != 0:
            print(f"error: --baseline: {args.baseline!r} is not a revision of this clone ({made.stderr.strip()})")
            return 2
        try:
            samples: dict[str, dict[str, list[float]]] = {"new": {}, "old": {}}
            for _ in range(repeats):
                for label, tree in (("old", base), ("new", ROOT)):
                    for case, seconds in loop_seconds(tree, episodes).items():
                        samples[label].setdefault(case, []).append(seconds)
                    samples[label].setdefault("evaluate", []).append(evaluate_seconds(tree, seeds))
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(base)], cwd=ROOT, capture_output=True)
    print(f"\nthis tree against {args.baseline} (fresh processes, alternating, median of {repeats}):")
    worst = 0.0
    for case in samples["new"]:
        new, old = statistics.median(samples["new"][case]), statistics.median(samples["old"][case])
        worst = max(worst, new / old)
        what = f"{episodes} episodes of 40 s" if case != "evaluate" else f"evaluate, {seeds} seeds, 2 jobs"
        print(f"  {case:18s} ({what}): {new:7.2f} s vs {old:7.2f} s   ratio {new / old:.3f}")
    print(f"worst ratio {worst:.3f} (target <= {TARGET_RATIO})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
