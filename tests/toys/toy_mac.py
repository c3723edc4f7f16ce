"""A toy MAC scheme: the standard sensing rule with step 5 (the half-duplex exclusion) switched off by the scheme
itself, whatever ``mac.half_duplex_exclusion`` says.

It is the example of docs/architecture.md ("how to add a MAC scheme"): this file and its test, no library change,
since :func:`rampmerge.v2x.mac.register_scheme` names a strategy for ``v2x.mac.scheme``. A strategy picks one of the
compiled rules (``code``, mac_kernels.SCHEME_*) and may override the switches it runs with (``options``).
"""

from __future__ import annotations

import numpy as np

from rampmerge.v2x.config import MacConfig
from rampmerge.v2x.mac import StandardSensing, register_scheme

NAME = "toy-no-half-duplex"


class StandardWithoutHalfDuplex(StandardSensing):
    """SB-SPS's projection and exclusion, but a candidate is never excluded for the vehicle's own deaf subframes."""

    name = NAME

    def options(self, cfg: MacConfig) -> np.ndarray:
        from rampmerge.v2x.mac_kernels import O_NO_HALF_DUPLEX

        opts = super().options(cfg).copy()
        opts[O_NO_HALF_DUPLEX] = 1
        return opts


def register() -> None:
    """Make ``v2x.mac.scheme = "toy-no-half-duplex"`` valid."""
    register_scheme(NAME, StandardWithoutHalfDuplex)
