"""``"module:function"`` strings: how registries (sweep runners, belief providers, controllers) name lazy code.

Lazily, so that nothing heavy is imported before a run needs it, and so that a fresh worker process (spawn, or a
Ray worker) finds the function by import instead of by pickling it.

A config or sweep file may name such a string itself (``runner = "mymod:run"``, ``beliefs.mode = "mymod:make"``):
loading the file then imports and runs that code, so a file from someone else is as trusted as their script.
:func:`refuse_unregistered` is the switch for files that are shared: with ``--registered-only`` (``run``,
``sweep``, ``evaluate``, ``train``) or ``RAMPMERGE_REGISTERED_ONLY=1``, only registered names are accepted.
"""

from __future__ import annotations

import importlib
import os
import re
from collections.abc import Callable, Iterable
from typing import Any

from rampmerge.errors import ConfigError

TARGET = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
"""A dotted module path, a colon, a function name."""


def is_target(text: str) -> bool:
    return bool(TARGET.match(text))


def resolve_target(target: str, field: str, allowed: str = "a 'module:function' string") -> Callable[..., Any]:
    """Import ``"module:function"`` and return the function; a bad string, module or name is a
    :class:`ConfigError` naming ``field``."""
    if not TARGET.match(target):
        raise ConfigError(field, target, allowed)
    module_name, func_name = target.split(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigError(field, target, f"an importable module ({exc})") from None
    func = getattr(module, func_name, None)
    if not callable(func):
        raise ConfigError(field, target, f"a function defined in {module_name}")
    return func


REGISTERED_ONLY_ENV = "RAMPMERGE_REGISTERED_ONLY"
"""``1``: refuse code named by a ``"module:function"`` string in a config or sweep file (``0`` or unset: allow).
``--registered-only`` sets it for the command and its worker processes."""
REGISTERED_ONLY_HELP = (
    "refuse a runner or belief provider named as 'module:function' in a config or sweep file (only registered "
    f"names; also {REGISTERED_ONLY_ENV}=1): for files from someone else"
)


def registered_only() -> bool:
    """Whether :data:`REGISTERED_ONLY_ENV` is on; a value other than 0 and 1 is an error (a typo must not turn
    the protection off)."""
    value = os.environ.get(REGISTERED_ONLY_ENV, "").strip()
    if value not in ("", "0", "1"):
        raise ConfigError(REGISTERED_ONLY_ENV, value, "1 (only registered names) or 0")
    return value == "1"


def refuse_unregistered(field: str, value: str, names: Iterable[str]) -> None:
    """The one-line refusal of a ``"module:function"`` ``value`` of ``field`` while :func:`registered_only`; the
    caller has checked that ``value`` is none of the registered ``names``."""
    if is_target(value) and registered_only():
        raise ConfigError(
            field,
            value,
            f"a registered name ({', '.join(sorted(names))}); 'module:function' code named by a config is refused "
            f"under --registered-only / {REGISTERED_ONLY_ENV}=1",
        )


class FactoryRegistry:
    """The factories one config field names (``beliefs.mode``, ``merge.controller``): the built-in names
    (``"module:function"`` strings, imported on first use), names registered in this process (a string, which
    spawned workers import too, or a callable, which reaches only this process), names that take no factory
    (``reserved``), and, unless :func:`registered_only`, any ``"module:function"`` string itself."""

    def __init__(self, field: str, builtin: dict[str, str], kind: str, reserved: Iterable[str] = ()) -> None:
        self.field = field
        self.builtin = builtin
        self.kind = kind
        self.reserved = frozenset(reserved)
        self._registered: dict[str, str | Callable[..., Any]] = {}

    def register(self, name: str, factory: str | Callable[..., Any]) -> None:
        if name in self.builtin or name in self.reserved:
            raise ConfigError(self.field, name, f"a name not taken by a built-in {self.kind}")
        if isinstance(factory, str) and not is_target(factory):
            raise ConfigError(self.field, factory, "a 'module:function' string")
        self._registered[name] = factory

    def unregister(self, name: str) -> None:
        self._registered.pop(name, None)

    def names(self) -> list[str]:
        return sorted({*self.reserved, *self.builtin, *self._registered})

    def knows(self, name: str) -> bool:
        """Whether ``name`` is a valid value of the field; under ``--registered-only`` a ``"module:function"``
        string that is not registered is the one-line refusal instead."""
        if name in self.reserved or name in self.builtin or name in self._registered:
            return True
        refuse_unregistered(self.field, name, self.names())
        return is_target(name)

    def factory(self, name: str) -> Callable[..., Any]:
        """The factory ``name`` selects (a reserved name has none: the one-line error)."""
        entry: Any = self.builtin.get(name) or self._registered.get(name)
        if entry is None:
            if not is_target(name):
                raise ConfigError(self.field, name, "one of " + ", ".join(self.names()) + ", or 'module:function'")
            refuse_unregistered(self.field, name, self.names())  # a worker of a --registered-only command too
            entry = name
        return resolve_target(entry, self.field) if isinstance(entry, str) else entry
