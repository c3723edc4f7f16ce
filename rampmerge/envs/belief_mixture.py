"""Training on V2X beliefs: the belief conditions a training episode can be drawn under.

A condition is written ``"perfect"`` (ground truth) or ``"<scheme>/<interferers>"`` (C-V2X Mode 4 beliefs with
that MAC scheme of :data:`rampmerge.v2x.config.SCHEMES` and that many scripted interferers), e.g.
``"enhanced/20"``. ``env.belief_mixture`` lists conditions; each training episode draws one uniformly (its own
seeded stream, :func:`rampmerge.seeding.belief_mixture_rng`, so the traffic draw is the same whatever the
mixture). A condition given twice is drawn twice as often. An empty mixture trains every episode under the
scenario's own ``beliefs`` and ``v2x`` (so ``[scenario.beliefs] mode = "v2x"`` alone trains on V2X).

:data:`PAPER_MIXTURE` is the issue's mixture: perfect, standard and enhanced beliefs with 0 / 20 / 40
interferers (ground truth has no interferers: 7 conditions, ground truth in 1 of 7 episodes).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from rampmerge.config import MAX_INTERFERERS, ExperimentConfig, with_scheme
from rampmerge.errors import ConfigError
from rampmerge.seeding import belief_mixture_rng
from rampmerge.v2x.config import SCHEMES

PERFECT = "perfect"

PAPER_MIXTURE: tuple[str, ...] = (
    PERFECT,
    "standard/0",
    "standard/20",
    "standard/40",
    "enhanced/0",
    "enhanced/20",
    "enhanced/40",
)


@dataclass(frozen=True)
class BeliefCondition:
    """Ground truth (``scheme = ""``) or V2X beliefs with ``scheme`` and ``interferers``."""

    scheme: str = ""
    interferers: int = 0

    @property
    def name(self) -> str:
        return PERFECT if not self.scheme else f"{self.scheme}/{self.interferers}"


def parse_condition(text: str, field: str = "env.belief_mixture") -> BeliefCondition:
    """``"perfect"`` or ``"<scheme>/<interferers>"``; anything else is a :class:`ConfigError` naming ``field``."""
    allowed = f'"perfect" or "<scheme>/<interferers>" with a scheme of {", ".join(SCHEMES)} and 0 .. {MAX_INTERFERERS}'
    if not isinstance(text, str):
        raise ConfigError(field, repr(text), allowed)
    if text == PERFECT:
        return BeliefCondition()
    scheme, sep, count = text.partition("/")
    if not sep or scheme not in SCHEMES or not count.isdigit() or not 0 <= int(count) <= MAX_INTERFERERS:
        raise ConfigError(field, text, allowed)
    return BeliefCondition(scheme, int(count))


def condition_config(config: ExperimentConfig, condition: BeliefCondition) -> ExperimentConfig:
    """``config`` under ``condition``: ``beliefs.mode`` and ``beliefs.interferers``, and ``v2x.mac.scheme``."""
    if not condition.scheme:
        return dataclasses.replace(config, beliefs=dataclasses.replace(config.beliefs, mode=PERFECT, interferers=0))
    beliefs = dataclasses.replace(config.beliefs, mode="v2x", interferers=condition.interferers)
    return with_scheme(dataclasses.replace(config, beliefs=beliefs), condition.scheme)


def draw_condition(conditions: tuple[BeliefCondition, ...], root_seed: int) -> BeliefCondition:
    """The condition of the training episode with root seed ``root_seed``: uniform over ``conditions``, from the
    episode's own stream (the traffic draw and the level start do not consume it)."""
    return conditions[int(belief_mixture_rng(root_seed).integers(len(conditions)))]
