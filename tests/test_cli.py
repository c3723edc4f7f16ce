"""The rampmerge command: runs, determinism, bad input, import cost."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.cli import main

SHORT = "[sim]\nduration_s = 8.0\n"


@pytest.fixture
def short_config(tmp_path: Path) -> Path:
    path = tmp_path / "short.toml"
    path.write_text(SHORT)
    return path


def test_run_writes_every_table(tmp_path, short_config, capsys):
    out = tmp_path / "run"
    assert main(["run", "--config", str(short_config), "--seed", "4", "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert names == {"trajectories.csv", "events.csv", "summary.csv", "config.toml", "manifest.json"}
    summary = pd.read_csv(out / "summary.csv")
    assert len(summary) == 1 and summary["seed"][0] == 4
    traj = pd.read_csv(out / "trajectories.csv")
    assert summary["vehicle_steps"][0] == len(traj) == summary["commanded_vehicle_steps"][0]
    assert set(traj["origin"]) == {"main", "ramp"}
    assert "merged" in capsys.readouterr().out
    assert not list(out.glob(".*")), "no temporary files left behind"


def test_same_seed_same_bytes_other_seed_differs(tmp_path, short_config):
    runs = {}
    for name, seed in (("a", 7), ("b", 7), ("c", 8)):
        assert main(["run", "--config", str(short_config), "--seed", str(seed), "--out", str(tmp_path / name)]) == 0
        runs[name] = {f: (tmp_path / name / f).read_bytes() for f in ("trajectories.csv", "events.csv", "summary.csv")}
    assert runs["a"] == runs["b"]
    assert runs["a"]["trajectories.csv"] != runs["c"]["trajectories.csv"]
    assert (tmp_path / "a" / "manifest.json").read_bytes() == (tmp_path / "b" / "manifest.json").read_bytes()


@pytest.mark.parametrize(
    ("toml", "needle"),
    [
        ("[traffic]\ndensity_min_veh_per_km = -5.0\n", "traffic.density_min_veh_per_km: -5.0 is invalid; allowed: > 0"),
        ("[traffic]\nunknown_key = 1\n", "traffic.unknown_key"),
        ("net_file = '/nope/x.net.xml'\n", "net_file"),
        ("[sim\n", "valid TOML"),
    ],
)
def test_bad_config_is_one_line_exit_2_no_output(tmp_path, capsys, toml, needle):
    cfg = tmp_path / "bad.toml"
    cfg.write_text(toml)
    out = tmp_path / "out"
    assert main(["run", "--config", str(cfg), "--seed", "1", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert needle in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_bad_seed_and_missing_config(tmp_path, capsys):
    assert main(["run", "--seed", "abc", "--out", str(tmp_path / "o")]) == 2
    assert "--seed" in capsys.readouterr().err
    assert main(["run", "--config", str(tmp_path / "none.toml"), "--seed", "1", "--out", str(tmp_path / "o")]) == 2
    assert "--config" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_nets_command(tmp_path):
    assert main(["nets", "--out", str(tmp_path), "--name", "x"]) == 0
    assert {p.name for p in tmp_path.iterdir()} == {"x.nod.xml", "x.edg.xml", "x.con.xml", "x.net.xml"}


def test_help_does_not_import_heavy_modules():
    code = (
        "import sys; from rampmerge.cli import build_parser; build_parser(); "
        "heavy = [m for m in ('torch', 'libsumo', 'pandas', 'matplotlib') if m in sys.modules]; "
        "print(heavy); sys.exit(1 if heavy else 0)"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_console_script_help():
    exe = Path(sys.executable).parent / "rampmerge"
    proc = subprocess.run([str(exe), "run", "--help"], capture_output=True, text=True, check=False)
    assert proc.returncode == 0 and "--seed" in proc.stdout


def test_missing_or_mismatched_sumo_says_how_to_install(monkeypatch, tmp_path, short_config, capsys):
    from rampmerge import sumo_tools

    monkeypatch.setattr(sumo_tools, "package_version", lambda dist: None if dist == "libsumo" else "1.28.0")
    assert main(["run", "--config", str(short_config), "--seed", "1", "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "libsumo is not installed" in err and "pip install eclipse-sumo==1.28.0" in err
    monkeypatch.setattr(sumo_tools, "package_version", lambda dist: "1.27.0" if dist == "sumolib" else "1.28.0")
    assert main(["run", "--config", str(short_config), "--seed", "1", "--out", str(tmp_path / "o")]) == 2
    assert "mismatch" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_inflow_mode_runs_with_warmup(tmp_path):
    cfg = tmp_path / "inflow.toml"
    cfg.write_text('[traffic]\nmode = "inflow"\ninflow_veh_per_h = 1200.0\nwarmup_s = 10.0\n[sim]\nduration_s = 30.0\n')
    assert main(["run", "--config", str(cfg), "--seed", "2", "--out", str(tmp_path / "o")]) == 0
    traj = pd.read_csv(tmp_path / "o" / "trajectories.csv")
    first_seen = traj.groupby("vehicle_id")["time_s"].min()
    assert first_seen.max() > 10.0 and first_seen.min() < 5.0  # vehicles keep entering
    summary = pd.read_csv(tmp_path / "o" / "summary.csv")
    assert summary["vehicle_steps"][0] == len(traj)


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["train", "--iterations", "abc", "--out", "o"], "error: --iterations: 'abc' is invalid; allowed: an integer"),
        (["evaluate", "--seeds", "x", "--out", "o"], "error: --seeds: 'x' is invalid; allowed: an integer"),
        (["run", "--out", "o"], "error: --seed: required by rampmerge run but missing (see rampmerge run --help)"),
        (["export"], "error: checkpoint, out: required by rampmerge export but missing (see rampmerge export --help)"),
        (["run", "--seed", "1", "--out", "o", "--x", "2"], "error: --x: unrecognized argument (--x 2; see rampmerge"),
        (["evaluate", "--controller", "pid", "--out", "o"], "error: --controller: invalid choice: 'pid' (choose from"),
        (["train", "--threads", "0", "--out", "o"], "error: --threads: '0' is invalid; allowed: an integer in [1, "),
        (["v2x", "pdr", "--density", "a", "--out", "o"], "error: --density: 'a' is invalid; allowed: a number"),
    ],
)  # fmt: skip
def test_argparse_errors_are_one_line_naming_the_argument(tmp_path, capsys, argv, line):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == "" and captured.err.count("\n") == 1 and captured.err.startswith(line), captured.err
    assert not (tmp_path / "o").exists() and not Path("o").exists()


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"], ["v2x", "pdr", "--help"], ["sweep", "--help"]])
def test_help_still_prints_usage_and_exits_0(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 0
    assert capsys.readouterr().out.startswith("usage: rampmerge")
