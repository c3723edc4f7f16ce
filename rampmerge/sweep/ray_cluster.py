"""What a Ray cluster's workers need from the driver, and nothing of its disk: code through Ray's runtime
environment, every file a run reads by path by content through the object store.

Used by the sweep's Ray backend (:func:`rampmerge.sweep.ray_backend.run_ray`, which ``rampmerge sweep`` and
``rampmerge evaluate`` run on) and the Ray env workers of ``rampmerge train`` (:mod:`rampmerge.envs.ray_workers`).
Numpy-free and torch-free: importing it costs nothing, Ray itself is imported only by the functions that need it.

Why by content: the nodes of a lab cluster share no folder with the driver (and the driver's paths mean nothing
there). So a by-path input (the built net, a ``net_file``, a policy ``.npz``, a BLER CSV) is read on the driver,
hashed (sha256), put once into the object store and written on each node into a node-local cache named by its
digest; the worker's copy of the config names that copy. The run's identity, its ``run.json`` and
``summary.json`` and the tables keep the driver's config: the worker never sees the driver's paths.

Why the built net goes into the node's net cache instead of a ``net_file``: the run then resolves its net by its
geometry as it does locally, its config is unchanged, and so is every number derived from it (the summary's
``config_hash`` hashes the config). A ``net_file``, a policy or a BLER CSV named in the config has to be named
by its local copy on the worker; the config hash counts such a file by its content, and the driver puts its own
paths back into the files the run returns (:func:`rampmerge.sweep.ray_backend.write_returned_run`).

Why ``py_modules`` only: cluster nodes may have no internet for pip; the nodes need the same Python packages
(numpy, pandas, SUMO, torch for training) installed, rampmerge's own code (and a runner's module that is not
installed) travels with the job.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import os
import socket
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from rampmerge.atomic import write_bytes_atomic
from rampmerge.errors import ConfigError

log = logging.getLogger(__name__)

RAY_MAX_RETRIES = 3
"""Times Ray re-runs a task whose worker process or node died (Ray's own default for tasks)."""

NET_CACHE_KEY = "net-cache:"
"""Prefix of an input that goes into the node's net cache under the name that follows (no config key)."""

INPUT_CACHE = "rampmerge-inputs"
"""Folder under the node's temporary folder that holds the shipped inputs, one sub-folder per sha256."""

LOCALHOST = "127.0.0.1"
JOB_MARKER = "RAMPMERGE_JOB"

ShippedInputs = dict[str, tuple[str, str]]
"""Input key (a dotted config key, or :data:`NET_CACHE_KEY` + file name) -> (sha256, file name)."""


def require_ray(field: str = "--backend") -> Any:
    """The ``ray`` module, or the one-line error that says how to install it."""
    try:
        import ray
    except ImportError:
        raise ConfigError(field, "ray", "installed Ray (pip install 'rampmerge[ray]')") from None
    return ray


BACKENDS = ("local", "ray")
"""Where sweeps, evaluations and training's env workers run: local processes, or Ray tasks and actors on a cluster;
both give the same results (a training's learner always runs on the driver)."""


def check_backend(backend: str, address: str | None) -> None:
    """The one-line errors of ``--backend`` / ``--address`` for sweep, evaluate and train, before any file is
    written: a known backend, an address only with Ray, an address that answers, Ray installed."""
    if backend not in BACKENDS:
        raise ConfigError("--backend", backend, " or ".join(BACKENDS))
    if address is not None and backend != "ray":
        raise ConfigError("--address", address, "only with --backend ray")
    if backend == "ray":
        if address is not None:
            check_address(address)  # before importing Ray, which takes seconds
        require_ray()


CONNECT_TIMEOUT_S = 10.0
"""How long a cluster address may take to answer a TCP connection before it counts as unreachable (Ray's own
``ray.init`` waits on an address that never answers)."""


def check_address(address: str, field: str = "--address") -> None:
    """A one-line error, before anything is written, for a cluster address nothing answers at: ``HOST:PORT`` (the
    GCS, ``ray start --head``'s port) or ``ray://HOST:PORT`` (Ray Client) must accept a TCP connection within
    :data:`CONNECT_TIMEOUT_S`; ``auto`` (the cluster this machine's ``ray start`` registered) is Ray's to find."""
    if address == "auto":
        return
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    host = host.strip("[]")
    if not sep or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(field, address, "HOST:PORT, ray://HOST:PORT or auto")
    try:
        with socket.create_connection((host, int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        reason = (
            f"nothing answered within {CONNECT_TIMEOUT_S:g} s"
            if isinstance(exc, TimeoutError)
            else (exc.strerror or type(exc).__name__).lower()
        )
        raise ConfigError(field, address, f"the address of a running Ray cluster ({reason})") from None


def connect(address: str | None, num_cpus: int | None, targets: Iterable[str] = (), field: str = "--address") -> bool:
    """Connect to the cluster at ``address``, or start a local Ray instance of ``num_cpus`` CPUs bound to the
    loopback address with no dashboard, as a job whose runtime env ships the code (:func:`code_runtime_env`
    of ``targets``: Ray uploads local folders only for a whole job). Returns whether this call connected (its
    caller then shuts Ray down); an already initialized Ray is used as it is, with its own runtime env."""
    ray = require_ray()
    if ray.is_initialized():
        return False
    with tempfile.TemporaryDirectory(prefix="rampmerge-job-") as empty:
        # A working_dir of its own (empty but for a marker): without one Ray puts the driver's current folder on
        # every worker's import path, and the workers start in a folder of the job's on their own node.
        (Path(empty) / JOB_MARKER).write_text("the working folder of a rampmerge Ray job\n")
        env = {**code_runtime_env(targets), "working_dir": empty}
        if address:
            check_address(address, field)
            try:
                with _loopback(ray, _is_loopback(address)):
                    ray.init(address=address, runtime_env=env, logging_level=logging.WARNING)
            except (ConnectionError, RuntimeError, ValueError, TimeoutError) as exc:  # Ray's for a bad address
                raise ConfigError(field, address, f"a reachable Ray cluster ({type(exc).__name__})") from None
            if not token_auth_enabled():
                log.warning(UNAUTHENTICATED_WARNING, address)
        else:
            with _loopback(ray, True):
                ray.init(
                    address="local",  # a new instance, never a cluster that happens to run on this machine
                    num_cpus=num_cpus or len(os.sched_getaffinity(0)),
                    include_dashboard=False,
                    logging_level=logging.WARNING,
                    runtime_env=env,
                    _node_ip_address=LOCALHOST,
                )
    return True


UNAUTHENTICATED_WARNING = (
    "the Ray cluster at %s runs without token authentication: anyone who can reach its ports can run code on it "
    "(start it with RAY_AUTH_MODE=token on a private interface: docs/cluster.md)"
)


def token_auth_enabled() -> bool:
    """Whether this driver, connected to a cluster, talks to it with token authentication: Ray refuses a driver
    whose mode (``RAY_AUTH_MODE``; token unless set to disabled in Ray 2.61) is not the cluster's, so a connected
    driver's mode is the cluster's. A Ray without token authentication has none."""
    try:
        from ray._private.authentication.authentication_utils import is_token_auth_enabled
    except ImportError:
        return False
    return bool(is_token_auth_enabled())


def _is_loopback(address: str) -> bool:
    host = address.removeprefix("ray://").rsplit(":", 1)[0].strip("[]")
    return host in ("localhost", "::1") or host.startswith("127.")


@contextmanager
def _loopback(ray: Any, on: bool) -> Iterator[None]:
    """Keep Ray on the loopback address while it starts or connects: it replaces 127.0.0.1 by this host's
    network address (``services.resolve_ip_for_localhost``) unless its cluster switch is off (the switch that
    ``RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0`` sets at import). A Ray without the switch is left as it is (a test
    checks that a local instance listens on 127.0.0.1)."""
    constants = getattr(getattr(ray, "_private", None), "ray_constants", None)
    if not on or constants is None or not hasattr(constants, "ENABLE_RAY_CLUSTER"):
        yield
        return
    saved = constants.ENABLE_RAY_CLUSTER
    constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        constants.ENABLE_RAY_CLUSTER = saved


def _is_installed(path: Path) -> bool:
    return any(part in ("site-packages", "dist-packages") for part in path.parts)


def code_runtime_env(targets: Iterable[str] = ()) -> dict[str, Any]:
    """The runtime environment that ships the code: rampmerge's package, and the top-level module of each
    ``"module:function"`` target that is not installed (a runner next to the driver's code, a test's runner)."""
    package = Path(__file__).resolve().parents[1]
    modules = [str(package)]
    for target in targets:
        top = target.split(":", 1)[0].split(".", 1)[0]
        if top == package.name:
            continue
        spec = importlib.util.find_spec(top)
        if spec is None:
            continue  # the worker's import will say so, as a run's error
        location = Path(next(iter(spec.submodule_search_locations or ()), "") or spec.origin or "")
        if location.name and location.exists() and not _is_installed(location) and str(location) not in modules:
            modules.append(str(location))
    return {"py_modules": modules, "excludes": ["__pycache__", "*.pyc"]}


def get_dotted(config: Mapping[str, Any], dotted: str) -> Any:
    node: Any = config
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _set_dotted(config: dict[str, Any], dotted: str, value: Any) -> None:
    *parents, last = dotted.split(".")
    node = config
    for part in parents:
        node[part] = dict(node[part])  # copied on the way down: the caller's mapping is never changed
        node = node[part]
    node[last] = value


def experiment_inputs(config: Mapping[str, Any], prefix: str = "") -> dict[str, str]:
    """The files a run of the resolved :class:`~rampmerge.config.ExperimentConfig` mapping at ``prefix`` (``""``
    or e.g. ``"experiment."``) reads by path, as input key -> path on this machine: the net (``net_file``, else
    the geometry's built net, which must exist: the runner's ``prepare`` builds it), ``merge.policy`` and a BLER
    CSV (``v2x.reception.bler_table`` when it names a file)."""
    from rampmerge.config import FILE_FIELDS
    from rampmerge.nets.build import geometry_key, net_for
    from rampmerge.nets.geometry import RampGeometry

    experiment = get_dotted(config, prefix[:-1]) if prefix else config
    if not isinstance(experiment, Mapping):
        return {}
    inputs: dict[str, str] = {}
    if experiment.get("net_file"):
        inputs[f"{prefix}net_file"] = str(experiment["net_file"])
    else:
        from rampmerge.config_io import from_mapping

        geometry = from_mapping(RampGeometry, dict(experiment.get("geometry", {})))
        inputs[f"{NET_CACHE_KEY}ramp_{geometry_key(geometry)}.net.xml"] = str(net_for(geometry))
    for dotted in (f for f in FILE_FIELDS if f != "net_file"):  # the net is handled above
        value = get_dotted(experiment, dotted)
        if isinstance(value, str) and value and Path(value).is_file():
            inputs[f"{prefix}{dotted}"] = value
    return inputs


def read_inputs(paths: Mapping[str, str]) -> tuple[ShippedInputs, dict[str, bytes]]:
    """Read every input on the driver: (key -> (sha256, file name), sha256 -> bytes)."""
    shipped: ShippedInputs = {}
    blobs: dict[str, bytes] = {}
    for key, path in paths.items():
        data = Path(path).read_bytes()
        digest = hashlib.sha256(data).hexdigest()
        name = key[len(NET_CACHE_KEY) :] if key.startswith(NET_CACHE_KEY) else Path(path).name
        shipped[key] = (digest, name)
        blobs[digest] = data
    return shipped, blobs


def placeholder(digest: str, name: str) -> str:
    """What stands in a task's config for a shipped file until the worker puts its local copy there."""
    return f"<shipped:{digest}:{name}>"


def ship_config(config: Mapping[str, Any], shipped: ShippedInputs) -> dict[str, Any]:
    """``config`` with each shipped file's path replaced by its :func:`placeholder` (what a task carries)."""
    out = dict(config)
    for key, (digest, name) in shipped.items():
        if not key.startswith(NET_CACHE_KEY):
            _set_dotted(out, key, placeholder(digest, name))
    return out


def net_cache_dir() -> Path:
    """Where :func:`rampmerge.nets.build.net_for` looks for a built net on this node (its cache folder; a test
    checks the two agree)."""
    from rampmerge.nets.build import SUMO_NETS_DIR

    return SUMO_NETS_DIR / "cache" if SUMO_NETS_DIR.is_dir() else Path.home() / ".cache" / "rampmerge" / "nets"


def _install(path: Path, data: bytes) -> None:
    """``data`` at ``path`` unless it is there already (atomically: workers of one node may race)."""
    try:
        if path.read_bytes() == data:
            return
    except OSError:
        pass
    write_bytes_atomic(path, data)


def materialize(shipped: ShippedInputs, blobs: Mapping[str, bytes]) -> dict[str, str]:
    """On a worker: write each shipped input on this node (checked against its digest) and return input key
    -> local path. Nets go into the node's net cache, other files into ``<tmp>/rampmerge-inputs/<sha256>/``."""
    local: dict[str, str] = {}
    for key, (digest, name) in shipped.items():
        data = blobs[digest]
        if hashlib.sha256(data).hexdigest() != digest:
            raise ConfigError(key, name, f"the file of sha256 {digest} (its bytes changed in transit)")
        if key.startswith(NET_CACHE_KEY):
            path = net_cache_dir() / name
        else:
            path = Path(tempfile.gettempdir()) / INPUT_CACHE / digest / name
        _install(path, data)
        local[key] = str(path)
    return local


def localize(config: Mapping[str, Any], local: Mapping[str, str]) -> dict[str, Any]:
    """``config`` (a task's) with each shipped file's placeholder replaced by its local copy."""
    out = dict(config)
    for key, path in local.items():
        if not key.startswith(NET_CACHE_KEY):
            _set_dotted(out, key, path)
    return out
