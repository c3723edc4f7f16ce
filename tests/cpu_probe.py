"""What tests/test_cpu_variants.py runs under each imitated CPU: canaries, then digests of result paths.

Run from the repository root as ``python -m tests.cpu_probe OUT_JSON``; the environment (``NPY_DISABLE_CPU_FEATURES``,
``OPENBLAS_CORETYPE``, ``GLIBC_TUNABLES``) is the variant. It writes one JSON object:

* ``canary``: digests of computations each variant is known to change when it takes effect (numpy's SIMD ``tanh``,
  numpy's ``sin``/``exp`` that call the C library on CPUs without AVX-512, a BLAS product, the C library through
  ``math``), and numpy's view of the CPU's AVX-512;
* ``results``: digests of the toolkit's result paths: the sidelink regression's two merge cases, one coupled V2X
  episode per takeover controller (exact floats and the output files' bytes), an evaluation episode of the full
  policy alone and behind the predictive shield (the output files' bytes);
* ``sumo``: the same first seconds of a native SUMO run (no rampmerge maths in it): where it differs under a variant,
  SUMO's own C++ maths differs (SUMO calls the C library), which rampmerge cannot change.
"""

from __future__ import annotations

import hashlib
import json
import math
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _array_digest(a: np.ndarray) -> str:
    return _digest(np.ascontiguousarray(a, dtype=np.float64).tobytes())


def canaries() -> dict[str, object]:
    from numpy._core._multiarray_umath import __cpu_features__

    rng = np.random.default_rng(0)
    x = rng.uniform(-20.0, 20.0, 200_000)
    a, b = rng.standard_normal((96, 96)), rng.standard_normal((96, 64))
    libm = [f(v) for v in x[:50_000].tolist() for f in (math.sin, math.cos, math.tan, math.atan, math.exp)]
    return {
        "numpy_tanh": _array_digest(np.tanh(x)),
        "numpy_sin_exp_log": _array_digest(np.concatenate([np.sin(x), np.exp(x), np.log(np.abs(x))])),
        "blas": _array_digest(a @ b),
        "libm": _array_digest(np.array(libm)),
        "avx512f": bool(__cpu_features__.get("AVX512F")),
    }


def _rows_digest(rows: list[tuple]) -> str:
    """Every value of every row, floats by their bits."""
    h = hashlib.sha256()
    for row in rows:
        for v in row:
            h.update(struct.pack("<d", v) if isinstance(v, float) else repr(v).encode())
    return h.hexdigest()[:16]


def _folder_digest(folder: Path) -> str:
    h = hashlib.sha256()
    for f in sorted(p for p in folder.rglob("*") if p.is_file()):
        h.update(f.name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def coupled_episodes(tmp: Path) -> dict[str, str]:
    """One V2X-coupled episode (ESB-SPS, 20 interferers, net off) per takeover controller."""
    from rampmerge.config import config_from_dict
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS, run_episode
    from rampmerge.sim.outputs import table, write_csv
    from rampmerge.sim.runner import resolve_net

    out = {}
    controllers = {
        "cacc-tp": {"merge": {"controller": "cacc-tp"}},
        "rl-full": {"merge": {"controller": "rl", "policy": str(ROOT / "models/ppo_merge.npz")}},
        "rl-lateral": {"merge": {"controller": "rl", "policy": str(ROOT / "models/ppo_merge_lateral.npz")}},
    }
    for name, merge in controllers.items():
        config = config_from_dict(
            {
                "sim": {"duration_s": 15.0, "safety_net": False},
                "beliefs": {"mode": "v2x", "interferers": 20},
                "v2x": {"mac": {"scheme": "enhanced"}},
                **merge,
            }
        )
        result = run_episode(config, split_seed(3), resolve_net(config))
        folder = tmp / name
        folder.mkdir()
        write_csv(folder / "trajectories.csv", table(result.trajectory_rows, TRAJECTORY_COLUMNS))
        out[f"coupled-{name}-exact"] = _rows_digest(result.trajectory_rows)
        out[f"coupled-{name}-file"] = _folder_digest(folder)
    return out


def evaluation_episodes(tmp: Path) -> dict[str, str]:
    """``rampmerge evaluate`` of the full policy on one seed, alone and behind the predictive shield."""
    out = {}
    for name, extra in (("alone", []), ("shield", ["--shield", "predictive"])):
        folder = tmp / f"eval-{name}"
        args = ["evaluate", "--policy", str(ROOT / "models/ppo_merge.npz"), "--seeds", "1", "--jobs", "1"]
        args += ["--set", "sim.duration_s=30"]
        subprocess.run(
            [sys.executable, "-m", "rampmerge.cli", *args, *extra, "--quiet", "--out", str(folder)],
            check=True,
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
        )
        out[f"evaluate-{name}"] = _digest(
            (folder / "evaluation_episodes.csv").read_bytes() + (folder / "evaluation.csv").read_bytes()
        )
    return out


def regression_merge() -> dict[str, str]:
    from tests.test_detmath import pinned_digest
    from tests.v2x.test_regression import merge_digest

    out = {f"regression-merge-{scheme}": merge_digest(scheme) for scheme in ("standard", "enhanced")}
    return {**out, "detmath-pinned": pinned_digest()}


def native_sumo() -> str:
    """Seed 3's merge traffic in SUMO alone for 15 s (never commanded: SUMO's car following and SL2015 decide), the
    states SUMO reports, by their bits. rampmerge's maths here is only the frame transform (:mod:`rampmerge.detmath`,
    the same on every CPU), so a difference is SUMO's."""
    from rampmerge.config import config_from_dict
    from rampmerge.nets.frame import load_frame
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import draw_traffic
    from rampmerge.sim.runner import resolve_net
    from rampmerge.sim.session import SumoSession

    config = config_from_dict({"sim": {"duration_s": 15.0}})
    seeds = split_seed(3)
    net = resolve_net(config)
    frame = load_frame(net)
    rows = []
    with SumoSession(config, net, frame, seeds.sumo_seed) as session:
        for spec in draw_traffic(config, seeds, frame):
            session.add_vehicle(spec)
        for _ in range(150):
            session.step()
            rows += [(session.time_s, vid, s.x_m, s.y_m, s.speed_mps) for vid, s in sorted(session.states().items())]
    return _rows_digest(rows)


def main() -> None:
    out_json = Path(sys.argv[1])
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        report = {
            "canary": canaries(),
            "sumo": native_sumo(),
            "results": {**regression_merge(), **coupled_episodes(tmp), **evaluation_episodes(tmp)},
        }
    out_json.write_text(json.dumps(report, indent=1, sort_keys=True))


if __name__ == "__main__":
    main()
