"""Merge takeover in the loop: CACC-TP baseline, moveToXY = bicycle pose, handover at P and back at O, RL env."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from rampmerge.config import config_from_dict
from rampmerge.control.takeover import MergeControl
from rampmerge.errors import ConfigError
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import Episode, run_episode

CACC_TP = {"merge": {"controller": "cacc-tp"}}


@pytest.fixture(scope="module")
def cacc_tp_run(default_net):
    config = config_from_dict(CACC_TP)
    return config, run_episode(config, split_seed(1), default_net)


def test_cacc_tp_merges_every_ramp_vehicle_without_violation(cacc_tp_run):
    _, result = cacc_tp_run
    ramp = {s.vehicle_id for s in result.specs if s.origin == "ramp"}
    assert set(result.merge_outcomes) == ramp and len(ramp) >= 5
    assert set(result.merge_outcomes.values()) == {"success"}
    assert not [e for e in result.events if e[1] in ("hard_violation", "collision")]
    assert result.collisions == []


def test_handover_at_p_and_back_to_cacc_at_o(cacc_tp_run, default_frame):
    config, result = cacc_tp_run
    for vid in result.merge_outcomes:
        events = [e for e in result.events if e[2] == vid and e[1] == "handover"]
        assert [e[4] for e in events] == ["cacc->cacc-tp", "cacc-tp->cacc"]
        rows = [r for r in result.trajectory_rows if r[1] == vid]
        modes = [r[12] for r in rows]
        first_tp = modes.index("cacc-tp")
        last_tp = len(modes) - 1 - modes[::-1].index("cacc-tp")
        assert rows[first_tp][4] == default_frame.acceleration_lane_id  # taken over on the acceleration lane (P)
        assert all(m == "cacc-tp" for m in modes[first_tp : last_tp + 1])
        assert all(m in ("cacc", "free") for m in modes[last_tp + 1 :]) and last_tp + 1 < len(modes)
        # handed back once the rear axle passed O: the front bumper is then a vehicle length past it
        assert rows[last_tp + 1][6] >= config.vehicle.length_m - 1e-6 and rows[last_tp][6] < 0.0 + 4.5 + 2.5
        assert rows[last_tp + 1][3] == "MAIN"
        steer = [r[11] for r in rows]
        assert all(np.isfinite(steer[first_tp : last_tp + 1])) and np.isnan(steer[last_tp + 1])


def test_move_to_xy_pose_equals_bicycle_pose(default_net):
    config = config_from_dict({**CACC_TP, "sim": {"duration_s": 8.0}})
    checked = 0
    with Episode(config, split_seed(2), default_net) as ep:
        while ep.advance():
            tk: MergeControl = ep.takeover
            for vid, mv in ep.referee.active.items():
                if len(mv.steers) == 0:
                    continue  # just taken over: the pose is SUMO's own
                x, y, phi = tk.front_bumper(mv)
                s = ep.truth[vid]
                assert abs(s.x_m - x) < 1e-6 and abs(s.y_m - y) < 1e-6
                assert abs(s.heading_rad - phi) < 1e-6
                checked += 1
            ep.actuate()
    assert checked > 50


def test_rl_needs_a_policy_and_unknown_merge_keys_are_rejected():
    with pytest.raises(ConfigError, match=r"merge\.policy"):
        config_from_dict({"merge": {"controller": "rl"}})
    with pytest.raises(ConfigError, match=r"merge\.steer"):
        config_from_dict({"merge": {"steer": 1}})
    with pytest.raises(ConfigError, match=r"merge\.controller"):
        config_from_dict({"merge": {"controller": "pid"}})


def test_default_stays_sumo_lane_changing(default_net):
    config = config_from_dict({"sim": {"duration_s": 3.0}})
    assert config.merge.controller == "sumo-lc"
    result = run_episode(config, split_seed(1), default_net)
    assert result.merge_outcomes == {} and not [e for e in result.events if e[1] == "handover"]


def test_sumo_env_protocol_and_determinism():
    from rampmerge.envs.sumo_env import SumoEnvConfig, SumoMergeEnv

    config = config_from_dict({"sim": {"duration_s": 12.0}})

    def roll(seed):
        env = SumoMergeEnv(config, SumoEnvConfig(n_slots=3))
        obs, valid = env.reset(seed)
        assert obs.shape == (3, 9) and valid.any()
        out, outcomes = [obs], []
        for _ in range(400):
            act = np.tile([0.5, 0.02], (3, 1))  # gentle left steer: some merge, some leave the road
            res = env.step(act)
            assert np.isfinite(res.reward).all() and np.isfinite(res.obs).all()
            assert not (res.valid & ~np.isfinite(res.next_obs).all(axis=1)).any()
            outcomes += [o for o in res.outcome if o]
            out.append(res.obs)
            if res.episode_over:
                break
        env.close()
        return np.stack(out), outcomes

    a, outcomes = roll(3)
    b, _ = roll(3)
    np.testing.assert_array_equal(a, b)
    assert outcomes and set(outcomes) <= {"success", "collision", "road_edge", "timeout"}


def test_run_with_an_rl_policy_does_not_import_torch(tmp_path):
    """The numpy export drives ``rampmerge run``: torch is never imported."""
    argv = ["run", "--config", str(tmp_path / "c.toml"), "--seed", "1", "--out", str(tmp_path / "o")]
    code = (
        "import sys; from rampmerge.cli import main; "
        f"rc = main({argv!r}); "
        "assert rc == 0; assert 'torch' not in sys.modules, 'torch imported'"
    )
    policy = tmp_path / "p.npz"
    _write_random_policy(policy)
    (tmp_path / "c.toml").write_text(f'[sim]\nduration_s = 5.0\n[merge]\ncontroller = "rl"\npolicy = "{policy}"\n')
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    summary = (tmp_path / "o" / "summary.csv").read_text()
    assert "merge_successes" in summary


def _write_random_policy(path):
    rng = np.random.default_rng(0)
    np.savez(
        path,
        W0=rng.normal(0, 0.1, (8, 9)).astype(np.float32),
        b0=np.zeros(8, np.float32),
        W1=rng.normal(0, 0.1, (4, 8)).astype(np.float32),
        b1=np.zeros(4, np.float32),
        n_layers=np.array(2),
        action_low=np.array([-3.0, -0.2617993877991494]),
        action_high=np.array([3.0, 0.2617993877991494]),
        activation=np.array("tanh"),
        format_version=np.array(1),
    )


def test_steering_rate_limit_bounds_the_applied_steering_in_the_loop(default_net):
    """With merge.max_steer_rate_deg_per_s the shipped policy's steering changes by at most rate x dT per step."""
    limit_deg_per_s = 5.0

    def steering_steps(extra):
        config = config_from_dict({"merge": {"controller": "rl", "policy": "models/ppo_merge.npz", **extra},
                                   "sim": {"duration_s": 15.0}})  # fmt: skip
        result = run_episode(config, split_seed(2), default_net)
        by_vehicle = {}
        for r in result.trajectory_rows:
            if r[12] == "rl":
                by_vehicle.setdefault(r[1], []).append(r[11])
        steps = np.concatenate([np.abs(np.diff(s)) for s in by_vehicle.values() if len(s) > 1])
        return steps, result.max_abs_lateral_jerk_mps3

    limited, limited_jerk = steering_steps({"max_steer_rate_deg_per_s": limit_deg_per_s})
    free, free_jerk = steering_steps({})
    assert limited.size > 20 and free.size > 20
    assert limited.max() <= np.radians(limit_deg_per_s) * 0.1 + 1e-9
    assert free.max() > np.radians(limit_deg_per_s) * 0.1  # the policy alone steers faster
    # d/dt (v^2 tan(delta) / L) = (2 v a tan(delta) + v^2 sec^2(delta) d(delta)/dt) / L: with the rate limit,
    # v <= 25 m/s, |a| <= 3 m/s^2 and |delta| <= 15 degrees the summary's peak lateral jerk is bounded
    d = np.radians(15.0)
    bound = (2 * 25.0 * 3.0 * np.tan(d) + 25.0**2 / np.cos(d) ** 2 * np.radians(limit_deg_per_s)) / 4.5
    assert 0.0 < limited_jerk <= bound and np.isfinite(free_jerk)


def _write_constant_policy(path, accel_c=(10.0, 1.1), steer_c=(6.0, 5.0)):
    """An actor whose Beta concentrations are fixed by the last bias: (c1, c0) for a and for delta."""

    def inverse_softplus(c):
        return np.log(np.expm1(c - 1.0))

    b1 = inverse_softplus(np.array([accel_c[0], steer_c[0], accel_c[1], steer_c[1]]))
    np.savez(
        path,
        W0=np.zeros((8, 9), np.float32),
        b0=np.zeros(8, np.float32),
        W1=np.zeros((4, 8), np.float32),
        b1=b1.astype(np.float32),
        n_layers=np.array(2),
        action_low=np.array([-3.0, -0.2617993877991494]),
        action_high=np.array([3.0, 0.2617993877991494]),
        activation=np.array("tanh"),
        format_version=np.array(1),
    )
    return -3.0 + 6.0 * accel_c[0] / sum(accel_c), -0.2617993877991494 + 0.5235987755982988 * steer_c[0] / sum(steer_c)


@pytest.mark.parametrize("lateral_only", [True, False])
def test_lateral_only_takes_the_acceleration_from_cacc_and_the_steering_from_the_policy(
    default_net, tmp_path, monkeypatch, lateral_only
):
    """merge.lateral_only: a = SUMO's CACC answer (v_cacc - v) / dT, clipped; delta = the policy's. Without it
    both come from the policy (here a constant 2.4 m/s^2 and 1.36 degrees)."""
    policy_accel, policy_steer = _write_constant_policy(tmp_path / "p.npz")
    config = config_from_dict({"merge": {"controller": "rl", "policy": str(tmp_path / "p.npz"),
                                         "lateral_only": lateral_only}, "sim": {"duration_s": 12.0}})  # fmt: skip
    seen = []
    command = MergeControl.command

    def spy(self, mv, believed, cacc_speed_mps, action):
        v = float(mv.state.speed_mps[0])
        command(self, mv, believed, cacc_speed_mps, action)
        seen.append((v, cacc_speed_mps, mv.last_accel_mps2, mv.steers[-1]))

    monkeypatch.setattr(MergeControl, "command", spy)
    run_episode(config, split_seed(2), default_net)
    v, v_cacc, accel, steer = (np.array(c) for c in zip(*seen, strict=True))
    assert len(seen) > 50
    np.testing.assert_allclose(steer, policy_steer, atol=1e-6)  # the policy's either way (float32 weights)
    if lateral_only:
        dt, vehicle = config.sim.step_length_s, config.vehicle
        expected = np.clip((v_cacc - v) / dt, -vehicle.decel_mps2, vehicle.accel_mps2)
        np.testing.assert_allclose(accel, expected, atol=1e-9)
        assert np.abs(accel - policy_accel).max() > 0.5  # CACC's answer, not the policy's
    else:
        np.testing.assert_allclose(accel, policy_accel, atol=1e-5)


def test_a_taken_over_vehicles_speed_and_acceleration_are_its_bicycle_models(cacc_tp_run):
    """SUMO keeps reporting the speed a vehicle had before moveToXY took it over (and zero acceleration); the
    loop's truth, the trajectories and the objective must carry the bicycle model's, which the pose follows."""
    config, result = cacc_tp_run
    dt = config.sim.step_length_s
    checked = 0
    for vid in result.merge_outcomes:
        rows = [r for r in result.trajectory_rows if r[1] == vid and r[12] == "cacc-tp"]
        speeds = np.array([r[8] for r in rows])
        accels = np.array([r[9] for r in rows])
        assert np.ptp(speeds) > 0.1  # the speed changes while merging (it was frozen)
        # v(t) - v(t - dT) = a(t) dT: the recorded acceleration is the one that produced the recorded speed
        assert np.allclose(np.diff(speeds), accels[1:] * dt, atol=1e-9)
        checked += len(rows)
    assert checked > 100
