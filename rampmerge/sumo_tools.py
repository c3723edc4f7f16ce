"""Locate SUMO's binaries from the eclipse-sumo wheel and check the installed versions.

No SUMO_HOME is needed: the wheel's ``sumo`` package knows where its binaries are. Nothing here imports
libsumo (that is :mod:`rampmerge.sim.session`'s job), so the CLI stays fast.
"""

from __future__ import annotations

import functools
import importlib.metadata
import subprocess
import tempfile
from pathlib import Path
from xml.etree import ElementTree

from rampmerge.errors import ConfigError, SumoError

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


#: The ``sumo`` options the toolkit sets itself (``rampmerge.sim.session.SumoSession.argv``), the outputs it
#: names from ``sim.sumo_outputs``, the ports and the meta options that would replace the whole configuration:
#: ``sim.sumo_options`` refuses them. A test pins that every option of the session's argv is listed here.
TOOLKIT_SUMO_OPTIONS = frozenset(
    {
        "net-file", "route-files", "additional-files", "step-length", "seed", "random", "lateral-resolution",
        "collision.action", "collision.check-junctions", "begin", "end", "no-step-log", "no-warnings",
        "duration-log.disable", "fcd-output", "tripinfo-output", "emission-output", "summary-output",
        "remote-port", "num-clients", "configuration-file", "save-configuration", "save-template",
        "save-schema", "help", "version", "delay", "start", "quit-on-end",
    }
)  # fmt: skip


@functools.lru_cache(maxsize=1)
def sumo_option_names() -> dict[str, str]:
    """Every option name of the installed ``sumo`` and its synonyms, mapped to the option's own name.

    Read once per process from ``sumo --save-template`` (SUMO's own list of its options: one XML element per
    option, with a ``synonymes`` attribute), so the list is always the installed binary's."""
    with tempfile.TemporaryDirectory(prefix="rampmerge-template-") as tmp:
        template = Path(tmp) / "template.sumocfg"
        try:
            subprocess.run(
                [str(sumo_binary("sumo")), "--save-template", str(template)],
                check=True, capture_output=True, timeout=60,
            )  # fmt: skip
            root = ElementTree.parse(template).getroot()
        except (OSError, subprocess.SubprocessError, ElementTree.ParseError) as exc:
            raise SumoError(f"could not read sumo's option list (sumo --save-template): {exc}") from exc
    names: dict[str, str] = {}
    for section in root:
        for option in section:
            names[option.tag] = option.tag
            for synonym in option.get("synonymes", "").split():
                names.setdefault(synonym, option.tag)
    return names


#: ``sim.sumo_outputs``: the SUMO outputs a run may ask for -> (SUMO's option, the file in the run folder).
SUMO_OUTPUT_FILES = {
    "fcd": ("fcd-output", "sumo-fcd.xml"),
    "tripinfo": ("tripinfo-output", "sumo-tripinfo.xml"),
    "emission": ("emission-output", "sumo-emission.xml"),
    "summary": ("summary-output", "sumo-summary.xml"),
}


def parse_sumo_option(text: str, field: str) -> tuple[str, str]:
    """``KEY=VALUE`` of one passed-through SUMO option as ``(key, value)``; the key must be an option of the
    installed ``sumo`` (a synonym counts as its option) that the toolkit does not set itself
    (:data:`TOOLKIT_SUMO_OPTIONS`). Anything else is a :class:`ConfigError` naming ``field``."""
    key, sep, value = text.partition("=") if isinstance(text, str) else ("", "", "")
    if not sep or not key or key.startswith("-") or not value:
        raise ConfigError(
            field, text, "KEY=VALUE with KEY a sumo option without its leading -- (e.g. time-to-teleport=-1)"
        )
    names = sumo_option_names()
    if key not in names:
        raise ConfigError(field, text, "KEY=VALUE with KEY an option of the installed sumo (see sumo --help)")
    if names[key] in TOOLKIT_SUMO_OPTIONS:
        raise ConfigError(
            field, text, f"an option the toolkit does not set itself ({names[key]} is set from the config or the run)"
        )
    return names[key], value
