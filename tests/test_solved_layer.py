"""``action.layer: solved`` (SPEC §11) in the environments: the action is the velocity and the
antennas, every slot's precoders are ``uavma.solve_beams`` at the slot's position and antennas, and
any action sequence is covert in every slot and arrives."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import uavma
from uavma import Config
from uavma.env.rollout import run_episode

SOLVED = Config().with_overrides({"action.layer": "solved"})
N = SOLVED.radio.antennas
unit = st.floats(-1.0, 1.0, allow_nan=False, width=64)


@pytest.mark.parametrize("variant, dim", [("full", 2 + N), ("fixed_antenna", 2), ("fixed_trajectory", N)])
def test_the_action_is_the_velocity_and_the_antennas(variant, dim) -> None:
    env = uavma.make_env(SOLVED, variant)
    paper = uavma.make_env(Config(), variant)
    assert env.action_space.shape == (dim,) and env.action_space.low.min() == -1 and env.action_space.high.max() == 1
    assert env.observation_space == paper.observation_space  # the observation is unchanged


def test_the_solved_environment_passes_gymnasiums_checker() -> None:
    check_env(uavma.make_env(SOLVED), skip_render_check=True)


@settings(max_examples=8, deadline=None)
@given(st.data())
@pytest.mark.parametrize("variant", ["full", "fixed_antenna", "fixed_trajectory"])
def test_any_action_sequence_arrives_covertly_with_the_solved_beams(variant, data) -> None:
    env = uavma.make_env(SOLVED, variant)
    actions = iter(data.draw(arrays(np.float64, (40, env.action_space.shape[0]), elements=unit)))
    episode = run_episode(env, lambda obs: next(actions), seed=data.draw(st.integers(0, 100)))
    assert episode.metrics["reached"] == 1 and episode.metrics["covert_violations"] == 0
    assert episode.plan.feasible, episode.plan.violated_constraints()
    # the precoders are the solver's at each slot's position and antennas, bit for bit
    w_c, w_e = uavma.solve_beams(SOLVED, episode.trajectory[:-1, :2], episode.antenna_x)
    np.testing.assert_array_equal(episode.w_c, w_c)
    np.testing.assert_array_equal(episode.w_e, w_e)
    # and the paper's penalties never fire, slot by slot
    env.reset(seed=0)
    actions = iter(data.draw(arrays(np.float64, (40, env.action_space.shape[0]), elements=unit)))
    for _ in range(40):
        *_, info = env.step(next(actions))
        assert info["reward_terms"]["penalty"] == 0.0 and info["in_bounds"] and info["covert_ok"]
    assert info["reached"]
