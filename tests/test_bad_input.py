"""Bad input, table-driven, through the real command line (a fresh process per case).

The contract for every row: exit code 2; stderr is exactly one line, ``error: ...``, naming the field; no
traceback anywhere; nothing left behind (the case's folder, ``--out`` included, is as it was before the
command). ``timeout=120`` guards against a hang; no timing is asserted. Runs are tiny (0.2 s episodes).
"""

from __future__ import annotations

import io
import os
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest

from rampmerge.cli import main
from rampmerge.config import config_from_dict
from rampmerge.control.mdp import OBS_DIM
from rampmerge.errors import ConfigError
from rampmerge.traffic import inflow_vehicles
from rampmerge.traffic_config import MAX_VEHICLES_PER_RUN, TrafficConfig

SHORT = "[sim]\nduration_s = 0.2\n"


def _policy_npz(w0_inputs: int = OBS_DIM) -> bytes:
    """An exported-actor archive (the format of rampmerge.rl.export) with W0 taking ``w0_inputs`` inputs."""
    rng = np.random.default_rng(0)
    buffer = io.BytesIO()
    np.savez(
        buffer,
        W0=rng.normal(size=(8, w0_inputs)).astype(np.float32),
        b0=np.zeros(8, np.float32),
        W1=rng.normal(size=(4, 8)).astype(np.float32),
        b1=np.zeros(4, np.float32),
        n_layers=np.array(2),
        action_low=np.array([-3.0, -0.26]),
        action_high=np.array([3.0, 0.26]),
        activation=np.array("tanh"),
        observation_gap_scale_m=np.array(20.0),
        format_version=np.array(2),
    )
    return buffer.getvalue()


def _torch_file(kind: str) -> bytes:
    torch = pytest.importorskip("torch")

    class Pickled:
        def __reduce__(self):
            import os

            return (os.getcwd, ())

    buffer = io.BytesIO()
    torch.save({"actor": Pickled() if kind == "pickled" else {"w": torch.zeros(3)}}, buffer)
    data = buffer.getvalue()
    return data[: len(data) // 2] if kind == "truncated" else data


def _net(mutate: Callable[[str], str]) -> str:
    """The committed ramp net, changed by ``mutate``."""
    return mutate((Path(__file__).resolve().parents[1] / "sumo_nets" / "ramp.net.xml").read_text())


def _rl_config(policy: str) -> str:
    return SHORT + f'[merge]\ncontroller = "rl"\npolicy = "{policy}"\n'


def _v2x_config(bler_table: str) -> str:
    return SHORT + f'[beliefs]\nmode = "v2x"\n[v2x.reception]\nbler_table = "{bler_table}"\n'


def _policy_sweep(policy: str, grid: str = "") -> str:
    """An episode sweep of an RL controller on ``policy`` (two seeds: two runs a worker pool would start)."""
    return (
        'runner = "episode"\nseeds = [1, 2]\n[base.sim]\nduration_s = 0.2\n[base.merge]\ncontroller = "rl"\n'
        + (f'policy = "{policy}"\n' if policy else "")
        + grid
    )


#: A module that marks its import (a file "pwned" in the working folder, which is on the import path of
#: ``python -m``): a config naming its functions must not get it imported under --registered-only.
EVIL = """from pathlib import Path

Path("pwned").write_text("imported")


def run(config, seed, out_dir):
    return {"x": 1.0}


def provider(context):
    raise RuntimeError("never to be called")
"""


FILES: dict[str, Callable[[], bytes | str]] = {
    "not_utf8.toml": lambda: b"\xff\xfe[sim]\nduration_s = 0.2\n",
    "utf16.toml": lambda: SHORT.encode("utf-16"),
    "syntax.toml": lambda: "[sim\n",
    "sumo_seed.toml": lambda: SHORT + 'sumo_options = ["seed=3"]\n',
    "deep.toml": lambda: "a = " + "[" * 5000 + "]" * 5000 + "\n",
    "unknown_key.toml": lambda: "[traffic]\nunknown_key = 1\n",
    "typo.toml": lambda: "[traffic]\ndensity_max_veh_per_kmh = 30.0\n",
    "typo_sweep.toml": lambda: "seeds = [1]\nmetric = ['merges']\n",
    "negative.toml": lambda: "[traffic]\ndensity_min_veh_per_km = -5.0\n",
    "wrong_type.toml": lambda: '[sim]\nduration_s = "long"\n',
    "nan.toml": lambda: "[sim]\nduration_s = nan\n",
    "inf.toml": lambda: SHORT + "[vehicle]\nheadway_s = inf\n",
    "inflow_1e9.toml": lambda: SHORT + '[traffic]\nmode = "inflow"\ninflow_veh_per_h = 1e9\n',
    "inflow_day.toml": lambda: '[sim]\nduration_s = 86400.0\n[traffic]\nmode = "inflow"\ninflow_veh_per_h = 3600.0\n',
    "huge_ramp.toml": lambda: SHORT + "[geometry]\nadjusting_length_m = 1e6\n",
    "rocket.toml": lambda: SHORT + "[vehicle]\naccel_mps2 = 50.0\n",
    "radar.toml": lambda: SHORT + "[beliefs.sensor]\nrange_m = 1e4\n",
    "old_mode.toml": lambda: SHORT + '[beliefs]\nmode = "v2x-enhanced"\n',
    "sumo_leaders_tp.toml": lambda: SHORT + '[merge]\ncontroller = "cacc-tp"\n[cacc]\nleaders = "sumo"\n',
    "sumo_leaders_comfort.toml": lambda: SHORT + '[cacc]\nleaders = "sumo"\nvirtual_leader_braking = "comfort"\n',
    "region.toml": lambda: SHORT + '[beliefs]\ntalk_region = "everywhere"\n',
    "listen.toml": lambda: SHORT + '[beliefs]\nmode = "v2x"\ninterferers_listen = "yes"\n',
    "short.toml": lambda: SHORT,
    "nan_bler.csv": lambda: "sinr_db,bler\n0,1\nnan,0.1\n10,0.01\n",
    "inf_bler.csv": lambda: "sinr_db,bler\n0,1\n10,inf\n",
    "not_utf8_bler.csv": lambda: b"sinr_db,bler\n0,1\n\xff,0.1\n",
    "bler_nan.toml": lambda: _v2x_config("nan_bler.csv"),
    "bler_inf.toml": lambda: _v2x_config("inf_bler.csv"),
    "bler_not_utf8.toml": lambda: _v2x_config("not_utf8_bler.csv"),
    "text.npz": lambda: "not a policy\n",
    "wide.npz": lambda: _policy_npz(OBS_DIM + 3),
    "truncated.npz": lambda: _policy_npz()[:300],
    "policy_text.toml": lambda: _rl_config("text.npz"),
    "policy_wide.toml": lambda: _rl_config("wide.npz"),
    "policy_truncated.toml": lambda: _rl_config("truncated.npz"),
    "policy.csv": lambda: "sinr_db,bler\n0,1\n10,0.01\n",
    "sweep_policy_truncated.toml": lambda: _policy_sweep("truncated.npz"),
    "sweep_policy_missing.toml": lambda: _policy_sweep("missing.npz"),
    "sweep_policy_grid.toml": lambda: _policy_sweep(
        "", f'[grid]\n"merge.policy" = ["{REPO / "models" / "ppo_merge.npz"}", "missing.npz"]\n'
    ),
    "evil.py": lambda: EVIL,
    "evil_sweep.toml": lambda: 'runner = "evil:run"\nseeds = [1]\n',
    "evil_provider.toml": lambda: SHORT + '[beliefs]\nmode = "evil:provider"\n',
    "a_file": lambda: "",
    "prior/keep.txt": lambda: "an earlier result\n",
    "text.pt": lambda: "not a checkpoint\n",
    "pickled.pt": lambda: _torch_file("pickled"),
    "truncated.pt": lambda: _torch_file("truncated"),
    "prior/checkpoint.pt": lambda: _torch_file("truncated"),
    "empty.net.xml": lambda: "",
    "no_lanes.net.xml": lambda: '<?xml version="1.0"?>\n<net version="1.20"/>\n',
    "shapeless.net.xml": lambda: _net(lambda text: re.sub(r'(<lane id="ramp_0"[^>]*?) shape="[^"]*"', r"\1", text)),
    "net_empty.toml": lambda: 'net_file = "empty.net.xml"\n' + SHORT,
    "net_no_lanes.toml": lambda: 'net_file = "no_lanes.net.xml"\n' + SHORT,
    "net_shapeless.toml": lambda: 'net_file = "shapeless.net.xml"\n' + SHORT,
}


class Case(NamedTuple):
    argv: tuple[str, ...]
    field: str
    """What the one error line must name."""
    files: tuple[str, ...] = ()
    says: tuple[str, ...] = ()
    """Further text the error line must hold."""
    never: tuple[str, ...] = ()
    """Text it must not hold (another layer's wording)."""
    env: tuple[tuple[str, str], ...] = ()
    """Environment variables of the command."""
    in_process: bool = False
    """Run through :func:`rampmerge.cli.main` in this process (a refusal of the argument layer, before any work
    or import that a fresh process would be needed for); the same checks."""


def run(config: str, out: str = "out", seed: str = "1") -> tuple[str, ...]:
    return ("run", "--config", config, "--seed", seed, "--out", out)


REPO = Path(__file__).resolve().parents[1]
DEMO_SWEEP = str(REPO / "experiments" / "demo_sweep_quick.toml")


def on_ray(*command: str, address: str) -> tuple[str, ...]:
    return (*command, "--backend", "ray", "--address", address, "--out", "out")


CASES: dict[str, Case] = {
    # the config file itself
    "config not UTF-8": Case(run("not_utf8.toml", out="prior"), "--config", ("not_utf8.toml", "prior/keep.txt")),
    "config UTF-16": Case(run("utf16.toml"), "--config", ("utf16.toml",)),
    "config bad TOML": Case(run("syntax.toml"), "--config", ("syntax.toml",)),
    "config nested too deep": Case(run("deep.toml"), "--config", ("deep.toml",)),
    "config missing": Case(run("missing.toml"), "--config"),
    "config is a folder": Case(run("."), "--config"),
    # its values
    "unknown key": Case(run("unknown_key.toml"), "traffic.unknown_key", ("unknown_key.toml",)),
    "negative density": Case(run("negative.toml"), "traffic.density_min_veh_per_km", ("negative.toml",)),
    "string for a number": Case(run("wrong_type.toml"), "sim.duration_s", ("wrong_type.toml",)),
    "nan": Case(run("nan.toml"), "sim.duration_s", ("nan.toml",)),
    "inf": Case(run("inf.toml"), "vehicle.headway_s", ("inf.toml",)),
    "inflow beyond lane capacity": Case(run("inflow_1e9.toml"), "traffic.inflow_veh_per_h", ("inflow_1e9.toml",)),
    "inflow too many vehicles": Case(run("inflow_day.toml"), "sim.duration_s", ("inflow_day.toml",)),
    "platoon too many vehicles": Case(run("huge_ramp.toml"), "geometry.adjusting_length_m", ("huge_ramp.toml",)),
    "acceleration beyond friction": Case(run("rocket.toml"), "vehicle.accel_mps2", ("rocket.toml",)),
    "radar beyond any radar": Case(run("radar.toml"), "beliefs.sensor.range_m", ("radar.toml",)),
    "old beliefs.mode": Case(run("old_mode.toml"), "beliefs.mode", ("old_mode.toml",)),
    "SUMO leaders with CACC-TP": Case(run("sumo_leaders_tp.toml"), "cacc.leaders", ("sumo_leaders_tp.toml",)),
    "comfort braking without virtual leaders": Case(
        run("sumo_leaders_comfort.toml"), "cacc.virtual_leader_braking", ("sumo_leaders_comfort.toml",)
    ),
    "unknown talk region": Case(run("region.toml"), "beliefs.talk_region", ("region.toml",)),
    "interferers_listen not a bool": Case(run("listen.toml"), "beliefs.interferers_listen", ("listen.toml",)),
    # the seed
    "negative seed": Case(run("short.toml", seed="-1"), "--seed", ("short.toml",)),
    "text seed": Case(run("short.toml", seed="abc"), "--seed", ("short.toml",)),
    # files a config names
    "BLER nan": Case(run("bler_nan.toml"), "bler_table", ("bler_nan.toml", "nan_bler.csv")),
    "BLER inf": Case(run("bler_inf.toml"), "bler_table", ("bler_inf.toml", "inf_bler.csv")),
    "BLER not UTF-8": Case(run("bler_not_utf8.toml"), "bler_table", ("bler_not_utf8.toml", "not_utf8_bler.csv")),
    "policy text": Case(run("policy_text.toml"), "merge.policy", ("policy_text.toml", "text.npz")),
    "policy wrong shape": Case(run("policy_wide.toml"), "merge.policy", ("policy_wide.toml", "wide.npz")),
    "policy truncated": Case(run("policy_truncated.toml"), "merge.policy", ("policy_truncated.toml", "truncated.npz")),
    # output folders and names
    "out in /proc": Case(run("short.toml", out="/proc/rampmerge-no-such/out"), "--out", ("short.toml",)),
    "out under a file": Case(run("short.toml", out="a_file/out"), "--out", ("short.toml", "a_file")),
    "out is a file": Case(run("short.toml", out="a_file"), "--out", ("short.toml", "a_file")),
    "out is a folder nobody can write": Case(run("short.toml", out="/proc/self"), "--out", ("short.toml",)),
    "evaluate out in /proc": Case(
        ("evaluate", "--controller", "cacc-tp", "--seeds", "1", "--out", "/proc/rampmerge-no-such"), "--out"
    ),
    "sweep out in /proc": Case(
        (
            "sweep",
            str(Path(__file__).resolve().parents[1] / "experiments" / "demo_sweep_quick.toml"),
            "--out",
            "/proc/rampmerge-no-such",
        ),
        "--out",
    ),
    "v2x pdr out in /proc": Case(
        ("v2x", "pdr", "--density", "0.05", "--duration", "0.2", "--out", "/proc/rampmerge-no-such"), "--out"
    ),
    "evaluate no seeds": Case(("evaluate", "--controller", "cacc-tp", "--seeds", "0", "--out", "out"), "--seeds"),
    # a Ray address nothing answers at (port 1 on the loopback refuses at once): an error, not a hang
    "sweep unreachable cluster": Case(on_ray("sweep", DEMO_SWEEP, address="127.0.0.1:1"), "--address"),
    "evaluate unreachable cluster": Case(
        on_ray("evaluate", "--controller", "cacc-tp", "--seeds", "1", address="127.0.0.1:1"), "--address"
    ),
    "train unreachable cluster": Case(on_ray("train", "--iterations", "1", address="127.0.0.1:1"), "--address"),
    "sweep malformed cluster address": Case(on_ray("sweep", DEMO_SWEEP, address="no-port"), "--address"),
    "nets name escapes --out": Case(("nets", "--out", "nets", "--name", "../escaped"), "--name"),
    "nets name with a folder": Case(("nets", "--out", "nets", "--name", "sub/ramp"), "--name"),
    "train zero iterations": Case(("train", "--iterations", "0", "--out", "out"), "--iterations"),
    # checkpoints (these start torch: a few seconds each)
    "evaluate text checkpoint": Case(
        ("evaluate", "--policy", "text.pt", "--seeds", "1", "--out", "prior"), "--policy", ("text.pt", "prior/keep.txt")
    ),
    "evaluate pickled checkpoint": Case(
        ("evaluate", "--policy", "pickled.pt", "--seeds", "1", "--out", "out"), "--policy", ("pickled.pt",)
    ),
    "export truncated checkpoint": Case(("export", "truncated.pt", "out/p.npz"), "checkpoint", ("truncated.pt",)),
    "train resumes a truncated checkpoint": Case(
        ("train", "--iterations", "1", "--out", "prior"), "--out", ("prior/checkpoint.pt", "prior/keep.txt")
    ),
    "train zero threads": Case(("train", "--threads", "0", "--out", "out"), "--threads"),
    "train more threads than CPUs": Case(("train", "--threads", "100000", "--out", "out"), "--threads"),
    # argparse's own refusals: one line too, naming the argument (no usage line)
    "train text iterations": Case(("train", "--iterations", "abc", "--out", "out"), "--iterations"),
    "evaluate text seeds": Case(("evaluate", "--seeds", "x", "--out", "out"), "--seeds"),
    "evaluate unknown controller": Case(("evaluate", "--controller", "x", "--out", "out"), "--controller"),
    "run without --seed": Case(("run", "--out", "out"), "--seed"),
    "run unknown option": Case((*run("short.toml"), "--bogus", "1"), "--bogus", ("short.toml",)),
    "unknown command": Case(("bogus",), "COMMAND"),
    "v2x without a command": Case(("v2x",), "COMMAND"),
    "pdr text lanes": Case(("v2x", "pdr", "--lanes", "two", "--out", "out"), "--lanes"),
    # v2x pdr: the engine's memory grows with the square of the vehicle count
    "pdr 100000 vehicles": Case(("v2x", "pdr", "--density", "1", "--length-m", "100000", "--out", "out"), "--density"),
    # a net_file SUMO could not have written
    "net_file empty": Case(run("net_empty.toml"), "net_file", ("net_empty.toml", "empty.net.xml")),
    "net_file without lanes": Case(run("net_no_lanes.toml"), "net_file", ("net_no_lanes.toml", "no_lanes.net.xml")),
    "net_file lane without shape": Case(
        run("net_shapeless.toml"), "net_file", ("net_shapeless.toml", "shapeless.net.xml")
    ),
    # SUMO's own outputs and the --sumo-option passthrough (issue 18)
    "sumo-output unknown": Case((*run("short.toml"), "--sumo-output", "fcd,lanes"), "--sumo-output", ("short.toml",)),
    "sumo-option unknown key": Case((*run("short.toml"), "--sumo-option", "bogus=1"), "--sumo-option", ("short.toml",)),
    "sumo-option seed": Case((*run("short.toml"), "--sumo-option", "seed=3"), "--sumo-option", ("short.toml",)),
    "sumo-option step-length": Case(
        (*run("short.toml"), "--sumo-option", "step-length=0.2"), "--sumo-option", ("short.toml",)
    ),
    "sumo-option net-file": Case((*run("short.toml"), "--sumo-option", "net-file=x"), "--sumo-option", ("short.toml",)),
    "sumo-option malformed": Case(
        (*run("short.toml"), "--sumo-option", "nokeyvalue"), "--sumo-option", ("short.toml",)
    ),
    "config sumo_options seed": Case(run("sumo_seed.toml"), "sim.sumo_options", ("sumo_seed.toml",)),
    "delay without --gui": Case((*run("short.toml"), "--delay", "100"), "--delay", ("short.toml",)),
    # --set overrides (issue 18), on run, evaluate and train
    "set unknown key": Case((*run("short.toml"), "--set", "sim.bogus=1"), "sim.bogus", ("short.toml",)),
    "set bad value": Case((*run("short.toml"), "--set", "sim.duration_s=abc"), "sim.duration_s", ("short.toml",)),
    "set malformed": Case((*run("short.toml"), "--set", "nokeyvalue"), "--set", ("short.toml",)),
    "set into a number": Case((*run("short.toml"), "--set", "sim.duration_s.x=1"), "--set", ("short.toml",)),
    "evaluate set unknown key": Case(
        ("evaluate", "--controller", "cacc-tp", "--seeds", "1", "--set", "sim.bogus=1", "--out", "out"), "sim.bogus"
    ),
    "train set unknown key": Case(("train", "--set", "ppo.bogus=1", "--out", "out"), "ppo.bogus"),
    # training on V2X beliefs (issue 14)
    "train missing init policy": Case(
        ("train", "--set", 'ppo.init_policy="nope.npz"', "--out", "out"), "ppo.init_policy"
    ),
    "train bad belief condition": Case(
        ("train", "--set", 'env.belief_mixture=["enhanced/x"]', "--out", "out"), "env.belief_mixture"
    ),
    "train warm-up without an actor iteration": Case(
        ("train", "--set", "ppo.iterations=2", "--set", "ppo.critic_warmup_iterations=2", "--out", "out"),
        "ppo.critic_warmup_iterations",
    ),
    # policy files, checked before any worker starts (issue 27): no runs/, no .sweep.lock in --out
    "evaluate truncated policy": Case(
        ("evaluate", "--policy", "truncated.npz", "--seeds", "1", "--out", "out"),
        "--policy",
        ("truncated.npz",),
        says=("truncated", ".pt"),
        never=("BadZipFile",),
    ),
    "evaluate missing policy on two workers": Case(
        ("evaluate", "--policy", "missing.npz", "--jobs", "2", "--seeds", "2", "--out", "prior"),
        "--policy",
        ("prior/keep.txt",),
        says=("'missing.npz'", "no such file"),
        never=("seed",),
    ),
    "evaluate csv as the policy": Case(
        ("evaluate", "--policy", "policy.csv", "--seeds", "1", "--out", "out"),
        "--policy",
        ("policy.csv",),
        says=("not a .npz archive", ".npz", "checkpoint.pt"),
        never=("allow_pickle", "pickled", "grid cell", "base config"),
    ),
    "evaluate text npz names what is accepted": Case(
        ("evaluate", "--policy", "text.npz", "--seeds", "1", "--out", "out"),
        "--policy",
        ("text.npz",),
        says=(".npz", "checkpoint.pt"),
    ),
    "sweep truncated policy": Case(
        ("sweep", "sweep_policy_truncated.toml", "--jobs", "2", "--out", "out"),
        "merge.policy",
        ("sweep_policy_truncated.toml", "truncated.npz"),
        says=("sweep_policy_truncated.toml",),
        never=("cell 0", "seed 1"),
    ),
    "sweep missing policy": Case(
        ("sweep", "sweep_policy_missing.toml", "--jobs", "2", "--out", "prior"),
        "merge.policy",
        ("sweep_policy_missing.toml", "prior/keep.txt"),
        never=("seed 1",),
    ),
    "sweep missing policy in a grid cell": Case(
        ("sweep", "sweep_policy_grid.toml", "--out", "out"),
        "merge.policy",
        ("sweep_policy_grid.toml",),
        says=("grid cell 1",),
    ),
    # --registered-only (issue 27): code named by a config is refused before it is imported
    "sweep registered-only runner": Case(
        ("sweep", "evil_sweep.toml", "--registered-only", "--out", "out"),
        "runner",
        ("evil_sweep.toml", "evil.py"),
        says=("'evil:run'", "registered"),
    ),
    "sweep registered-only runner by the environment": Case(
        ("sweep", "evil_sweep.toml", "--out", "out"),
        "runner",
        ("evil_sweep.toml", "evil.py"),
        env=(("RAMPMERGE_REGISTERED_ONLY", "1"),),
    ),
    "run registered-only provider": Case(
        (*run("evil_provider.toml"), "--registered-only"),
        "beliefs.mode",
        ("evil_provider.toml", "evil.py"),
        says=("'evil:provider'", "perfect, v2x"),
    ),
    "evaluate registered-only provider": Case(
        ("evaluate", "--controller", "cacc-tp", "--beliefs", "evil:provider", "--registered-only", "--out", "out"),
        "beliefs.mode",
        ("evil.py",),
    ),
    # a flag and a --set of its field that contradict each other: one line naming both
    "evaluate controller against set": Case(
        ("evaluate", "--controller", "cacc-tp", "--set", "merge.controller=sumo-lc", "--out", "out"),
        "--controller",
        says=("'cacc-tp'", "--set merge.controller='sumo-lc'"),
        in_process=True,
    ),
    "evaluate beliefs against set": Case(
        ("evaluate", "--beliefs", "v2x", "--set", "beliefs.mode=perfect", "--out", "out"),
        "--beliefs",
        says=("--set beliefs.mode='perfect'",),
        in_process=True,
    ),
    "evaluate scheme against set": Case(
        ("evaluate", "--scheme", "enhanced", "--set", "v2x.mac.scheme=standard", "--out", "out"),
        "--scheme",
        says=("--set v2x.mac.scheme='standard'",),
        in_process=True,
    ),
    "evaluate shield against set": Case(
        ("evaluate", "--shield", "backup", "--set", "merge.shield=none", "--out", "out"),
        "--shield",
        says=("--set merge.shield='none'",),
        in_process=True,
    ),
    "evaluate policy against set": Case(
        ("evaluate", "--policy", "a.npz", "--set", "merge.policy=b.npz", "--out", "out"),
        "--policy",
        says=("--set merge.policy='b.npz'",),
        in_process=True,
    ),
    "train seed against set": Case(
        ("train", "--seed", "1", "--set", "ppo.seed=2", "--out", "out"),
        "--seed",
        says=("--set ppo.seed=2",),
        in_process=True,
    ),
    "train iterations against set": Case(
        ("train", "--iterations", "2", "--set", "ppo.iterations=3", "--out", "out"),
        "--iterations",
        says=("--set ppo.iterations=3",),
        in_process=True,
    ),
    "train logger against set": Case(
        ("train", "--logger", "csv", "--set", "ppo.logger=tensorboard", "--out", "out"),
        "--logger",
        says=("--set ppo.logger='tensorboard'",),
        in_process=True,
    ),
    "train workers against set": Case(
        ("train", "--workers", "2", "--set", "workers=3", "--out", "out"),
        "--workers",
        says=("--set workers=3",),
        in_process=True,
    ),
    "run sumo-output against set": Case(
        (*run("short.toml"), "--sumo-output", "fcd", "--set", 'sim.sumo_outputs=["tripinfo"]'),
        "--sumo-output",
        ("short.toml",),
        says=("--set sim.sumo_outputs=['tripinfo']",),
        in_process=True,
    ),
    # --policy only where the controller takes one
    "evaluate policy with cacc-tp": Case(
        ("evaluate", "--controller", "cacc-tp", "--policy", "models/ppo_merge.npz", "--out", "out"),
        "--policy",
        says=("only with --controller rl",),
        in_process=True,
    ),
    "evaluate policy with sumo-lc by set": Case(
        ("evaluate", "--set", "merge.controller=sumo-lc", "--policy", "a.npz", "--out", "out"),
        "--policy",
        says=("sumo-lc takes no policy",),
        in_process=True,
    ),
    # a misspelt key names the closest known one, in a file and a --set alike
    "typo in a file": Case(
        run("typo.toml"),
        "traffic.density_max_veh_per_kmh",
        ("typo.toml",),
        says=("did you mean traffic.density_max_veh_per_km?",),
    ),
    "typo in a set": Case(
        (*run("short.toml"), "--set", "sim.duraton_s=5"),
        "sim.duraton_s",
        ("short.toml",),
        says=("did you mean sim.duration_s?",),
    ),
    "typo in a sweep file": Case(
        ("sweep", "typo_sweep.toml", "--out", "out"), "metric", ("typo_sweep.toml",), says=("did you mean metrics?",)
    ),
    # sweep --seeds and --set
    "sweep more seeds than the file": Case(
        ("sweep", DEMO_SWEEP, "--seeds", "4", "--out", "out"), "--seeds", says=("1 .. 3",)
    ),
    "sweep set of a grid key": Case(
        ("sweep", DEMO_SWEEP, "--set", "traffic.density_max_veh_per_km=20", "--out", "out"),
        "--set",
        says=("varies traffic.density_max_veh_per_km",),
    ),
    "sweep set typo": Case(
        ("sweep", DEMO_SWEEP, "--set", "sim.duraton_s=1", "--out", "out"),
        "sim.duraton_s",
        says=("did you mean sim.duration_s?",),
    ),
    "registered-only switch misspelt": Case(
        run("short.toml"), "RAMPMERGE_REGISTERED_ONLY", ("short.toml",), env=(("RAMPMERGE_REGISTERED_ONLY", "yes"),)
    ),
}


def snapshot(root: Path) -> dict[str, tuple[int, int] | None]:
    """Every entry under ``root``: files by (size, mtime), folders by name (probing may touch their mtime)."""
    out: dict[str, tuple[int, int] | None] = {}
    for p in root.rglob("*"):
        st = p.lstat()
        out[str(p.relative_to(root))] = None if p.is_dir() else (st.st_size, st.st_mtime_ns)
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, name, monkeypatch, capsys):
    case = CASES[name]
    for file in case.files:
        content = FILES[file]()
        path = tmp_path / file
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    before = snapshot(tmp_path)
    if case.in_process:
        monkeypatch.chdir(tmp_path)
        returncode = main(list(case.argv))
        captured = capsys.readouterr()
        done = subprocess.CompletedProcess(case.argv, returncode, captured.out, captured.err)
    else:
        done = subprocess.run(
            [sys.executable, "-m", "rampmerge.cli", *case.argv],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            errors="replace",
            timeout=120,
            env={**os.environ, **dict(case.env)},
        )
    assert "Traceback" not in done.stdout + done.stderr, done.stderr
    assert done.returncode == 2, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and done.stderr.endswith("\n"), done.stderr
    assert lines[0].startswith("error: "), lines[0]
    assert f"{case.field}" in lines[0], lines[0]
    for text in case.says:
        assert text in lines[0], (text, lines[0])
    for text in case.never:
        assert text not in lines[0], (text, lines[0])
    assert snapshot(tmp_path) == before, "a refused command left something behind"


@pytest.mark.parametrize(
    "argv",
    [
        ("run", "--config", "short.toml", "--seed", "1", "--out", "out"),
        ("--help",),
        ("evaluate", "--help"),
        ("--version",),
        ("config", "show"),
    ],
    ids=lambda argv: " ".join(argv[:2]),
)
def test_a_closed_stdout_ends_the_command_quietly(tmp_path, argv):
    """``rampmerge ... | head -1``: the reader is gone before the command prints; no traceback, no message, the
    shell's status of a command ended by SIGPIPE (141)."""
    (tmp_path / "short.toml").write_text(SHORT)
    read, write = os.pipe()
    os.close(read)  # the reader went away before the first byte: every write fails with EPIPE
    try:
        done = subprocess.run(
            [sys.executable, "-m", "rampmerge.cli", *argv],
            cwd=tmp_path,
            stdout=write,
            stderr=subprocess.PIPE,
            text=True,
            timeout=60,
        )
    finally:
        os.close(write)
    # argparse's own output (--help, --version) swallows the write error and exits 0; a command's ends with 141
    expected = {0, 141} if argv[-1] in ("--help", "--version") else {141}
    assert done.stderr == "" and done.returncode in expected, (done.returncode, done.stderr)
    if argv[0] == "run":  # the run itself finished: only its report had no reader
        assert (tmp_path / "out" / "summary.csv").is_file()


#: (field, the bound, a value just beyond it): every config number has a physical upper bound.
BOUNDS = [
    ("traffic.inflow_veh_per_h", 3600.0, 3601.0),
    ("traffic.warmup_s", 3600.0, 3601.0),
    ("traffic.initial_speed_max_mps", 70.0, 71.0),
    ("traffic.insertion_margin_m", 100.0, 101.0),
    ("traffic.insertion_speed_margin_mps", 10.0, 11.0),
    ("vehicle.length_m", 30.0, 31.0),
    ("vehicle.width_m", 3.0, 3.1),
    ("vehicle.min_gap_m", 10.0, 11.0),
    ("vehicle.accel_mps2", 12.0, 13.0),
    ("vehicle.decel_mps2", 9.0, 13.0),
    ("vehicle.emergency_decel_mps2", 12.0, 13.0),
    ("vehicle.headway_s", 5.0, 6.0),
    ("vehicle.speed_gain_k1", 10.0, 11.0),
    ("beliefs.interferer_speed_max_mps", 70.0, 71.0),
    ("beliefs.interferer_turn_mean_s", 600.0, 601.0),
    ("beliefs.aoi_thresholds_ms", [10_000.0], [10_001.0]),
    ("beliefs.error_thresholds_m", [1000.0], [1001.0]),
    ("beliefs.distances_m", [2000.0], [2001.0]),
    ("beliefs.distances_m", [100.0] * 100, [100.0] * 101),
    ("beliefs.sensor.range_m", 500.0, 501.0),
    ("beliefs.sensor.staleness_threshold_ms", 10_000.0, 10_001.0),
]


def _nested(dotted: str, value: object) -> dict:
    *sections, key = dotted.split(".")
    data: dict = {key: value}
    for name in reversed(sections):
        data = {name: data}
    return data


@pytest.mark.parametrize(("field", "bound", "beyond"), BOUNDS, ids=[f"{b[0]}={b[2]}" for b in BOUNDS])
def test_each_bound_admits_its_edge_and_refuses_beyond(field, bound, beyond):
    config_from_dict(_nested(field, bound))
    with pytest.raises(ConfigError) as info:
        config_from_dict(_nested(field, beyond))
    assert info.value.field == field


def test_the_vehicle_count_of_a_run_is_checked_before_any_vehicle_is_drawn():
    traffic = TrafficConfig(mode="inflow", inflow_veh_per_h=3600.0)
    longest_s = MAX_VEHICLES_PER_RUN * 3600.0 / (2 * 3600.0)
    config_from_dict({"traffic": {"mode": "inflow", "inflow_veh_per_h": 3600.0}, "sim": {"duration_s": longest_s}})
    with pytest.raises(ConfigError) as info:
        config_from_dict(
            {"traffic": {"mode": "inflow", "inflow_veh_per_h": 3600.0}, "sim": {"duration_s": longest_s + 1.0}}
        )
    assert info.value.field == "sim.duration_s"
    rng = np.random.default_rng(0)
    with pytest.raises(ConfigError, match=r"sim\.duration_s"):
        inflow_vehicles(rng, 1e12, 0.1, traffic)  # without the check: ~7e12 draws, memory exhausted
    assert rng.random() == np.random.default_rng(0).random(), "refused before the first draw"
    with pytest.raises(ConfigError) as info:
        config_from_dict({"geometry": {"adjusting_length_m": 200_000.0}})
    assert info.value.field == "geometry.adjusting_length_m"
