"""fig-platform: how each switch of the authors' platform moves the ESB-SPS - SB-SPS difference.

    python experiments/v2x/fig_platform.py --out results/fig-platform [--quick] [--jobs N]

One ``v2x-merge`` sweep (the scripted merge scenario of fig-aor) whose cases are sets of the switches of
:data:`rampmerge.v2x.profiles.SWITCHES` (``v2x.switches``): none (the 3GPP-exact default), each switch alone
("add"), all of them (the ``paper-platform`` profile) and all but one ("drop"), each at 20 and 40 interferers with
SB-SPS and ESB-SPS (subframe reading) on the same seeds. OUT gets the sweep's TOML and folder,
``platform_switches.csv`` (case, mode, switch, interferers, metric, n, mean enhanced - standard, CI, sign, and the
shift against the default's or the profile's difference) and ``platform_switches.png`` (the difference per case,
add-one beside drop-one). A second sweep settles issue 15's smaller departures (:data:`CHOICES`: S-RSSI spacing,
phantom reservations, listening before the first selection) for SB-SPS and both ESB-SPS readings at 0 / 20 / 40
interferers: ``platform_choices.csv`` (ESB-SPS - SB-SPS per choice) and ``platform_choices_effect.csv`` (choice -
3GPP default per scheme). A third sweep tests a reading of the paper's comparison (:func:`released_spec`): SB-SPS
with the authors' released selection against SB-SPS with the 3GPP selection, the rest of the profile in both, 5
seeds x 35 s: ``platform_released_selection.csv`` (released - 3GPP). The quick variant (``--quick``) runs 2 seeds x
3 s on four cases and 40 interferers.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

import v2x_figlib as lib

from rampmerge.errors import ConfigError, RampmergeError
from rampmerge.figures import fail, pyplot, save_png
from rampmerge.v2x.profiles import SWITCH_NAMES, SWITCHES

FULL = {"seeds": 3, "duration_s": 15.0, "interferers": [20, 40], "cases": "all", "choice_interferers": [0, 20, 40],
        "released_seeds": 5, "released_duration_s": 35.0}  # fmt: skip
QUICK = {"seeds": 2, "duration_s": 3.0, "interferers": [40], "cases": "quick", "choice_interferers": [40],
         "released_seeds": 2, "released_duration_s": 3.0}  # fmt: skip
SCHEMES = ("standard", "enhanced")

CHOICES: dict[str, dict[str, Any]] = {
    "3gpp": {"v2x.mac.rssi_spacing": "rri"},
    "rssi-spacing-100ms": {"v2x.mac.rssi_spacing": "100ms"},
    "departed-dropped": {"v2x.mac.departed_reservations": "dropped"},
    "listen-1000ms": {"v2x.mac.listen_before_first_ms": 1000},
}
"""Issue 15 part 3, the smaller departures to settle (each against the 3GPP-exact default, stated explicitly as the
first case): step 8's S-RSSI spacing as the paper's text writes it (100 subframes, not the RRI); an oracle that
forgets the reservations of vehicles that left at P (the phantom reservations, measured); a vehicle that listens
1 s before its first selection (instead of selecting with no sensing history)."""


def cases(which: str) -> dict[str, list[str]]:
    """Case label -> the switches it applies (labels: 'default', 'add:<switch>', 'profile', 'drop:<switch>')."""
    out: dict[str, list[str]] = {"default": []}
    names = SWITCH_NAMES if which == "all" else SWITCH_NAMES[:1]
    out.update({f"add:{n}": [n] for n in names})
    out["profile"] = list(SWITCH_NAMES)
    out.update({f"drop:{n}": [s for s in SWITCH_NAMES if s != n] for n in names})
    return out


def spec(p: dict[str, Any]) -> dict[str, Any]:
    return lib.v2x_merge_sweep(
        "the authors' platform, switch by switch: ESB-SPS - SB-SPS",
        p["seeds"],
        # no warmup_s here: the run's default (2 s) or, with authors-traffic, the authors' 5 s standing start
        {"duration_s": p["duration_s"]},
        {"interferers": p["interferers"], "v2x.mac.scheme": list(SCHEMES)},
        [{"v2x.switches": sw} for sw in cases(p["cases"]).values()],
    )


def mac_selection_switches() -> list[str]:
    """The switches of the authors' selection itself (every key under ``v2x.mac``)."""
    return [sw.name for sw in SWITCHES if all(k.startswith("v2x.mac.") for k, _ in sw.values)]


def released_spec(p: dict[str, Any]) -> dict[str, Any]:
    """SB-SPS with the authors' released selection against SB-SPS with the 3GPP selection, everything else of the
    profile (reception, channel, scenario, metrics) in both. The released tree has one selection function and no
    scheme switch (docs/v2x.md): if its selection was the paper's "ESB-SPS" and the stock module its "SB-SPS", the
    paper's comparison is this one."""
    others = [n for n in SWITCH_NAMES if n not in mac_selection_switches()]
    return lib.v2x_merge_sweep(
        "the authors' released selection vs the 3GPP selection, the rest of the profile in both",
        p["released_seeds"],
        {"duration_s": p["released_duration_s"], "v2x": {"mac": {"scheme": "standard"}}},
        {"interferers": p["choice_interferers"]},
        [{"v2x.switches": list(SWITCH_NAMES)}, {"v2x.switches": others}],
    )


def reduce_released(folder: Path, out: Path) -> None:
    runs = lib.read_runs(folder)
    every = len(SWITCH_NAMES)
    runs["selection"] = ["released" if len(json.loads(v)) == every else "3gpp" for v in runs["v2x.switches"]]
    table = lib.paired(runs, ["interferers"], ["released"], factor="selection", reference="3gpp", label="selection")
    lib.write_table(table, out / "platform_released_selection.csv")


def choices_spec(p: dict[str, Any]) -> dict[str, Any]:
    return lib.v2x_merge_sweep(
        "issue 15 part 3: S-RSSI spacing, phantom reservations, listening before the first selection",
        p["seeds"],
        {"duration_s": p["duration_s"], "warmup_s": 2.0},
        {"interferers": p["choice_interferers"], "v2x.mac.scheme": list(lib.SCHEMES)},
        list(CHOICES.values()),
    )


def _choice_of(row) -> str:
    for name, keys in list(CHOICES.items())[1:]:
        if all(row.get(k) == v for k, v in keys.items()):
            return name
    return "3gpp"


def reduce_choices(folder: Path, out: Path) -> None:
    """Two tables: the ESB-SPS - SB-SPS difference per choice, and each choice's effect on each scheme (choice -
    3gpp, paired over seeds)."""
    runs = lib.read_runs(folder)
    runs["choice"] = [_choice_of(r) for _, r in runs.iterrows()]
    lib.write_table(lib.paired(runs, ["choice", "interferers"]), out / "platform_choices.csv")
    effect = lib.paired(runs, ["scheme", "interferers"], list(CHOICES)[1:], factor="choice", reference="3gpp",
                        label="choice")  # fmt: skip
    lib.write_table(effect, out / "platform_choices_effect.csv")


def _case_of_runs(runs, labels: dict[str, list[str]]):
    """The case label of each run, from its ``v2x.switches`` cell value (written as JSON text)."""
    by_switches = {tuple(sw): name for name, sw in labels.items()}
    return [by_switches.get(tuple(json.loads(v)), v) for v in runs["v2x.switches"]]


def reduce(folder: Path, out: Path, labels: dict[str, list[str]]) -> None:
    runs = lib.read_runs(folder)
    runs["case"] = _case_of_runs(runs, labels)
    table = lib.paired(runs, ["case", "interferers"], readings=("enhanced",))
    table["mode"] = [c.split(":")[0] for c in table["case"]]
    table["switch"] = [c.split(":")[1] if ":" in c else "" for c in table["case"]]
    # shift of the difference: an added switch against the default, a dropped one against the whole profile
    ref = {(r["case"], r["interferers"], r["metric"]): r["mean"] for _, r in table.iterrows()}
    shift = []
    for _, r in table.iterrows():
        base = {"add": "default", "drop": "profile"}.get(r["mode"])
        shift.append(r["mean"] - ref[(base, r["interferers"], r["metric"])] if base else float("nan"))
    table["shift_vs_reference"] = shift
    order = {name: i for i, name in enumerate(labels)}
    table = table.sort_values(["metric", "interferers", "case"], key=lambda s: s.map(order) if s.name == "case" else s)
    lib.write_table(table, out / "platform_switches.csv")
    _plot(table, out / "platform_switches.png", labels)


def _plot(table, path: Path, labels: dict[str, list[str]]) -> None:
    plt = pyplot()
    metrics = list(lib.METRICS)
    itfs = sorted(table["interferers"].unique())
    fig, axes = plt.subplots(len(metrics), len(itfs), figsize=(6.5 * len(itfs), 0.28 * len(labels) * 2 + 1.5),
                             squeeze=False)  # fmt: skip
    names = list(labels)
    for i, metric in enumerate(metrics):
        for j, itf in enumerate(itfs):
            ax = axes[i, j]
            sub = table[(table["metric"] == metric) & (table["interferers"] == itf)].set_index("case")
            ys = list(range(len(names)))
            means = [sub["mean"].get(n, float("nan")) for n in names]
            errs = [sub["ci95_half_width"].get(n, float("nan")) for n in names]
            colors = ["k" if n in ("default", "profile") else "tab:blue" if n.startswith("add") else "tab:orange"
                      for n in names]  # fmt: skip
            ax.barh(ys, means, xerr=errs, color=colors, capsize=2)
            ax.axvline(0.0, color="k", lw=0.8)
            ax.set_yticks(ys, names, fontsize=7)
            ax.invert_yaxis()
            ax.set_title(f"{metric}, {itf} interferers: enhanced - standard", fontsize=9)
    fig.tight_layout()
    save_png(fig, path, metadata={"Software": None})


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--quick", action="store_true", help="2 seeds x 3 s on four cases")
    ap.add_argument("--jobs", type=int, default=None, help="worker processes (default: the sweep's default)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(message)s")
    p = QUICK if args.quick else FULL
    try:
        if args.out.exists() and not args.out.is_dir():
            raise ConfigError("--out", str(args.out), "a folder")
    except RampmergeError as exc:
        return fail(str(exc))
    args.out.mkdir(parents=True, exist_ok=True)
    code, folder = lib.run_study("switches", spec(p), args.out, args.jobs, args.quiet)
    if code not in (0, 1):
        return code
    reduce(folder, args.out, cases(p["cases"]))
    print(f"wrote {args.out}/platform_switches.csv and .png")
    code_c, folder_c = lib.run_study("choices", choices_spec(p), args.out, args.jobs, args.quiet)
    if code_c not in (0, 1):
        return code_c
    reduce_choices(folder_c, args.out)
    print(f"wrote {args.out}/platform_choices.csv and platform_choices_effect.csv")
    code_r, folder_r = lib.run_study("released", released_spec(p), args.out, args.jobs, args.quiet)
    if code_r not in (0, 1):
        return code_r
    reduce_released(folder_r, args.out)
    print(f"wrote {args.out}/platform_released_selection.csv")
    return max(code, code_c, code_r)


if __name__ == "__main__":
    sys.exit(main())
