"""What the Ray backend sends a worker (no Ray needed): every file a run reads goes by content, no task names a
path of the driver's machine, and a worker's copies give the run the same inputs."""

from __future__ import annotations

import pickle
import sys
import tempfile
from pathlib import Path

import pytest

from rampmerge.config import config_from_dict
from rampmerge.nets.build import SUMO_NETS_DIR, net_for
from rampmerge.nets.geometry import RampGeometry
from rampmerge.sweep import ray_backend
from rampmerge.sweep.ray_cluster import NET_CACHE_KEY, experiment_inputs, localize, materialize, net_cache_dir
from rampmerge.sweep.runners import get_runner
from rampmerge.sweep.spec import SweepSpec, plan_runs

REPO = Path(__file__).resolve().parents[2]


class FakeRay:
    """``put`` as the object store does it, without a cluster: a reference stands for the bytes."""

    def __init__(self) -> None:
        self.store: dict[str, bytes] = {}

    def put(self, data: bytes) -> str:
        ref = f"ref-{len(self.store)}"
        self.store[ref] = data
        return ref


def driver_inputs(tmp_path: Path) -> dict[str, str]:
    folder = tmp_path / "on-the-driver"
    folder.mkdir()
    net = folder / "my.net.xml"
    net.write_bytes((SUMO_NETS_DIR / "ramp.net.xml").read_bytes())
    policy = folder / "policy.npz"
    policy.write_bytes((REPO / "models" / "ppo_merge.npz").read_bytes())
    bler = folder / "bler.csv"
    bler.write_text("sinr_db,bler\n-10,1.0\n0,0.5\n10,0.0\n")
    return {"net_file": str(net), "policy": str(policy), "bler": str(bler)}


def test_no_task_names_a_driver_path_and_the_worker_copies_are_the_files(tmp_path, monkeypatch):
    paths = driver_inputs(tmp_path)
    base = {
        "net_file": paths["net_file"],
        "merge": {"controller": "rl", "policy": paths["policy"]},
        "v2x": {"reception": {"bler_table": paths["bler"]}},
    }
    spec = SweepSpec(runner="episode", seeds=(1, 2), base=base)
    plans = plan_runs(spec)
    fake = FakeRay()
    reader = ray_backend._InputReader(get_runner("episode").inputs, fake)
    tasks = []
    for plan in plans:
        shipped = reader.shipped(plan)
        assert set(shipped) == {"net_file", "merge.policy", "v2x.reception.bler_table"}
        tasks.append(ray_backend.remote_task_of(plan, get_runner("episode").run, shipped))
    assert len(fake.store) == 3  # each file read and put once for both runs
    blob = pickle.dumps(tasks)
    driver = {str(tmp_path), str(REPO), str(Path.home()), str(Path.cwd())}
    driver |= {p for p in sys.path if len(p) > 1 and Path(p).is_dir()}
    assert not [p for p in driver if p.encode() in blob]

    # a worker node: its own temporary folder and home; it writes the copies and names them in the config
    worker = tmp_path / "worker"
    (worker / "tmp").mkdir(parents=True)
    monkeypatch.setattr(tempfile, "tempdir", str(worker / "tmp"))
    monkeypatch.setenv("HOME", str(worker))
    data = {digest: fake.store[reader.refs[digest]] for digest in reader.refs}
    for task in tasks:
        local = materialize(task["inputs"], data)
        config = config_from_dict(localize(task["config"], local))  # validates: the net file exists here
        assert Path(config.net_file).read_bytes() == Path(paths["net_file"]).read_bytes()
        assert Path(config.merge.policy).read_bytes() == Path(paths["policy"]).read_bytes()
        assert Path(config.v2x.reception.bler_table).read_bytes() == Path(paths["bler"]).read_bytes()
        assert all(Path(p).is_relative_to(worker) for p in local.values())


def test_a_built_net_goes_where_the_worker_looks_for_it():
    geometry = RampGeometry(ramp_angle_deg=9.0)
    config = config_from_dict({"geometry": {"ramp_angle_deg": 9.0}}).to_dict()
    inputs = experiment_inputs(config)
    ((key, path),) = inputs.items()
    assert key.startswith(NET_CACHE_KEY) and Path(path) == net_for(geometry)
    assert net_cache_dir() / key[len(NET_CACHE_KEY) :] == net_for(geometry)  # nets.build.net_for's cache


def test_a_returned_file_outside_its_run_folder_is_refused(tmp_path):
    plan = plan_runs(SweepSpec(runner="episode", seeds=(1,), base={"sim": {"duration_s": 1.0}}))[0]
    with pytest.raises(ValueError, match="outside its folder"):
        ray_backend.write_returned_run(tmp_path, plan, {"status": "ok", "metrics": {}, "files": {"../x": b""}})
