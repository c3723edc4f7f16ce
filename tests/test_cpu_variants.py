"""Same seed, same bytes on every x86-64 CPU: the result paths under each CPU variant one machine can imitate.

Each variant runs :mod:`tests.cpu_probe` in a subprocess whose environment makes numpy, OpenBLAS or glibc compute as
another CPU would, and its digests must equal the default run's. A variant first proves on a canary that it took
effect (the computation it is known to change changed); one that cannot take effect here is skipped by name, never
passed silently. A native SUMO run is probed too: where SUMO's own C++ maths (the C library's) differs under a
variant, the episodes that SUMO drives are reported separately as SUMO's (``test_sumo_maths_under_variant``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

VARIANTS: dict[str, tuple[dict[str, str], str]] = {
    # name: (environment, the canary it must change)
    "numpy-no-avx512": ({"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}, "numpy_sin_exp_log"),
    "numpy-no-x86-v3": ({"NPY_DISABLE_CPU_FEATURES": "X86_V3"}, "numpy_tanh"),
    "openblas-sandybridge": ({"OPENBLAS_CORETYPE": "Sandybridge"}, "blas"),
    "openblas-prescott": ({"OPENBLAS_CORETYPE": "Prescott"}, "blas"),
    "glibc-no-avx-fma": ({"GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX"}, "libm"),
}
SUMO_DRIVEN = ("coupled-", "evaluate-")
"""Results of episodes that SUMO drives (the regression's sidelink runs have no SUMO in them)."""


def _probe(env_changes: dict[str, str], out: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "GLIBC_TUNABLES")}
    env.update(env_changes)
    subprocess.run([sys.executable, "-m", "tests.cpu_probe", str(out)], cwd=ROOT, env=env, check=True, timeout=900)
    return json.loads(out.read_text())


@pytest.fixture(scope="module")
def probes(tmp_path_factory) -> dict[str, dict]:
    """Every probe, two at a time (the suite's machine has two cores); the default first, alone, so the numba
    kernels are compiled (and cached where a cache is writable) once."""
    tmp = tmp_path_factory.mktemp("cpu-variants")
    out = {"default": _probe({}, tmp / "default.json")}
    # without AVX-512 the first variant computes as the default: its canary says so without a probe of its own
    todo = {k: v for k, v in VARIANTS.items() if k != "numpy-no-avx512" or out["default"]["canary"]["avx512f"]}
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {name: pool.submit(_probe, env, tmp / f"{name}.json") for name, (env, _) in todo.items()}
        out.update({name: f.result() for name, f in futures.items()})
    return out


def _took_effect(name: str, probes: dict[str, dict]) -> None:
    env, canary = VARIANTS[name]
    default = probes["default"]["canary"]
    if name == "numpy-no-avx512" and not default["avx512f"]:
        pytest.skip(f"{name} ({env}): not imitable on this machine: its CPU has no AVX-512, so numpy runs as without")
    if probes[name]["canary"][canary] == default[canary]:
        pytest.skip(f"{name} ({env}): not imitable on this machine: its canary {canary!r} did not change")


def _differences(name: str, probes: dict[str, dict], sumo_driven: bool) -> dict[str, tuple[str, str]]:
    default, variant = probes["default"]["results"], probes[name]["results"]
    return {
        key: (default[key], variant[key])
        for key in default
        if key.startswith(SUMO_DRIVEN) == sumo_driven and variant.get(key) != default[key]
    }


@pytest.mark.parametrize("name", list(VARIANTS))
def test_results_are_the_same_bytes_under_variant(name, probes):
    _took_effect(name, probes)
    assert _differences(name, probes, sumo_driven=False) == {}
    if probes[name]["sumo"] == probes["default"]["sumo"]:  # SUMO computes as by default: every episode must too
        assert _differences(name, probes, sumo_driven=True) == {}


@pytest.mark.parametrize("name", list(VARIANTS))
def test_sumo_maths_under_variant(name, probes):
    """Where native SUMO itself differs under a variant, the SUMO-driven results are SUMO's to differ: reported."""
    _took_effect(name, probes)
    if probes[name]["sumo"] == probes["default"]["sumo"]:
        return
    differing = sorted(_differences(name, probes, sumo_driven=True))
    pytest.skip(
        f"{name}: SUMO's own maths differs under this variant (native SUMO run); SUMO-driven results that "
        f"differ with it: {differing or 'none'}"
    )
