"""The provider interface and the registry of providers by name.

A belief provider turns the ground truth of a step into, for each observer, a :class:`BeliefSet`: the other
vehicles it knows of, with their reported state and how old that report is. ``beliefs.mode`` names a
provider of this registry; controllers see only what the provider hands out.

Providers are registered as ``"module:function"`` strings and imported only when a run asks for them, so the
V2X provider can live above the radio layer (and nothing of the sidelink engine is imported for a
perfect-belief run). A factory receives a :class:`ProviderContext` and returns a :class:`BeliefProvider`.
Adding a provider is one module with its factory plus one :func:`register_provider` call (or one line in
:data:`BUILTIN_PROVIDERS`); ``beliefs.mode`` may also name an unregistered ``"module:function"`` directly,
which is how a spawned sweep worker finds a provider registered only in its parent.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from rampmerge.beliefs.samples import BeliefSamples
from rampmerge.beliefs.state import BeliefSet, VehicleState
from rampmerge.targets import FactoryRegistry

#: The run's config and net frame, as the context carries them: the seam does not name the layers above it
#: (:class:`rampmerge.config.ExperimentConfig`, :class:`rampmerge.nets.frame.NetFrame`).
ConfigT = TypeVar("ConfigT")
FrameT = TypeVar("FrameT")


class BeliefProvider(Protocol):
    samples: BeliefSamples
    """Control-instant samples (AoI, position error, true distance) for the AOR/PEOR metrics."""

    def update(self, time_s: float, truth: Mapping[str, VehicleState]) -> None:
        """Take the ground truth of the step (the provider decides what of it reaches whom)."""

    def beliefs_of(self, observer_id: str) -> BeliefSet:
        """What ``observer_id`` believes now."""


@dataclass(frozen=True)
class ProviderContext(Generic[ConfigT, FrameT]):
    """What a provider factory gets: the run's config, its provider seed stream, the net, and the log switch.

    The simulation hands out ``ProviderContext[ExperimentConfig, NetFrame]`` (:mod:`rampmerge.sim.wiring`); a
    factory annotates the parameters it reads, e.g. ``ProviderContext[ExperimentConfig, Any]``."""

    config: ConfigT
    """The run's experiment config (:class:`rampmerge.config.ExperimentConfig`)."""
    seed: np.random.SeedSequence
    """The run's belief stream (:func:`rampmerge.seeding.split_seed`'s ``v2x``): split it, never reseed globally."""
    frame: FrameT
    """The net's frame (:class:`rampmerge.nets.frame.NetFrame`): lanes, lengths and the merge point."""
    log: bool = False
    """Keep one sample row per (control instant, observer, target) for ``beliefs.csv``."""


ProviderFactory = Callable[[ProviderContext[Any, Any]], BeliefProvider]

#: Providers known by name: ``beliefs.mode`` -> ``"module:function"`` of the factory.
BUILTIN_PROVIDERS: dict[str, str] = {
    "perfect": "rampmerge.beliefs.perfect:perfect_provider",
    "v2x": "rampmerge.sim.v2x_beliefs:v2x_provider",
}

_PROVIDERS = FactoryRegistry("beliefs.mode", BUILTIN_PROVIDERS, "provider")


def register_provider(name: str, factory: str | ProviderFactory) -> None:
    """Make ``name`` usable as ``beliefs.mode`` in this process (a ``"module:function"`` string also works in
    spawned workers, which import it; a callable only in this process)."""
    _PROVIDERS.register(name, factory)


def unregister_provider(name: str) -> None:
    _PROVIDERS.unregister(name)


def provider_names() -> list[str]:
    return _PROVIDERS.names()


def is_provider(name: str) -> bool:
    """Whether ``beliefs.mode = name`` names a provider (registered, or a ``"module:function"`` string); under
    ``--registered-only`` a ``"module:function"`` string is the one-line refusal instead."""
    return _PROVIDERS.knows(name)


def provider_factory(name: str) -> ProviderFactory:
    """The factory ``beliefs.mode = name`` selects."""
    return _PROVIDERS.factory(name)


def make_provider(name: str, context: ProviderContext) -> BeliefProvider:
    return provider_factory(name)(context)
