"""What every vehicle of the sidelink engine has sensed: the SCI records of earlier blocks with the RSRP each vehicle
decoded them at, and each vehicle's S-RSSI and own-transmission rings.

Records are time-sorted, rows subframe / subchannel / counter / transmitter uid (``rec``), with ``rsrp[uid, record]``
(float32, -inf: not decoded). Records older than the sensing window are dropped when room is needed. The rings hold
the last RING_MS subframes per vehicle: the received power per subchannel [mW] and whether it transmitted (so could
not monitor). The compiled writer is ``sensing_kernels.store_block``; a selection reads one vehicle's part
(:meth:`SensingStore.records_of`).
"""

from __future__ import annotations

import numpy as np

from rampmerge.v2x.config import SENSING_WINDOW_MS
from rampmerge.v2x.sidelink_bundles import RING_MS, SensingRecords


class SensingStore:
    """Records and rings of ``vehicles`` vehicle slots (grown by :meth:`grow_vehicles`)."""

    def __init__(self, subchannels: int, vehicles: int, records: int) -> None:
        self.rssi_mw = np.zeros((vehicles, RING_MS, subchannels), dtype=np.float64)
        self.own_tx = np.zeros((vehicles, RING_MS), dtype=bool)
        self.rsrp = np.full((vehicles, 1), -np.inf, dtype=np.float32)
        self.rec_len, self.rec_cap = 0, 0
        self._grow_records(records)

    def grow_vehicles(self, vehicles: int) -> None:
        """Room for ``vehicles`` slots; a new slot has decoded none of the stored records and sensed nothing."""
        n = self.rssi_mw.shape[0]
        rssi = np.zeros((vehicles, RING_MS, self.rssi_mw.shape[2]), dtype=np.float64)
        own = np.zeros((vehicles, RING_MS), dtype=bool)
        rsrp = np.full((vehicles, max(self.rec_cap, 1)), -np.inf, dtype=np.float32)
        rssi[:n] = self.rssi_mw
        own[:n] = self.own_tx
        rsrp[:n, : self.rsrp.shape[1]] = self.rsrp
        self.rssi_mw, self.own_tx, self.rsrp = rssi, own, rsrp

    def _grow_records(self, cap: int) -> None:
        n = self.rec_len
        rec = np.zeros((4, cap), dtype=np.int64)
        # uninitialised: sensing_kernels.store_block writes every vehicle's entry of each record it stores
        rsrp = np.empty((self.rsrp.shape[0], cap), dtype=np.float32)
        if self.rec_cap:
            rec[:, :n] = self.rec[:, :n]
            rsrp[:, :n] = self.rsrp[:, :n]
        self.rec, self.rsrp, self.rec_cap = rec, rsrp, cap

    def records_of(self, uid: int) -> SensingRecords:
        """The selecting vehicle's view, for sensing_kernels.select_in_block."""
        return SensingRecords(self.rec, self.rec_len, self.rsrp[uid], self.rssi_mw[uid], self.own_tx[uid])

    def forget_transmitter(self, uid: int) -> None:
        """Every receiver forgets the SCIs ``uid`` sent (the S-RSSI they added stays: the rings hold sums only)."""
        mine = np.flatnonzero(self.rec[3, : self.rec_len] == uid)
        self.rsrp[:, mine] = -np.inf

    def clear_ring(self, b0: int, b1: int) -> None:
        """Empty the ring slots of subframes [b0, b1) for every vehicle."""
        # the slots are one or two contiguous runs of the ring (slices: no index arrays)
        lo, hi = b0 % RING_MS, (b1 - 1) % RING_MS + 1
        for a, b in ((lo, hi),) if lo < hi else ((lo, RING_MS), (0, hi)):
            self.rssi_mw[:, a:b, :] = 0.0
            self.own_tx[:, a:b] = False

    def make_room(self, k: int, now: int) -> None:
        """Room for ``k`` more records: records older than the sensing window of ``now`` are dropped first, then the
        arrays grow if still half full."""
        if self.rec_len + k > self.rec_cap:
            n = self.rec_len
            start = int(np.searchsorted(self.rec[0, :n], now - SENSING_WINDOW_MS))
            keep = n - start
            self.rec[:, :keep] = self.rec[:, start:n]
            self.rsrp[:, :keep] = self.rsrp[:, start:n]
            self.rec_len = keep
            if self.rec_len + k > self.rec_cap // 2:
                self._grow_records(max(2 * self.rec_cap, 4 * (self.rec_len + k)))

    def store_block(
        self, act, tx_uid, tx_s, tx_ch, tx_counter, rsrp: np.ndarray, gsum: np.ndarray, b0: int, b1: int, now: int
    ) -> None:
        """Append a block's SCIs (its transmissions, with the RSRP each active column decoded them at) and write
        its ring slots (``gsum``: the S-RSSI per (subframe - b0) * subchannels + subchannel and column)."""
        from rampmerge.v2x.sensing_kernels import store_block  # numba loads with the engine, not on import

        self.make_room(tx_uid.size, now)
        store_block(
            self.rec, self.rsrp, self.rec_len, act, tx_uid, tx_s, tx_ch, tx_counter, rsrp, gsum, b0, b1 - b0,
            self.rssi_mw.shape[2], self.rssi_mw, self.own_tx,
        )  # fmt: skip
        # the transmitter of each record, in store_block's (stable, by subframe) order (forget_transmitter)
        self.rec[3, self.rec_len : self.rec_len + tx_uid.size] = tx_uid[np.argsort(tx_s, kind="stable")]
        self.rec_len += tx_uid.size

    def slots(self, act: np.ndarray, subframes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(S-RSSI [mW], own transmission) of vehicles ``act`` at ``subframes`` (within the last RING_MS)."""
        at = subframes % RING_MS
        return self.rssi_mw[np.ix_(act, at)], self.own_tx[np.ix_(act, at)]
