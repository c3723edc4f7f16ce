"""Named groups of sidelink and metric switches: the authors' simulation platform as a profile.

The default configuration is 3GPP-exact (TS 36.213 14.1.1.6 as written). The paper's results come from a modified
ns-3 C-V2X Mode 4 module whose selection, measurement, reception and AoI bookkeeping depart from the standard in
ways that change the SB-SPS vs ESB-SPS comparison. Each departure is a switch of its own config field(s), documented
where the field is defined (docs/v2x.md "The authors' platform"); this module is the one list that groups them:

* :data:`SWITCHES` names each departure and the config values that reproduce it, as dotted keys of the
  ``v2x-merge`` run (``v2x.*`` for the sidelink, the rest for the scripted scenario and the AOR/PEOR metrics);
* ``v2x.profile = "paper-platform"`` applies every switch, ``v2x.switches = [...]`` applies the named ones
  (one at a time, or all but one, for the per-switch study of ``make fig-platform``);
* explicit keys always win over a profile's or a switch's values, so a profile with one switch undone is the
  profile plus that key at its default.

Expansion happens on the config *mapping*, before the dataclasses are built (:func:`expand_sidelink` for any
``[v2x]`` table, :func:`expand_run` for a ``v2x-merge`` run), so the resolved config shows every value it used.
The coupled SUMO loop has no scripted scenario: there a profile applies its sidelink switches only, and naming a
scenario or metric switch in ``v2x.switches`` is refused (:func:`study_switches`).
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from rampmerge.errors import ConfigError

PROFILES: tuple[str, ...] = ("3gpp", "paper-platform")
"""``v2x.profile`` values: ``3gpp`` (the default, no switch) and ``paper-platform`` (every switch below)."""


@dataclass(frozen=True)
class Switch:
    """One departure of the authors' platform from the default."""

    name: str
    what: str
    """What the authors' platform does (one line, for tables and plots)."""
    values: tuple[tuple[str, Any], ...]
    """Dotted keys of the ``v2x-merge`` run and the values that reproduce it."""

    @property
    def sidelink_only(self) -> bool:
        return all(key.startswith("v2x.") for key, _ in self.values)


SWITCHES: tuple[Switch, ...] = (
    Switch(
        "no-step-5",
        "no half-duplex exclusion (TS 36.213 step 5) in the selection",
        (("v2x.mac.half_duplex_exclusion", False),),
    ),
    Switch(
        "last-period-sensing",
        "a candidate is occupied only if an SCI was seen at its position mod RRI in the last RRI subframes",
        (("v2x.mac.sensing", "last-period"),),
    ),
    Switch(
        "sensing-delay",
        "sensing reaches the MAC late: the SCIs and S-RSSI of the last 4 subframes before a selection are unseen",
        (("v2x.mac.sensing_delay_ms", 4),),
    ),
    Switch(
        "subframe-rsrp",
        "PSSCH-RSRP = linear mean of all sidelink signal in the subframe, averaged in dB",
        (("v2x.mac.rsrp_measure", "subframe-mean"),),
    ),
    Switch(
        "db-rssi",
        "step 8 averages S-RSSI (signal only) in dB, unsensed positions at -200 dBm",
        (("v2x.mac.rssi_average", "db"),),
    ),
    Switch(
        "earliest-sb",
        "S_B = the first floor(0.2 M) candidates of a stable sort, no shuffle (earliest win ties)",
        (("v2x.mac.sb_rounding", "floor"), ("v2x.mac.sb_ties", "earliest")),
    ),
    Switch(
        "counter-expiry",
        "reselection in the subframe after the counter reaches 0, not at the next packet",
        (("v2x.mac.reselection_trigger", "counter-expiry"),),
    ),
    Switch(
        "listen-first",
        "a vehicle senses for a whole window (1 s) before its first selection (the authors' MAC: 2-3 s)",
        (("v2x.mac.listen_before_first_ms", 1000),),
    ),
    Switch(
        "sinr-x4",
        "SINR multiplied by 4 (+6.02 dB) before decoding, PSSCH and PSCCH",
        (("v2x.reception.sinr_gain_db", 6.0206),),
    ),
    Switch(
        "mcs20",
        "AWGN BLER of MCS 20 on subchannels of 10 RBs (2 SCI + 8 PSSCH)",
        (
            ("v2x.reception.rbs_per_subchannel", 10),
            ("v2x.reception.sci_rbs", 2),
            ("v2x.reception.bler_table", "mcs20-8rb-awgn"),
        ),
    ),
    Switch(
        "no-shadowing",
        "no shadowing or fading; antennas at 10 m (effectively line of sight)",
        (("v2x.channel.shadowing_sigma_db", 0.0), ("v2x.channel.antenna_height_m", 10.0)),
    ),
    Switch(
        "mac-timestamp",
        "packet content and timestamp taken at the MAC's reserved subframe",
        (("v2x.reception.content_sampled_at", "transmission"),),
    ),
    Switch(
        "inclusive-thresholds",
        "AOR/PEOR count AoI >= th and error >= e_th",
        (("threshold_inclusive", True),),
    ),
    Switch(
        "truth-neighbours",
        "each observer's two same-road neighbours refreshed with ground truth at every control instant",
        (("truth_neighbours", 2),),
    ),
    Switch(
        "authors-interferers",
        "interferers in x [-575, -175] m, y [-55, 5] m, random direction at 1-2 m/s with 2 s pauses",
        (
            ("scenario.interferer_box_m", (-575.0, -175.0, -55.0, 5.0)),
            ("scenario.interferer_speed_min_mps", 1.0),
            ("scenario.interferer_speed_max_mps", 2.0),
            ("scenario.interferer_pause_s", 2.0),
        ),
    ),
    Switch(
        "authors-traffic",
        "6 or 7 vehicles per road in a column (all transmitting), standing for the first 5 s",
        (("scenario.vehicles_per_road", (6, 7)), ("scenario.lead_in_m", 250.0), ("warmup_s", 5.0)),
    ),
)

SWITCH_NAMES: tuple[str, ...] = tuple(s.name for s in SWITCHES)
_BY_NAME = {s.name: s for s in SWITCHES}


def switches_of(profile: str, named: tuple[str, ...] | list[str], field: str = "v2x") -> tuple[Switch, ...]:
    """The switches a profile and an explicit list select (profile's first, in catalogue order, no duplicates)."""
    prefix = f"{field}." if field else ""
    if profile not in PROFILES:
        raise ConfigError(f"{prefix}profile", profile, "one of " + ", ".join(PROFILES))
    if not isinstance(named, (list, tuple)) or not all(isinstance(n, str) for n in named):
        raise ConfigError(f"{prefix}switches", named, "a list of switch names")
    for n in named:
        if n not in _BY_NAME:
            raise ConfigError(f"{prefix}switches", n, "one of " + ", ".join(SWITCH_NAMES))
    chosen = set(SWITCH_NAMES) if profile == "paper-platform" else set()
    chosen.update(named)
    return tuple(s for s in SWITCHES if s.name in chosen)


def _set_default(table: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``dotted`` in the nested ``table`` unless it is already there (explicit keys win)."""
    *parents, leaf = dotted.split(".")
    node = table
    for part in parents:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):  # a scalar where a table belongs: leave it for the type check to refuse
            return
        node = child
    node.setdefault(leaf, list(value) if isinstance(value, tuple) else value)


def _selection(v2x: Any, field: str) -> tuple[Switch, ...]:
    if not isinstance(v2x, Mapping):
        return ()
    return switches_of(v2x.get("profile", "3gpp"), v2x.get("switches", []), field)


def expand_sidelink(v2x: Mapping[str, Any], field: str = "v2x") -> dict[str, Any]:
    """A ``[v2x]`` table with its profile's and switches' sidelink values filled in (a copy).

    Scenario and metric switches do not touch the sidelink table: the ``v2x-merge`` study applies them
    (:func:`expand_run`); a config without that study refuses them by name (:func:`study_switches`)."""
    out = copy.deepcopy(dict(v2x))
    for sw in _selection(v2x, field):
        if sw.sidelink_only:
            for key, value in sw.values:
                _set_default(out, key[len("v2x.") :], value)
    return out


def study_switches(named: tuple[str, ...]) -> tuple[str, ...]:
    """The names in ``named`` that act on the scripted study (scenario or metrics), not on the sidelink."""
    return tuple(n for n in named if n in _BY_NAME and not _BY_NAME[n].sidelink_only)


def expand_run(config: Mapping[str, Any]) -> dict[str, Any]:
    """A ``v2x-merge`` run config with its ``v2x.profile`` / ``v2x.switches`` values filled in (a copy)."""
    out = copy.deepcopy(dict(config))
    for sw in _selection(config.get("v2x", {}), "v2x"):
        for key, value in sw.values:
            _set_default(out, key, value)
    return out
