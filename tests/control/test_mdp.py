"""Observation construction from plain arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.control.mdp import OBS_DIM, Kinematics, ObservationConfig, build_observation, find_neighbours
from rampmerge.nets.geometry import RampGeometry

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


def test_normalisation_reads_the_ramp_description():
    # x / L_m and y / R_w: P and the acceleration-lane centre map to (-1, -1) for the paper's ramp and for another
    egos_paper = Kinematics.of([-175.0], [-3.75], [25.0])
    egos_short = Kinematics.of([-150.0], [-3.0], [25.0])
    short = ObservationConfig(geometry=RampGeometry(merging_length_m=150.0, lane_width_m=3.0))
    for egos, cfg in ((egos_paper, CFG), (egos_short, short)):
        obs, _ = build_observation(egos, Kinematics.of([], [], []), cfg)
        assert obs[0, :4].tolist() == pytest.approx([-1.0, -1.0, -1.0, 1.0])
    assert CFG.scales().tolist()[:3] == [175.0, 3.75, 3.75]  # the shipped policy's normalisation, bit for bit
