"""The files a user hands the toolkit, truncated and bit-flipped: a policy ``.npz``, a training checkpoint ``.pt``
and a BLER table CSV. Every damaged copy either loads into something valid or is refused with a one-line
:class:`ConfigError` naming the field; no other exception gets out (it would reach the user as a traceback).

A seeded loop, not hypothesis: the same few hundred mutations every run, each a few milliseconds; a failure
names its seed and mutation so it can be replayed.
"""

from __future__ import annotations

import io
import random
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
import pytest

from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.errors import ConfigError
from rampmerge.v2x.bler import BUILTIN_TABLES, BlerTable, load_bler_csv

REPO = Path(__file__).resolve().parents[1]
POLICY = REPO / "models" / "ppo_merge.npz"
SEED = 20261222


def mutations(data: bytes, n_truncations: int, n_flips: int, seed: int = SEED) -> Iterator[tuple[str, bytes]]:
    """(what was done, the damaged bytes): cuts at evenly spread and at random lengths (the empty file and the
    last byte off included), single bit flips anywhere, and bursts of flipped bytes."""
    rng = random.Random(seed)
    cuts = {0, 1, len(data) - 1, *np.linspace(0, len(data) - 1, n_truncations // 2).astype(int).tolist()}
    cuts |= {rng.randrange(len(data)) for _ in range(n_truncations // 2)}
    for cut in sorted(cuts):
        yield f"truncated to {cut} bytes", data[:cut]
    for _ in range(n_flips):
        at, bit = rng.randrange(len(data)), rng.randrange(8)
        damaged = bytearray(data)
        damaged[at] ^= 1 << bit
        yield f"bit {bit} of byte {at} flipped", bytes(damaged)
    for _ in range(n_flips // 4):
        at = rng.randrange(len(data))
        damaged = bytearray(data)
        for i in range(at, min(at + rng.randrange(1, 16), len(data))):
            damaged[i] = rng.randrange(256)
        yield f"bytes from {at} scrambled", bytes(damaged)


def check_each(
    tmp_path: Path, name: str, data: bytes, load: Callable[[Path], object], valid: Callable[[object], None], **kw: int
) -> dict[str, int]:
    """Write each mutation of ``data`` to ``tmp_path / name`` and load it: a ConfigError of one line, or a result
    ``valid`` accepts. Returns how many of each there were (the loop must exercise both where it can)."""
    path = tmp_path / name
    counts = {"refused": 0, "loaded": 0}
    for what, damaged in mutations(data, **kw):
        path.write_bytes(damaged)
        try:
            result = load(path)
        except ConfigError as exc:
            message = str(exc)
            assert "\n" not in message and exc.field and len(message) < 2000, (what, message)
            counts["refused"] += 1
        except Exception as exc:  # the point of the test: nothing else may get out
            pytest.fail(f"{name} {what}: {type(exc).__name__}: {exc}")
        else:
            valid(result)
            counts["loaded"] += 1
    return counts


def valid_policy(policy: object) -> None:
    assert isinstance(policy, NumpyPolicy)
    obs = np.zeros((3, policy.obs_dim))
    action = policy.act(obs)
    assert np.all(np.isfinite(action))
    assert np.all(action >= policy.action_low) and np.all(action <= policy.action_high)


def test_damaged_policy_npz_loads_or_is_one_line(tmp_path):
    counts = check_each(
        tmp_path, "policy.npz", POLICY.read_bytes(), NumpyPolicy.load, valid_policy, n_truncations=60, n_flips=400
    )
    assert counts["refused"] > 100 and counts["loaded"] > 0, counts  # a flip in the weights still loads


def test_damaged_policy_npz_is_one_line_for_the_evaluation_digest_too(tmp_path):
    """``rampmerge evaluate`` and the sweep's ``evaluate`` runner digest the policy's arrays at planning (in the
    parent, before any worker): the same file damage is the same one-line error there."""
    from rampmerge.sim.evaluate import policy_digest

    def digest(path: Path) -> str:
        out = policy_digest(str(path))
        assert out is not None
        return out

    def valid_digest(result: object) -> None:
        assert isinstance(result, str) and len(result) == 64

    counts = check_each(
        tmp_path, "policy.npz", POLICY.read_bytes(), digest, valid_digest, n_truncations=20, n_flips=120
    )
    assert counts["refused"] > 20, counts


def checkpoint_bytes() -> bytes:
    """A checkpoint as rampmerge train writes one: the actor's state and what its export needs."""
    torch = pytest.importorskip("torch")
    from rampmerge.control.mdp import ObservationSpec
    from rampmerge.rl.export import policy_metadata
    from rampmerge.rl.models import NetworkConfig, build_actor

    torch.manual_seed(0)
    cfg = NetworkConfig(hidden=(8, 8))
    buffer = io.BytesIO()
    torch.save({"actor": build_actor(cfg).state_dict(), **policy_metadata(cfg, ObservationSpec())}, buffer)
    return buffer.getvalue()


def test_damaged_checkpoint_exports_or_is_one_line(tmp_path):
    from rampmerge.rl.export import export_checkpoint_npz
    from rampmerge.rl.models import NetworkConfig

    out = tmp_path / "exported.npz"

    def export(path: Path) -> Path:
        out.unlink(missing_ok=True)
        return export_checkpoint_npz(path, out, NetworkConfig(hidden=(8, 8)), field="--policy")

    def exported_is_a_policy(path: object) -> None:
        valid_policy(NumpyPolicy.load(Path(str(path))))

    counts = check_each(
        tmp_path, "checkpoint.pt", checkpoint_bytes(), export, exported_is_a_policy, n_truncations=30, n_flips=100
    )
    assert counts["refused"] > 30 and counts["loaded"] > 0, counts


def test_damaged_checkpoint_without_a_network_config_is_one_line(tmp_path):
    """Without the caller's network config (``rampmerge export``, ``evaluate --policy x.pt``) the checkpoint's
    own ``obs_dim`` and ``action_mode`` build the actor: damaged ones must not build a wrong or huge one."""
    from rampmerge.rl.export import export_checkpoint_npz

    torch = pytest.importorskip("torch")
    from rampmerge.control.mdp import ObservationSpec
    from rampmerge.rl.export import policy_metadata
    from rampmerge.rl.models import NetworkConfig, build_actor

    cfg = NetworkConfig()
    out = tmp_path / "exported.npz"
    path = tmp_path / "checkpoint.pt"
    for bad in ("9", [9], 2**40, -1, 0, torch.tensor([1, 2]), None, 1.5, True):
        buffer = io.BytesIO()
        state = {"actor": build_actor(cfg).state_dict(), **policy_metadata(cfg, ObservationSpec()), "obs_dim": bad}
        torch.save(state, buffer)
        path.write_bytes(buffer.getvalue())
        with pytest.raises(ConfigError) as info:
            export_checkpoint_npz(path, out, field="--policy")
        assert info.value.field == "--policy" and "obs_dim" in str(info.value), (bad, str(info.value))
        assert not out.exists()


def bler_csv(table: BlerTable) -> bytes:
    rows = "".join(f"{s!r},{b!r}\n" for s, b in zip(table.sinr_db, table.bler, strict=True))
    return ("sinr_db,bler\n" + rows).encode()


def valid_table(table: object) -> None:
    assert isinstance(table, BlerTable)
    values = table.at(np.linspace(-20.0, 40.0, 61))
    assert np.all(np.isfinite(values)) and np.all((values >= 0.0) & (values <= 1.0))


def test_damaged_bler_table_loads_or_is_one_line(tmp_path):
    table = next(iter(BUILTIN_TABLES.values()))
    counts = check_each(
        tmp_path, "bler.csv", bler_csv(table), load_bler_csv, valid_table, n_truncations=60, n_flips=400
    )
    assert counts["refused"] > 50 and counts["loaded"] > 50, counts


def test_damaged_bler_table_named_by_a_config_is_one_line(tmp_path):
    """Through the config, as a user gives one (``v2x.reception.bler_table = "file.csv"``)."""
    from rampmerge.v2x.bler import resolve_bler_table

    table = next(iter(BUILTIN_TABLES.values()))
    counts = check_each(
        tmp_path,
        "bler.csv",
        bler_csv(table),
        lambda path: resolve_bler_table(str(path), 10),
        valid_table,
        n_truncations=10,
        n_flips=60,
        seed=SEED + 1,
    )
    assert counts["refused"] > 5, counts
