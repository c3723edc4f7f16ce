"""Locate SUMO's binaries from the eclipse-sumo wheel and check the installed versions.

No SUMO_HOME is needed: the wheel's ``sumo`` package knows where its binaries are. Nothing here imports
libsumo (that is :mod:`rampmerge.sim.session`'s job), so the CLI stays fast.
"""

from __future__ import annotations

import importlib.metadata
from pathlib import Path

from rampmerge.errors import SumoError

#: The SUMO version the toolkit is tested with; libsumo and sumolib must match it.
SUMO_VERSION = "1.28.0"

INSTALL_HINT = (
    f"install it with: pip install eclipse-sumo=={SUMO_VERSION} libsumo=={SUMO_VERSION} sumolib=={SUMO_VERSION}"
)


def package_version(dist: str) -> str | None:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return None


def check_versions() -> dict[str, str]:
    """Versions of eclipse-sumo, libsumo and sumolib; raise :class:`SumoError` if missing or mismatched."""
    versions = {}
    for dist in ("eclipse-sumo", "libsumo", "sumolib"):
        v = package_version(dist)
        if v is None:
            raise SumoError(f"{dist} is not installed; {INSTALL_HINT}")
        versions[dist] = v
    if len(set(versions.values())) != 1 or versions["libsumo"] != SUMO_VERSION:
        found = ", ".join(f"{k} {v}" for k, v in versions.items())
        raise SumoError(f"SUMO packages mismatch ({found}); need {SUMO_VERSION} for all; {INSTALL_HINT}")
    return versions


def sumo_binary(name: str) -> Path:
    """Path of a SUMO binary (``sumo``, ``netconvert``, ``sumo-gui``) shipped by the eclipse-sumo wheel."""
    try:
        import sumo  # the eclipse-sumo wheel's package; cheap to import
    except ImportError as exc:
        raise SumoError(f"eclipse-sumo is not installed; {INSTALL_HINT}") from exc
    path = Path(sumo.SUMO_HOME) / "bin" / name
    if not path.exists():
        raise SumoError(f"{name} not found at {path}; {INSTALL_HINT}")
    return path
