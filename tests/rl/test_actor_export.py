"""Beta actor: samples inside the box, finite log-probs, deterministic = mean; numpy export matches to 1e-6."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import ExplorationType, set_exploration_type

from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.errors import ConfigError
from rampmerge.rl.distributions import ScaledBeta
from rampmerge.rl.export import export_actor_npz, export_checkpoint_npz
from rampmerge.rl.models import BetaHead, NetworkConfig, build_actor


def test_scaled_beta_support_logprob_and_mean():
    c1 = torch.tensor([[1.0, 50.0]])
    c0 = torch.tensor([[50.0, 1.0]])  # mass at the low end of a, at the high end of delta
    dist = ScaledBeta(c1, c0, torch.tensor([-3.0, -0.26]), torch.tensor([3.0, 0.26]))
    x = dist.sample((1000,))
    assert bool((x[..., 0] > -3.0).all()) and bool((x[..., 1] < 0.26).all())
    assert torch.isfinite(dist.log_prob(x)).all()
    assert torch.isfinite(dist.log_prob(torch.tensor([[-3.0, 0.26]]))).all()  # even on the boundary
    assert dist.log_prob(x).shape == (1000, 1)
    np.testing.assert_allclose(dist.mean.numpy(), [[-3.0 + 6.0 / 51.0, -0.26 + 0.52 * 50.0 / 51.0]], rtol=1e-6)


def test_numpy_export_matches_torch_deterministic_actions(tmp_path):
    torch.manual_seed(7)
    cfg = NetworkConfig()
    actor = build_actor(cfg)
    with torch.no_grad():  # non-trivial weights (the default init makes the last layer tiny)
        for p in actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    obs = torch.randn(64, cfg.obs_dim) * 2.0
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        torch_actions = actor(TensorDict({"observation": obs}, batch_size=[64]))["action"].numpy()
    path = export_actor_npz(actor, cfg, tmp_path / "policy.npz")
    policy = NumpyPolicy.load(path)
    np.testing.assert_allclose(policy.act(obs.numpy()), torch_actions, atol=1e-6, rtol=0)
    assert np.all(np.abs(torch_actions[:, 1]) <= math.radians(15.0))
    samples = policy.sample(obs.numpy(), np.random.default_rng(0))
    assert np.all(samples[:, 0] > -3.0) and np.all(samples[:, 0] < 3.0)


def test_policy_file_carries_the_observation_gap_scale(tmp_path):
    """A file records the dx divisor the actor was trained with; format 1 files mean 100 m. The loop's
    observation of a loaded policy uses it, so dx = 10 m reaches a 20-m policy as 0.5."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.wiring import make_takeover

    cfg = NetworkConfig()
    path = export_actor_npz(build_actor(cfg), cfg, tmp_path / "p20.npz", 20.0)
    policy = NumpyPolicy.load(path)
    assert policy.observation_gap_scale_m == 20.0
    with np.load(path) as data:
        legacy = {k: data[k] for k in data.files if k != "observation_gap_scale_m"}
    legacy["format_version"] = np.array(1)
    np.savez(tmp_path / "v1.npz", **legacy)
    assert NumpyPolicy.load(tmp_path / "v1.npz").observation_gap_scale_m == 100.0
    takeover = make_takeover(config_from_dict({"merge": {"controller": "rl", "policy": str(path)}}))
    assert takeover.observation.scales()[5] == 20.0 and takeover.observation.scales()[7] == 20.0


def test_a_lateral_extended_policy_runs_from_its_file_alone(tmp_path):
    """Format 3: the action mode, the observation set and every divisor travel in the file, so a config that
    names it (nothing else: no lateral_only, no observation key) runs it as it was trained, torch and numpy
    agreeing; the takeover steers with it and takes a from CACC."""
    from rampmerge.config import config_from_dict
    from rampmerge.control.mdp import EXTENDED_OBS_DIM, ObservationSpec
    from rampmerge.sim.wiring import make_takeover

    torch.manual_seed(3)
    cfg = NetworkConfig(obs_dim=EXTENDED_OBS_DIM, action_mode="lateral_only")
    actor = build_actor(cfg)
    with torch.no_grad():
        for p in actor.parameters():
            p.add_(0.3 * torch.randn_like(p))
    spec = ObservationSpec(observation_set="extended", gap_scale_m=20.0, x_scale_m=160.0, lateral_speed_scale_mps=1.5)
    path = export_actor_npz(actor, cfg, tmp_path / "lat.npz", spec, 10.0)
    policy = NumpyPolicy.load(path)
    assert policy.lateral_only and policy.observation == spec
    obs = torch.randn(16, EXTENDED_OBS_DIM)
    with set_exploration_type(ExplorationType.DETERMINISTIC), torch.no_grad():
        expected = actor(TensorDict({"observation": obs}, batch_size=[16]))["action"].numpy()
    assert expected.shape == (16, 1)
    np.testing.assert_allclose(policy.act(obs.numpy()), expected, atol=1e-6, rtol=0)
    takeover = make_takeover(config_from_dict({"merge": {"controller": "rl", "policy": str(path)}}))
    assert takeover.lateral_only and takeover.observation.spec() == spec
    assert takeover.observation.scales()[0] == 160.0  # the trained L_m, not this config's 175 m
    assert takeover.rl_bicycle.max_steer_rate_deg_per_s == 10.0  # trained under a limit, run under it
    assert takeover.bicycle.max_steer_rate_deg_per_s is None  # CACC-TP's vehicles keep the config's model


def test_a_checkpoint_exports_with_the_metadata_it_recorded(tmp_path):
    from rampmerge.control.mdp import EXTENDED_OBS_DIM, ObservationSpec
    from rampmerge.rl.export import policy_metadata

    cfg = NetworkConfig(obs_dim=EXTENDED_OBS_DIM, action_mode="lateral_only")
    spec = ObservationSpec(observation_set="extended", gap_scale_m=20.0)
    torch.save({"actor": build_actor(cfg).state_dict(), **policy_metadata(cfg, spec)}, tmp_path / "c.pt")
    policy = NumpyPolicy.load(export_checkpoint_npz(tmp_path / "c.pt", tmp_path / "c.npz"))
    assert policy.lateral_only and policy.observation == spec and policy.obs_dim == EXTENDED_OBS_DIM
    assert torch.load(tmp_path / "c.pt", weights_only=True)["observation_set"] == "extended"


def test_initial_concentrations_follow_the_config():
    """The last bias is softplus^-1(c - 1): the untrained actor's Betas have concentrations ~c (the last
    layer's weights are orthogonal with gain 0.01, so inputs move them only slightly)."""
    torch.manual_seed(0)
    for c in (1.0 + math.log(2.0), 8.0):
        head = next(m for m in build_actor(NetworkConfig(init_concentration=c)).modules() if isinstance(m, BetaHead))
        c1, c0 = head(torch.randn(32, 9))
        np.testing.assert_allclose(c1.detach().numpy(), c, atol=0.05)
        np.testing.assert_allclose(c0.detach().numpy(), c, atol=0.05)


class _Pickled:
    """An object ``weights_only=True`` must refuse (loading it would call ``os.getcwd``)."""

    def __reduce__(self):
        import os

        return (os.getcwd, ())


def _checkpoints(tmp_path):
    """Training-checkpoint look-alikes that export must refuse, by name."""
    cfg = NetworkConfig()
    actor = build_actor(cfg).state_dict()
    torch.save({"actor": actor}, tmp_path / "good.pt")
    good = (tmp_path / "good.pt").read_bytes()
    (tmp_path / "text.pt").write_text("not a checkpoint\n")
    (tmp_path / "empty.pt").write_bytes(b"")
    (tmp_path / "truncated.pt").write_bytes(good[: len(good) // 2])
    torch.save({"actor": _Pickled()}, tmp_path / "pickled.pt")
    torch.save({"actor": np.zeros(3)}, tmp_path / "numpy.pt")  # numpy arrays are pickles, not tensors
    torch.save({"critic": actor}, tmp_path / "no_actor.pt")
    torch.save([1, 2, 3], tmp_path / "list.pt")
    torch.save({"actor": build_actor(NetworkConfig(hidden=(8,))).state_dict()}, tmp_path / "other_shape.pt")
    nan = {k: torch.full_like(v, float("nan")) for k, v in actor.items()}
    torch.save({"actor": nan}, tmp_path / "nan.pt")
    torch.save({"actor": actor, "observation_gap_scale_m": "far"}, tmp_path / "bad_scale.pt")
    names = ("text", "empty", "truncated", "pickled", "numpy", "no_actor", "list", "other_shape", "nan", "bad_scale")
    return [tmp_path / f"{n}.pt" for n in names] + [tmp_path / "missing.pt"]


def test_a_bad_checkpoint_is_a_config_error_naming_the_argument_and_writes_nothing(tmp_path):
    (tmp_path / "in").mkdir()
    for checkpoint in _checkpoints(tmp_path / "in"):
        out = tmp_path / "out" / "p.npz"
        with pytest.raises(ConfigError) as info:
            export_checkpoint_npz(checkpoint, out, field="--policy")
        assert info.value.field == "--policy" and info.value.value == str(checkpoint), checkpoint
        assert "\n" not in str(info.value), checkpoint
        assert not (tmp_path / "out").exists(), checkpoint
    with pytest.raises(ConfigError, match=r"weights_only=True refused it: it pickles posix\.getcwd"):
        export_checkpoint_npz(tmp_path / "in" / "pickled.pt", tmp_path / "p.npz")


def test_export_to_an_unwritable_path_names_the_output(tmp_path):
    torch.save({"actor": build_actor(NetworkConfig()).state_dict()}, tmp_path / "good.pt")
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError) as info:
        export_checkpoint_npz(tmp_path / "good.pt", tmp_path / "file" / "p.npz")
    assert info.value.field == "out"
    path = export_checkpoint_npz(tmp_path / "good.pt", tmp_path / "new" / "p")
    assert path == tmp_path / "new" / "p.npz" and NumpyPolicy.load(path).observation_gap_scale_m == 100.0
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["p.npz"], "no temporary file left"


def test_the_actor_shape_follows_the_env_and_a_contradiction_is_refused():
    """rampmerge train sizes the actor from env.observation and merge.lateral_only (rl/policy_shape.py)."""
    import dataclasses

    from rampmerge.config import ExperimentConfig
    from rampmerge.envs.sumo_env import SumoEnvConfig
    from rampmerge.rl.policy_shape import network_for

    scenario = ExperimentConfig()
    lateral = dataclasses.replace(scenario, merge=dataclasses.replace(scenario.merge, lateral_only=True))
    net = network_for(NetworkConfig(), lateral, SumoEnvConfig(observation="extended"))
    assert (net.obs_dim, net.action_mode, net.action_dim) == (26, "lateral_only", 1)
    assert network_for(NetworkConfig(), scenario, SumoEnvConfig()) == NetworkConfig()
    with pytest.raises(ConfigError, match=r"ppo\.network\.obs_dim"):
        network_for(NetworkConfig(obs_dim=12), scenario, SumoEnvConfig(observation="extended"))
    with pytest.raises(ConfigError, match=r"ppo\.network\.action_mode"):
        network_for(NetworkConfig(action_mode="lateral_only"), scenario, SumoEnvConfig())
