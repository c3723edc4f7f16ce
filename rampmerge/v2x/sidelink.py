"""The sidelink engine: who transmits on which resource, who receives what, and when.

Exact block processing. Every vehicle generates a packet every RRI ms at its own phase and sends it on its current
SPS reservation, so the transmissions of the coming subframes are known in advance, except those of reservations
chosen inside the block. A selection at generation instant g only needs sensing results of subframes < g and its
reservation is used at >= g + T1. The engine therefore processes long blocks [b0, b1) (up to ``max_block_ms``,
spanning many reselections) in three steps:

1. the transmissions known at b0 and their interference-free channel to every active receiver (one vectorised pass);
2. the selections inside the block in (g, uid) order: each one's sensing history is the stored records of earlier
   blocks plus the block's transmissions before g evaluated for that one receiver only (all of them are known by
   then: later selections add uses at >= their own g + T1 > g); its new uses inside the block are appended;
3. every reception outcome of the block at once, then records, sensing ring, observers and deliveries.

Interference sums are accumulated in a canonical order (by transmitter uid within each resource), so outcomes are
bit-identical to a per-subframe loop however blocks are cut (``tests/v2x/test_regression.py`` pins them).

Per (packet, receiver) one loss cause, in this precedence: half-duplex, below the power floor, propagation
(uniform u < BLER(SNR)), collision (u < BLER(SINR)); otherwise delivered at transmission + app lag.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from rampmerge import detmath
from rampmerge.detmath import scalar
from rampmerge.errors import ConfigError
from rampmerge.seeding import SIDELINK_CHANNEL, SIDELINK_MAC, shadow_seed, vehicle_seed
from rampmerge.v2x.beliefs import DeliveryBatch, VehicleStates
from rampmerge.v2x.bler import resolve_bler_table
from rampmerge.v2x.channel import channel_params, link_distance_m, noise_dbm, path_loss_db
from rampmerge.v2x.config import SENSING_WINDOW_MS, SidelinkConfig
from rampmerge.v2x.mac import candidates_needed, mac_options, make_strategy
from rampmerge.v2x.resources import reselection_counter_range, selection_window
from rampmerge.v2x.rng import key_from

logger = logging.getLogger(__name__)

StateFn = Callable[[np.ndarray], VehicleStates]
"""state_fn(subframes) -> VehicleStates shaped (len(subframes), len(engine.active_ids)), columns in active_ids order."""

RING_MS = 1024  # > sensing window + T1, see kernel_block.select_in_block

CAUSE_SELF = -1  # internal: the transmitter itself, never reported
CAUSE_DELIVERED = 0
CAUSE_HALF_DUPLEX = 1
CAUSE_BELOW_FLOOR = 2
CAUSE_PROPAGATION = 3
CAUSE_COLLISION = 4
CAUSE_NAMES = ("delivered", "hd", "below_threshold", "propagation", "collision")

CBR_THRESHOLD_DBM = -94.0
"""S-RSSI above which a subchannel counts as busy for the channel busy ratio (TS 36.214)."""


@dataclass(frozen=True)
class ReceptionBatch:
    """Every (transmission, potential receiver) outcome of one block, for statistics."""

    tx_uid: np.ndarray
    rx_uid: np.ndarray
    subframe: np.ndarray
    subchannel: np.ndarray
    distance_m: np.ndarray
    cause: np.ndarray


@dataclass(frozen=True)
class TransmissionBatch:
    """The transmissions of one block (for logs and tests)."""

    uid: np.ndarray
    subframe: np.ndarray
    subchannel: np.ndarray
    counter: np.ndarray


class SidelinkEngine:
    """C-V2X Mode 4 sidelink over a changing set of vehicles.

    ``seed`` is split per vehicle (by uid = order of addition) and per purpose (MAC decisions, channel draws), plus
    one stream for link shadowing, so two schemes run on the same seed see the same channel for the same events.
    """

    def __init__(
        self,
        config: SidelinkConfig,
        seed: np.random.SeedSequence,
        vehicle_ids: Iterable[Hashable] = (),
        *,
        start_subframe: int = 0,
        reception_observer: Callable[[ReceptionBatch], None] | None = None,
        transmission_observer: Callable[[TransmissionBatch], None] | None = None,
    ) -> None:
        # numba loads here, with the first engine, so commands without V2X never import it
        from rampmerge.v2x import kernel_block

        self._k = kernel_block
        self.config = config
        self._seed = seed
        self._strategy = make_strategy(config.mac.scheme)
        self._mac_opts = mac_options(config.mac)  # the selection switches, for kernel_block.select_in_block
        self._bler = resolve_bler_table(config.reception.bler_table, config.reception.pssch_rbs)
        self._noise_dbm = noise_dbm(config.channel, config.reception.rbs_per_subchannel)
        self._noise_mw = scalar.exp10(self._noise_dbm / 10.0)
        self._params = channel_params(config.channel, config.reception, self._noise_dbm)
        # reception.sinr_gain_db: decoding sees SINR + gain, i.e. the BLER curve and the SCI threshold move down by
        # the gain (the kernels stay as they are; at 0 both subtractions are exact, so results are bit-identical)
        from rampmerge.v2x.kernel_math import P_SCI_SINR_DB

        gain_db = config.reception.sinr_gain_db
        self._bler_sinr_db = np.asarray(self._bler.sinr_db, dtype=np.float64) - gain_db
        self._params[P_SCI_SINR_DB] -= gain_db
        self._bler_log10 = detmath.log10(np.asarray(self._bler.bler, dtype=np.float64))
        self._shadow_key = np.uint64(key_from(shadow_seed(seed)))
        self._cut_m = cutoff_distance_m(config)
        self._counter_lo, self._counter_hi = reselection_counter_range(config.mac.rri_ms)
        self._now = int(start_subframe)
        self._reception_observer = reception_observer
        self._transmission_observer = transmission_observer
        self._selections, self._raised, self._threshold_raise_db = 0, 0, 0.0
        self._ids: list[Hashable] = []
        self._uid_of: dict[Hashable, int] = {}
        self._mac_rng: list[np.random.Generator] = []
        self._cap = 0
        self._alloc(16)
        self._rec_len = 0
        self._rec_cap = 0
        self._alloc_records(1024)
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # see _take_deliveries
        self._shadow_uids = np.zeros(0, dtype=np.int64)
        self._shadow_cache = (np.zeros((0, 0), dtype=np.int64), np.zeros((0, 0)), np.zeros((0, 0)))
        for vid in vehicle_ids:
            self.add_vehicle(vid)

    # ----------------------------------------------------------------------------------------------- vehicles
    def _alloc(self, cap: int) -> None:
        old, n = getattr(self, "_v", None), self._cap
        sc = self.config.mac.subchannels
        spec = {
            "active": (bool, False),
            "next_gen": (np.int64, 0),
            "resel_gen": (np.int64, 0),
            "gen_after": (np.int64, 0),
            "res_next_tx": (np.int64, -1),
            "latency": (np.int64, 0),
            "subchannel": (np.int64, 0),
            "counter": (np.int64, 0),
            "has_reservation": (bool, False),
            "tx_count": (np.int64, 0),
            "channel_key": (np.uint64, 0),
            "odo_m": (np.float64, 0.0),
            "last_x": (np.float64, np.nan),
            "last_y": (np.float64, np.nan),
            "pend_gen": (np.int64, -1),
            "pend_x": (np.float64, np.nan),
            "pend_y": (np.float64, np.nan),
            "pend_speed": (np.float64, np.nan),
            "pend_heading": (np.float64, np.nan),
            "pend_road": (np.int64, 0),
        }
        v = {k: np.full(cap, fill, dtype=dt) for k, (dt, fill) in spec.items()}
        rssi = np.zeros((cap, RING_MS, sc), dtype=np.float64)
        own = np.zeros((cap, RING_MS), dtype=bool)
        rsrp = np.full((cap, max(self._rec_cap if hasattr(self, "_rec_cap") else 0, 1)), -np.inf, dtype=np.float32)
        if old is not None:
            for k in spec:
                v[k][:n] = old[k]
            rssi[:n] = self._rssi_mw
            own[:n] = self._own_tx
            rsrp[:n, : self._rsrp.shape[1]] = self._rsrp
        self._v, self._rssi_mw, self._own_tx, self._rsrp, self._cap = v, rssi, own, rsrp, cap

    def _alloc_records(self, cap: int) -> None:
        """Records: SCIs of earlier blocks, time-sorted, rows subframe / subchannel / counter / transmitter uid
        (``_rec``), and the RSRP each vehicle decoded each at (``_rsrp[uid, record]``, float32, -inf: not decoded)."""
        n = self._rec_len
        rec = np.zeros((4, cap), dtype=np.int64)
        # uninitialised: kernel_block.store_block writes every vehicle's entry of each record it stores (no big fills)
        rsrp = np.empty((self._cap, cap), dtype=np.float32)
        if self._rec_cap:
            rec[:, :n] = self._rec[:, :n]
            rsrp[:, :n] = self._rsrp[:, :n]
        self._rec, self._rsrp, self._rec_cap = rec, rsrp, cap

    def add_vehicle(self, vehicle_id: Hashable) -> None:
        """Vehicle joins at the current subframe; it senses ``mac.listen_before_first_ms`` ms, then its first packet
        is generated at a random phase in [0, RRI) ms (from its own MAC stream) and triggers its first selection."""
        if vehicle_id in self._uid_of and self._v["active"][self._uid_of[vehicle_id]]:
            raise ConfigError("vehicle_id", vehicle_id, "an id not already active in the engine")
        rri = self.config.mac.rri_ms
        uid = len(self._ids)
        if uid >= self._cap:
            self._alloc(2 * self._cap)
        self._ids.append(vehicle_id)
        self._uid_of[vehicle_id] = uid
        rng = np.random.default_rng(vehicle_seed(self._seed, uid, SIDELINK_MAC))
        self._mac_rng.append(rng)
        first_gen = self._now + self.config.mac.listen_before_first_ms + int(rng.integers(rri))
        v = self._v
        v["active"][uid] = True
        v["next_gen"][uid] = first_gen
        v["resel_gen"][uid] = first_gen
        v["channel_key"][uid] = key_from(vehicle_seed(self._seed, uid, SIDELINK_CHANNEL))

    def remove_vehicle(self, vehicle_id: Hashable) -> None:
        """Vehicle leaves now; its queued packet is dropped, deliveries already in flight still arrive. Its SCIs
        stay in the other vehicles' sensing records unless ``mac.departed_reservations`` is `dropped` (an oracle:
        every receiver forgets them; the S-RSSI they added stays, the ring holds sums only)."""
        uid = self._uid_of.get(vehicle_id)
        if uid is None or not self._v["active"][uid]:
            raise ConfigError("vehicle_id", vehicle_id, "an id active in the engine")
        self._v["active"][uid] = False
        self._v["counter"][uid] = 0
        if self.config.mac.departed_reservations == "dropped":
            # removal happens between advance calls, so every SCI it sent is in the records by now
            mine = np.flatnonzero(self._rec[3, : self._rec_len] == uid)
            self._rsrp[:, mine] = -np.inf

    @property
    def now_subframe(self) -> int:
        return self._now

    @property
    def active_ids(self) -> tuple[Hashable, ...]:
        """Active vehicles in the column order state_fn must use."""
        return tuple(self._ids[u] for u in np.flatnonzero(self._v["active"][: len(self._ids)]))

    @property
    def ids(self) -> list[Hashable]:
        """uid -> vehicle id (every vehicle ever added)."""
        return self._ids

    @property
    def uid_of(self) -> dict[Hashable, int]:
        return self._uid_of

    # ----------------------------------------------------------------------------------------------- stepping
    def advance(self, until_subframe: int, state_fn: StateFn) -> DeliveryBatch:
        """Run subframes [now, until_subframe) and return the packets delivered to applications in that span."""
        until = int(until_subframe)
        if until < self._now:
            raise ConfigError("until_subframe", until, f"a subframe >= now ({self._now})")
        # A reservation made at g is reselected at g + counter * RRI >= g + counter_lo * RRI (>= 500 ms for every
        # Rel-14 RRI), so a block no longer than that sees at most one selection per vehicle. Under counter-expiry
        # the next trigger is the last use + 1 >= t + T1 + (counter_lo - 1) * RRI + 1 (a kept resource: t + C RRI).
        rri, mac = self.config.mac.rri_ms, self.config.mac
        if mac.reselection_trigger == "counter-expiry":
            gap_ms = (self._counter_lo - 1) * rri + mac.t1_ms + 1
        else:
            gap_ms = self._counter_lo * rri
        block_ms = min(self.config.max_block_ms, gap_ms)
        while self._now < until:
            b0 = self._now
            b1 = min(until, b0 + block_ms)
            act = np.flatnonzero(self._v["active"][: len(self._ids)])
            if act.size:
                assert int(self._v["resel_gen"][act].min()) >= b0, "a reselection was skipped"
                self._block(b0, b1, act, state_fn)
            else:
                self._clear_ring(b0, b1)
            self._now = b1
        return self._take_deliveries(until)

    def _take_deliveries(self, until: int) -> DeliveryBatch:
        """The pending deliveries due before ``until``, by delivery time (stable); pending packs are (int64 rows,
        float64 rows) matrices of kernel_block.gather_deliveries, so a step is a few array calls, not per column."""
        if not self._pending:
            return self._batch(np.zeros((6, 0), dtype=np.int64), np.zeros((4, 0)))
        if len(self._pending) == 1:
            ints, floats = self._pending[0]
        else:
            ints = np.concatenate([p[0] for p in self._pending], axis=1)
            floats = np.concatenate([p[1] for p in self._pending], axis=1)
        due = ints[4] < until
        idx = np.flatnonzero(due)
        idx = idx[np.argsort(ints[4, idx], kind="stable")]
        out = self._batch(ints[:, idx], floats[:, idx])
        rest = np.flatnonzero(~due)
        self._pending = [(ints[:, rest], floats[:, rest])] if rest.size else []
        return out

    def _batch(self, ints: np.ndarray, floats: np.ndarray) -> DeliveryBatch:
        return DeliveryBatch(
            receiver_uid=ints[0],
            sender_uid=ints[1],
            generation_ms=ints[2],
            transmission_subframe=ints[3],
            delivery_ms=ints[4],
            x_m=floats[0],
            y_m=floats[1],
            speed_mps=floats[2],
            heading_rad=floats[3],
            road=ints[5],
            uid_of=self._uid_of,
            ids=self._ids,
        )

    def _clear_ring(self, b0: int, b1: int) -> None:
        # the block's slots are one or two contiguous runs of the ring (slices: no index arrays)
        lo, hi = b0 % RING_MS, (b1 - 1) % RING_MS + 1
        for a, b in ((lo, hi),) if lo < hi else ((lo, RING_MS), (0, hi)):
            self._rssi_mw[:, a:b, :] = 0.0
            self._own_tx[:, a:b] = False

    def _block(self, b0: int, b1: int, act: np.ndarray, state_fn: StateFn) -> None:
        """Process subframes [b0, b1): the transmissions known at b0, the selections inside the block (each sees the
        exact sensing results of subframes < g, computed lazily for its own receiver) and the transmissions those
        selections add to the block; then every reception outcome of the block at once."""
        cfg = self.config
        rri = cfg.mac.rri_ms
        v = self._v
        n_act = act.size
        col_of = np.full(self._cap, -1, dtype=np.int64)
        col_of[act] = np.arange(n_act)

        # Transmissions of the block on reservations made before b0.
        has = act[(v["counter"][act] > 0) & (v["res_next_tx"][act] < b1)]
        n_k = np.minimum(v["counter"][has], (b1 - 1 - v["res_next_tx"][has]) // rri + 1)
        tx_uid = np.repeat(has, n_k)
        i_in = np.arange(tx_uid.size) - np.repeat(np.cumsum(n_k) - n_k, n_k)
        tx_s = v["res_next_tx"][tx_uid] + i_in * rri
        tx_gen = tx_s - v["latency"][tx_uid]
        # (uid, subframe, subchannel, counter, generation, packet index, generated before b0), before the update
        known = (tx_uid, tx_s, v["subchannel"][tx_uid], v["counter"][tx_uid] - i_in, tx_gen,
                 v["tx_count"][tx_uid] + i_in, tx_gen < b0)  # fmt: skip
        v["res_next_tx"][has] += n_k * rri
        v["counter"][has] -= n_k
        v["tx_count"][has] += n_k

        # Packet generations of the block.
        gens_v = act[v["next_gen"][act] < b1]
        m_k = (b1 - 1 - v["next_gen"][gens_v]) // rri + 1
        last_gen = v["next_gen"][gens_v] + (m_k - 1) * rri
        v["next_gen"][gens_v] += m_k * rri

        # States at every subframe of the block (the odometer then does not depend on how blocks are cut).
        st = state_fn(np.arange(b0, b1))
        shape = (b1 - b0, n_act)
        fields = {}
        for name in ("x_m", "y_m", "speed_mps", "heading_rad", "road"):
            if np.shape(getattr(st, name)) != shape:
                raise ValueError(f"state_fn returned {name} with shape {np.shape(getattr(st, name))}, expected {shape}")
            fields[name] = np.asarray(getattr(st, name)).astype(np.int64 if name == "road" else np.float64)
        xy = np.stack([fields["x_m"], fields["y_m"]], axis=-1)
        self._sync_shadow_cache(act)
        # Selections at generation instants inside the block, in (g, uid) order; each adds its reservation's uses
        # that fall inside the block.
        sel = act[(v["resel_gen"][act] >= b0) & (v["resel_gen"][act] < b1)]
        sel = sel[np.lexsort((sel, v["resel_gen"][sel]))]
        room = tx_uid.size + sel.size * ((b1 - b0) // rri + 1)
        blk = _Block(b0, b1, act, col_of, xy, self._odometer(act, xy), room)
        blk.append(*known)
        for uid in sel.tolist():
            self._reselect(uid, int(v["resel_gen"][uid]), blk)

        # Content of each transmitted packet (pending packets were generated before b0).
        order = self._k.canonical_order(blk.rows, blk.n, b1)
        r = {name: blk.rows[f, order] for name, f in _ROW_FIELDS.items()}
        col_tx = col_of[r["uid"]]
        by_generation = cfg.reception.content_sampled_at == "generation"
        at = (r["gen"] if by_generation else r["s"]) - b0
        pend = (r["pend"] != 0) & by_generation
        u_at = np.where(pend, 0, at)
        content = [np.where(pend, r["gen"], r["gen"] if by_generation else r["s"])]
        for name, pname in _CONTENT:
            content.append(np.where(pend, v[pname][r["uid"]], fields[name][u_at, col_tx]))
        if by_generation:
            cg = col_of[gens_v]
            v["pend_gen"][gens_v] = last_gen
            for name, pname in _CONTENT:
                v[pname][gens_v] = fields[name][last_gen - b0, cg]

        self._clear_ring(b0, b1)
        if r["uid"].size:
            self._finish(blk, order, r, content)

    def _odometer(self, act: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Cumulative distance travelled per active vehicle at each subframe of the block (for shadowing)."""
        v = self._v
        prev = np.stack([v["last_x"][act], v["last_y"][act]], axis=-1)
        prev = np.where(np.isnan(prev), xy[0], prev)
        path = np.concatenate([prev[None], xy], axis=0)
        step = link_distance_m(path[1:], path[:-1], self.config.channel)
        odo_at = v["odo_m"][act][None, :] + np.cumsum(step, axis=0)
        v["odo_m"][act] = odo_at[-1]
        v["last_x"][act] = xy[-1, :, 0]
        v["last_y"][act] = xy[-1, :, 1]
        return odo_at

    def _neighbours(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """x-neighbour lists of the block's columns for the cut-off (``use_nbr`` False: every pair is evaluated).

        The lists hold every pair within the cut-off distance at any subframe of the block: the reach is the cut-off
        plus twice the largest x movement of any vehicle since the block's first subframe, plus 1 m for rounding."""
        none = np.zeros(1, dtype=np.int64)
        if not np.isfinite(self._cut_m) or xy.shape[1] < 2:
            return none, none, False
        wrap = self.config.channel.wrap_x_m or 0.0
        moved = np.abs(xy[:, :, 0] - xy[0, :, 0])
        if wrap:
            moved = np.mod(moved, wrap)
            moved = np.minimum(moved, wrap - moved)
        reach = self._cut_m + 2.0 * float(moved.max()) + 1.0
        if wrap and 2.0 * reach >= wrap:
            return none, none, False
        ptr, idx = self._k.neighbour_lists(np.ascontiguousarray(xy[0, :, 0]), reach, float(wrap))
        return ptr, idx, True

    def _sync_shadow_cache(self, act: np.ndarray) -> None:
        """Re-index the knot cache (rows and columns = active vehicles) when the active set changed."""
        old_uids, old = self._shadow_uids, self._shadow_cache
        if old_uids.size == act.size and np.array_equal(old_uids, act):
            return
        n = act.size
        new = (np.full((n, n), -1, dtype=np.int64), np.zeros((n, n)), np.zeros((n, n)))
        pos = np.full(self._cap, -1, dtype=np.int64)
        pos[old_uids] = np.arange(old_uids.size)
        p = pos[act]
        keep = np.flatnonzero(p >= 0)
        if keep.size:
            for a, b in zip(new, old, strict=True):
                a[np.ix_(keep, keep)] = b[np.ix_(p[keep], p[keep])]
        self._shadow_uids, self._shadow_cache = act.copy(), new

    def _finish(self, blk: _Block, order: np.ndarray, r: dict, content: list) -> None:
        """All reception outcomes of the block, the sensing records and ring, observers and deliveries."""
        cfg = self.config
        sc = cfg.mac.subchannels
        act, b0 = blk.act, blk.b0
        cache_k, cache_z0, cache_z1 = self._shadow_cache
        nbr_ptr, nbr_idx, use_nbr = self._neighbours(blk.xy)
        dist, cause, rsrp, gsum_all = self._k.block_outcomes(
            blk.rows, order, b0, blk.b1, sc, blk.col_of, act, blk.xy, blk.odo_at, cache_k, cache_z0, cache_z1,
            self._shadow_key, self._v["channel_key"], self._params, self._bler_sinr_db, self._bler_log10,
            cfg.reception.sci_decoding == "sinr", self._cut_m, nbr_ptr, nbr_idx, use_nbr,
            self._reception_observer is not None,
        )  # fmt: skip
        tx_uid, tx_s, tx_ch = r["uid"], r["s"], r["ch"]
        if self._transmission_observer is not None:
            self._transmission_observer(TransmissionBatch(tx_uid, tx_s, tx_ch, r["counter"]))
        self._make_room_for_records(tx_uid.size)
        self._k.store_block(
            self._rec, self._rsrp, self._rec_len, act, tx_uid, tx_s, tx_ch, r["counter"], rsrp, gsum_all, b0,
            blk.b1 - b0, sc, self._rssi_mw, self._own_tx,
        )  # fmt: skip
        # the transmitter of each record, in store_block's (stable, by subframe) order (departed_reservations)
        self._rec[3, self._rec_len : self._rec_len + tx_uid.size] = tx_uid[np.argsort(tx_s, kind="stable")]
        self._rec_len += tx_uid.size

        if self._reception_observer is not None:
            k_idx, c_idx = np.nonzero(cause != CAUSE_SELF)
            self._reception_observer(
                ReceptionBatch(
                    tx_uid[k_idx], act[c_idx], tx_s[k_idx], tx_ch[k_idx], dist[k_idx, c_idx], cause[k_idx, c_idx]
                )
            )

        gen, cx, cy, cspeed, chead, croad = content
        self._pending.append(
            self._k.gather_deliveries(
                cause, act, tx_uid, tx_s, gen, croad, cx, cy, cspeed, chead, cfg.reception.app_lag_ms
            )
        )

    def _make_room_for_records(self, k: int) -> None:
        """Room for ``k`` more records: records older than the sensing window are dropped first, then the arrays
        grow if still half full."""
        if self._rec_len + k > self._rec_cap:
            n = self._rec_len
            start = int(np.searchsorted(self._rec[0, :n], self._now - SENSING_WINDOW_MS))
            keep = n - start
            self._rec[:, :keep] = self._rec[:, start:n]
            self._rsrp[:, :keep] = self._rsrp[:, start:n]
            self._rec_len = keep
            if self._rec_len + k > self._rec_cap // 2:
                self._alloc_records(max(2 * self._rec_cap, 4 * (self._rec_len + k)))

    def _reselect(self, uid: int, g: int, blk: _Block) -> None:
        """The selection triggered at ``g``: a packet generation (`next-packet`, and every vehicle's first one) or
        the subframe after the last use (`counter-expiry`). ``g_next`` is the first packet the old reservation did
        not carry (g itself under next-packet); each use s carries the packet generated at s - latency."""
        v, cfg = self._v, self.config.mac
        rri = cfg.rri_ms
        rng = self._mac_rng[uid]
        keep_draw = rng.random()
        counter = int(rng.integers(self._counter_lo, self._counter_hi + 1))
        by_expiry = cfg.reselection_trigger == "counter-expiry"
        expired = by_expiry and bool(v["has_reservation"][uid])
        g_next = int(v["gen_after"][uid]) if expired else g
        if v["has_reservation"][uid] and keep_draw < cfg.keep_prob:
            v["res_next_tx"][uid] = g_next + v["latency"][uid]
        else:
            cand_y, cand_x = selection_window(g, cfg)
            # Always draw the same amount so that the MAC stream of a vehicle does not depend on the scheme.
            tie = rng.random(cand_y.size)
            pick = rng.random()
            cache_k, cache_z0, cache_z1 = self._shadow_cache
            chosen, threshold, _left = self._k.select_in_block(
                uid, g, counter, self._strategy.code, cand_y, cand_x, candidates_needed(cfg, cand_y.size),
                cfg.rri_ms, cfg.rsrp_threshold_dbm, cfg.threshold_step_db, tie, pick,
                self._rec, self._rec_len, self._rsrp[uid], self._rssi_mw[uid], self._own_tx[uid],
                blk.rows, blk.n, blk.b0, cfg.subchannels, blk.col_of, blk.act, blk.xy, blk.odo_at,
                cache_k, cache_z0, cache_z1, self._shadow_key, v["channel_key"], self._params,
                self._bler_sinr_db, self._bler_log10, self.config.reception.sci_decoding == "tb", self._cut_m,
                self._mac_opts,
            )  # fmt: skip
            # the +3 dB loop's escalation, the mechanism behind a scheme's choice under load (selection_stats)
            self._selections += 1
            self._threshold_raise_db += threshold - cfg.rsrp_threshold_dbm
            self._raised += threshold > cfg.rsrp_threshold_dbm
            v["res_next_tx"][uid] = cand_y[chosen]
            # under counter-expiry the window is not tied to a packet: the latency in [1, RRI] from g_next's grid
            v["latency"][uid] = (cand_y[chosen] - g_next - 1) % rri + 1 if expired else cand_y[chosen] - g
            v["subchannel"][uid] = cand_x[chosen]
        latency = int(v["latency"][uid])
        last_use = int(v["res_next_tx"][uid]) + (counter - 1) * rri
        v["gen_after"][uid] = last_use - latency + rri
        v["resel_gen"][uid] = last_use + 1 if by_expiry else g + counter * rri
        v["counter"][uid] = counter
        if v["res_next_tx"][uid] - latency < g_next:
            # counter-expiry only: the first use comes before any new packet; it stays empty but, as in the
            # authors' MAC (the counter falls at every reserved subframe), it counts
            v["res_next_tx"][uid] += rri
            v["counter"][uid] -= 1
        v["has_reservation"][uid] = True
        # Uses of the new reservation that fall inside the block.
        first, left = int(v["res_next_tx"][uid]), int(v["counter"][uid])
        if first < blk.b1:
            n_new = min(left, (blk.b1 - 1 - first) // rri + 1)
            i_in = np.arange(n_new)
            s = first + i_in * rri
            gen = s - latency  # before b0 only under counter-expiry (a packet generated just before the block)
            blk.append(
                np.full(n_new, uid), s, np.full(n_new, v["subchannel"][uid]), left - i_in, gen,
                v["tx_count"][uid] + i_in, gen < blk.b0,
            )  # fmt: skip
            v["res_next_tx"][uid] += n_new * rri
            v["counter"][uid] -= n_new
            v["tx_count"][uid] += n_new

    # ----------------------------------------------------------------------------------------------- metrics
    def selection_stats(self) -> dict[str, float]:
        """Over every selection so far (kept resources not counted; `random` never raises): how many, the share
        whose RSRP threshold had to be raised above ``mac.rsrp_threshold_dbm`` to keep |S_B| candidates, and the
        mean raise [dB]."""
        n = self._selections
        return {
            "selections": n,
            "threshold_raised_share": self._raised / n if n else float("nan"),
            "threshold_raise_mean_db": self._threshold_raise_db / n if n else float("nan"),
        }

    def channel_busy_ratio(self, window_ms: int = 100) -> tuple[tuple[Hashable, ...], np.ndarray]:
        """CBR of each active vehicle over the last ``window_ms`` monitored subframes (S-RSSI > -94 dBm)."""
        act = np.flatnonzero(self._v["active"][: len(self._ids)])
        window = np.arange(max(self._now - window_ms, 0), self._now)
        slots = window % RING_MS
        total_dbm = 10.0 * detmath.log10(self._rssi_mw[np.ix_(act, slots)] + self._noise_mw)
        monitored = ~self._own_tx[np.ix_(act, slots)]
        busy = ((total_dbm > CBR_THRESHOLD_DBM) & monitored[..., None]).sum(axis=(1, 2))
        denom = np.maximum(monitored.sum(axis=1) * self.config.mac.subchannels, 1)
        return tuple(self._ids[u] for u in act), busy / denom


def cutoff_distance_m(config: SidelinkConfig) -> float:
    """Distance beyond which the cut-off skips a pair: where the median received power (transmit power minus path
    loss, no shadowing) falls ``channel.cutoff_margin_db`` below ``reception.power_floor_dbm``; inf without a
    cut-off (the exact engine) or when the path loss never gets there within 100 km."""
    margin = config.channel.cutoff_margin_db
    if margin is None:
        return float("inf")
    target_db = config.channel.tx_power_dbm - (config.reception.power_floor_dbm - margin)  # path loss to reach

    def loss(d: float) -> float:
        return float(path_loss_db(np.array([d]), config.channel)[0])

    lo, hi = 0.0, 100_000.0
    if loss(hi) <= target_db:
        return float("inf")
    for _ in range(80):  # path loss increases with distance: bisect to well below a millimetre
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if loss(mid) <= target_db else (lo, mid)
    return lo


_CONTENT = (
    ("x_m", "pend_x"),
    ("y_m", "pend_y"),
    ("speed_mps", "pend_speed"),
    ("heading_rad", "pend_heading"),
    ("road", "pend_road"),
)
_ROW_FIELDS = {"uid": 0, "s": 1, "ch": 2, "counter": 3, "gen": 4, "index": 5, "pend": 6}
"""Row fields of a block (kernel_block.R_*): transmitter, subframe, subchannel, counter, generation, packet index,
generated before the block."""


class _Block:
    """The transmissions of one block, an int64 matrix ``rows[field, i]`` in creation order (those known at b0, then
    each selection's new uses), and what their channel is computed from (positions and odometers at every subframe
    of the block). The kernels evaluate them in canonical (uid, subframe) order."""

    def __init__(self, b0: int, b1: int, act, col_of, xy, odo_at, room: int) -> None:
        self.b0, self.b1, self.act, self.col_of, self.xy, self.odo_at = b0, b1, act, col_of, xy, odo_at
        self.n = 0
        self.rows = np.zeros((len(_ROW_FIELDS), max(room, 1)), dtype=np.int64)

    def append(self, *fields: np.ndarray) -> None:
        k = fields[0].size
        sl = slice(self.n, self.n + k)
        for f, values in enumerate(fields):
            self.rows[f, sl] = values
        self.n += k
