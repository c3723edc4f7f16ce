"""SUMO's own outputs (``sim.sumo_outputs``), the ``--sumo-option`` passthrough and ``--gui``'s refusals.

One short episode writes every output; the FCD is read back against ``trajectories.csv`` (SUMO's front bumper
in SUMO's coordinates = the paper frame + ``SUMO_OFFSET_M``), the tripinfo against the vehicles of the run, and
SUMO's traceExporter turns the FCD into an ns-2/ns-3 mobility trace (what ns-3's ``Ns2MobilityHelper`` reads).
"""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path
from xml.etree import ElementTree

import pandas as pd
import pytest

from rampmerge.cli import main
from rampmerge.config import ExperimentConfig, SimConfig, config_from_dict
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import SUMO_OFFSET_M
from rampmerge.sim.runner import run_to_folder
from rampmerge.sim.session import SumoSession
from rampmerge.sumo_tools import SUMO_OUTPUT_FILES, TOOLKIT_SUMO_OPTIONS, parse_sumo_option

# write-unfinished: tripinfo then lists every vehicle, also those still driving at the end (a passthrough option)
CONFIG = config_from_dict(
    {
        "sim": {
            "duration_s": 6.0,
            "sumo_outputs": ["fcd", "tripinfo", "emission", "summary"],
            "sumo_options": ["tripinfo-output.write-unfinished=true", "time-to-teleport=-1"],
        }
    }
)


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("sumo_outputs") / "run"
    run_to_folder(CONFIG, 3, out)
    return out


def fcd_points(path: Path) -> pd.DataFrame:
    rows = []
    for _, elem in ElementTree.iterparse(path):
        if elem.tag == "timestep":
            t = float(elem.get("time"))
            for v in elem.iter("vehicle"):
                rows.append((t, v.get("id"), float(v.get("x")), float(v.get("y")), float(v.get("speed"))))
            elem.clear()
    return pd.DataFrame(rows, columns=["time_s", "vehicle_id", "x", "y", "speed"])


def test_every_output_is_written_by_sumo_into_the_run_folder(run_folder):
    for _, file_name in SUMO_OUTPUT_FILES.values():
        path = run_folder / file_name
        assert path.stat().st_size > 0, file_name
        ElementTree.parse(path)  # complete XML: SUMO closed it before the folder was swapped in
    assert not list(run_folder.parent.glob(".run.tmp-*")), "the temporary folder is gone"
    header = (run_folder / "sumo-fcd.xml").read_text()[:4000]
    assert "tripinfo-output.write-unfinished" in header and "time-to-teleport" in header, "passthrough reached SUMO"


def test_fcd_is_the_trajectory_table_in_sumo_coordinates(run_folder):
    traj = pd.read_csv(run_folder / "trajectories.csv")
    fcd = fcd_points(run_folder / "sumo-fcd.xml")
    times = sorted(traj["time_s"].unique())
    assert len(times) > 20
    for t in (times[0], times[len(times) // 2], times[-1]):
        ours = traj[traj["time_s"].round(6) == round(t, 6)].set_index("vehicle_id").sort_index()
        theirs = fcd[fcd["time_s"].round(6) == round(t, 6)].set_index("vehicle_id").sort_index()
        assert list(ours.index) == list(theirs.index), t
        # FCD prints 2 decimals; the table is the paper frame, SUMO's shifted by -SUMO_OFFSET_M
        assert (ours["x_m"] + SUMO_OFFSET_M[0] - theirs["x"]).abs().max() <= 0.006, t
        assert (ours["y_m"] + SUMO_OFFSET_M[1] - theirs["y"]).abs().max() <= 0.006, t
        assert (ours["speed_mps"] - theirs["speed"]).abs().max() <= 0.006, t


def test_tripinfo_lists_every_vehicle_of_the_run(run_folder):
    traj = pd.read_csv(run_folder / "trajectories.csv")
    root = ElementTree.parse(run_folder / "sumo-tripinfo.xml").getroot()
    assert {trip.get("id") for trip in root.iter("tripinfo")} == set(traj["vehicle_id"])


def test_trace_exporter_turns_the_fcd_into_an_ns3_mobility_trace(run_folder, tmp_path):
    import sumo

    trace = tmp_path / "mobility.tcl"
    done = subprocess.run(
        [
            sys.executable,
            str(Path(sumo.SUMO_HOME) / "tools" / "traceExporter.py"),
            "--fcd-input", str(run_folder / "sumo-fcd.xml"),
            "--ns2mobility-output", str(trace),
        ],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    text = trace.read_text()
    nodes = set(re.findall(r"\$node_\((\d+)\) set X_", text))
    assert len(nodes) == fcd_points(run_folder / "sumo-fcd.xml")["vehicle_id"].nunique() > 0
    assert re.search(r'\$ns_ at [\d.]+ "\$node_\(\d+\) setdest [\d.-]+ [\d.-]+ [\d.]+"', text)


def test_argv_names_each_output_and_option_once_and_owns_the_rest(tmp_path, default_net, default_frame):
    argv = SumoSession(CONFIG, default_net, default_frame, 7, output_dir=tmp_path).argv(tmp_path / "v.add.xml")
    for name, (option, file_name) in SUMO_OUTPUT_FILES.items():
        assert argv[argv.index(f"--{option}") + 1] == str(tmp_path / file_name), name
    assert argv[argv.index("--time-to-teleport") + 1] == "-1"
    passed = {"tripinfo-output.write-unfinished", "time-to-teleport"}
    own = {a[2:] for a in argv if a.startswith("--")} - passed
    assert own <= TOOLKIT_SUMO_OPTIONS, own - TOOLKIT_SUMO_OPTIONS


def test_gui_argv_has_delay_and_start_and_quits_at_the_end(tmp_path, default_net, default_frame):
    sim = dataclasses.replace(SimConfig(), gui=True, gui_delay_ms=250.0, gui_start=True)
    config = dataclasses.replace(ExperimentConfig(), sim=sim)
    argv = SumoSession(config, default_net, default_frame, 7).argv(tmp_path / "v.add.xml")
    assert Path(argv[0]).name == "sumo-gui"
    assert argv[argv.index("--delay") + 1] == "250.0" and argv[argv.index("--start") + 1] == "true"
    assert argv[argv.index("--quit-on-end") + 1] == "true"
    assert {a[2:] for a in argv if a.startswith("--")} <= TOOLKIT_SUMO_OPTIONS


def test_outputs_without_a_folder_are_refused_before_sumo_starts(default_net, default_frame):
    with pytest.raises(ConfigError) as info:
        SumoSession(CONFIG, default_net, default_frame, 7)
    assert info.value.field == "sim.sumo_outputs"


BAD_OPTIONS = ["bogus=1", "seed=3", "step-length=0.2", "net-file=x", "n=x", "nokeyvalue", "--seed=3", "key=", "=1"]


@pytest.mark.parametrize("text", BAD_OPTIONS)
def test_bad_sumo_options_are_refused_by_name(text):
    with pytest.raises(ConfigError) as info:
        parse_sumo_option(text, "--sumo-option")
    assert info.value.field == "--sumo-option"
    with pytest.raises(ConfigError) as info:
        config_from_dict({"sim": {"sumo_options": [text]}})
    assert info.value.field == "sim.sumo_options"


def test_a_synonym_is_its_option():
    assert parse_sumo_option("H=true", "f") == ("human-readable-time", "true")
    for synonym, option in (("tripinfo", "tripinfo-output"), ("b", "begin"), ("net", "net-file")):
        with pytest.raises(ConfigError, match=f"{option} is set"):
            parse_sumo_option(f"{synonym}=x", "f")


@pytest.mark.parametrize("outputs", [["lanes"], ["fcd", "fcd"]])
def test_bad_sumo_outputs_are_refused(outputs):
    with pytest.raises(ConfigError) as info:
        config_from_dict({"sim": {"sumo_outputs": outputs}})
    assert info.value.field.startswith("sim.sumo_outputs")


def test_gui_without_a_display_is_one_line_exit_2_and_leaves_no_folder(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    code = main(["run", "--seed", "1", "--out", "out", "--gui", "--start", "--delay", "100"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: --gui: ") and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == [], "nothing written, no temporary folder"


def test_a_config_asking_for_the_gui_without_a_display_is_refused_before_sumo(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.chdir(tmp_path)
    code = main(["run", "--seed", "1", "--out", "out", "--set", "sim.gui=true", "--set", "sim.duration_s=0.2"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: sim.gui: ") and err.count("\n") == 1, err
    assert list(tmp_path.iterdir()) == []


def test_cli_sumo_output_flag_writes_the_files(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "--seed", "2", "--out", str(out), "--set", "sim.duration_s=1", "--sumo-output", "fcd,summary"])
    assert code == 0, capsys.readouterr().err
    assert (out / "sumo-fcd.xml").is_file() and (out / "sumo-summary.xml").is_file()
    assert not (out / "sumo-tripinfo.xml").exists()
    assert tomllib.loads((out / "config.toml").read_text())["sim"]["sumo_outputs"] == ["fcd", "summary"]
    # a run folder holding SUMO's files is a run folder: the next run replaces it as a whole
    assert main(["run", "--seed", "2", "--out", str(out), "--set", "sim.duration_s=1"]) == 0
    assert not (out / "sumo-fcd.xml").exists()
    assert os.listdir(tmp_path) == ["run"]
