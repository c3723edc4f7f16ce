"""The seam and the controllers are leaves: importing any of their modules loads nothing of the layers above.

Checked at run time, one fresh interpreter per module (``sys.modules`` after the import), beside the static
contract ``make lint`` enforces with import-linter: lazy imports inside functions are not executed here, and
the static check does not see what an import drags in through third-party code, so each covers the other.
"""

from __future__ import annotations

import json
import pkgutil
import subprocess
import sys

import pytest

import rampmerge.beliefs
import rampmerge.control

FORBIDDEN_PREFIXES = ("rampmerge.sim", "rampmerge.v2x", "rampmerge.rl", "rampmerge.sweep", "rampmerge.cli")
FORBIDDEN_EXTERNAL = ("libsumo", "traci", "torch", "torchrl", "tensordict")


def leaf_modules() -> list[str]:
    names = []
    for package in (rampmerge.beliefs, rampmerge.control):
        names.append(package.__name__)
        names += [f"{package.__name__}.{m.name}" for m in pkgutil.iter_modules(package.__path__)]
    return sorted(names)


def loaded_by(module: str) -> list[str]:
    code = f"import importlib, json, sys; importlib.import_module({module!r}); print(json.dumps(sorted(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=120)
    return json.loads(out.stdout)


def test_the_leaf_packages_have_modules():
    names = leaf_modules()
    assert "rampmerge.control.takeover" in names and "rampmerge.beliefs.provider" in names and len(names) > 12


@pytest.mark.parametrize("module", leaf_modules())
def test_importing_a_leaf_module_loads_no_upper_layer(module):
    loaded = loaded_by(module)
    upper = [m for m in loaded if m.startswith(FORBIDDEN_PREFIXES)]
    external = [m for m in loaded if m.split(".")[0] in FORBIDDEN_EXTERNAL]
    assert upper == [] and external == [], f"{module} loads {upper + external}"


#: What the seam sits below besides :data:`FORBIDDEN_PREFIXES` (the controllers may import nets and each other).
ABOVE_THE_SEAM = ("rampmerge.config", "rampmerge.control", "rampmerge.nets", "rampmerge.traffic", "rampmerge.render")


@pytest.mark.parametrize("module", [m for m in leaf_modules() if m.startswith("rampmerge.beliefs")])
def test_importing_a_seam_module_loads_nothing_it_sits_below(module):
    packages = tuple(f"{name}." for name in ABOVE_THE_SEAM)
    above = [m for m in loaded_by(module) if m in ABOVE_THE_SEAM or m.startswith(packages)]
    assert above == [], f"{module} loads {above}"


def test_the_check_sees_an_upper_layer():
    """The probe itself works: the loop does load the simulation and the seam."""
    loaded = loaded_by("rampmerge.sim.loop")
    assert "rampmerge.sim.session" in loaded and "rampmerge.beliefs.state" in loaded
