"""Sweeps, evaluation and training on a real multi-node Ray cluster (conftest: a head and two worker nodes on
this machine, each with its own folders) give the local backend's results bit for bit, without a shared disk;
a node lost in the middle of a sweep costs no run and no run twice. The tests share one cluster; the last one
removes a node."""

from __future__ import annotations

import json
import logging
import pickle
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from rampmerge.sweep import load_sweep, ray_backend, run_sweep

pytest.importorskip("ray")

REPO = Path(__file__).resolve().parents[2]
POLICY = REPO / "models" / "ppo_merge.npz"

EPISODES = """runner = "episode"
seeds = [1, 2]
[base.sim]
duration_s = 3.0
[grid]
"geometry.ramp_angle_deg" = [7.0, 12.0]
"""


def capture_tasks(monkeypatch: pytest.MonkeyPatch) -> list[dict]:
    """Every task payload the Ray backend sends, as it sends it."""
    sent: list[dict] = []
    original = ray_backend.remote_task_of

    def recording(*args, **kwargs):
        task = original(*args, **kwargs)
        sent.append(task)
        return task

    monkeypatch.setattr(ray_backend, "remote_task_of", recording)
    return sent


def driver_paths(*extra: Path) -> set[str]:
    """Paths of this machine that a task must not name: the given ones, the repository, the import path."""
    paths = {str(p) for p in extra} | {str(p.resolve()) for p in extra} | {str(REPO)}
    return paths | {p for p in sys.path if len(p) > 1 and Path(p).is_dir()}


def assert_no_driver_path(tasks: list[dict], paths: set[str]) -> None:
    assert tasks
    blob = pickle.dumps(tasks)
    named = sorted(p for p in paths if p.encode() in blob)
    assert not named, f"task payloads name paths of the driver: {named}"


def test_the_cluster_writes_its_address_file_into_its_own_folder_not_tmp_ray(local_cluster):
    """``Cluster`` writes ``ray_current_cluster`` into Ray's default temporary folder: the fixture's, so the tests
    neither need a /tmp/ray an earlier Ray made nor leave one behind for a later ``ray.init()`` to connect to."""
    address_file = local_cluster.root / "ray" / "ray_current_cluster"
    assert address_file.read_text() == local_cluster.address
    shared = Path("/tmp/ray/ray_current_cluster")  # another Ray of this machine's may have written one: not ours
    assert not shared.exists() or shared.read_text().strip() != local_cluster.address


ONE_EPISODE = 'runner = "episode"\nseeds = [1]\n[base.sim]\nduration_s = 0.5\n'


def test_a_cluster_without_token_authentication_is_warned_about_once(tmp_path, local_cluster, caplog, monkeypatch):
    """The test cluster runs without authentication (RAY_AUTH_MODE=disabled, set by Cluster in this process):
    connecting to it by --address says so in one warning line, once per command; a cluster with token
    authentication gets none."""
    from rampmerge.sweep import ray_cluster

    path = tmp_path / "one.toml"  # not the "where" runner: its record of attempts on each node is the last test's
    path.write_text(ONE_EPISODE)
    with caplog.at_level(logging.WARNING, logger="rampmerge"):
        result = run_sweep(load_sweep(path), tmp_path / "ray", backend="ray", address=local_cluster.address)
    assert result.n_ok == 1
    warned = [r.getMessage() for r in caplog.records if "authentication" in r.getMessage()]
    assert warned == [ray_cluster.UNAUTHENTICATED_WARNING % local_cluster.address]
    assert "anyone who can reach its ports can run code on it" in warned[0]
    caplog.clear()
    monkeypatch.setattr(ray_cluster, "token_auth_enabled", lambda: True)
    with caplog.at_level(logging.WARNING, logger="rampmerge"):
        run_sweep(load_sweep(path), tmp_path / "ray2", backend="ray", address=local_cluster.address)
    assert not [r for r in caplog.records if "authentication" in r.getMessage()]


def test_the_command_line_prints_the_authentication_warning_as_one_line_once(tmp_path, local_cluster):
    path = tmp_path / "one.toml"
    path.write_text(ONE_EPISODE)
    argv = ["sweep", str(path), "--out", str(tmp_path / "out"), "--quiet", "--backend", "ray"]
    done = subprocess.run(
        [sys.executable, "-m", "rampmerge.cli", *argv, "--address", local_cluster.address],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    warned = [line for line in done.stderr.splitlines() if "authentication" in line]
    assert len(warned) == 1, done.stderr
    assert warned[0].startswith("WARNING ") and local_cluster.address in warned[0], warned[0]


def test_sweep_on_the_cluster_matches_local_byte_for_byte_and_resumes(tmp_path, local_cluster, monkeypatch):
    path = tmp_path / "episodes.toml"
    path.write_text(EPISODES)
    spec = load_sweep(path)
    local = run_sweep(spec, tmp_path / "local", jobs=2)
    tasks = capture_tasks(monkeypatch)
    remote = run_sweep(spec, tmp_path / "ray", backend="ray", address=local_cluster.address)
    assert (local.n_ok, remote.n_ok, remote.n_failed) == (4, 4, 0)
    for name in ("runs.csv", "aggregate.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    for folder in (tmp_path / "local" / "runs").iterdir():
        twin = tmp_path / "ray" / "runs" / folder.name
        for name in ("summary.json", "run.json", "summary.csv", "trajectories.csv", "events.csv"):
            assert (twin / name).read_bytes() == (folder / name).read_bytes(), (folder.name, name)
    # the built nets of both geometries went by content (the driver's net cache is a driver path)
    assert all(any(k.startswith("net-cache:") for k in t["inputs"]) for t in tasks)
    assert_no_driver_path(tasks, driver_paths(tmp_path, Path.cwd(), Path.home()))
    resumed = run_sweep(spec, tmp_path / "ray", backend="ray", address=local_cluster.address)
    assert (resumed.n_skipped, resumed.n_ok) == (4, 0)


def test_runs_naming_driver_only_files_write_the_local_bytes_config_and_hash_included(
    tmp_path, local_cluster, default_net, monkeypatch
):
    """A net_file and a policy in a folder only the driver has: the workers run on node-local copies, yet every
    file of every run folder (config.toml and the config_hash column included) is the local backend's."""
    only = tmp_path / "driver-only"
    only.mkdir()
    (only / "ramp.net.xml").write_bytes(default_net.read_bytes())
    (only / "policy.npz").write_bytes(POLICY.read_bytes())
    path = tmp_path / "files.toml"
    path.write_text(
        f'runner = "episode"\nseeds = [1, 2]\n[base]\nnet_file = "{only / "ramp.net.xml"}"\n'
        f'[base.sim]\nduration_s = 4.0\n[base.merge]\ncontroller = "rl"\npolicy = "{only / "policy.npz"}"\n'
    )
    spec = load_sweep(path)
    local = run_sweep(spec, tmp_path / "local", jobs=2)
    tasks = capture_tasks(monkeypatch)
    remote = run_sweep(spec, tmp_path / "ray", backend="ray", address=local_cluster.address)
    assert (local.n_ok, remote.n_ok) == (2, 2)
    assert {"net_file", "merge.policy"} <= set(tasks[0]["inputs"])
    assert_no_driver_path(tasks, driver_paths(only, Path.cwd(), Path.home()))
    for name in ("runs.csv", "aggregate.csv"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes(), name
    for folder in (tmp_path / "local" / "runs").iterdir():
        twin = tmp_path / "ray" / "runs" / folder.name
        names = sorted(p.name for p in folder.iterdir())
        assert names == sorted(p.name for p in twin.iterdir())
        for name in names:
            if name != "manifest.json":  # versions and paths of the machine that ran it, by design
                assert (twin / name).read_bytes() == (folder / name).read_bytes(), (folder.name, name)


def test_evaluation_on_the_cluster_ships_the_policy_and_matches_local(tmp_path, local_cluster, monkeypatch):
    from rampmerge.config import config_from_dict
    from rampmerge.sim.evaluate import evaluation_config
    from rampmerge.sweep.evaluate import run_evaluation

    policy = tmp_path / "driver-only" / "policy.npz"  # a folder that exists on the driver alone
    policy.parent.mkdir()
    policy.write_bytes(POLICY.read_bytes())
    scenario = config_from_dict({"sim": {"duration_s": 6.0}})
    config = evaluation_config(scenario, "rl", str(policy), None)
    seeds = [1_000_000, 1_000_001]
    local = run_evaluation(config, seeds, tmp_path / "local", jobs=2)
    tasks = capture_tasks(monkeypatch)
    remote = run_evaluation(config, seeds, tmp_path / "ray", backend="ray", address=local_cluster.address)
    assert not local.failures and not remote.failures
    assert remote.rows == local.rows and len(remote.rows) == 2
    assert all("experiment.merge.policy" in t["inputs"] for t in tasks)
    assert_no_driver_path(tasks, driver_paths(tmp_path, policy, Path.cwd(), Path.home()))


def test_two_ray_env_workers_train_the_weights_of_two_local_workers(tmp_path, local_cluster):
    pytest.importorskip("torch")
    import torch

    from rampmerge.config_io import from_mapping
    from rampmerge.rl.ppo_io import PROGRESS_NAME
    from rampmerge.rl.train_sumo import POLICY_NAME, TrainConfig, train_from_config

    torch.set_num_threads(1)
    cfg = from_mapping(
        TrainConfig,
        {
            "workers": 2,
            "ppo": {"iterations": 1, "frames_per_batch": 120, "minibatch_size": 60, "epochs": 1, "seed": 3},
            "env": {"n_slots": 2},
        },
    )
    train_from_config(cfg, tmp_path / "local")
    train_from_config(cfg, tmp_path / "ray", backend="ray", address=local_cluster.address)
    with np.load(tmp_path / "local" / POLICY_NAME) as a, np.load(tmp_path / "ray" / POLICY_NAME) as b:
        assert sorted(a.files) == sorted(b.files)
        for name in a.files:
            np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    local_ckpt = torch.load(tmp_path / "local" / "checkpoint.pt", weights_only=True)
    ray_ckpt = torch.load(tmp_path / "ray" / "checkpoint.pt", weights_only=True)
    for part in ("actor", "critic"):
        for key, value in local_ckpt[part].items():
            assert torch.equal(value, ray_ckpt[part][key]), (part, key)

    def rows(folder: Path) -> list[list[str]]:
        lines = (folder / PROGRESS_NAME).read_text().splitlines()
        header = lines[0].split(",")
        keep = [i for i, h in enumerate(header) if h not in ("wall_s", "env_steps_per_s")]
        return [[line.split(",")[i] for i in keep] for line in lines]

    assert rows(tmp_path / "ray") == rows(tmp_path / "local")


def test_a_node_lost_mid_sweep_costs_no_run_and_no_run_twice(tmp_path, local_cluster, monkeypatch):
    import ray
    from cluster_runners import ATTEMPTS

    path = tmp_path / "where.toml"
    # seed 1 returns at once, so the other node is still in the middle of seed 2 when it is removed
    path.write_text('runner = "where"\nseeds = [1, 2, 3]\n[base]\nsleep_s = 1.5\nquick_seed = 1\n')
    spec = load_sweep(path)
    tasks = capture_tasks(monkeypatch)
    written: list[str] = []
    original = ray_backend.write_returned_run

    def counting(out, plan, result):
        written.append(plan.run_id)
        original(out, plan, result)

    monkeypatch.setattr(ray_backend, "write_returned_run", counting)
    reported: list[str] = []
    removed: list[str] = []

    def progress(outcome, done, total):
        if outcome is None:
            return
        reported.append(outcome.plan.run_id)
        if not removed:  # the other node is busy with a run now (one CPU each): take it away
            first = json.loads((tmp_path / "ray" / "runs" / outcome.plan.run_id / "where.json").read_text())
            name, node = next((n, x) for n, x in local_cluster.workers.items() if x.node_id != first["node_id"])
            attempts = local_cluster.folders[name] / "tmp" / ATTEMPTS
            for _ in range(300):  # until its run has started (its worker process may still be starting)
                if attempts.exists():
                    break
                time.sleep(0.1)
            local_cluster.cluster.remove_node(node, allow_graceful=False)
            del local_cluster.workers[name]
            removed.append(name)

    result = run_sweep(spec, tmp_path / "ray", backend="ray", address=local_cluster.address, progress=progress)
    assert (result.n_ok, result.n_failed) == (3, 0)
    assert len(reported) == len(set(reported)) == 3  # every run reported once ...
    assert sorted(written) == sorted(reported)  # ... and written once
    assert len(tasks) == 3  # the lost task was re-run by Ray (max_retries), not submitted again
    victim_folder = local_cluster.folders[removed[0]]
    started_there = [json.loads(line)["run_id"] for line in (victim_folder / "tmp" / ATTEMPTS).read_text().splitlines()]
    finished = {r: json.loads((tmp_path / "ray" / "runs" / r / "where.json").read_text()) for r in reported}
    lost = [r for r in started_there if finished[r]["node_id"] != local_cluster.workers_ids[removed[0]]]
    assert lost, "no run was in flight on the removed node"
    for w in finished.values():  # nothing ran in a folder of the driver's or with the driver's copy of the code
        assert any(w["cwd"].startswith(str(f)) for f in local_cluster.folders.values()), w
        assert any(w["tmp"].startswith(str(f)) for f in local_cluster.folders.values()), w
        assert not w["run_dir"].startswith(str(tmp_path)), w
        assert not w["rampmerge"].startswith(str(REPO)), w
    assert_no_driver_path(tasks, driver_paths(tmp_path, Path.cwd(), Path.home()))
    assert not ray.is_initialized()  # the sweep disconnected from the cluster
    assert len((tmp_path / "ray" / "runs.csv").read_text().splitlines()) == 4
