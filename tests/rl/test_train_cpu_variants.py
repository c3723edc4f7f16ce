"""``rampmerge train`` gives the same bytes whichever CPU kernels the machine would pick.

Two tiny trainings in subprocesses: one plain, one in an environment that makes this process behave like
another CPU (ATen's scalar kernels as on a CPU without AVX2, another MKL branch, numpy without its AVX2
dispatch, glibc's libm without its FMA variants). With the pinning of :mod:`rampmerge.rl.cpu_kernels` both
write the same progress.csv (but its wall-clock columns) and policy.npz; with it switched off
(``RAMPMERGE_CPU_KERNELS=native``) the same two differ, which shows the variant changes what torch computes.
"""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from rampmerge.rl.cpu_kernels import PINNED, SWITCH, pin_cpu_kernels

pytest.importorskip("libsumo")

TINY = """workers = 1
[ppo]
iterations = 1
frames_per_batch = 200
minibatch_size = 100
epochs = 1
lr = 3e-4
seed = 0
"""
#: Another CPU, imitated: ATen's kernels of a CPU without AVX2, MKL's CNR AUTO branch (not the unset default),
#: numpy without its AVX2 kernels and glibc's libm without its FMA variants (which ATen's scalar kernels call).
#: The last two changed no training byte here, pinned or not; they are here so that a dependency on them shows.
OTHER_CPU = {
    "ATEN_CPU_CAPABILITY": "default",
    "MKL_CBWR": "AUTO",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3",
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
}
WALL_CLOCK = ("wall_s", "env_steps_per_s")
CLI = "import sys; from rampmerge.cli import main; sys.exit(main(sys.argv[1:]))"


def start(config: Path, out: Path, extra: dict[str, str]) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if k not in (*PINNED, SWITCH, *OTHER_CPU)}
    env.update(extra)
    argv = [sys.executable, "-c", CLI, "train", "--config", str(config), "--out", str(out)]
    return subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)


def outputs(out: Path) -> tuple[list[dict[str, str]], bytes]:
    with (out / "progress.csv").open(newline="") as fh:
        rows = [{k: v for k, v in row.items() if k not in WALL_CLOCK} for row in csv.DictReader(fh)]
    return rows, (out / "policy.npz").read_bytes()


def pair(tmp_path: Path, name: str, extra: dict[str, str]) -> tuple[tuple, tuple]:
    """The plain and the other-CPU training (run side by side), each under ``extra``."""
    config = tmp_path / "tiny.toml"
    config.write_text(TINY)
    runs = {
        "plain": start(config, tmp_path / f"{name}-plain", extra),
        "other": start(config, tmp_path / f"{name}-other", {**OTHER_CPU, **extra}),
    }
    for key, proc in runs.items():
        _, err = proc.communicate(timeout=300)
        assert proc.returncode == 0, f"{name} {key}: {err[-2000:]}"
    return outputs(tmp_path / f"{name}-plain"), outputs(tmp_path / f"{name}-other")


def test_pinned_training_is_the_same_under_another_cpus_kernels(tmp_path):
    plain, other = pair(tmp_path, "pinned", {})
    assert plain[0] == other[0]  # progress.csv: episodes, rewards, losses to the last digit
    assert plain[1] == other[1]  # policy.npz bytes
    native_plain, native_other = pair(tmp_path, "native", {SWITCH: "native"})
    assert native_plain != native_other  # unpinned, the variant trains differently: the check above means something
    assert native_plain[0][0]["episodes"] == plain[0][0]["episodes"]  # the same tiny run, only the last bits moved


def test_pin_sets_the_kernels_and_native_leaves_them():
    env = {"ATEN_CPU_CAPABILITY": "avx2", "MKL_CBWR": "AUTO"}
    assert pin_cpu_kernels(env) == PINNED
    assert env == PINNED  # an inherited value is another CPU's choice: overridden
    env = {SWITCH: "native", "MKL_CBWR": "AUTO"}
    assert pin_cpu_kernels(env) == {}
    assert env == {SWITCH: "native", "MKL_CBWR": "AUTO"}
    with pytest.raises(ValueError, match=SWITCH):
        pin_cpu_kernels({SWITCH: "fast"})
