"""The vector environment (``make_vec(..., vectorization_mode="vector_entry_point")``) against
Gymnasium's own SyncVectorEnv over the single environment."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

import uavma
from uavma import Config
from uavma.env.vector import CovertWPTVectorEnv
from uavma.model.metrics import METRIC_COLUMNS

CASES = [
    ({}, "full"),
    ({"action.layer": "feasible"}, "full"),
    ({"action.layer": "feasible", "scenario.randomize_layout": True}, "full"),
    ({"action.layer": "feasible", "action.beam_frame": "channel"}, "fixed_antenna"),
    ({}, "fixed_trajectory"),
    ({"action.layer": "solved"}, "full"),
    ({"action.layer": "solved", "scenario.randomize_layout": True}, "fixed_trajectory"),
    # each sub-environment its own layout, and the Warden's disc: the disc solver's row subsets
    ({"action.layer": "solved", "scenario.randomize_layout": True, "scenario.warden_radius": 15.0}, "fixed_antenna"),
    ({"action.layer": "path", "scenario.randomize_layout": True}, "full"),
    ({"action.layer": "path"}, "fixed_antenna"),
]


def _pair(overrides: dict, variant: str, k: int):
    config = Config().with_overrides(overrides)
    ours = gym.make_vec(uavma.ENV_ID, num_envs=k, vectorization_mode="vector_entry_point", config=config,
                        variant=variant)
    ref = gym.make_vec(uavma.ENV_ID, num_envs=k, vectorization_mode="sync", config=config, variant=variant)
    return ours, ref


@pytest.mark.parametrize("overrides, variant", CASES)
def test_vector_env_matches_sync_vector_env_through_autoreset(overrides, variant) -> None:
    k = 3
    ours, ref = _pair(overrides, variant, k)
    assert isinstance(ours.unwrapped, CovertWPTVectorEnv)
    assert ours.observation_space == batch_space(ref.single_observation_space,
                                                 k) and ours.action_space == ref.action_space
    assert ours.metadata["autoreset_mode"] == ref.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    o1, _ = ours.reset(seed=7)
    o2, _ = ref.reset(seed=7)
    np.testing.assert_allclose(o1, o2, rtol=0, atol=1e-6)
    rng = np.random.default_rng(1)
    ended = 0
    for t in range(90):  # two full missions of 40 slots, their autoresets, and some more
        a = rng.uniform(-1.2, 1.2, (k, ours.single_action_space.shape[0])).astype(np.float32)
        obs1, r1, term1, trunc1, info1 = ours.step(a)
        obs2, r2, term2, trunc2, info2 = ref.step(a)
        assert obs1 in ours.observation_space
        np.testing.assert_allclose(obs1, obs2, rtol=0, atol=1e-5)
        np.testing.assert_allclose(r1, r2, rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(term1, term2)
        assert not trunc1.any() and not trunc2.any()
        if term1.any():
            ended += 1
            for key in METRIC_COLUMNS:
                np.testing.assert_allclose(info1["episode_metrics"][key], info2["episode_metrics"][key], rtol=1e-6,
                                           atol=1e-9)
    assert ended == 2


def test_next_step_autoreset_returns_the_first_observation_with_reward_zero() -> None:
    env = CovertWPTVectorEnv(2, Config())
    obs, _ = env.reset(seed=0)
    first = obs.copy()
    for _ in range(40):
        obs, reward, terminated, _, _ = env.step(np.zeros((2, 27), dtype=np.float32))
    assert terminated.all()
    obs, reward, terminated, _, _ = env.step(np.ones((2, 27), dtype=np.float32))  # ignored: both reset
    np.testing.assert_array_equal(obs, first)
    assert (reward == 0).all() and not terminated.any()
    assert (obs[:, 0] == 0).all()  # t/T of a new mission


def test_reset_is_seeded_per_sub_environment() -> None:
    config = Config().with_overrides({"scenario.randomize_layout": True})
    env = CovertWPTVectorEnv(4, config)
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    np.testing.assert_array_equal(a, b)
    assert len({row.tobytes() for row in a}) == 4  # four different layouts
    single, _ = uavma.make_env(config).reset(seed=13)
    np.testing.assert_allclose(a[2], single, atol=1e-6)  # sub-environment i gets seed + i


def test_vector_env_input_errors() -> None:
    with pytest.raises(ValueError, match="num_envs"):
        CovertWPTVectorEnv(0)
    env = CovertWPTVectorEnv(2)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="actions: expected shape"):
        env.step(np.zeros((3, 27)))
    bad = np.zeros((2, 27))
    bad[1, 4] = np.nan
    with pytest.raises(ValueError, match="actions: contain NaN"):
        env.step(bad)
