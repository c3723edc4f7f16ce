"""Sensing-based semi-persistent resource selection (TS 36.213 14.1.1.6 steps 4-8) and the paper's ESB-SPS.

All schemes share :func:`select_resource`; a scheme is a small strategy object that says how a decoded SCI is
projected into the future and how many of the selecting vehicle's own future uses must stay clear of it:

* ``standard``: the SCI carries the RRI but not the counter, so it is assumed repeated at t_m + q P_rx for
  q = 1..Q (Q = 100/P_rx when P_rx < 100 ms and the SCI is from the last P_rx ms, else 1), against the candidate's
  uses y + j P_tx for j < C_resel = 10 x counter; overlap means the same subframe and subchannel.
* ``enhanced`` (Algorithm 1, the half-duplex reading of the paper's text): the SCI carries the remaining counter RC',
  so the neighbour's exact future uses t_m + i P_rx, i = 1..RC'-1, are compared with the candidate's exact uses
  y + j P_tx, j = 0..RC-1; sharing a *subframe* on any subchannel excludes the candidate.
* ``enhanced-resource`` (Algorithm 1 as printed): the same exact projection, excluding only (subframe, subchannel)
  overlaps.
* ``random``: no sensing; uniform choice among all candidates of the selection window.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rampmerge import detmath
from rampmerge.errors import ConfigError
from rampmerge.v2x.config import (
    SENSING_WINDOW_MS,
    MacConfig,
    ReceptionConfig,
    add_scheme_name,
    remove_scheme_name,
    scheme_names,
)
from rampmerge.v2x.resources import selection_window

# detmath's numpy reference (the compiled functions' bits, without loading numba on import)
RSRP_OFFSET_DB = 10.0 * float(detmath.reference.log10(np.float64(12.0 * ReceptionConfig().rbs_per_subchannel)))
"""PSSCH-RSRP normalisation of the default subchannel (12 subcarriers x 14 RBs) [dB]."""


@dataclass(frozen=True)
class SensedScis:
    """SCIs the selecting vehicle decoded in its sensing window (one row each)."""

    subframe: np.ndarray
    subchannel: np.ndarray
    rri_ms: np.ndarray
    counter: np.ndarray
    """Reselection counter carried in the SCI: transmissions left in the reservation, this one included."""
    rsrp_dbm: np.ndarray
    """PSSCH-RSRP per resource element [dBm]."""

    @staticmethod
    def empty() -> SensedScis:
        z = np.zeros(0, dtype=np.int64)
        return SensedScis(z, z, z, z, np.zeros(0))


@dataclass(frozen=True)
class SensingHistory:
    """What a vehicle measured in subframes [n - 1000, n - 1] before its selection at n."""

    scis: SensedScis
    own_tx_subframes: np.ndarray
    """Subframes in the window in which the vehicle transmitted (so could not monitor)."""
    rssi_mw: np.ndarray
    """S-RSSI-like received power from other transmitters, shape (1000, subchannels), row i = subframe n-1000+i [mW]."""
    transmissions: np.ndarray | None = None
    """Transmissions in each subframe of the window (row i = subframe n-1000+i), the K of rsrp_measure
    "subframe-mean"; None: not recorded, K = the subchannels that carried power (exact without co-channel overlap)."""
    rsrp_offset_db: float = RSRP_OFFSET_DB
    """Total power -> power per resource element, 10 log10(12 N_RB) [dB] (rsrp_measure "subframe-mean")."""

    @staticmethod
    def silent(subchannels: int) -> SensingHistory:
        return SensingHistory(
            SensedScis.empty(), np.zeros(0, dtype=np.int64), np.zeros((SENSING_WINDOW_MS, subchannels))
        )


@dataclass(frozen=True)
class Selection:
    subframe: int
    subchannel: int
    threshold_dbm: float
    """RSRP threshold at which enough candidates survived."""
    n_remaining: int
    """Candidates left in S_A after exclusion."""
    n_total: int
    """M_total."""


class SensingStrategy:
    """A scheme: how SCIs are projected and compared with a candidate's own uses (compiled in
    :mod:`rampmerge.v2x.mac_kernels`, where ``code`` selects the rule), and which MAC switches it runs with."""

    name = "base"
    code = -1
    senses = True
    match_subchannel = True

    def own_uses(self, counter: int) -> int:
        """Number of the candidate's future uses that must avoid sensed reservations."""
        return counter

    def options(self, cfg: MacConfig) -> np.ndarray:
        """The kernels' option vector this scheme selects with: the config's switches (:func:`mac_options`); a
        scheme that is a variant of a rule overrides some of them."""
        return mac_options(cfg)

    def blocking_rsrp(
        self, now: int, cand_y: np.ndarray, cand_x: np.ndarray, counter: int, scis: SensedScis, p_tx: int
    ) -> np.ndarray:
        """Per candidate, the strongest sensed reservation that overlaps its own uses (-inf: none)."""
        from rampmerge.v2x import mac_kernels

        y, x = _ints(cand_y), _ints(cand_x)
        y_min, y_max = (int(y.min()), int(y.max())) if y.size else (now, now)
        proj = mac_kernels.project(self.code, now, y_min, y_max, p_tx, *_sci_arrays(scis))
        return mac_kernels.blocking_rsrp(y, x, *proj, p_tx, self.own_uses(counter), self.match_subchannel)


class StandardSensing(SensingStrategy):
    """SB-SPS: an SCI is assumed repeated at t_m + q P_rx, q = 1..Q, against the candidate's next 10 x counter uses."""

    name = "standard"
    code = 0

    def own_uses(self, counter: int) -> int:
        return 10 * counter


class EnhancedSensing(SensingStrategy):
    """ESB-SPS: exact reservations from the counter carried in the SCI."""

    def __init__(self, match_subchannel: bool) -> None:
        self.match_subchannel = match_subchannel
        self.name = "enhanced-resource" if match_subchannel else "enhanced"
        self.code = 2 if match_subchannel else 1


class RandomSelection(SensingStrategy):
    name = "random"
    code = 3
    senses = False


#: Each built-in MAC scheme's strategy, by the name ``v2x.mac.scheme`` uses (the names are listed once, in
#: :data:`rampmerge.v2x.config.SCHEMES`; a test checks that the two agree).
STRATEGIES: dict[str, Callable[[], SensingStrategy]] = {
    "standard": StandardSensing,
    "enhanced": lambda: EnhancedSensing(match_subchannel=False),
    "enhanced-resource": lambda: EnhancedSensing(match_subchannel=True),
    "random": RandomSelection,
}


_REGISTERED: dict[str, Callable[[], SensingStrategy]] = {}


def register_scheme(name: str, strategy: Callable[[], SensingStrategy]) -> None:
    """Add a MAC scheme from outside the package: ``v2x.mac.scheme = name`` then runs ``strategy()``. Its rule is
    one of the compiled ones (``code``), its switches those its ``options`` returns."""
    add_scheme_name(name)
    _REGISTERED[name] = strategy


def unregister_scheme(name: str) -> None:
    """Remove a scheme added by :func:`register_scheme`."""
    remove_scheme_name(name)
    del _REGISTERED[name]


def make_strategy(scheme: str) -> SensingStrategy:
    factory = STRATEGIES.get(scheme) or _REGISTERED.get(scheme)
    if factory is None:
        raise ConfigError("mac.scheme", scheme, "one of " + ", ".join(scheme_names()))
    return factory()


def _ints(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


def _sci_arrays(scis: SensedScis) -> tuple[np.ndarray, ...]:
    return (
        _ints(scis.subframe),
        _ints(scis.subchannel),
        _ints(scis.rri_ms),
        _ints(scis.counter),
        np.ascontiguousarray(scis.rsrp_dbm, dtype=np.float64),
    )


def candidates_needed(cfg: MacConfig, m_total: int) -> int:
    """|S_B|, and the survivors step 7 needs: the share of M_total, rounded up (TS 36.213: ">= 0.2 M_total") or down
    (``sb_rounding = "floor"``, the authors' int(0.2 M)), at least one."""
    share = cfg.min_candidate_fraction * m_total
    if cfg.sb_rounding == "floor":
        return max(1, math.floor(share + 1e-9))
    return math.ceil(share - 1e-9)


def mac_options(cfg: MacConfig) -> np.ndarray:
    """The switches of ``cfg`` as the kernels' int64 option vector (indices ``mac_kernels.O_*``)."""
    from rampmerge.v2x import mac_kernels as k

    opts = np.zeros(k.N_OPTIONS, dtype=np.int64)
    opts[k.O_NO_HALF_DUPLEX] = not cfg.half_duplex_exclusion
    opts[k.O_LAST_PERIOD] = cfg.sensing == "last-period"
    opts[k.O_DELAY_MS] = cfg.sensing_delay_ms
    opts[k.O_SUBFRAME_MEAN] = cfg.rsrp_measure == "subframe-mean"
    opts[k.O_RSSI_DB] = cfg.rssi_average == "db"
    opts[k.O_RSSI_SPACING_MS] = cfg.rri_ms if cfg.rssi_spacing == "rri" else 100
    opts[k.O_SB_EARLIEST] = cfg.sb_ties == "earliest"
    return opts


def _measurements(history: SensingHistory) -> tuple[np.ndarray, np.ndarray, float]:
    rssi = np.ascontiguousarray(history.rssi_mw, dtype=np.float64)
    none = history.transmissions is None
    count = np.zeros(rssi.shape[0], dtype=np.int64) if none else _ints(history.transmissions)
    return rssi, count, float(history.rsrp_offset_db)


def _exclusion(
    now: int, counter: int, strategy: SensingStrategy, cfg: MacConfig, history: SensingHistory
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    from rampmerge.v2x import mac_kernels

    cand_y, cand_x = selection_window(now, cfg)
    remaining, threshold, occupied = mac_kernels.exclusion(
        strategy.code,
        now,
        counter,
        cand_y,
        cand_x,
        candidates_needed(cfg, cand_y.size),
        cfg.rri_ms,
        cfg.rsrp_threshold_dbm,
        cfg.threshold_step_db,
        *_sci_arrays(history.scis),
        _ints(history.own_tx_subframes),
        strategy.options(cfg),
        *_measurements(history),
    )
    return cand_y, cand_x, remaining, float(threshold), occupied


def exclusion(
    now: int, counter: int, strategy: SensingStrategy, cfg: MacConfig, history: SensingHistory
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Steps 4-7: (cand_y, cand_x, remaining mask, final threshold dBm)."""
    return _exclusion(now, counter, strategy, cfg, history)[:4]


def select_resource(
    now: int, counter: int, strategy: SensingStrategy, cfg: MacConfig, history: SensingHistory, rng: np.random.Generator
) -> Selection:
    """Choose the resource for a reservation triggered at subframe ``now`` with new reselection ``counter``."""
    from rampmerge.v2x import mac_choice_kernels

    cand_y, cand_x, remaining, threshold, occupied = _exclusion(now, counter, strategy, cfg, history)
    m_total = cand_y.size
    # Always draw the same amount so that the MAC stream of a vehicle does not depend on the scheme's branch (or on
    # sb_ties: "earliest" draws the tie-breakers too and ignores them).
    tie = rng.random(m_total)
    pick = rng.random()
    rssi = np.ascontiguousarray(history.rssi_mw, dtype=np.float64)
    chosen = mac_choice_kernels.choose(
        strategy.senses,
        now,
        cand_y,
        cand_x,
        remaining,
        candidates_needed(cfg, m_total),
        _ints(history.own_tx_subframes),
        rssi,
        cfg.rri_ms,
        tie,
        pick,
        strategy.options(cfg),
        _ints(history.scis.subframe),
        _ints(history.scis.subchannel),
        occupied,
    )
    return Selection(int(cand_y[chosen]), int(cand_x[chosen]), threshold, int(remaining.sum()), m_total)
