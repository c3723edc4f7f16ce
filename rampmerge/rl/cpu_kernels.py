"""Torch's CPU kernels pinned for training, so that a training run gives the same bytes on any x86-64 CPU.

Why: torch picks its CPU code at run time from the CPU it finds, and the picks round differently.

* ATen's own vectorised kernels (elementwise maths, reductions, the normal and Beta samplers) come in a
  ``default`` (scalar, SSE2), an ``avx2`` and an ``avx512`` build; the widest the CPU has is used. They differ in
  the last bits (FMA, vector-width summation orders, SLEEF's vector transcendentals): on one machine,
  ``ATEN_CPU_CAPABILITY=default`` vs ``avx2`` already changes ``torch.randn`` (the Box-Muller of the orthogonal
  initialisation), hence the initial weights, the first rollout's actions and every loss after.
* MKL (torch's BLAS and LAPACK: every ``nn.Linear``, the QR of the orthogonal initialisation) dispatches by
  CPU vendor and model unless its Conditional Numerical Reproducibility is set. ``MKL_CBWR=COMPATIBLE`` is the
  one branch MKL documents as the same on Intel and non-Intel CPUs (on this AMD machine ``MKL_CBWR=AVX2`` is
  refused and runs as ``AUTO``, which again differs from the unset default).

So :func:`pin_cpu_kernels` sets ``ATEN_CPU_CAPABILITY=default`` and ``MKL_CBWR=COMPATIBLE``, overriding values
inherited from the environment (those are the knobs that make a process behave like another CPU, which is
what the pinning removes). Both are read once, at torch's first CPU dispatch and MKL's first call, so this
must run before torch computes anything in the process: :mod:`rampmerge.rl.train_sumo` (``rampmerge train``,
train_seeds.py, v2x_training.py) calls it on import, before it imports torch. Env worker processes inherit the
environment; they do not compute with torch anyway (the env is numpy). Cost and evidence: docs/reference.md
("Determinism", training). oneDNN (``DNNL_MAX_CPU_ISA``) is not pinned: the networks' float32 matmuls go to
MKL, and setting it changed no byte.

Not covered: the thread count (``rampmerge train --threads``, default 1: MKL and ATen split work by it, so a
run is reproduced at its own count), other torch/MKL versions, non-x86 CPUs (no MKL there), and numpy's own
CPU dispatch in the env (covered by :mod:`rampmerge.detmath` instead).

``RAMPMERGE_CPU_KERNELS=native`` leaves torch's dispatch alone (the fastest kernels this CPU has, results
that depend on the CPU).
"""

from __future__ import annotations

import logging
import os
import sys
from collections.abc import MutableMapping

from rampmerge.errors import ConfigError

log = logging.getLogger(__name__)

#: The escape hatch: ``native`` leaves torch's CPU dispatch alone; unset or ``pinned`` pins it.
SWITCH = "RAMPMERGE_CPU_KERNELS"
SWITCH_VALUES = ("pinned", "native")
#: What the pinning sets (see the module docstring).
PINNED: dict[str, str] = {"ATEN_CPU_CAPABILITY": "default", "MKL_CBWR": "COMPATIBLE"}


def pin_cpu_kernels(environ: MutableMapping[str, str] | None = None) -> dict[str, str]:
    """Set :data:`PINNED` in ``environ`` (the process environment) unless ``RAMPMERGE_CPU_KERNELS=native``;
    returns what it set. Call it before torch computes anything in this process (the values are read once);
    where torch has run already, the pinning may not take effect, which :func:`cpu_kernels_pinned` reports."""
    env = os.environ if environ is None else environ
    mode = env.get(SWITCH, "pinned") or "pinned"
    if mode not in SWITCH_VALUES:
        raise ConfigError(SWITCH, mode, " or ".join(SWITCH_VALUES))
    if mode == "native":
        return {}
    for key, value in PINNED.items():
        if env.get(key, value) != value:
            log.info("%s=%s overridden by %s (%s=native keeps it)", key, env[key], value, SWITCH)
        env[key] = value
    return dict(PINNED)


def cpu_kernels_pinned() -> bool:
    """Whether this process's torch runs the pinned ATen kernels (False where the pinning came too late, after
    torch's first dispatch, or was switched off). MKL's branch cannot be asked through torch's API: its
    variable is checked instead."""
    if "torch" not in sys.modules:
        return False
    import torch

    return torch.backends.cpu.get_cpu_capability() == "DEFAULT" and os.environ.get("MKL_CBWR") == "COMPATIBLE"


def warn_if_unpinned() -> bool:
    """Log a warning where the pinning was wanted but did not take (torch computed before
    :mod:`rampmerge.rl.train_sumo` was imported, e.g. in a caller's own script); returns whether it took."""
    if os.environ.get(SWITCH) == "native":
        return False
    pinned = cpu_kernels_pinned()
    if not pinned:
        log.warning(
            "torch's CPU kernels are not pinned (torch ran before rampmerge.rl.train_sumo was imported): this "
            "training's bytes depend on the CPU; import it first, or set %s",
            " ".join(f"{k}={v}" for k, v in PINNED.items()),
        )
    return pinned
