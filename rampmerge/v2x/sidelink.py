"""The sidelink engine: who transmits on which resource, who receives what, and when.

Exact block processing. Every vehicle generates a packet every RRI ms at its own phase and sends it on its current
SPS reservation, so the transmissions of the coming subframes are known in advance. A reservation ends when its
counter runs out; the new one is chosen at the generation instant g that needs it and is used at >= g + T1. The
engine therefore processes whole blocks [b0, b1) with b1 <= (first reselection instant at or after b0) + T1: every
transmission of the block is known at b0, and every selection inside the block only needs sensing results of
subframes < g, which the block has already produced (selections filter their history by subframe). Results are
identical to a per-subframe loop; blocks are also cut at ``until_subframe`` and ``max_block_ms``.

Per (packet, receiver) one loss cause, in this precedence: half-duplex, below the power floor, propagation
(uniform u < BLER(SNR)), collision (u < BLER(SINR)); otherwise delivered at transmission + app lag.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable, Iterable
from dataclasses import dataclass

import numpy as np

from rampmerge.errors import ConfigError
from rampmerge.v2x.beliefs import DeliveryBatch, VehicleStates
from rampmerge.v2x.bler import resolve_bler_table
from rampmerge.v2x.channel import link_distance_m, noise_dbm, path_loss_db, rsrp_per_re_dbm, shadowing_db
from rampmerge.v2x.config import SENSING_WINDOW_MS, SidelinkConfig
from rampmerge.v2x.mac import SensedScis, SensingHistory, make_strategy, select_resource
from rampmerge.v2x.resources import reselection_counter_range
from rampmerge.v2x.rng import hash_uniform, hash_words, key_from

logger = logging.getLogger(__name__)

StateFn = Callable[[np.ndarray], VehicleStates]
"""state_fn(subframes) -> VehicleStates shaped (len(subframes), len(engine.active_ids)), columns in active_ids order."""

RING_MS = 1024  # > sensing window + T1, see _history
_PURPOSE_MAC = 0
_PURPOSE_CHANNEL = 1
_PURPOSE_SHADOWING = 2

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
        self.config = config
        self._seed = seed
        self._strategy = make_strategy(config.mac.scheme)
        self._bler = resolve_bler_table(config.reception.bler_table, config.reception.pssch_rbs)
        self._noise_dbm = noise_dbm(config.channel, config.reception.rbs_per_subchannel)
        self._noise_mw = 10.0 ** (self._noise_dbm / 10.0)
        self._shadow_key = key_from(np.random.SeedSequence(seed.entropy, spawn_key=(*seed.spawn_key, 1 << 30)))
        self._counter_lo, self._counter_hi = reselection_counter_range(config.mac.rri_ms)
        self._now = int(start_subframe)
        self._reception_observer = reception_observer
        self._transmission_observer = transmission_observer
        self._ids: list[Hashable] = []
        self._uid_of: dict[Hashable, int] = {}
        self._mac_rng: list[np.random.Generator] = []
        self._cap = 0
        self._alloc(16)
        self._rec_len = 0
        self._rec_cap = 0
        self._alloc_records(1024)
        self._pending: list[DeliveryBatch] = []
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
        n = self._rec_len
        rec = {k: np.zeros(cap, dtype=np.int64) for k in ("subframe", "subchannel", "uid", "rri", "counter")}
        rsrp = np.full((self._cap, cap), -np.inf, dtype=np.float32)
        if self._rec_cap:
            for k in rec:
                rec[k][:n] = self._rec[k][:n]
            rsrp[:, :n] = self._rsrp[:, :n]
        self._rec, self._rsrp, self._rec_cap = rec, rsrp, cap

    def add_vehicle(self, vehicle_id: Hashable, first_generation_offset_ms: int | None = None) -> None:
        """Vehicle joins at the current subframe; its first packet is generated ``offset`` ms later (random phase
        in [0, RRI) from its own MAC stream when None) and triggers its first selection."""
        if vehicle_id in self._uid_of and self._v["active"][self._uid_of[vehicle_id]]:
            raise ConfigError("vehicle_id", vehicle_id, "an id not already active in the engine")
        rri = self.config.mac.rri_ms
        uid = len(self._ids)
        if uid >= self._cap:
            self._alloc(2 * self._cap)
        self._ids.append(vehicle_id)
        self._uid_of[vehicle_id] = uid
        sk = self._seed.spawn_key
        rng = np.random.default_rng(np.random.SeedSequence(self._seed.entropy, spawn_key=(*sk, uid, _PURPOSE_MAC)))
        self._mac_rng.append(rng)
        phase = int(rng.integers(rri)) if first_generation_offset_ms is None else int(first_generation_offset_ms)
        if not 0 <= phase < 10 * rri:
            raise ConfigError("first_generation_offset_ms", phase, f"an integer in [0, {10 * rri})")
        v = self._v
        v["active"][uid] = True
        v["next_gen"][uid] = self._now + phase
        v["resel_gen"][uid] = self._now + phase
        v["channel_key"][uid] = key_from(
            np.random.SeedSequence(self._seed.entropy, spawn_key=(*sk, uid, _PURPOSE_CHANNEL))
        )

    def remove_vehicle(self, vehicle_id: Hashable) -> None:
        """Vehicle leaves now; its queued packet is dropped, deliveries already in flight still arrive."""
        uid = self._uid_of.get(vehicle_id)
        if uid is None or not self._v["active"][uid]:
            raise ConfigError("vehicle_id", vehicle_id, "an id active in the engine")
        self._v["active"][uid] = False
        self._v["counter"][uid] = 0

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
        t1, max_block = self.config.mac.t1_ms, self.config.max_block_ms
        while self._now < until:
            b0 = self._now
            act = np.flatnonzero(self._v["active"][: len(self._ids)])
            b1 = min(until, b0 + max_block)
            if act.size:
                first_sel = int(self._v["resel_gen"][act].min())
                assert first_sel >= b0, "a reselection was skipped"
                b1 = min(b1, first_sel + t1)
                self._block(b0, b1, act, state_fn)
            self._now = b1
        return self._take_deliveries(until)

    def _take_deliveries(self, until: int) -> DeliveryBatch:
        allb = DeliveryBatch.concat(self._pending) if self._pending else _empty_batch(self._uid_of, self._ids)
        due = allb.delivery_ms < until
        order = np.argsort(allb.delivery_ms[due], kind="stable")

        def pick(mask: np.ndarray, idx: np.ndarray | None) -> DeliveryBatch:
            cols = {c: getattr(allb, c)[mask] for c in _BATCH_COLS}
            if idx is not None:
                cols = {c: a[idx] for c, a in cols.items()}
            return DeliveryBatch(**cols, uid_of=self._uid_of, ids=self._ids)

        out = pick(due, order)
        rest = pick(~due, None)
        self._pending = [rest] if len(rest) else []
        return out

    def _block(self, b0: int, b1: int, act: np.ndarray, state_fn: StateFn) -> None:
        cfg = self.config
        rri, _sc = cfg.mac.rri_ms, cfg.mac.subchannels
        v = self._v
        n_act = act.size
        col_of = np.full(self._cap, -1, dtype=np.int64)
        col_of[act] = np.arange(n_act)

        # Transmissions of the block (all on reservations made before b0).
        has = act[(v["counter"][act] > 0) & (v["res_next_tx"][act] < b1)]
        n_k = np.minimum(v["counter"][has], (b1 - 1 - v["res_next_tx"][has]) // rri + 1)
        tx_uid = np.repeat(has, n_k)
        i_in = np.arange(tx_uid.size) - np.repeat(np.cumsum(n_k) - n_k, n_k)
        tx_s = v["res_next_tx"][tx_uid] + i_in * rri
        tx_ch = v["subchannel"][tx_uid]
        tx_counter = v["counter"][tx_uid] - i_in
        tx_gen = tx_s - v["latency"][tx_uid]
        tx_index = v["tx_count"][tx_uid] + i_in
        v["res_next_tx"][has] += n_k * rri
        v["counter"][has] -= n_k
        v["tx_count"][has] += n_k

        # Packet generations of the block.
        gens_v = act[v["next_gen"][act] < b1]
        m_k = (b1 - 1 - v["next_gen"][gens_v]) // rri + 1
        last_gen = v["next_gen"][gens_v] + (m_k - 1) * rri
        v["next_gen"][gens_v] += m_k * rri

        by_generation = cfg.reception.content_sampled_at == "generation"
        wanted = [tx_s, np.array([b0])]
        if by_generation:
            wanted += [last_gen, tx_gen[tx_gen >= b0]]
        sample_sf = np.unique(np.concatenate(wanted))
        st = state_fn(sample_sf)
        shape = (sample_sf.size, n_act)
        for name in ("x_m", "y_m", "speed_mps", "heading_rad", "road"):
            if np.shape(getattr(st, name)) != shape:
                raise ValueError(f"state_fn returned {name} with shape {np.shape(getattr(st, name))}, expected {shape}")
        xy = np.stack([np.asarray(st.x_m, float), np.asarray(st.y_m, float)], axis=-1)
        odo_at = self._odometer(act, xy)

        # Content of each transmitted packet.
        col_tx = col_of[tx_uid]
        u_tx = np.searchsorted(sample_sf, tx_s)
        if by_generation:
            fresh = tx_gen >= b0
            u_gen = np.searchsorted(sample_sf, np.where(fresh, tx_gen, b0))
            if np.any(fresh & (sample_sf[np.minimum(u_gen, sample_sf.size - 1)] != tx_gen)):
                # A generation inside the block whose packet is also sent in the block but not the last one: sample it.
                raise AssertionError("generation sample missing")

            def content(field_now: np.ndarray, pend: np.ndarray) -> np.ndarray:
                return np.where(fresh, field_now[u_gen, col_tx] if col_tx.size else field_now[:0, 0], pend[tx_uid])

            c_x = content(np.asarray(st.x_m, float), v["pend_x"])
            c_y = content(np.asarray(st.y_m, float), v["pend_y"])
            c_speed = content(np.asarray(st.speed_mps, float), v["pend_speed"])
            c_heading = content(np.asarray(st.heading_rad, float), v["pend_heading"])
            c_road = content(np.asarray(st.road).astype(np.int64), v["pend_road"])
            c_gen = tx_gen
            u_last = np.searchsorted(sample_sf, last_gen)
            cg = col_of[gens_v]
            v["pend_gen"][gens_v] = last_gen
            v["pend_x"][gens_v] = np.asarray(st.x_m, float)[u_last, cg]
            v["pend_y"][gens_v] = np.asarray(st.y_m, float)[u_last, cg]
            v["pend_speed"][gens_v] = np.asarray(st.speed_mps, float)[u_last, cg]
            v["pend_heading"][gens_v] = np.asarray(st.heading_rad, float)[u_last, cg]
            v["pend_road"][gens_v] = np.asarray(st.road).astype(np.int64)[u_last, cg]
        else:
            c_x = np.asarray(st.x_m, float)[u_tx, col_tx]
            c_y = np.asarray(st.y_m, float)[u_tx, col_tx]
            c_speed = np.asarray(st.speed_mps, float)[u_tx, col_tx]
            c_heading = np.asarray(st.heading_rad, float)[u_tx, col_tx]
            c_road = np.asarray(st.road).astype(np.int64)[u_tx, col_tx]
            c_gen = tx_s

        # Sensing ring: forget what was stored for the subframes this block overwrites.
        slots = np.arange(b0, b1) % RING_MS
        self._rssi_mw[:, slots, :] = 0.0
        self._own_tx[:, slots] = False

        if tx_uid.size:
            if self._transmission_observer is not None:
                self._transmission_observer(TransmissionBatch(tx_uid, tx_s, tx_ch, tx_counter))
            self._receive(
                b0,
                act,
                col_of,
                tx_uid,
                tx_s,
                tx_ch,
                tx_counter,
                tx_index,
                xy,
                u_tx,
                odo_at,
                (c_gen, c_x, c_y, c_speed, c_heading, c_road),
            )

        # Selections at generation instants inside the block (take effect at >= g + T1 >= b1).
        sel = act[(v["resel_gen"][act] >= b0) & (v["resel_gen"][act] < b1)]
        sel = sel[np.lexsort((sel, v["resel_gen"][sel]))]
        for uid in sel:
            self._reselect(int(uid), int(v["resel_gen"][uid]))

    def _odometer(self, act: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Cumulative distance travelled per active vehicle at each sampled subframe (for shadowing)."""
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

    def _receive(self, b0, act, col_of, tx_uid, tx_s, tx_ch, tx_counter, tx_index, xy, u_tx, odo_at, content):
        cfg = self.config
        ch_cfg, rx_cfg = cfg.channel, cfg.reception
        sc = cfg.mac.subchannels
        n_act = act.size
        col_tx = col_of[tx_uid]
        tx_xy = xy[u_tx, col_tx]
        rx_xy = xy[u_tx]
        dist = link_distance_m(tx_xy[:, None, :], rx_xy, ch_cfg)
        travelled = odo_at[u_tx, col_tx][:, None] + odo_at[u_tx]
        shadow = shadowing_db(self._shadow_key, tx_uid[:, None], act[None, :], travelled, ch_cfg)
        prx_dbm = ch_cfg.tx_power_dbm - path_loss_db(dist, ch_cfg) - shadow
        is_self = act[None, :] == tx_uid[:, None]
        p_mw = np.where(is_self, 0.0, 10.0 ** (prx_dbm / 10.0))

        # Interference: all other transmitters on the same (subframe, subchannel).
        res_key = (tx_s - b0) * sc + tx_ch
        ukey, inv = np.unique(res_key, return_inverse=True)
        gsum = np.zeros((ukey.size, n_act))
        np.add.at(gsum, inv, p_mw)
        interference = np.maximum(gsum[inv] - p_mw, 0.0)
        # Half-duplex: receivers that transmit in the same subframe (any subchannel).
        usf, inv_s = np.unique(tx_s, return_inverse=True)
        busy = np.zeros((usf.size, n_act), dtype=bool)
        busy[inv_s, col_tx] = True
        hd = busy[inv_s]

        snr_db = prx_dbm - self._noise_dbm
        sinr_db = 10.0 * np.log10(np.maximum(p_mw, 1e-300) / (self._noise_mw + interference))
        per_packet = hash_words(self._v["channel_key"][tx_uid], tx_index)
        u = hash_uniform(per_packet[:, None], act[None, :])
        below = prx_dbm < rx_cfg.power_floor_dbm
        cause = np.full(p_mw.shape, CAUSE_DELIVERED, dtype=np.int8)
        cause[u < self._bler.at(sinr_db)] = CAUSE_COLLISION
        cause[u < self._bler.at(snr_db)] = CAUSE_PROPAGATION
        cause[below] = CAUSE_BELOW_FLOOR
        cause[hd] = CAUSE_HALF_DUPLEX
        cause[is_self] = -1

        if rx_cfg.sci_decoding == "sinr":
            sci_ok = ~hd & ~below & (sinr_db >= rx_cfg.sci_sinr_threshold_db) & ~is_self
        else:
            sci_ok = cause == CAUSE_DELIVERED
        rsrp = np.where(sci_ok, rsrp_per_re_dbm(prx_dbm, rx_cfg.rbs_per_subchannel), -np.inf)
        self._append_records(b0, act, tx_uid, tx_s, tx_ch, tx_counter, rsrp)

        flat = self._rssi_mw.reshape(self._cap, RING_MS * sc)
        uflat = ((b0 + ukey // sc) % RING_MS) * sc + ukey % sc
        flat[np.ix_(act, uflat)] += gsum.T
        self._own_tx[tx_uid, tx_s % RING_MS] = True

        if self._reception_observer is not None:
            k_idx, c_idx = np.nonzero(~is_self)
            self._reception_observer(
                ReceptionBatch(
                    tx_uid[k_idx], act[c_idx], tx_s[k_idx], tx_ch[k_idx], dist[k_idx, c_idx], cause[k_idx, c_idx]
                )
            )

        k_ok, c_ok = np.nonzero(cause == CAUSE_DELIVERED)
        gen, cx, cy, cspeed, chead, croad = content
        self._pending.append(
            DeliveryBatch(
                receiver_uid=act[c_ok],
                sender_uid=tx_uid[k_ok],
                generation_ms=gen[k_ok],
                transmission_subframe=tx_s[k_ok],
                delivery_ms=tx_s[k_ok] + rx_cfg.app_lag_ms,
                x_m=cx[k_ok],
                y_m=cy[k_ok],
                speed_mps=cspeed[k_ok],
                heading_rad=chead[k_ok],
                road=croad[k_ok],
                uid_of=self._uid_of,
                ids=self._ids,
            )
        )

    def _append_records(self, b0, act, tx_uid, tx_s, tx_ch, tx_counter, rsrp) -> None:
        k = tx_uid.size
        if self._rec_len + k > self._rec_cap:
            keep = np.flatnonzero(self._rec["subframe"][: self._rec_len] >= b0 - SENSING_WINDOW_MS - RING_MS // 8)
            for name in self._rec:
                self._rec[name][: keep.size] = self._rec[name][keep]
            self._rsrp[:, : keep.size] = self._rsrp[:, keep]
            self._rsrp[:, keep.size : self._rec_len] = -np.inf
            self._rec_len = keep.size
            if self._rec_len + k > self._rec_cap:
                self._alloc_records(max(2 * self._rec_cap, self._rec_len + k))
        sl = slice(self._rec_len, self._rec_len + k)
        self._rec["subframe"][sl] = tx_s
        self._rec["subchannel"][sl] = tx_ch
        self._rec["uid"][sl] = tx_uid
        self._rec["rri"][sl] = self.config.mac.rri_ms
        self._rec["counter"][sl] = tx_counter
        block = np.full((self._cap, k), -np.inf, dtype=np.float32)
        block[act] = rsrp.T
        self._rsrp[:, sl] = block
        self._rec_len += k

    def _history(self, uid: int, g: int) -> SensingHistory:
        n = self._rec_len
        sub = self._rec["subframe"][:n]
        row = self._rsrp[uid, :n]
        m = (row > -np.inf) & (sub >= g - SENSING_WINDOW_MS) & (sub < g)
        scis = SensedScis(
            sub[m],
            self._rec["subchannel"][:n][m],
            self._rec["rri"][:n][m],
            self._rec["counter"][:n][m],
            row[m].astype(np.float64),
        )
        window = np.arange(g - SENSING_WINDOW_MS, g)
        slots = window % RING_MS
        own = window[self._own_tx[uid, slots] & (window >= 0)]
        return SensingHistory(scis, own, self._rssi_mw[uid, slots, :])

    def _reselect(self, uid: int, g: int) -> None:
        v, cfg = self._v, self.config.mac
        rng = self._mac_rng[uid]
        keep_draw = rng.random()
        counter = int(rng.integers(self._counter_lo, self._counter_hi + 1))
        if v["has_reservation"][uid] and keep_draw < cfg.keep_prob:
            v["res_next_tx"][uid] = g + v["latency"][uid]
        else:
            sel = select_resource(g, counter, self._strategy, cfg, self._history(uid, g), rng)
            v["res_next_tx"][uid] = sel.subframe
            v["latency"][uid] = sel.subframe - g
            v["subchannel"][uid] = sel.subchannel
        v["counter"][uid] = counter
        v["resel_gen"][uid] = g + counter * cfg.rri_ms
        v["has_reservation"][uid] = True

    # ----------------------------------------------------------------------------------------------- metrics
    def channel_busy_ratio(self, window_ms: int = 100) -> tuple[tuple[Hashable, ...], np.ndarray]:
        """CBR of each active vehicle over the last ``window_ms`` monitored subframes (S-RSSI > -94 dBm)."""
        act = np.flatnonzero(self._v["active"][: len(self._ids)])
        window = np.arange(max(self._now - window_ms, 0), self._now)
        slots = window % RING_MS
        total_dbm = 10.0 * np.log10(self._rssi_mw[np.ix_(act, slots)] + self._noise_mw)
        monitored = ~self._own_tx[np.ix_(act, slots)]
        busy = ((total_dbm > CBR_THRESHOLD_DBM) & monitored[..., None]).sum(axis=(1, 2))
        denom = np.maximum(monitored.sum(axis=1) * self.config.mac.subchannels, 1)
        return tuple(self._ids[u] for u in act), busy / denom


_BATCH_COLS = (
    "receiver_uid",
    "sender_uid",
    "generation_ms",
    "transmission_subframe",
    "delivery_ms",
    "x_m",
    "y_m",
    "speed_mps",
    "heading_rad",
    "road",
)


def _empty_batch(uid_of, ids) -> DeliveryBatch:
    zi, zf = np.zeros(0, dtype=np.int64), np.zeros(0)
    return DeliveryBatch(zi, zi, zi, zi, zi, zf, zf, zf, zf, zi, uid_of=uid_of, ids=ids)
