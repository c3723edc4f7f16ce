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

from rampmerge.errors import ConfigError
from rampmerge.v2x.config import SCHEMES, SENSING_WINDOW_MS, MacConfig
from rampmerge.v2x.resources import selection_window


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


def _blocking_rsrp(
    cand_y: np.ndarray,
    cand_x: np.ndarray,
    proj_sub: np.ndarray,
    proj_ch: np.ndarray,
    proj_rsrp: np.ndarray,
    p_tx: int,
    n_own: int,
    match_subchannel: bool,
) -> np.ndarray:
    """Max RSRP of projected uses that coincide with some own use y + j p_tx (0 <= j < n_own); -inf if none."""
    out = np.full(cand_y.shape, -np.inf)
    if proj_sub.size == 0 or cand_y.size == 0:
        return out
    y_min, y_max = int(cand_y.min()), int(cand_y.max())
    if y_max - y_min < p_tx:
        # Candidate subframes span less than one period (the selection window, T2 - T1 < RRI): a projected use can
        # only coincide with the one candidate subframe congruent to it mod p_tx, so scatter instead of comparing
        # every candidate with every projection (same result, O(projections)).
        y = y_min + (proj_sub - y_min) % p_tx
        d = proj_sub - y
        ok = (d >= 0) & (y <= y_max) & (d < n_own * p_tx)
        y, ch, rsrp = y[ok] - y_min, proj_ch[ok], proj_rsrp[ok]
        if not match_subchannel:
            per_subframe = np.full(y_max - y_min + 1, -np.inf)
            np.maximum.at(per_subframe, y, rsrp)
            return per_subframe[cand_y - y_min]
        n_ch = int(max(cand_x.max(), ch.max() if ch.size else 0)) + 1
        per_resource = np.full((y_max - y_min + 1, n_ch), -np.inf)
        np.maximum.at(per_resource, (y, ch), rsrp)
        return per_resource[cand_y - y_min, cand_x]
    d = proj_sub[None, :] - cand_y[:, None]
    hit = (d >= 0) & (d % p_tx == 0) & (d < n_own * p_tx)
    if match_subchannel:
        hit &= proj_ch[None, :] == cand_x[:, None]
    vals = np.where(hit, proj_rsrp[None, :], -np.inf)
    return np.maximum(out, vals.max(axis=1))


class SensingStrategy:
    """Base of the sensing schemes: how SCIs are projected and compared with a candidate's own uses."""

    name = "base"
    senses = True
    match_subchannel = True

    def own_uses(self, counter: int) -> int:
        """Number of the candidate's future uses that must avoid sensed reservations."""
        raise NotImplementedError

    def project(self, now: int, scis: SensedScis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(subframe, subchannel, rsrp_dbm) of the sensed vehicles' assumed future uses."""
        raise NotImplementedError

    def blocking_rsrp(
        self, now: int, cand_y: np.ndarray, cand_x: np.ndarray, counter: int, scis: SensedScis, p_tx: int
    ) -> np.ndarray:
        sub, ch, rsrp = self.project(now, scis)
        keep = sub >= cand_y.min() if cand_y.size else sub >= now
        return _blocking_rsrp(
            cand_y, cand_x, sub[keep], ch[keep], rsrp[keep], p_tx, self.own_uses(counter), self.match_subchannel
        )


def _standard_q(now: int, subframe: np.ndarray, rri_ms: np.ndarray) -> np.ndarray:
    """Q of step 6: 100/P for P < 100 ms if the SCI is from the last P ms, else 1."""
    recent = (rri_ms < 100) & (now - subframe <= rri_ms)
    return np.where(recent, 100 // np.maximum(rri_ms, 1), 1)


class StandardSensing(SensingStrategy):
    name = "standard"
    match_subchannel = True

    def own_uses(self, counter: int) -> int:
        return 10 * counter

    def project(self, now: int, scis: SensedScis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        q_count = _standard_q(now, scis.subframe, scis.rri_ms)
        # Only SCIs whose last assumed repetition is not in the past can matter (the rest would be dropped anyway).
        live = np.flatnonzero(scis.subframe + q_count * scis.rri_ms >= now)
        scis = SensedScis(
            scis.subframe[live], scis.subchannel[live], scis.rri_ms[live], scis.counter[live], scis.rsrp_dbm[live]
        )
        q_count = q_count[live]
        if q_count.size == 0:
            return scis.subframe, scis.subchannel, scis.rsrp_dbm
        q = np.arange(1, int(q_count.max()) + 1)
        ok = q[None, :] <= q_count[:, None]
        sub = scis.subframe[:, None] + q[None, :] * scis.rri_ms[:, None]
        shape = sub.shape
        return (
            sub[ok],
            np.broadcast_to(scis.subchannel[:, None], shape)[ok],
            np.broadcast_to(scis.rsrp_dbm[:, None], shape)[ok],
        )


class EnhancedSensing(SensingStrategy):
    """ESB-SPS: exact reservations from the counter carried in the SCI."""

    def __init__(self, match_subchannel: bool) -> None:
        self.match_subchannel = match_subchannel
        self.name = "enhanced-resource" if match_subchannel else "enhanced"

    def own_uses(self, counter: int) -> int:
        return counter

    def project(self, now: int, scis: SensedScis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        live = np.flatnonzero(scis.subframe + (scis.counter - 1) * scis.rri_ms >= now)
        scis = SensedScis(
            scis.subframe[live], scis.subchannel[live], scis.rri_ms[live], scis.counter[live], scis.rsrp_dbm[live]
        )
        if scis.subframe.size == 0:
            return scis.subframe, scis.subchannel, scis.rsrp_dbm
        # Every SCI of one reservation (same subchannel and RRI, counters decreasing by one per use) names the
        # same last use, so all of them project the same future uses >= now (earlier SCIs only add uses that are
        # already past). Project each (last use, subchannel, RRI) group once with the group's strongest RSRP: the
        # same maxima as projecting every SCI, at ~1/50 of the work (a reservation is sensed ~RC times).
        last = scis.subframe + (scis.counter - 1) * scis.rri_ms
        # one int64 key per (last use, subchannel < 32, RRI <= 1000 ms)
        keys = (last * 32 + scis.subchannel) * 1024 + scis.rri_ms
        groups, member = np.unique(keys, return_inverse=True)
        rsrp = np.full(groups.size, -np.inf)
        np.maximum.at(rsrp, member, scis.rsrp_dbm)
        rri = groups % 1024
        channel = (groups // 1024) % 32
        last = groups // (1024 * 32)
        uses_left = (last - now) // rri + 1  # uses last, last - rri, ... that are >= now
        k = np.arange(int(uses_left.max()))
        ok = k[None, :] < uses_left[:, None]
        sub = last[:, None] - k[None, :] * rri[:, None]
        shape = sub.shape
        return (
            sub[ok],
            np.broadcast_to(channel[:, None], shape)[ok],
            np.broadcast_to(rsrp[:, None], shape)[ok],
        )


class RandomSelection(SensingStrategy):
    name = "random"
    senses = False

    def own_uses(self, counter: int) -> int:
        return counter

    def project(self, now: int, scis: SensedScis) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return SensedScis.empty().subframe, SensedScis.empty().subchannel, SensedScis.empty().rsrp_dbm


#: Each MAC scheme's strategy, by the name ``v2x.mac.scheme`` uses (the names are listed once, in
#: :data:`rampmerge.v2x.config.SCHEMES`; a test checks that the two agree).
STRATEGIES: dict[str, Callable[[], SensingStrategy]] = {
    "standard": StandardSensing,
    "enhanced": lambda: EnhancedSensing(match_subchannel=False),
    "enhanced-resource": lambda: EnhancedSensing(match_subchannel=True),
    "random": RandomSelection,
}


def make_strategy(scheme: str) -> SensingStrategy:
    if scheme not in STRATEGIES:
        raise ConfigError("mac.scheme", scheme, "one of " + ", ".join(SCHEMES))
    return STRATEGIES[scheme]()


def half_duplex_excluded(
    now: int, cand_y: np.ndarray, counter_uses: int, own_tx: np.ndarray, cfg: MacConfig
) -> np.ndarray:
    """Step 5: candidates whose own uses fall where an SCI sent in an unmonitored subframe could have reserved."""
    if own_tx.size == 0:
        return np.zeros(cand_y.shape, dtype=bool)
    rri = np.full(own_tx.shape, cfg.rri_ms, dtype=np.int64)
    q_count = _standard_q(now, own_tx, rri)
    q = np.arange(1, int(q_count.max()) + 1)
    ok = q[None, :] <= q_count[:, None]
    sub = (own_tx[:, None] + q[None, :] * cfg.rri_ms)[ok]
    zeros = np.zeros(sub.shape, dtype=np.int64)
    blocked = _blocking_rsrp(
        cand_y, np.zeros_like(cand_y), sub, zeros, np.zeros(sub.shape), cfg.rri_ms, counter_uses, match_subchannel=False
    )
    return blocked > -np.inf


def exclusion(
    now: int, counter: int, strategy: SensingStrategy, cfg: MacConfig, history: SensingHistory
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """Steps 4-7: (cand_y, cand_x, remaining mask, final threshold dBm)."""
    cand_y, cand_x = selection_window(now, cfg)
    m_total = cand_y.size
    if not strategy.senses:
        return cand_y, cand_x, np.ones(m_total, dtype=bool), cfg.rsrp_threshold_dbm
    need = math.ceil(cfg.min_candidate_fraction * m_total - 1e-9)
    blocking = strategy.blocking_rsrp(now, cand_y, cand_x, counter, history.scis, cfg.rri_ms)
    hd = half_duplex_excluded(now, cand_y, strategy.own_uses(counter), history.own_tx_subframes, cfg)
    threshold = cfg.rsrp_threshold_dbm
    top = blocking.max() if blocking.size else -np.inf
    while True:
        remaining = ~hd & (blocking <= threshold)
        if remaining.sum() >= need:
            break
        if threshold > top:
            # Raising the threshold cannot help any more: only step 5 still excludes. The standard would loop
            # forever; we drop the half-duplex exclusions (documented in docs/v2x.md).
            remaining = blocking <= threshold
            break
        threshold += cfg.threshold_step_db
    return cand_y, cand_x, remaining, float(threshold)


def average_rssi_mw(now: int, cand_y: np.ndarray, cand_x: np.ndarray, history: SensingHistory, p_tx: int) -> np.ndarray:
    """Step 8 metric E_x,y: linear mean S-RSSI over monitored subframes y - j P_tx (j >= 1) in the window."""
    start = now - SENSING_WINDOW_MS
    j = np.arange(1, (int(cand_y.max() - start) // p_tx) + 2) if cand_y.size else np.arange(1, 2)
    past = cand_y[:, None] - j[None, :] * p_tx
    valid = (past >= start) & (past < now)
    row = np.clip(past - start, 0, SENSING_WINDOW_MS - 1)
    if history.own_tx_subframes.size:
        # Unmonitored subframes of the window (a dense mask: cheaper than isin on every candidate's past uses).
        own = history.own_tx_subframes - start
        unmonitored = np.zeros(SENSING_WINDOW_MS, dtype=bool)
        unmonitored[own[(own >= 0) & (own < SENSING_WINDOW_MS)]] = True
        valid &= ~unmonitored[row]
    vals = history.rssi_mw[row, cand_x[:, None]]
    count = valid.sum(axis=1)
    total = np.where(valid, vals, 0.0).sum(axis=1)
    return np.divide(total, count, out=np.zeros_like(total), where=count > 0)


def select_resource(
    now: int, counter: int, strategy: SensingStrategy, cfg: MacConfig, history: SensingHistory, rng: np.random.Generator
) -> Selection:
    """Choose the resource for a reservation triggered at subframe ``now`` with new reselection ``counter``."""
    cand_y, cand_x, remaining, threshold = exclusion(now, counter, strategy, cfg, history)
    m_total = cand_y.size
    # Always draw the same amount so that the MAC stream of a vehicle does not depend on the scheme's branch.
    tie = rng.random(m_total)
    pick = rng.random()
    idx = np.flatnonzero(remaining)
    if strategy.senses:
        need = math.ceil(cfg.min_candidate_fraction * m_total - 1e-9)
        e = average_rssi_mw(now, cand_y[idx], cand_x[idx], history, cfg.rri_ms)
        order = np.lexsort((tie[idx], e))
        s_b = idx[order[:need]]
    else:
        s_b = idx
    chosen = int(s_b[min(int(pick * s_b.size), s_b.size - 1)])
    return Selection(int(cand_y[chosen]), int(cand_x[chosen]), threshold, int(remaining.sum()), m_total)
