"""Frozen configuration of the C-V2X Mode 4 sidelink layer.

Every field carries its unit in the name or docstring and the paper's value as default where the paper gives one
(Table "Simulation Parameters of V2X"). Range checks raise :class:`rampmerge.errors.ConfigError`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

from rampmerge.config_io import require
from rampmerge.v2x.profiles import PROFILES, expand_sidelink, switches_of

#: The built-in MAC schemes, by the name ``v2x.mac.scheme`` takes (their strategies:
#: :data:`rampmerge.v2x.mac.STRATEGIES`, a test checks that the two agree). A scheme from outside the package is
#: added by :func:`rampmerge.v2x.mac.register_scheme`; :func:`scheme_names` lists both.
SCHEMES: tuple[str, ...] = ("standard", "enhanced", "enhanced-resource", "random")
_REGISTERED_SCHEMES: list[str] = []

# Resource reservation intervals Rel-14 allows (TS 36.331 SL-RestrictResourceReservationPeriod: 20, 50, k*100 ms).
ALLOWED_RRI_MS: tuple[int, ...] = (20, 50, *tuple(range(100, 1001, 100)))

SENSING_WINDOW_MS = 1000
"""Sensing window length (TS 36.213 14.1.1.6: subframes n-1000 .. n-1)."""


def scheme_names() -> tuple[str, ...]:
    """Every name ``v2x.mac.scheme`` accepts: the built-in SCHEMES, then the registered ones in registration order."""
    return SCHEMES + tuple(_REGISTERED_SCHEMES)


def add_scheme_name(name: str) -> None:
    """Accept ``name`` as ``v2x.mac.scheme`` (called by rampmerge.v2x.mac.register_scheme with the strategy)."""
    require(name not in scheme_names(), "mac.scheme", name, "a name not already a scheme")
    _REGISTERED_SCHEMES.append(name)


def remove_scheme_name(name: str) -> None:
    """Stop accepting a registered name (rampmerge.v2x.mac.unregister_scheme)."""
    require(name in _REGISTERED_SCHEMES, "mac.scheme", name, "a registered scheme name")
    _REGISTERED_SCHEMES.remove(name)


@dataclass(frozen=True)
class MacConfig:
    """SB-SPS / ESB-SPS medium access parameters."""

    scheme: str = "standard"
    """Resource selection strategy: standard SB-SPS, the paper's ESB-SPS in its subframe reading (`enhanced`) or its
    resource reading (`enhanced-resource`), or `random` (no sensing; uniform in the selection window)."""
    rri_ms: int = 20
    """Resource reservation interval = packet generation period [ms]. Paper: 20 ms."""
    subchannels: int = 3
    """Subchannels per subframe (SC). Paper: 3."""
    t1_ms: int = 4
    """Start of the selection window after the trigger [ms]. Paper: 4 (standard: 1 <= T1 <= 4)."""
    t2_ms: int = 20
    """End of the selection window after the trigger [ms]. Paper: 20 (standard: 20 <= T2 <= 100); must not exceed
    rri_ms so that a packet is sent before the next one is generated."""
    keep_prob: float = 0.0
    """Probability of keeping the resource when the reselection counter expires (probResourceKeep). Paper: 0.0."""
    rsrp_threshold_dbm: float = -110.0
    """Initial PSSCH-RSRP exclusion threshold per resource element [dBm]."""
    threshold_step_db: float = 3.0
    """Threshold increase while too few candidates remain [dB]."""
    min_candidate_fraction: float = 0.2
    """Share of M_total that must survive exclusion and that forms S_B (standard: 0.2)."""
    reselection_trigger: Literal["next-packet", "counter-expiry"] = "next-packet"
    """When a reservation whose counter ran out is reselected. `next-packet` (TS 36.321 5.14.1.1): at the next packet
    generation g, window [g + T1, g + T2]. `counter-expiry` (the authors' ns-3 platform): in the subframe t after the
    last use (the counter reaching 0), window [t + T1, t + T2]; the packets generated afterwards go on the new
    reservation's uses, each use y + k RRI carrying the packet generated lat = ((y - g_next - 1) mod RRI) + 1 ms
    before it (g_next: the first packet the old reservation did not carry); a use with no such packet (y <= g_next)
    stays empty but counts toward the counter, as in the authors' code. See docs/v2x.md."""
    listen_before_first_ms: int = 0
    """Sensing time of a joining vehicle before its first packet [ms]: the first packet (and selection) comes at
    join + this + a random phase in [0, RRI). 0: today's uniform first pick from an empty history; 1000 fills the
    whole sensing window (the authors' ns-3 MAC waits 2000-3000 subframes before its first selection)."""
    departed_reservations: Literal["kept", "dropped"] = "kept"
    """What receivers do with the sensed SCIs of a vehicle removed from the engine. `kept` (physical, the authors'
    platform too): they stay in every sensing window, so its reservations are phantoms for up to 1 s. `dropped`: an
    oracle for measurement only: every receiver forgets them (its S-RSSI contributions stay)."""
    half_duplex_exclusion: bool = True
    """TS 36.213 step 5: exclude candidates whose uses coincide with the reservations an SCI sent in a subframe the
    vehicle transmitted in (so could not monitor) could have made. False (the authors' platform): no step 5; those
    subframes merely have no sensing entries."""
    sensing: Literal["window", "last-period"] = "window"
    """How sensed SCIs exclude candidates. `window` (TS 36.213): the 1000-subframe window, SCIs projected by Q and
    C_resel (`standard`) or by the counter they carry (`enhanced*`). `last-period` (the authors' rewritten selection):
    a candidate (y, x) is occupied only if an SCI was seen at t = y mod RRI in the last RRI subframes the MAC knows
    of (no projection, no counter), matched on (subframe, subchannel), on the subframe only for `enhanced`; its RSRP
    is the dB mean of every SCI the MAC knows of at that position in the window; an unoccupied candidate has no
    RSRP and ranks in step 8 with E = the empty value (0 mW linear, -200 dBm in dB), as the authors' code sets
    both its averages to -200. See docs/v2x.md."""
    sensing_delay_ms: int = 0
    """Subframes before a selection at g whose sensing is not yet known to the MAC [ms]: the SCIs and S-RSSI of
    [g - d, g) are invisible (both sensing readings). The authors' platform: 4 (its MAC runs 4 subframes ahead of
    the PHY, which hands an SCI over one subframe after it, so the newest SCI a selection for g sees is at g - 5)."""
    rsrp_measure: Literal["per-transmitter", "subframe-mean"] = "per-transmitter"
    """PSSCH-RSRP of a sensed SCI. `per-transmitter` (TS 36.214): its own received power per resource element.
    `subframe-mean` (the authors' platform): one linear mean per resource element over all sidelink signal received
    in its subframe, 10 log10(sum of the subframe's S-RSSI over subchannels / K) - 10 log10(12 N_RB), K the
    transmissions in that subframe; then the dB mean over the SCIs of the window at the same position (subframe mod
    RRI, subchannel). See docs/v2x.md."""
    rssi_average: Literal["linear", "db"] = "linear"
    """Step 8's E_x,y. `linear` (TS 36.213): linear mean of S-RSSI over the monitored positions y - j spacing of the
    window. `db` (the authors' platform): mean in dB of the received signal power (no noise) over every position of
    the window, a position where no SCI was sensed on the subchannel (unmonitored, hidden by the sensing delay or
    empty) counting as -200 dBm."""
    rssi_spacing: Literal["rri", "100ms"] = "rri"
    """Spacing of the past positions y - j P averaged in step 8: `rri` (P = the RRI, TS 36.213 for P_rsvp_TX < 100 ms;
    the authors' code: positions mod 20) or `100ms` (P_step = 100, the paper's text "a 100-subframe interval")."""
    sb_rounding: Literal["ceil", "floor"] = "ceil"
    """|S_B| and the survivors step 7 needs: ceil(fraction M_total) (TS 36.213: ">= 0.2 M_total") or floor (the
    authors' code: int(0.2 M_total) for both), at least 1."""
    sb_ties: Literal["random", "earliest"] = "random"
    """Order among equal E in step 8: `random` (S_A shuffled by the MAC stream) or `earliest` (the authors' stable
    sort without shuffle: candidates earlier in the selection window, subframe-major, win)."""

    def __post_init__(self) -> None:
        names = scheme_names()
        require(self.scheme in names, "mac.scheme", self.scheme, "one of " + ", ".join(names))
        require(self.rri_ms in ALLOWED_RRI_MS, "mac.rri_ms", self.rri_ms, "20, 50 or a multiple of 100 up to 1000")
        require(1 <= self.subchannels <= 20, "mac.subchannels", self.subchannels, "an integer in [1, 20]")
        require(1 <= self.t1_ms <= 4, "mac.t1_ms", self.t1_ms, "an integer in [1, 4]")
        require(
            20 <= self.t2_ms <= min(100, self.rri_ms),
            "mac.t2_ms",
            self.t2_ms,
            f"an integer in [20, min(100, rri_ms={self.rri_ms})]",
        )
        require(0.0 <= self.keep_prob <= 0.8, "mac.keep_prob", self.keep_prob, "a probability in [0, 0.8]")
        require(self.threshold_step_db > 0, "mac.threshold_step_db", self.threshold_step_db, "a positive number")
        require(
            0.0 < self.min_candidate_fraction <= 1.0,
            "mac.min_candidate_fraction",
            self.min_candidate_fraction,
            "a number in (0, 1]",
        )
        require(
            self.reselection_trigger in ("next-packet", "counter-expiry"),
            "mac.reselection_trigger",
            self.reselection_trigger,
            "'next-packet' or 'counter-expiry'",
        )
        require(
            isinstance(self.listen_before_first_ms, int)
            and not isinstance(self.listen_before_first_ms, bool)
            and 0 <= self.listen_before_first_ms <= 1000,
            "mac.listen_before_first_ms",
            self.listen_before_first_ms,
            "an integer in [0, 1000]",
        )
        require(
            self.departed_reservations in ("kept", "dropped"),
            "mac.departed_reservations",
            self.departed_reservations,
            "'kept' or 'dropped'",
        )
        require(
            isinstance(self.half_duplex_exclusion, bool),
            "mac.half_duplex_exclusion",
            self.half_duplex_exclusion,
            "true or false",
        )
        require(self.sensing in ("window", "last-period"), "mac.sensing", self.sensing, "'window' or 'last-period'")
        require(
            isinstance(self.sensing_delay_ms, int)
            and not isinstance(self.sensing_delay_ms, bool)
            and 0 <= self.sensing_delay_ms <= 20,
            "mac.sensing_delay_ms",
            self.sensing_delay_ms,
            "an integer in [0, 20]",
        )
        require(
            self.rsrp_measure in ("per-transmitter", "subframe-mean"),
            "mac.rsrp_measure",
            self.rsrp_measure,
            "'per-transmitter' or 'subframe-mean'",
        )
        require(self.rssi_average in ("linear", "db"), "mac.rssi_average", self.rssi_average, "'linear' or 'db'")
        require(self.rssi_spacing in ("rri", "100ms"), "mac.rssi_spacing", self.rssi_spacing, "'rri' or '100ms'")
        require(self.sb_rounding in ("ceil", "floor"), "mac.sb_rounding", self.sb_rounding, "'ceil' or 'floor'")
        require(self.sb_ties in ("random", "earliest"), "mac.sb_ties", self.sb_ties, "'random' or 'earliest'")


@dataclass(frozen=True)
class ChannelConfig:
    """WINNER+ B1 path loss, shadowing and noise."""

    carrier_ghz: float = 5.9
    """Carrier frequency [GHz]."""
    tx_power_dbm: float = 23.0
    """Transmit power [dBm]. Paper: 23 dBm."""
    antenna_height_m: float = 1.5
    """Antenna height of every vehicle [m]."""
    environment_height_m: float = 1.0
    """Effective environment height h_E [m]; effective antenna height is h - h_E (WINNER+ convention 1.0 m; the
    analytical Mode 4 model of Gonzalez-Martin et al. uses 0)."""
    shadowing_sigma_db: float = 3.0
    """Log-normal shadowing standard deviation [dB]; 0 disables shadowing."""
    shadowing_decorrelation_m: float = 25.0
    """Distance over which a link's shadowing decorrelates [m] (knot spacing of the correlated process)."""
    noise_psd_dbm_per_hz: float = -174.0
    """Thermal noise power spectral density [dBm/Hz]."""
    noise_figure_db: float = 9.0
    """Receiver noise figure [dB]."""
    min_distance_m: float = 3.0
    """Distances are clamped to at least this [m] (path-loss model validity)."""
    wrap_x_m: float | None = None
    """If set, x distances wrap around a ring road of this length [m] (removes edge effects on a highway)."""
    cutoff_margin_db: float | None = None
    """Spatial cut-off for large N [dB]; none (the default): the exact engine, every (transmission, receiver) pair
    evaluated. A number: a pair farther apart than the distance at which the median received power (path loss,
    no shadowing) falls this far below ``reception.power_floor_dbm`` is not evaluated: it counts as below the
    floor and adds nothing to the interference or S-RSSI of the receiver (an approximation; its error and speed-up
    are measured in docs/v2x.md). Pairs are found through x-sorted neighbour lists, so far pairs cost nothing."""

    def __post_init__(self) -> None:
        require(0.5 <= self.carrier_ghz <= 100.0, "channel.carrier_ghz", self.carrier_ghz, "a number in [0.5, 100]")
        require(-30 <= self.tx_power_dbm <= 46, "channel.tx_power_dbm", self.tx_power_dbm, "a number in [-30, 46]")
        require(
            0 <= self.environment_height_m < self.antenna_height_m <= 50,
            "channel.environment_height_m",
            self.environment_height_m,
            f"0 <= environment_height_m < antenna_height_m ({self.antenna_height_m}) <= 50",
        )
        require(0 <= self.shadowing_sigma_db <= 20, "channel.shadowing_sigma_db", self.shadowing_sigma_db, "in [0, 20]")
        require(
            self.shadowing_decorrelation_m > 0,
            "channel.shadowing_decorrelation_m",
            self.shadowing_decorrelation_m,
            "a positive number",
        )
        require(0 <= self.noise_figure_db <= 30, "channel.noise_figure_db", self.noise_figure_db, "in [0, 30]")
        require(0 < self.min_distance_m <= 100, "channel.min_distance_m", self.min_distance_m, "in (0, 100]")
        require(
            self.wrap_x_m is None or self.wrap_x_m > 0, "channel.wrap_x_m", self.wrap_x_m, "a positive length or none"
        )
        require(
            self.cutoff_margin_db is None
            or (not isinstance(self.cutoff_margin_db, bool) and 0 <= self.cutoff_margin_db <= 60),
            "channel.cutoff_margin_db",
            self.cutoff_margin_db,
            "none (exact) or a margin in [0, 60] dB",
        )


@dataclass(frozen=True)
class ReceptionConfig:
    """Decoding, sensing measurement and application delivery."""

    rbs_per_subchannel: int = 14
    """Resource blocks per subchannel [RB], SCI included (adjacent scheme). 14 = 2 SCI + 12 PSSCH RBs, which with
    190-byte packets is the rate ~0.5 MCS of the default BLER table."""
    sci_rbs: int = 2
    """Resource blocks of the SCI (PSCCH) inside the subchannel [RB]."""
    bler_table: str = "auto"
    """BLER-vs-SINR table: `auto` (by PSSCH RBs: 12 -> r05-12rb, 10 -> r07-10rb), `r05-12rb`, `r07-10rb`,
    `mcs20-8rb-awgn` (the authors' ns-3 platform: NIST AWGN BLER of MCS 20, for 10-RB subchannels = 2 SCI + 8 PSSCH
    RBs; never picked by `auto`), or a path to a CSV with columns sinr_db,bler."""
    sinr_gain_db: float = 0.0
    """Gain added to every SINR before decoding [dB]: the TB's BLER lookup, its below-the-floor (propagation) check
    and the SCI's `sinr` rule all see SINR + this (applied as a shift of the BLER table's SINR axis and of
    ``sci_sinr_threshold_db``; sensing powers are untouched). 0 = none. The authors' ns-3 platform multiplies the
    linear SINR by 4 ("average gain for SIMO"), i.e. 10 log10(4) = 6.02 dB, for PSSCH and PSCCH alike."""
    power_floor_dbm: float = -90.5
    """Received packet power below which neither SCI nor TB is decoded [dBm]."""
    sci_decoding: Literal["sinr", "tb"] = "sinr"
    """When an SCI counts as decoded for sensing: `sinr` (its own rule: SINR >= sci_sinr_threshold_db, above the power
    floor, not half-duplex) or `tb` (only when its transport block is decoded)."""
    sci_sinr_threshold_db: float = 0.0
    """SINR needed to decode an SCI under the `sinr` rule [dB] (the SCI is far more robustly coded than the TB)."""
    app_lag_ms: int = 4
    """MAC-to-application delay added to every delivery [ms]. Paper (ns-3): 4 ms."""
    content_sampled_at: Literal["generation", "transmission"] = "generation"
    """`generation`: content and timestamp are taken when the packet is generated, so the wait for the reserved
    subframe counts in its age. `transmission`: both are taken at the transmission subframe (the authors' ns-3)."""

    def __post_init__(self) -> None:
        require(
            3 <= self.rbs_per_subchannel <= 100,
            "reception.rbs_per_subchannel",
            self.rbs_per_subchannel,
            "an integer in [3, 100]",
        )
        require(
            1 <= self.sci_rbs < self.rbs_per_subchannel,
            "reception.sci_rbs",
            self.sci_rbs,
            f"an integer in [1, rbs_per_subchannel={self.rbs_per_subchannel})",
        )
        require(
            -150 <= self.power_floor_dbm <= 0, "reception.power_floor_dbm", self.power_floor_dbm, "in [-150, 0] dBm"
        )
        require(self.sci_decoding in ("sinr", "tb"), "reception.sci_decoding", self.sci_decoding, "'sinr' or 'tb'")
        require(0 <= self.app_lag_ms <= 100, "reception.app_lag_ms", self.app_lag_ms, "an integer in [0, 100]")
        require(
            self.content_sampled_at in ("generation", "transmission"),
            "reception.content_sampled_at",
            self.content_sampled_at,
            "'generation' or 'transmission'",
        )
        require(bool(self.bler_table), "reception.bler_table", self.bler_table, "a table name or CSV path")
        require(0.0 <= self.sinr_gain_db <= 20.0, "reception.sinr_gain_db", self.sinr_gain_db, "a number in [0, 20] dB")

    @property
    def pssch_rbs(self) -> int:
        """Resource blocks carrying the transport block."""
        return self.rbs_per_subchannel - self.sci_rbs


@dataclass(frozen=True)
class SidelinkConfig:
    """The whole sidelink layer: MAC, channel and reception."""

    mac: MacConfig = field(default_factory=MacConfig)
    channel: ChannelConfig = field(default_factory=ChannelConfig)
    reception: ReceptionConfig = field(default_factory=ReceptionConfig)
    max_block_ms: int = 100
    """Longest block of subframes processed at once [ms]; bounds memory only, results do not depend on it."""
    profile: str = "3gpp"
    """A named group of switches (:mod:`rampmerge.v2x.profiles`): ``3gpp`` (TS 36.213 as written, the default) or
    ``paper-platform`` (every departure of the authors' ns-3 platform). It fills in the values of its switches'
    keys where the config does not set them; explicit keys win."""
    switches: tuple[str, ...] = ()
    """Further switches by name (:data:`rampmerge.v2x.profiles.SWITCH_NAMES`), applied like a profile's."""

    @staticmethod
    def expand_mapping(data: Mapping[str, Any], path: str) -> dict[str, Any]:
        """The table with its profile's and switches' values filled in (``config_io.from_mapping`` calls this
        before building the dataclass, so the resolved config shows every value used)."""
        return expand_sidelink(data, path or "v2x")

    def __post_init__(self) -> None:
        require(self.profile in PROFILES, "profile", self.profile, "one of " + ", ".join(PROFILES))
        switches_of(self.profile, self.switches, "")
        require(len(set(self.switches)) == len(self.switches), "switches", list(self.switches), "distinct switch names")
        require(
            self.mac.t1_ms <= self.max_block_ms <= 1000,
            "max_block_ms",
            self.max_block_ms,
            f"an integer in [t1_ms={self.mac.t1_ms}, 1000]",
        )
