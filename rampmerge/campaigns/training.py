"""What every training campaign shares: train a set of policies, evaluate each on the same held-out seeds, reduce
the evaluations to tables and write them.

A campaign (:class:`Campaign`: :mod:`.train_seeds`, :mod:`.v2x_training`) says which trainings it runs
(:class:`TrainingRun`: a ``rampmerge train`` folder and its TOML mapping), which evaluations follow
(:class:`EvaluationTarget`), and which tables it makes of them; :func:`run_campaign` does the rest in that order.
Every training folder and every evaluation folder resumes, so a rerun of an interrupted campaign picks up where
it stopped. Torch is imported only when a training runs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import pandas as pd

from rampmerge.campaigns.evaluation import evaluate
from rampmerge.figures import FigureError

if TYPE_CHECKING:
    from rampmerge.config import ExperimentConfig

REPO = Path(__file__).resolve().parents[2]
"""The repository: the campaigns' training files live in ``experiments/rl/``, the shipped policies in ``models/``."""
EXPERIMENTS = REPO / "experiments" / "rl"

Report = Callable[[str], None]
"""Where a campaign says what it starts and what each evaluation gave (a script passes ``print``)."""
Results = dict[Any, tuple[dict[str, float], pd.DataFrame]]
"""Per evaluation target: its aggregate and its per-seed table (:func:`rampmerge.campaigns.evaluation.per_seed`)."""

QUICK_PPO = {"iterations": 1, "frames_per_batch": 200, "minibatch_size": 64, "epochs": 1}
"""A quick (CI) training: one iteration of 200 transitions, one epoch."""


def shorten(mapping: dict[str, Any]) -> None:
    """Make a training mapping quick (:data:`QUICK_PPO`, one env worker), in place."""
    mapping["workers"] = 1
    mapping["ppo"].update(QUICK_PPO)


@dataclass(frozen=True)
class TrainingRun:
    """One training of a campaign."""

    key: Any
    """How the campaign's tables name the policy it gives."""
    label: str
    """How the report line names it."""
    folder: Path
    """Its ``rampmerge train`` folder (a rerun resumes from its checkpoint; a finished one is not retrained)."""
    mapping: dict[str, Any]
    """Its training config as a TOML mapping (:class:`rampmerge.rl.train_sumo.TrainConfig`)."""


@dataclass(frozen=True)
class EvaluationTarget:
    """One evaluation of a campaign: a controller (a trained policy, a shipped one or CACC-TP) alone."""

    key: Any
    label: str
    folder: Path
    config: ExperimentConfig
    meta: Mapping[str, Any]
    """The columns ``evaluation.csv`` carries before the aggregate."""


class Campaign(Protocol):
    """A training campaign, as :func:`run_campaign` runs it."""

    out: Path
    seeds: int
    first_seed: int
    jobs: int
    quiet: bool

    def trainings(self) -> list[TrainingRun]: ...

    def evaluations(self, policies: Mapping[Any, Path]) -> list[EvaluationTarget]: ...

    def tables(self, results: Results) -> tuple[dict[str, pd.DataFrame], str, str]:
        """``({csv name: table}, markdown file name, markdown text)``."""
        ...


def check_counts(seeds: int, jobs: int, first_seed: int | None = None) -> None:
    """The evaluation's seed count, first seed (where the campaign takes one) and worker count; a bad one is a
    :class:`FigureError` whose line names its flag."""
    if seeds < 1:
        raise FigureError(f"--seeds: {seeds} is invalid; allowed: >= 1")
    if first_seed is not None and not 0 <= first_seed < 2**40 - seeds:
        raise FigureError(f"--first-seed: {first_seed} is invalid; allowed: 0 .. 2**40 - seeds (training seeds)")
    if jobs < 1:
        raise FigureError(f"--jobs: {jobs} is invalid; allowed: >= 1")


def train_all(runs: Sequence[TrainingRun], report: Report = lambda line: None) -> dict[Any, Path]:
    """Train every run in order (each resumes or is skipped when finished): ``{key: policy.npz}``."""
    from rampmerge.config_io import from_mapping
    from rampmerge.rl.train_sumo import TrainConfig, train_from_config

    policies = {}
    for run in runs:
        cfg = from_mapping(TrainConfig, run.mapping)
        report(f"training {run.label} ({cfg.ppo.iterations} iterations)")
        policies[run.key] = train_from_config(cfg, run.folder)
    return policies


def evaluate_all(
    targets: Sequence[EvaluationTarget], seeds: Sequence[int], jobs: int, quiet: bool, report: Report = lambda _: None
) -> Results:
    """Evaluate every target on ``seeds`` (each folder resumable): ``{key: (aggregate, per-seed table)}``."""
    results: Results = {}
    for target in targets:
        done = evaluate(target.config, seeds, target.folder, meta=target.meta, jobs=jobs, show_progress=not quiet)
        results[target.key] = (done.aggregate, done.episodes)
        agg = done.aggregate
        report(f"{target.label}: success {agg['success_rate']:.4f}, collisions {agg['collision_rate']:.4f}")
    return results


def run_campaign(campaign: Campaign, report: Report = lambda line: None) -> tuple[Path, ...]:
    """Train, evaluate, write the tables into ``campaign.out``: the paths written. Ctrl-C raises
    :class:`KeyboardInterrupt` (a rerun resumes); a bad input anywhere, a :class:`~rampmerge.errors.RampmergeError`."""
    from rampmerge.atomic import write_text_atomic
    from rampmerge.sim.outputs import write_csv

    campaign.out.mkdir(parents=True, exist_ok=True)
    policies = train_all(campaign.trainings(), report)
    seeds = list(range(campaign.first_seed, campaign.first_seed + campaign.seeds))
    results = evaluate_all(campaign.evaluations(policies), seeds, campaign.jobs, campaign.quiet, report)
    tables, markdown_name, text = campaign.tables(results)
    for name, table in tables.items():
        write_csv(campaign.out / name, table)
    write_text_atomic(campaign.out / markdown_name, text)
    return (*(campaign.out / name for name in tables), campaign.out / markdown_name)


def run_script(make_campaign: Callable[[], Campaign], out: Path) -> int:
    """A campaign script's exit code: build the campaign (a bad flag is one ``error:`` line, exit 2), run it,
    print what it wrote (0); a bad input on the way exits 2, Ctrl-C 130 (rerun to resume)."""
    import sys

    from rampmerge.errors import RampmergeError
    from rampmerge.figures import fail

    try:
        campaign = make_campaign()
    except FigureError as exc:
        return fail(str(exc))
    try:
        paths = run_campaign(campaign, lambda line: print(line, flush=True))
    except RampmergeError as exc:
        return fail(str(exc))
    except KeyboardInterrupt:
        print(f"interrupted; rerun to resume ({out})", file=sys.stderr)
        return 130
    print(f"wrote {out}/" + ", ".join(path.name for path in paths))
    return 0
