"""``action.layer: path`` (SPEC §12) in the environments: the action is the velocity, every slot's
antennas and precoders are ``uavma.solve_slot`` at the slot's position (FAP: the beams at the λ/2
ULA), and any action sequence is covert in every slot and arrives."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import uavma
from uavma import Config, ConfigError
from uavma.env.rollout import run_episode
from uavma.layers.projection import ula_positions

PATH = Config().with_overrides({"action.layer": "path"})
unit = st.floats(-1.0, 1.0, allow_nan=False, width=64)


@pytest.mark.parametrize("variant", ["full", "fixed_antenna"])
def test_the_action_is_the_velocity_and_the_observation_where_and_when(variant) -> None:
    env = uavma.make_env(PATH, variant)
    m = PATH.num_iot
    assert env.action_space.shape == (2,)
    assert env.observation_space.shape == (1 + 2 + 2 * (3 + m),)  # t/T, position, offsets to the layout
    obs, _ = env.reset(seed=0)
    # the start (0, 0) is the area's corner: -1, -1 in the observation
    np.testing.assert_allclose(obs[1:3], [-1.0, -1.0])
    check_env(env, skip_render_check=True)


def test_fixed_trajectory_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigError, match="fixed_trajectory has no action under action.layer: path"):
        uavma.make_env(PATH, "fixed_trajectory")


@settings(max_examples=5, deadline=None)
@given(st.data())
@pytest.mark.parametrize("variant", ["full", "fixed_antenna"])
def test_any_action_sequence_arrives_covertly_with_the_solved_slots(variant, data) -> None:
    env = uavma.make_env(PATH, variant)
    actions = iter(data.draw(arrays(np.float64, (40, 2), elements=unit)))
    episode = run_episode(env, lambda obs: next(actions), seed=data.draw(st.integers(0, 100)))
    assert episode.metrics["reached"] == 1 and episode.metrics["covert_violations"] == 0
    assert episode.plan.feasible, episode.plan.violated_constraints()
    here = episode.trajectory[:-1, :2]
    if variant == "full":  # the antennas and beams are solve_slot's at each slot's position, bit for bit
        x, w_c, w_e = uavma.solve_slot(PATH, here)
        np.testing.assert_array_equal(episode.antenna_x, x)
    else:  # FAP: the λ/2 ULA, and its solved beams
        x = np.broadcast_to(ula_positions(PATH.radio.antennas, PATH.radio.wavelength), episode.antenna_x.shape)
        np.testing.assert_array_equal(episode.antenna_x, x)
        w_c, w_e = uavma.solve_beams(PATH, here, x)
    np.testing.assert_array_equal(episode.w_c, w_c)
    np.testing.assert_array_equal(episode.w_e, w_e)
