"""The belief conditions the campaigns evaluate and train under: ground truth, or what C-V2X Mode 4 delivered.

A condition is the default experiment with only its belief provider, MAC scheme and interferers changed, with
``sim.safety_net = false`` (the default), so that ground truth never caps a command.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rampmerge.config import ExperimentConfig

TRUTH = "truth"
"""The reference condition: every controller's V2X rows are paired against it."""
BELIEFS: dict[str, tuple[str, str | None, int]] = {
    TRUTH: ("perfect", None, 0),
    "v2x-enhanced": ("v2x", "enhanced", 20),
    "v2x-standard": ("v2x", "standard", 20),
}
"""Belief conditions: name -> (beliefs.mode, v2x.mac.scheme or None for the default, beliefs.interferers)."""


def belief_config(name: str) -> ExperimentConfig:
    """The default experiment under one belief condition (:data:`BELIEFS`)."""
    from rampmerge.config import ExperimentConfig, with_scheme

    mode, scheme, interferers = BELIEFS[name]
    config = ExperimentConfig()
    beliefs = dataclasses.replace(config.beliefs, mode=mode, interferers=interferers)
    config = dataclasses.replace(config, beliefs=beliefs)
    if scheme is not None:
        config = with_scheme(config, scheme)
    return config
