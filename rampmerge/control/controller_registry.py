"""The merge controllers by name (a leaf beside the controllers): ``merge.controller`` -> the factory of its controller.

Entries are ``"module:function"`` strings (:mod:`rampmerge.targets`), imported when an episode first needs the
controller. Adding a controller is its module with a factory ``(ControllerContext) -> controller`` plus one
line in :data:`BUILTIN_CONTROLLERS` (or one :func:`register_controller` call); ``merge.controller`` may also
name an unregistered ``"module:function"`` directly, as ``beliefs.mode`` may.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rampmerge.errors import ConfigError
from rampmerge.targets import is_target, refuse_unregistered, resolve_target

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

_registered: dict[str, str | ControllerFactory] = {}


def register_controller(name: str, factory: str | ControllerFactory) -> None:
    """Make ``name`` usable as ``merge.controller`` in this process (a ``"module:function"`` string also works in
    spawned workers, which import it; a callable only in this process)."""
    if name in BUILTIN_CONTROLLERS or name == NO_TAKEOVER:
        raise ConfigError("merge.controller", name, "a name not taken by a built-in controller")
    if isinstance(factory, str) and not is_target(factory):
        raise ConfigError("merge.controller", factory, "a 'module:function' string")
    _registered[name] = factory


def unregister_controller(name: str) -> None:
    _registered.pop(name, None)


def controller_names() -> list[str]:
    return sorted({NO_TAKEOVER, *BUILTIN_CONTROLLERS, *_registered})


def is_controller(name: str) -> bool:
    """Whether ``merge.controller = name`` names a controller (``"sumo-lc"``, registered, or a ``"module:function"``
    string); under ``--registered-only`` a ``"module:function"`` string is the one-line refusal instead."""
    if name == NO_TAKEOVER or name in BUILTIN_CONTROLLERS or name in _registered:
        return True
    refuse_unregistered("merge.controller", name, controller_names())
    return is_target(name)


def controller_factory(name: str) -> ControllerFactory:
    """The factory ``merge.controller = name`` selects (never ``"sumo-lc"``, which takes no vehicle over)."""
    entry: Any = BUILTIN_CONTROLLERS.get(name) or _registered.get(name)
    if entry is None:
        if not is_target(name):
            raise ConfigError(
                "merge.controller", name, "one of " + ", ".join(controller_names()) + ", or 'module:function'"
            )
        refuse_unregistered("merge.controller", name, controller_names())
        entry = name
    return resolve_target(entry, "merge.controller") if isinstance(entry, str) else entry
