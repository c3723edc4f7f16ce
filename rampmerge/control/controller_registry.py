"""The merge controllers by name (a leaf beside the controllers): ``merge.controller`` -> the factory of its controller.

Entries are ``"module:function"`` strings (:mod:`rampmerge.targets`), imported when an episode first needs the
controller. Adding a controller is its module with a factory ``(ControllerContext) -> controller`` plus one
line in :data:`BUILTIN_CONTROLLERS` (or one :func:`register_controller` call); ``merge.controller`` may also
name an unregistered ``"module:function"`` directly, as ``beliefs.mode`` may.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rampmerge.targets import FactoryRegistry

ControllerFactory = Callable[[Any], Any]
"""``(ControllerContext) -> controller`` (:mod:`rampmerge.control.controllers.command`): spelt loosely here, because
:mod:`rampmerge.control.merge_config` validates names against this registry and the controllers import that config."""

#: ``merge.controller`` value without a takeover (SUMO's lane changing merges): no factory.
NO_TAKEOVER = "sumo-lc"

#: Controllers known by name: ``merge.controller`` -> ``"module:function"`` of the factory.
BUILTIN_CONTROLLERS: dict[str, str] = {
    "cacc-tp": "rampmerge.control.controllers.cacc_tp:cacc_tp_controller",
    "rl": "rampmerge.control.controllers.rl:rl_controller",
}

_CONTROLLERS = FactoryRegistry("merge.controller", BUILTIN_CONTROLLERS, "controller", reserved=(NO_TAKEOVER,))


def register_controller(name: str, factory: str | ControllerFactory) -> None:
    """Make ``name`` usable as ``merge.controller`` in this process (a ``"module:function"`` string also works in
    spawned workers, which import it; a callable only in this process)."""
    _CONTROLLERS.register(name, factory)


def unregister_controller(name: str) -> None:
    _CONTROLLERS.unregister(name)


def controller_names() -> list[str]:
    return _CONTROLLERS.names()


def is_controller(name: str) -> bool:
    """Whether ``merge.controller = name`` names a controller (``"sumo-lc"``, registered, or a ``"module:function"``
    string); under ``--registered-only`` a ``"module:function"`` string is the one-line refusal instead."""
    return _CONTROLLERS.knows(name)


def controller_factory(name: str) -> ControllerFactory:
    """The factory ``merge.controller = name`` selects (never ``"sumo-lc"``, which takes no vehicle over)."""
    return _CONTROLLERS.factory(name)
