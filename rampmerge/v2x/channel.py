"""Propagation: WINNER+ B1 LOS path loss, spatially correlated shadowing, thermal noise, per-RE power quantities."""

from __future__ import annotations

import numpy as np

from rampmerge.v2x.config import ChannelConfig
from rampmerge.v2x.rng import hash_normal, hash_words

SPEED_OF_LIGHT_MPS = 299_792_458.0
RB_BANDWIDTH_HZ = 180e3
SUBCARRIERS_PER_RB = 12


def breakpoint_m(cfg: ChannelConfig) -> float:
    """WINNER+ B1 breakpoint d'_BP = 4 h'_tx h'_rx f_c / c with h' = h - h_E."""
    h_eff = cfg.antenna_height_m - cfg.environment_height_m
    return 4.0 * h_eff * h_eff * cfg.carrier_ghz * 1e9 / SPEED_OF_LIGHT_MPS


def path_loss_db(distance_m: np.ndarray | float, cfg: ChannelConfig) -> np.ndarray:
    """WINNER+ B1 LOS path loss with a free-space floor; distance clamped at ``cfg.min_distance_m``."""
    d = np.maximum(np.asarray(distance_m, dtype=np.float64), cfg.min_distance_m)
    fc = cfg.carrier_ghz
    h_eff = cfg.antenna_height_m - cfg.environment_height_m
    log_d = np.log10(d)
    near = 22.7 * log_d + 27.0 + 20.0 * np.log10(fc)
    far = 40.0 * log_d + 7.56 - 2.0 * 17.3 * np.log10(h_eff) + 2.7 * np.log10(fc)
    pl = np.where(d < breakpoint_m(cfg), near, far)
    free_space = 20.0 * log_d + 20.0 * np.log10(fc) + 32.45
    return np.maximum(pl, free_space)


def noise_dbm(cfg: ChannelConfig, n_rb: int) -> float:
    """Thermal noise plus noise figure over ``n_rb`` resource blocks [dBm]."""
    return cfg.noise_psd_dbm_per_hz + 10.0 * np.log10(n_rb * RB_BANDWIDTH_HZ) + cfg.noise_figure_db


def rsrp_per_re_dbm(received_dbm: np.ndarray, n_rb: int) -> np.ndarray:
    """PSSCH-RSRP: linear average power per resource element = total power / (12 N_RB)."""
    return received_dbm - 10.0 * np.log10(SUBCARRIERS_PER_RB * n_rb)


def link_distance_m(xy_a: np.ndarray, xy_b: np.ndarray, cfg: ChannelConfig) -> np.ndarray:
    """Euclidean distance between broadcast ``xy_a[..., 2]`` and ``xy_b[..., 2]``, x wrapped on a ring road."""
    dx = np.abs(xy_a[..., 0] - xy_b[..., 0])
    if cfg.wrap_x_m is not None:
        dx = np.mod(dx, cfg.wrap_x_m)
        dx = np.minimum(dx, cfg.wrap_x_m - dx)
    dy = xy_a[..., 1] - xy_b[..., 1]
    return np.hypot(dx, dy)


def shadowing_db(
    key: int, uid_a: np.ndarray, uid_b: np.ndarray, travelled_m: np.ndarray, cfg: ChannelConfig
) -> np.ndarray:
    """Spatially correlated log-normal shadowing of the link (a, b), symmetric in a and b.

    The link's shadowing is a Gaussian process over ``travelled_m`` (the sum of both ends' odometers): independent
    N(0, sigma) values at knots every decorrelation distance, joined by variance-preserving linear interpolation.
    It is a pure function of the link and how far its ends moved, so it needs no per-link state, is reciprocal, and
    gives identical draws to two MAC schemes whose vehicles move the same way (common random numbers). Correlation
    falls from 1 to 0 over one decorrelation distance (Gudmundson's exponential reaches 1/e there).
    """
    if cfg.shadowing_sigma_db == 0:
        return np.zeros(np.broadcast_shapes(np.shape(uid_a), np.shape(uid_b), np.shape(travelled_m)))
    k0, w = shadowing_knot(travelled_m, cfg)
    z0, z1 = shadowing_knot_values(key, uid_a, uid_b, k0)
    return shadowing_interpolate(z0, z1, w, cfg)


def shadowing_knot(travelled_m: np.ndarray, cfg: ChannelConfig) -> tuple[np.ndarray, np.ndarray]:
    """Knot index below ``travelled_m`` and the interpolation weight towards the next knot."""
    pos = np.asarray(travelled_m, dtype=np.float64) / cfg.shadowing_decorrelation_m
    knot = np.floor(pos)
    return knot.astype(np.int64), pos - knot


def shadowing_knot_values(
    key: int, uid_a: np.ndarray, uid_b: np.ndarray, k0: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Standard normal values of the link (a, b) at knots k0 and k0 + 1 (a pure function: cacheable)."""
    lo = np.minimum(uid_a, uid_b).astype(np.int64)
    hi = np.maximum(uid_a, uid_b).astype(np.int64)
    link = hash_words(key, (lo << 32) | hi)
    return hash_normal(link, k0), hash_normal(link, k0 + 1)


def shadowing_interpolate(z0: np.ndarray, z1: np.ndarray, w: np.ndarray, cfg: ChannelConfig) -> np.ndarray:
    """Variance-preserving linear interpolation between two knot values [dB]."""
    norm = np.sqrt((1.0 - w) ** 2 + w**2)
    return cfg.shadowing_sigma_db * ((1.0 - w) * z0 + w * z1) / norm
