"""Observation construction from plain arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.control.mdp import OBS_DIM, Kinematics, ObservationConfig, build_observation, find_neighbours

CFG = ObservationConfig()


def test_observation_by_hand_with_self_in_others():
    egos = Kinematics.of([-100.0], [-3.75], [20.0], [0.1])
    others = Kinematics.of([-80.0, -100.0, -130.0, -60.0], [0.0, -3.75, 0.0, 0.0], [18.0, 20.0, 22.0, 10.0])
    obs, nb = build_observation(egos, others, CFG, self_index=[1], normalise=False)
    assert obs.shape == (1, OBS_DIM)
    assert nb.leader.tolist() == [0]
    assert nb.follower.tolist() == [2]
    vx = 20.0 * math.cos(0.1)
    expected = [-100.0, -3.75, -3.75 + 4.5 * math.sin(0.1), 20.0, 0.1, 20.0, vx - 18.0, -30.0, vx - 22.0]
    np.testing.assert_allclose(obs[0], expected)
    normed, _ = build_observation(egos, others, CFG, self_index=[1])
    np.testing.assert_allclose(normed[0], np.array(expected) / CFG.scales())


def test_absent_neighbours_take_fixed_values():
    egos = Kinematics.of([-100.0, -50.0], [-3.75, -3.75], [15.0, 15.0])
    others = Kinematics.of([-300.0], [0.0], [20.0])  # out of the 100 m range for both
    obs, nb = build_observation(egos, others, CFG, normalise=False)
    assert nb.leader.tolist() == [-1, -1]
    np.testing.assert_allclose(obs[:, 5:], [[100.0, 0.0, -100.0, 0.0]] * 2)
    empty, _ = build_observation(egos, Kinematics.of([], [], []), CFG, normalise=False)
    np.testing.assert_allclose(empty[:, 5:], [[100.0, 0.0, -100.0, 0.0]] * 2)


def test_level_vehicle_counts_as_follower_and_ties_go_to_lower_index():
    egos = Kinematics.of([0.0], [0.0], [10.0])
    others = Kinematics.of([0.0, 5.0, 5.0], [3.0, 0.0, 0.0], [10.0, 10.0, 10.0])
    nb = find_neighbours(egos, others)
    assert nb.follower.tolist() == [0]
    assert nb.leader.tolist() == [1]


def test_many_egos_vectorised():
    x = np.array([-150.0, -120.0, -90.0])
    k = Kinematics.of(x, -3.75, 15.0)
    obs, nb = build_observation(k, k, CFG, self_index=[0, 1, 2], normalise=False)
    assert nb.leader.tolist() == [1, 2, -1]
    assert nb.follower.tolist() == [-1, 0, 1]
    assert obs[:, 5].tolist() == pytest.approx([30.0, 30.0, 100.0])
