"""fig-training: mean episode reward and success rate per PPO iteration, over several training seeds.

    python experiments/rl/fig_training.py --out results/fig-training [--quick] [--seeds 0,1,2]

Full: ``rampmerge train --config experiments/rl/train_budget.toml --seed S`` for each seed (the ``make train``
budget: 250 iterations of 4000 transitions, 2 env workers, about 30 minutes per seed on 2 CPU cores).
Quick: the same command with ``experiments/rl/train_smoke.toml`` (2 iterations of 400 transitions, about 20 s per
seed): it shows that the pipeline runs and what the curves look like at the start of training, **not** learning.
Both also draw the shipped policy's own training log (``models/ppo_merge_progress.csv``: train_budget.toml,
seed 0) as a dashed reference line; it is not one of the band's seeds. Training is deterministic, so the full
run's seed 0 retraces it exactly (copy ``runs/ppo_budget`` to ``--out/seed_0`` to reuse a ``make train`` run).
Each seed trains into ``--out/seed_S`` and resumes from its checkpoint on a rerun (a finished seed is not
retrained). Writes into ``--out``:
- ``training_progress.csv``: the seeds' progress.csv rows (all columns of docs/rl.md) with ``seed`` and ``source``
  (``trained`` or ``shipped``);
- ``training_band.csv``: per iteration and metric over the trained seeds: ``n_seeds``, ``mean``, ``std``,
  ``min``, ``max``;
- ``fig_training.png``: mean episode reward and success rate against the iteration: the seeds' mean, a min-max
  band, each seed thin, and the shipped log dashed.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
from figlib import REPO

from rampmerge.figures import FigureError, fail, figure_parser, pyplot, save_png, seed_list
from rampmerge.sim.outputs import write_csv

BUDGET = REPO / "experiments" / "rl" / "train_budget.toml"
SMOKE = REPO / "experiments" / "rl" / "train_smoke.toml"
SHIPPED = REPO / "models" / "ppo_merge_progress.csv"
BAND_METRICS = ("mean_episode_reward", "success_rate", "collision_rate", "road_edge_rate")
PLOTTED = (("mean_episode_reward", "mean episode reward"), ("success_rate", "success rate per merging vehicle"))


def parse_seeds(text: str) -> list[int]:
    return seed_list("--seeds", text)


def train_seed(config: Path, out: Path, seed: int, iterations: int | None) -> int:
    """``rampmerge train`` in a child process (torch and the env workers stay out of this one)."""
    cli = Path(sys.executable).with_name("rampmerge")
    argv = [str(cli), "train", "--config", str(config), "--out", str(out), "--seed", str(seed)]
    if iterations is not None:
        argv += ["--iterations", str(iterations)]
    return subprocess.run(argv, check=False).returncode


def read_progress(path: Path, seed: int, source: str) -> pd.DataFrame:
    if not path.is_file():
        raise FigureError(f"{path} does not exist; allowed: the progress.csv of a `rampmerge train` run")
    frame = pd.read_csv(path)
    missing = [c for c in ("iteration", *BAND_METRICS) if c not in frame.columns]
    if missing or frame.empty:
        raise FigureError(f"{path} has no rows or lacks column {missing[0] if missing else 'iteration'!r}")
    frame["iteration"] = frame["iteration"].astype(int)
    frame.insert(0, "source", source)
    frame.insert(0, "seed", seed)
    return frame


def band(progress: pd.DataFrame) -> pd.DataFrame:
    """Per iteration and metric over the trained seeds that reached it: n_seeds, mean, std (ddof 1), min, max."""
    trained = progress[progress["source"] == "trained"]
    rows = []
    for metric in BAND_METRICS:
        stats = trained.groupby("iteration")[metric].agg(n_seeds="count", mean="mean", std="std", min="min", max="max")
        stats = stats.reset_index()
        stats.insert(1, "metric", metric)
        rows.append(stats)
    return pd.concat(rows, ignore_index=True)


def plot(progress: pd.DataFrame, table: pd.DataFrame, title: str, path: Path) -> None:
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    trained = progress[progress["source"] == "trained"]
    shipped = progress[progress["source"] == "shipped"]
    n_seeds = trained["seed"].nunique()
    for ax, (metric, label) in zip(axes, PLOTTED, strict=True):
        b = table[table["metric"] == metric]
        ax.fill_between(b["iteration"], b["min"], b["max"], color="tab:green", alpha=0.25, lw=0,
                        label=f"min-max over {n_seeds} seeds")  # fmt: skip
        ax.plot(b["iteration"], b["mean"], color="tab:green", lw=2, marker="o", ms=3, label="mean over seeds")
        for _seed, g in trained.groupby("seed"):
            ax.plot(g["iteration"], g[metric], color="tab:green", lw=0.6, alpha=0.6)
        if len(shipped):
            ax.plot(shipped["iteration"], shipped[metric], color="black", ls="--", lw=1.2,
                    label="shipped policy's log (train_budget, seed 0)")  # fmt: skip
        ax.set_xlabel("PPO iteration")
        ax.set_title(label, fontsize=10)
        ax.grid(alpha=0.3)
    axes[1].set_ylim(-0.05, 1.05)
    axes[0].legend(fontsize=8)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_png(fig, path)


def main(argv: list[str] | None = None) -> int:
    parser = figure_parser(__doc__)
    parser.add_argument("--out", type=Path, required=True, help="folder for the training runs, tables and PNG")
    parser.add_argument("--quick", action="store_true", help="train_smoke.toml (2 tiny iterations per seed)")
    parser.add_argument("--seeds", default="0,1,2", help="training seeds (default 0,1,2)")
    parser.add_argument("--iterations", type=int, help="override the config's iteration count (e.g. a partial run)")
    parser.add_argument("--no-shipped", action="store_true", help="leave out models/ppo_merge_progress.csv")
    parser.add_argument("--tables-only", action="store_true", help="no training, only rebuild tables and PNG")
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
        if args.iterations is not None and args.iterations < 1:
            raise FigureError(f"--iterations: {args.iterations} is invalid; allowed: >= 1")
    except FigureError as exc:
        return fail(str(exc))
    config = SMOKE if args.quick else BUDGET
    rc = 0
    if not args.tables_only:
        for seed in seeds:
            code = train_seed(config, args.out / f"seed_{seed}", seed, args.iterations)
            if code == 130:
                return code
            if code != 0:
                print(f"warning: training seed {seed} exited with {code}", file=sys.stderr)
                rc = 1
    try:
        frames = [read_progress(args.out / f"seed_{s}" / "progress.csv", s, "trained") for s in seeds]
        if not args.no_shipped:
            frames.append(read_progress(SHIPPED, 0, "shipped"))
    except FigureError as exc:
        return fail(str(exc))
    progress = pd.concat(frames, ignore_index=True)
    table = band(progress)
    write_csv(args.out / "training_progress.csv", progress)
    write_csv(args.out / "training_band.csv", table)
    what = "quick: train_smoke.toml, 2 tiny iterations per seed (pipeline check, not learning)" if args.quick else (
        f"train_budget.toml{f', {args.iterations} iterations' if args.iterations else ''}")  # fmt: skip
    plot(progress, table, f"PPO on SUMO, seeds {args.seeds} ({what})", args.out / "fig_training.png")
    last = table[table["iteration"] == table["iteration"].max()]
    print(last.round(3).to_string(index=False))
    print(f"wrote {args.out}/training_progress.csv, training_band.csv, fig_training.png")
    return rc


if __name__ == "__main__":
    sys.exit(main())
