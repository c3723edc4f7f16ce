"""Control-instant samples of what vehicles believe, and the paper's AOR / PEOR computed from them.

AOR(AoI_th, d): share of (control instant, observer, target) samples with the target within true distance d
whose AoI exceeds AoI_th. PEOR(e_th, d): the same for the position error of the belief used for control.
A target never heard from has infinite AoI and error (it does not exist for the observer).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rampmerge.v2x.metrics import aoi_over_rate, position_error_over_rate

BELIEF_LOG_COLUMNS = (
    "time_s",
    "observer",
    "target",
    "true_distance_m",
    "aoi_ms",
    "error_before_m",
    "error_after_m",
)


@dataclass
class BeliefSamples:
    """Accumulates samples step by step (arrays; the optional log keeps one row per pair)."""

    aoi_ms: list[np.ndarray] = field(default_factory=list)
    error_m: list[np.ndarray] = field(default_factory=list)
    distance_m: list[np.ndarray] = field(default_factory=list)
    log_rows: list[tuple] = field(default_factory=list)

    def add(
        self,
        ids: Sequence[str],
        time_s: np.ndarray,
        pair: np.ndarray,
        distance_m: np.ndarray,
        aoi_ms: np.ndarray,
        error_before_m: np.ndarray,
        error_after_m: np.ndarray,
        log: bool,
    ) -> None:
        """Matrices are (observer, target); ``pair`` masks the pairs that count; ``time_s`` is per observer."""
        self.aoi_ms.append(aoi_ms[pair])
        self.error_m.append(error_after_m[pair])
        self.distance_m.append(distance_m[pair])
        if log:
            for i, j in zip(*np.nonzero(pair), strict=True):
                self.log_rows.append(
                    (
                        time_s[i],
                        ids[i],
                        ids[j],
                        distance_m[i, j],
                        aoi_ms[i, j],
                        error_before_m[i, j],
                        error_after_m[i, j],
                    )
                )

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        def cat(parts: list[np.ndarray]) -> np.ndarray:
            return np.concatenate(parts) if parts else np.zeros(0)

        return cat(self.aoi_ms), cat(self.error_m), cat(self.distance_m)


def metric_columns(aoi_th_ms: Sequence[float], e_th_m: Sequence[float], d_m: Sequence[float]) -> list[str]:
    cols = [f"aor_{th:g}ms_{d:g}m" for d in d_m for th in aoi_th_ms]
    cols += [f"peor_{th:g}m_{d:g}m" for d in d_m for th in e_th_m]
    return [*cols, "mean_aoi_ms"]


def belief_metrics(
    samples: BeliefSamples, aoi_th_ms: Sequence[float], e_th_m: Sequence[float], d_m: Sequence[float]
) -> dict[str, float]:
    """Summary columns ``aor_{th}ms_{d}m``, ``peor_{th}m_{d}m`` and ``mean_aoi_ms`` (over heard pairs)."""
    aoi, err, dist = samples.arrays()
    aor = aoi_over_rate(aoi, dist, np.asarray(aoi_th_ms, dtype=float), np.asarray(d_m, dtype=float))
    peor = position_error_over_rate(err, dist, np.asarray(e_th_m, dtype=float), np.asarray(d_m, dtype=float))
    heard = np.isfinite(aoi)
    values = [*aor.ravel(), *peor.ravel(), float(aoi[heard].mean()) if heard.any() else float("nan")]
    return dict(zip(metric_columns(aoi_th_ms, e_th_m, d_m), (float(v) for v in values), strict=True))
