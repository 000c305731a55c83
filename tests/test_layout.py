"""Random layouts per episode and the held-out evaluation set (SPEC §10, scenario.randomize_layout)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st

import uavma
from uavma import Config, ConfigError
from uavma.env import CovertWPTEnv
from uavma.env.rollout import run_episode
from uavma.model.layout import (
    _HELDOUT_ENTROPY,
    HELDOUT_COUNT,
    Layout,
    draw_layout,
    heldout_layouts,
    layout_of,
    min_distance,
    with_layout,
)

RANDOM = Config().with_overrides({"scenario.randomize_layout": True})


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), separation=st.sampled_from([0.0, 10.0, 30.0, 60.0]))
def test_reset_draws_a_separated_layout_inside_the_area_from_the_seed(seed, separation) -> None:
    config = RANDOM.with_overrides({"scenario.min_separation": separation})
    env = CovertWPTEnv(config)
    obs1, info1 = env.reset(seed=seed)
    obs2, info2 = env.reset(seed=seed)
    assert info1["layout"] == info2["layout"]
    np.testing.assert_array_equal(obs1, obs2)
    layout = info1["layout"]
    xy = layout.as_array()
    assert np.all((xy >= 0) & (xy <= 300))
    assert min_distance(layout, config) >= separation
    assert len(layout.iot_nodes) == 4
    # the spaces stay those of the preset
    assert env.observation_space.shape == (69,) and env.action_space.shape == (27,)
    # the observation carries the layout: the offsets to the covert user, the Warden and the nodes
    offsets = obs1[1 + 2 * 5 * 5 :][: 2 * 7].reshape(7, 2)
    np.testing.assert_allclose(offsets[1] * 300, np.asarray(layout.covert_user) - (0, 0), rtol=1e-6)
    np.testing.assert_allclose(offsets[2] * 300, np.asarray(layout.warden), rtol=1e-6)


def test_different_seeds_give_different_layouts_and_the_env_checks_pass() -> None:
    env = CovertWPTEnv(RANDOM)
    layouts = {env.reset(seed=s)[1]["layout"] for s in range(20)}
    assert len(layouts) == 20
    check_env(CovertWPTEnv(RANDOM.with_overrides({"action.layer": "feasible"})), skip_render_check=True)


def test_an_episode_is_evaluated_on_its_own_layout() -> None:
    config = RANDOM.with_overrides({"action.layer": "feasible"})
    env = CovertWPTEnv(config)
    rng = np.random.default_rng(0)
    episode = run_episode(env, lambda obs: rng.uniform(-1, 1, 27), seed=11)
    layout = env.reset(seed=11)[1]["layout"]
    # evaluate_plan on the episode's own layout reproduces the environment's slots
    again = uavma.evaluate_plan(with_layout(config, layout), **episode.plan_arrays())
    np.testing.assert_array_equal(again.harvested_energy, episode.plan.harvested_energy)
    assert episode.plan.feasible and episode.metrics["covert_violations"] == 0
    # ... which is not the config's fixed layout
    assert layout != layout_of(config)


def test_heldout_set_is_named_seeded_and_never_drawn_in_training() -> None:
    held = heldout_layouts(RANDOM)
    assert len(held) == HELDOUT_COUNT and held == heldout_layouts(RANDOM)
    assert len(set(held)) == HELDOUT_COUNT
    for layout in held:
        assert min_distance(layout, RANDOM) >= RANDOM.scenario.min_separation
    # a generator that would produce the held-out layouts in order: draw_layout skips every one
    rng = np.random.default_rng(np.random.SeedSequence(_HELDOUT_ENTROPY))
    drawn = [draw_layout(RANDOM, rng) for _ in range(3)]
    assert not set(drawn) & set(held)
    # the set depends on what shapes a layout (area, node count, separation), not on radio keys
    assert heldout_layouts(RANDOM.with_overrides({"radio.covertness": 0.05})) == held
    assert heldout_layouts(RANDOM.with_overrides({"scenario.min_separation": 40.0})) != held


def test_reset_options_set_a_layout() -> None:
    env = CovertWPTEnv(RANDOM)
    target = heldout_layouts(RANDOM)[3]
    _, info = env.reset(seed=0, options={"layout": target})
    assert info["layout"] == target
    _, info = env.reset(seed=0, options={"layout": target._asdict()})
    assert info["layout"] == target
    # a fixed-layout env goes back to its own layout after one set by options
    fixed = CovertWPTEnv(Config())
    fixed.reset(options={"layout": target})
    assert fixed.reset()[1]["layout"] == layout_of(Config())


def test_layout_config_errors_name_the_key() -> None:
    with pytest.raises(ConfigError, match=r"scenario\.min_separation: is too large"):
        RANDOM.with_overrides({"scenario.min_separation": 150})
    with pytest.raises(ConfigError, match=r"scenario\.min_separation: must be >= 0 m"):
        Config().with_overrides({"scenario.min_separation": -1})
    with pytest.raises(ConfigError, match=r"scenario\.randomize_layout: expected true or false"):
        Config().with_overrides({"scenario.randomize_layout": "yes"})
    with pytest.raises(ConfigError, match="layout: has 2 IoT nodes"):
        with_layout(Config(), Layout(((1.0, 1.0), (2.0, 2.0)), (3.0, 3.0), (4.0, 4.0)))
    assert math.isfinite(min_distance(layout_of(Config()), Config()))
