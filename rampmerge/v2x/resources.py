"""Subframe / subchannel indexing.

Time is an absolute subframe index (1 subframe = 1 ms), never SFN (frame, subframe) numbers: reservation arithmetic
modulo 10240 would be wrong because 10240 is not a multiple of every RRI.
"""

from __future__ import annotations

import functools

import numpy as np

from rampmerge.v2x.config import MacConfig


def reselection_counter_range(rri_ms: int) -> tuple[int, int]:
    """Inclusive range of SL_RESOURCE_RESELECTION_COUNTER (TS 36.321 5.14.1.1)."""
    if rri_ms >= 100:
        return 5, 15
    if rri_ms >= 50:
        return 10, 30
    return 25, 75


def selection_window(trigger_subframe: int, cfg: MacConfig) -> tuple[np.ndarray, np.ndarray]:
    """All candidate resources R(x, y) in [n + T1, n + T2]: arrays (subframe y, subchannel x), subframe-major."""
    offset_y, x = _window_offsets(cfg.t1_ms, cfg.t2_ms, cfg.subchannels)
    return offset_y + trigger_subframe, x.copy()


@functools.lru_cache(maxsize=16)
def _window_offsets(t1_ms: int, t2_ms: int, subchannels: int) -> tuple[np.ndarray, np.ndarray]:
    subframes = np.arange(t1_ms, t2_ms + 1, dtype=np.int64)
    y = np.repeat(subframes, subchannels)
    x = np.tile(np.arange(subchannels, dtype=np.int64), subframes.size)
    y.flags.writeable = False
    x.flags.writeable = False
    return y, x
