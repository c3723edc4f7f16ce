"""The compiled kernels: loaded only with a sidelink engine, and never failing for want of a writable cache."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

import rampmerge

PACKAGE = Path(rampmerge.__file__).resolve().parent

TINY_ENGINE = """
import numpy as np
from rampmerge.v2x.config import MacConfig, SidelinkConfig
from rampmerge.v2x.highway import Highway, HighwayConfig
from rampmerge.v2x.sidelink import SidelinkEngine
hw = Highway(HighwayConfig(density_veh_per_m=0.02, length_m=500.0, lanes=2), np.random.default_rng(1))
eng = SidelinkEngine(SidelinkConfig(mac=MacConfig(scheme="enhanced")), np.random.SeedSequence(1), hw.ids)
print(len(eng.advance(300, hw)))
"""


def _python(code: str, env: dict[str, str], cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], env=env, cwd=cwd, capture_output=True, text=True, timeout=600, check=False
    )


def test_commands_without_an_engine_do_not_import_numba():
    code = (
        "import sys, rampmerge.cli, rampmerge.sim.loop, rampmerge.sim.v2x_beliefs, rampmerge.v2x.metrics, "
        "rampmerge.v2x.mac, rampmerge.v2x.channel; print('numba' in sys.modules)"
    )
    out = _python(code, dict(os.environ), PACKAGE.parent)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"


def test_engine_runs_where_no_cache_folder_is_writable(tmp_path):
    """A read-only install: the package's __pycache__, NUMBA_CACHE_DIR and the user cache all unusable (paths
    under a plain file, which even root cannot create folders in). The kernels compile in memory; the run goes on
    and gives the same deliveries as a run with a working cache."""
    install = tmp_path / "site"
    shutil.copytree(PACKAGE, install / "rampmerge", ignore=shutil.ignore_patterns("__pycache__"))
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("")
    (install / "rampmerge" / "v2x" / "__pycache__").write_text("")  # in-tree cache: a file where the folder goes
    env = dict(os.environ, PYTHONPATH=str(install), NUMBA_CACHE_DIR=str(blocker / "numba"))
    env["XDG_CACHE_HOME"] = str(blocker / "cache")
    env["HOME"] = str(blocker)
    no_cache = _python(TINY_ENGINE, env, tmp_path)
    assert no_cache.returncode == 0, no_cache.stderr
    cached_env = dict(os.environ, PYTHONPATH=str(install), NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    with_cache = _python(TINY_ENGINE, cached_env, tmp_path)
    assert with_cache.returncode == 0, with_cache.stderr
    assert no_cache.stdout == with_cache.stdout
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # the user-provided folder received the cache


def test_hash_is_splitmix64():
    """rng_kernels.hash2 against splitmix64's finaliser written out on Python integers."""
    from rampmerge.v2x import rng_kernels

    mask = (1 << 64) - 1

    def mix(x: int) -> int:
        x = (x + 0x9E3779B97F4A7C15) & mask
        x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) & mask
        x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) & mask
        return x ^ (x >> 31)

    for key, word in ((0, 0), (12345, 7), (2**63 + 5, -3)):
        expected = mix(mix(key) ^ (word & mask))
        assert int(rng_kernels.hash2(np.uint64(key), np.int64(word))) == expected
