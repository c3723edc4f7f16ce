"""What a reception can end in: the loss causes of a (packet, receiver) pair and the batch of a block's outcomes.

Per (packet, receiver) one cause, in this precedence: half-duplex (the receiver transmitted in that subframe), below
the power floor, propagation (uniform u < BLER(SNR)), collision (u < BLER(SINR)); otherwise delivered at
transmission + app lag. The compiled decoding is :mod:`rampmerge.v2x.reception_kernels`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

CAUSE_SELF = -1  # internal: the transmitter itself, never reported
CAUSE_DELIVERED = 0
CAUSE_HALF_DUPLEX = 1
CAUSE_BELOW_FLOOR = 2
CAUSE_PROPAGATION = 3
CAUSE_COLLISION = 4
CAUSE_NAMES = ("delivered", "hd", "below_threshold", "propagation", "collision")
"""Name of each reported cause, indexed by its CAUSE_* value."""


@dataclass(frozen=True)
class ReceptionBatch:
    """Every (transmission, potential receiver) outcome of one block, for statistics."""

    tx_uid: np.ndarray
    rx_uid: np.ndarray
    subframe: np.ndarray
    subchannel: np.ndarray
    distance_m: np.ndarray
    cause: np.ndarray
