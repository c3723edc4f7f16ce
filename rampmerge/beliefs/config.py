"""The on-board radar fallback's config (:mod:`rampmerge.beliefs.radar` is the provider that applies it)."""

from __future__ import annotations

from dataclasses import dataclass

from rampmerge.config_io import require


@dataclass(frozen=True)
class SensorConfig:
    """On-board range sensor as a fallback (beyond the paper; what real CACC does). Off by default."""

    enabled: bool = False
    """Use the sensor when V2X information about the leader is missing or too old."""
    range_m: float = 100.0
    """Radar range: it sees the same-lane leader within this bumper-to-bumper distance, without delay (m)."""
    staleness_threshold_ms: float = 300.0
    """Above this age of the believed leader's information (or with no believed leader, or when the radar sees
    a same-lane vehicle more than 1 m nearer than the believed leader: one V2X does not know of), the vehicle
    degrades from CACC on V2X beliefs to ACC on its sensor (ms)."""

    def __post_init__(self) -> None:
        # Automotive long-range radars see 200-300 m; 500 m is beyond any of them.
        require(0 < self.range_m <= 500.0, "beliefs.sensor.range_m", self.range_m, "0 < range <= 500")
        # Beliefs older than 10 s (200 m at 20 m/s) are no information; a larger threshold never triggers.
        require(
            0 < self.staleness_threshold_ms <= 10_000.0,
            "beliefs.sensor.staleness_threshold_ms",
            self.staleness_threshold_ms,
            "0 < threshold <= 10000",
        )
