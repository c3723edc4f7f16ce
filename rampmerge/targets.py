"""``"module:function"`` strings: how registries (sweep runners, belief providers) name code they import lazily.

Lazily, so that nothing heavy is imported before a run needs it, and so that a fresh worker process (spawn, or a
Ray worker) finds the function by import instead of by pickling it.
"""

from __future__ import annotations

import importlib
import re
from collections.abc import Callable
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
