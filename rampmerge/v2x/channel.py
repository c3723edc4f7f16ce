"""Propagation: WINNER+ B1 LOS path loss, spatially correlated shadowing, thermal noise, per-RE power quantities."""

from __future__ import annotations

import numpy as np

from rampmerge import detmath
from rampmerge.detmath import scalar
from rampmerge.v2x.config import ChannelConfig, ReceptionConfig

SPEED_OF_LIGHT_MPS = 299_792_458.0
RB_BANDWIDTH_HZ = 180e3
SUBCARRIERS_PER_RB = 12


def breakpoint_m(cfg: ChannelConfig) -> float:
    """WINNER+ B1 breakpoint d'_BP = 4 h'_tx h'_rx f_c / c with h' = h - h_E."""
    h_eff = cfg.antenna_height_m - cfg.environment_height_m
    return 4.0 * h_eff * h_eff * cfg.carrier_ghz * 1e9 / SPEED_OF_LIGHT_MPS


def channel_params(channel: ChannelConfig, reception: ReceptionConfig | None, noise_dbm: float) -> np.ndarray:
    """The constants of :mod:`rampmerge.v2x.channel_kernels` as one float64 vector (indices ``channel_kernels.P_*``),
    computed with :mod:`rampmerge.detmath` (the same bits on every CPU)."""
    from rampmerge.v2x import channel_kernels as k

    fc = channel.carrier_ghz
    h_eff = channel.antenna_height_m - channel.environment_height_m
    p = np.zeros(k.N_PARAMS)
    p[k.P_TX_POWER_DBM] = channel.tx_power_dbm
    p[k.P_MIN_DISTANCE_M] = channel.min_distance_m
    p[k.P_BREAKPOINT_M] = breakpoint_m(channel)
    p[k.P_NEAR_FC_DB] = 20.0 * scalar.log10(fc)
    p[k.P_FAR_H_DB] = 2.0 * 17.3 * scalar.log10(h_eff)
    p[k.P_FAR_FC_DB] = 2.7 * scalar.log10(fc)
    p[k.P_WRAP_X_M] = 0.0 if channel.wrap_x_m is None else channel.wrap_x_m
    p[k.P_SIGMA_DB] = channel.shadowing_sigma_db
    p[k.P_DECORRELATION_M] = channel.shadowing_decorrelation_m
    p[k.P_NOISE_DBM] = noise_dbm
    p[k.P_NOISE_MW] = scalar.exp10(noise_dbm / 10.0)
    if reception is not None:
        p[k.P_RSRP_OFFSET_DB] = 10.0 * scalar.log10(12.0 * reception.rbs_per_subchannel)
        p[k.P_FLOOR_DBM] = reception.power_floor_dbm
        p[k.P_SCI_SINR_DB] = reception.sci_sinr_threshold_db
    return p


def path_loss_db(distance_m: np.ndarray | float, cfg: ChannelConfig) -> np.ndarray:
    """WINNER+ B1 LOS path loss with a free-space floor; distance clamped at ``cfg.min_distance_m``.

    The formula is :func:`rampmerge.v2x.channel_kernels.path_loss_db` (the one the engine runs), here on arrays."""
    from rampmerge.v2x import channel_kernels

    d = np.asarray(distance_m, dtype=np.float64)
    p = channel_params(cfg, None, 0.0)
    return channel_kernels.path_loss_db_many(np.ascontiguousarray(d.ravel()), p).reshape(d.shape)


def noise_dbm(cfg: ChannelConfig, n_rb: int) -> float:
    """Thermal noise plus noise figure over ``n_rb`` resource blocks [dBm]."""
    return cfg.noise_psd_dbm_per_hz + 10.0 * scalar.log10(float(n_rb * RB_BANDWIDTH_HZ)) + cfg.noise_figure_db


def rsrp_per_re_dbm(received_dbm: np.ndarray, n_rb: int) -> np.ndarray:
    """PSSCH-RSRP: linear average power per resource element = total power / (12 N_RB)."""
    return received_dbm - 10.0 * scalar.log10(float(SUBCARRIERS_PER_RB * n_rb))


def link_distance_m(xy_a: np.ndarray, xy_b: np.ndarray, cfg: ChannelConfig) -> np.ndarray:
    """Euclidean distance between broadcast ``xy_a[..., 2]`` and ``xy_b[..., 2]``, x wrapped on a ring road."""
    dx = np.abs(xy_a[..., 0] - xy_b[..., 0])
    if cfg.wrap_x_m is not None:
        dx = np.mod(dx, cfg.wrap_x_m)
        dx = np.minimum(dx, cfg.wrap_x_m - dx)
    dy = xy_a[..., 1] - xy_b[..., 1]
    return detmath.hypot(dx, dy)


def shadowing_db(
    key: int, uid_a: np.ndarray, uid_b: np.ndarray, travelled_m: np.ndarray, cfg: ChannelConfig
) -> np.ndarray:
    """Spatially correlated log-normal shadowing of the link (a, b), symmetric in a and b.

    The link's shadowing is a Gaussian process over ``travelled_m`` (the sum of both ends' odometers): independent
    N(0, sigma) values at knots every decorrelation distance, joined by variance-preserving linear interpolation.
    It is a pure function of the link and how far its ends moved, so it needs no per-link state, is reciprocal, and
    gives identical draws to two MAC schemes whose vehicles move the same way (common random numbers). Correlation
    falls from 1 to 0 over one decorrelation distance (Gudmundson's exponential reaches 1/e there). The formula is
    the engine's (:mod:`rampmerge.v2x.channel_kernels`), here on arrays.
    """
    shape = np.broadcast_shapes(np.shape(uid_a), np.shape(uid_b), np.shape(travelled_m))
    if cfg.shadowing_sigma_db == 0:
        return np.zeros(shape)
    from rampmerge.v2x import channel_kernels

    a, b, t = (np.ascontiguousarray(np.broadcast_to(x, shape).ravel()) for x in (uid_a, uid_b, travelled_m))
    p = channel_params(cfg, None, 0.0)
    out = channel_kernels.shadowing_db_many(
        np.uint64(key), a.astype(np.int64), b.astype(np.int64), t.astype(np.float64), p
    )
    return out.reshape(shape)


def reindex_knot_cache(
    old_uids: np.ndarray, old: tuple[np.ndarray, np.ndarray, np.ndarray], act: np.ndarray, cap: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The shadowing knot cache (knot, z0, z1 per (transmitter, receiver) column; rows and columns = the vehicles
    ``old_uids``) re-indexed to the active set ``act``: pairs present in both keep their entries, new pairs start
    empty (knot -1). ``cap``: one more than the largest uid. The cache never changes a result (the values are a pure
    function of the link and the knot); it saves recomputing the knot normals."""
    n = act.size
    new = (np.full((n, n), -1, dtype=np.int64), np.zeros((n, n)), np.zeros((n, n)))
    pos = np.full(cap, -1, dtype=np.int64)
    pos[old_uids] = np.arange(old_uids.size)
    p = pos[act]
    keep = np.flatnonzero(p >= 0)
    if keep.size:
        for a, b in zip(new, old, strict=True):
            a[np.ix_(keep, keep)] = b[np.ix_(p[keep], p[keep])]
    return new
