"""The Gymnasium environment (SPEC §6) and its agreement with evaluate_plan."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import uavma
from uavma import Config, evaluate_plan
from uavma.agents.random_agent import RandomPolicy
from uavma.env import CovertWPTEnv
from uavma.env.rollout import METRIC_COLUMNS, run_episode
from uavma.model.physics import channels, hover_power
from uavma.model.reward import RewardModel

DIMS = {"full": 27, "fixed_antenna": 22, "fixed_trajectory": 25}


@pytest.mark.parametrize("variant", list(DIMS))
def test_check_env_and_dimensions(variant: str) -> None:
    env = gym.make(uavma.ENV_ID, config=Config(), variant=variant)
    assert env.observation_space.shape == (69,)
    assert env.action_space.shape == (DIMS[variant],)
    check_env(env.unwrapped, skip_render_check=True)


def test_bad_variant_and_non_finite_actions() -> None:
    with pytest.raises(ValueError, match="variant"):
        CovertWPTEnv(variant="fap")
    env = CovertWPTEnv()
    env.reset(seed=0)
    a = np.zeros(27)
    a[3] = np.nan
    with pytest.raises(ValueError, match=r"action: contains NaN or inf at index \[3\]"):
        env.step(a)
    with pytest.raises(ValueError, match="action: expected shape"):
        env.step(np.zeros(26))


def test_out_of_box_actions_are_clipped() -> None:
    rng = np.random.default_rng(0)
    a = rng.uniform(-3, 3, size=27)
    e1, e2 = CovertWPTEnv(), CovertWPTEnv()
    e1.reset(), e2.reset()
    o1, r1, *_, i1 = e1.step(a)
    o2, r2, *_, i2 = e2.step(np.clip(a, -1, 1))
    np.testing.assert_array_equal(o1, o2)
    assert r1 == r2


def test_episode_terminates_at_T_and_never_truncates() -> None:
    env = CovertWPTEnv()
    obs, _ = env.reset(seed=1)
    pol = RandomPolicy(env.action_space, seed=1)
    for t in range(40):
        assert obs in env.observation_space
        assert obs[0] == pytest.approx(t / 40)
        obs, reward, terminated, truncated, info = env.step(pol(obs))
        assert not truncated
        assert terminated == (t == 39)
    assert set(METRIC_COLUMNS) <= set(info["episode_metrics"])
    with pytest.raises(RuntimeError, match="reset"):
        env.step(pol(obs))


def test_observation_layout_by_hand() -> None:
    env = CovertWPTEnv()
    obs, _ = env.reset()
    c = env.config
    h = channels(env.system, np.array(c.scenario.start), env._antenna_x)
    scale = 60.0 / math.sqrt(1e-4)  # z_u^(alpha/2) / sqrt(beta_0), alpha = 2
    rows = [4, 0, 1, 2, 3]  # covert user, then IoT nodes
    np.testing.assert_allclose(obs[1:26], (h[rows].real * scale).ravel(), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(obs[26:51], (h[rows].imag * scale).ravel(), rtol=1e-6, atol=1e-7)
    targets = [c.scenario.destination, c.scenario.covert_user, c.scenario.warden, *c.scenario.iot_nodes]
    np.testing.assert_allclose(obs[51:65], (np.array(targets) / 300.0).ravel(), rtol=1e-6)
    np.testing.assert_allclose(obs[65:69], 0.0625 / 1.0, rtol=1e-6)


@pytest.mark.parametrize("variant", list(DIMS))
def test_env_and_evaluate_plan_agree_slot_by_slot(variant: str) -> None:
    env = CovertWPTEnv(variant=variant)
    episode = run_episode(env, RandomPolicy(env.action_space, seed=3), seed=3)
    # replay the same actions and compare each slot's info with evaluate_plan
    env.reset(seed=3)
    pol = RandomPolicy(env.action_space, seed=3)
    infos = [env.step(pol(None))[4] for _ in range(40)]
    plan = evaluate_plan(env.config, np.array([i["velocity"] for i in infos]), np.array([i["w_c"] for i in infos]),
                         np.array([i["w_e"] for i in infos]), np.array([i["antenna_x"] for i in infos]))
    for t, info in enumerate(infos):
        np.testing.assert_allclose(plan.position[t], info["position"], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(plan.harvested_energy[t], info["harvested_energy"], rtol=1e-9)
        assert plan.covert_rate[t] == pytest.approx(info["covert_rate"], rel=1e-9)
        assert plan.propulsion_energy[t] == pytest.approx(info["propulsion_energy"], rel=1e-9)
        assert plan.detection_error[t] == pytest.approx(info["detection_error"], rel=1e-9)
        for key in ("covert_ok", "power_ok", "antenna_ok", "speed_ok"):
            assert bool(getattr(plan, key)[t]) == info[key], key
        assert plan.in_bounds[t + 1]  # the environment keeps the UAV inside the area
    assert plan.reached == infos[-1]["reached"]
    m = infos[-1]["episode_metrics"]
    assert m["harvested_energy_J"] == pytest.approx(plan.total_harvested_energy, rel=1e-9)
    assert m["sum_rate"] == pytest.approx(plan.sum_rate, rel=1e-9)
    assert m["covert_sum_rate"] == pytest.approx(plan.covert_sum_rate, rel=1e-9)
    assert m["propulsion_energy_J"] == pytest.approx(plan.total_propulsion_energy, rel=1e-9)
    assert m["covert_violations"] == plan.covert_violations
    assert episode.metrics == m  # run_episode is the same path


def test_reward_terms_by_hand() -> None:
    env = CovertWPTEnv()
    env.reset()
    a = np.zeros(27)
    a[0:2] = [0.2, 0.2]  # 7 m/s along the diagonal, inside the area
    a[2:7] = 0.3  # some covert power, no energy beam
    _, reward, _, _, info = env.step(a)
    rm = RewardModel.from_config(env.config)
    e_ref = 0.6 * 1.0 * 5 * 1.0 * 1e-4 / 60.0**2
    r_ref = math.log2(1 + 5 * 1.0 * 1e-4 / 60.0**2 / 1e-17)
    assert rm.energy_ref == pytest.approx(e_ref) and rm.rate_ref == pytest.approx(r_ref)
    expected_objective = (
        sum(info["harvested_energy"]) / e_ref
        + info["covert_rate"] / r_ref
        - info["propulsion_energy"] / hover_power(env.config.uav_power)
    )
    assert info["reward_terms"]["objective"] == pytest.approx(expected_objective, rel=1e-12)
    progress = math.dist((0, 0), (280, 280)) - math.dist((7, 7), (280, 280))
    assert info["reward_terms"]["shaping"] == pytest.approx(0.02 * progress, rel=1e-12)
    assert info["reward_terms"]["penalty"] == (-2.0 if not info["covert_ok"] else 0.0)
    assert reward == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)


def test_leaving_the_area_is_clipped_and_penalized() -> None:
    env = CovertWPTEnv()
    env.reset()
    a = np.zeros(27)
    a[0:2] = [-1.0, 0.5]  # from (0, 0): west is outside
    a[2] = 1e-3  # tiny covert signal, certainly covert? the Warden sees no cover: check flag below
    _, _, _, _, info = env.step(a)
    # the commanded way-point left the area (penalized); the executed one, clipped, is inside it,
    # as evaluate_plan's in_bounds of the executed plan says
    assert info["left_area"] and info["in_bounds"]
    assert info["reward_terms"]["penalty"] <= -2.0
    np.testing.assert_allclose(info["next_position"][:2], [0.0, 35.0 * 0.5 / math.hypot(1, 0.5)])
    np.testing.assert_allclose(info["velocity"], [0.0, 35.0 * 0.5 / math.hypot(1, 0.5)])
    expected_penalty = -2.0 - (2.0 if not info["covert_ok"] else 0.0)
    assert info["reward_terms"]["penalty"] == pytest.approx(expected_penalty)


def _last_info(env: CovertWPTEnv, action: np.ndarray) -> dict:
    env.reset()
    for _ in range(env.horizon):
        *_, info = env.step(action)
    return info


def test_arrival_bonus_and_fixed_trajectory_reaches() -> None:
    ft = CovertWPTEnv(variant="fixed_trajectory")
    info = _last_info(ft, np.zeros(25))
    assert info["reached"] and info["reward_terms"]["terminal"] == 10.0
    np.testing.assert_allclose(info["next_position"][:2], [280, 280], atol=1e-9)
    hover = _last_info(CovertWPTEnv(), np.zeros(27))  # stays at the start
    assert not hover["reached"] and hover["reward_terms"]["terminal"] == -10.0
    assert hover["distance_to_destination"] == pytest.approx(math.dist((0, 0), (280, 280)))
    ep = run_episode(ft, lambda obs: np.zeros(25, dtype=np.float32))
    assert ep.metrics["reached"] == 1 and ep.plan.reached and ep.plan.feasible is not None


def test_reset_is_deterministic() -> None:
    env = CovertWPTEnv()
    o1, _ = env.reset(seed=5)
    env.step(env.action_space.sample())
    o2, _ = env.reset(seed=5)
    np.testing.assert_array_equal(o1, o2)
