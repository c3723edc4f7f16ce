"""A real multi-node Ray cluster on this machine (``ray.cluster_utils.Cluster``): a head without CPUs and two
worker nodes of one CPU each, every node bound to 127.0.0.1, dashboard off, with its own temporary folder,
home and working directory (so a worker that relied on a folder of the driver's would be seen). Shared by the
tests of this folder and stopped after them; skipped without Ray.

Every file Ray writes stays under the fixture's own folder (pytest's temporary folder, or a short one under /tmp
that is removed afterwards when pytest's is too long for Ray's Unix sockets): the nodes' temporary folders, and
the address file ``ray_current_cluster`` that ``Cluster`` writes into Ray's *default* temporary folder
(``$RAY_TMPDIR/ray``, pointed here while the cluster runs). Nothing depends on, or is left in, ``/tmp/ray``.
The test cluster runs without token authentication (``enable_token_auth=False``; docs/cluster.md says why a
real one must not)."""

from __future__ import annotations

import contextlib
import os
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

HERE = str(Path(__file__).resolve().parent)
if HERE not in sys.path:  # the driver resolves the test runner by import (the workers get it shipped)
    sys.path.insert(0, HERE)

from cluster_runners import register  # noqa: E402

register()

# Detect a removed node within ~1 s instead of Ray's default 30 s or so.
FAST_HEALTH_CHECKS = {
    "health_check_period_ms": 200,
    "health_check_failure_threshold": 3,
    "health_check_initial_delay_ms": 0,
}


@dataclass
class LocalCluster:
    cluster: Any
    address: str
    workers: dict[str, Any]
    """Worker node name ("a", "b") -> its Ray node."""
    folders: dict[str, Path]
    """Node name -> its own folder (working directory, home, temporary folder inside)."""
    workers_ids: dict[str, str]
    """Worker node name -> its Ray node id (kept after a test removed the node)."""
    root: Path
    """The folder that holds all of the above and Ray's default temporary folder (``root / "ray"``)."""


MAX_SOCKET_PATH = 107
"""Bytes of a Unix socket's path at most. Ray's live at <node tmp>/<session>/sockets/plasma_store[.N], the
session named session_<date>_<time>_<usec>_<pid> by the process that starts the head: this one."""


def socket_tail() -> int:
    """What follows the fixture's root in the longest socket path of the cluster (a numbered socket at worst)."""
    return len(f"/head/tmp/session_2026-12-31_23-59-59_999999_{os.getpid()}/sockets/plasma_store.9")


def cluster_root(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bool]:
    """The folder for all of the cluster's files and whether the fixture must remove it: a folder of pytest's
    (kept like any test's), or, when that is too long for Ray's sockets, a short new one under /tmp."""
    root = tmp_path_factory.mktemp("r")
    if len(os.fsencode(root)) + socket_tail() <= MAX_SOCKET_PATH:
        return root, False
    return Path(tempfile.mkdtemp(prefix="rr", dir="/tmp")), True


@pytest.fixture(scope="session")
def local_cluster(tmp_path_factory: pytest.TempPathFactory) -> Iterator[LocalCluster]:
    pytest.importorskip("ray")
    from ray.cluster_utils import Cluster

    root, remove_root = cluster_root(tmp_path_factory)
    folders = {name: root / name for name in ("head", "a", "b")}
    for folder in folders.values():
        (folder / "tmp").mkdir(parents=True)
    # Cluster writes the head's address into Ray's default temporary folder ($RAY_TMPDIR/ray, else /tmp/ray),
    # which it does not create: point that default into the root for the cluster's lifetime
    (root / "ray").mkdir()
    env = pytest.MonkeyPatch()
    env.setenv("RAY_TMPDIR", str(root))
    common = {"node_ip_address": "127.0.0.1", "include_dashboard": False, "object_store_memory": 80 * 1024**2}
    cluster = None
    try:
        with contextlib.chdir(folders["head"]):
            cluster = Cluster(
                initialize_head=True,
                head_node_args={
                    **common,
                    "num_cpus": 0,
                    "temp_dir": str(folders["head"] / "tmp"),
                    "_system_config": FAST_HEALTH_CHECKS,
                },
                enable_token_auth=False,
            )
        workers = {}
        for name in ("a", "b"):
            folder = folders[name]
            with contextlib.chdir(folder):  # the raylet, and so its workers, start in the node's own folder
                workers[name] = cluster.add_node(
                    **common,
                    num_cpus=1,
                    resources={f"node_{name}": 1.0},
                    temp_dir=str(folder / "tmp"),
                    env_vars={"HOME": str(folder), "TMPDIR": str(folder / "tmp")},
                )
        cluster.wait_for_nodes()
        ids = {name: node.node_id for name, node in workers.items()}
        yield LocalCluster(cluster, cluster.address, workers, folders, ids, root)
    finally:
        import ray

        if ray.is_initialized():
            ray.shutdown()
        if cluster is not None:
            cluster.shutdown()
        env.undo()
        if remove_root:
            shutil.rmtree(root, ignore_errors=True)
