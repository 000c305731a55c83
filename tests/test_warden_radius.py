"""An uncertain Warden (SPEC §10, scenario.warden_radius): covertness for every position in the disc."""

from __future__ import annotations

import numpy as np
import pytest
from _disc import dense_rho, disc_points, probe
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import uavma
from uavma import Config
from uavma.env import CovertWPTEnv
from uavma.env.rollout import run_episode
from uavma.layers.feasible import FeasibleLayer
from uavma.layers.projection import ActionProjection, PhysicalAction
from uavma.model.physics import (
    SystemModel,
    geometry,
    max_covert_ratio,
    slot_metrics,
    warden_disc,
    worst_warden,
)

RHO_MAX = max_covert_ratio(0.1)


@pytest.mark.parametrize("steering", ["paper", "ula"])
def test_disc_bounds_hold_at_every_position(steering) -> None:
    config = Config().with_overrides({"scenario.warden_radius": 30.0, "radio.steering": steering})
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(0)
    for q in rng.uniform(0, 300, (20, 2)):
        g_max, lo, hi = warden_disc(system, q, xp=np)
        gain, cosine = geometry(probe(system, disc_points(config, rng, 5000)), q, xp=np)
        assert gain.max() <= g_max * (1 + 1e-12)
        assert cosine.min() >= lo and cosine.max() <= hi


def test_radius_zero_is_the_nominal_warden() -> None:
    config = Config()
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(1)
    q = np.array([210.0, 60.0])
    x = np.arange(5) * 0.0625
    w_c, w_e = rng.normal(size=(2, 5)) + 1j * rng.normal(size=(2, 5))
    rho, cosine = worst_warden(system, q, x, w_c, w_e, xp=np)
    slot = slot_metrics(system, q, x, w_c, w_e, np.zeros(2), xp=np)
    assert rho == pytest.approx(float(slot.warden_ratio), rel=1e-12)
    assert cosine == pytest.approx(geometry(system, q, xp=np)[1][system.warden_index], rel=1e-15)


@pytest.mark.parametrize("seed", range(6))
def test_worst_case_bounds_a_dense_check_of_the_disc(seed) -> None:
    config = Config().with_overrides(
        {"scenario.warden_radius": [5.0, 20.0, 50.0][seed % 3], "radio.steering": ["paper", "ula"][seed % 2]}
    )
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(seed)
    q = rng.uniform(150, 300, 2)
    x = np.arange(5) * 0.2 + rng.uniform(0, 0.05, 5)
    w_c, w_e = rng.normal(size=(2, 5)) + 1j * rng.normal(size=(2, 5))
    rho, _ = worst_warden(system, q, x, w_c, w_e, xp=np)
    dense = dense_rho(config, q, x, w_c, w_e, rng)
    assert dense.max() <= rho * (1 + 1e-9)


def _ratio_on(cosines, g, noise, k, x, w_c, w_e) -> np.ndarray:
    """The Warden's ratio at ``cosines``, straight from its definition."""
    conj_a = np.exp(-1j * k * np.outer(cosines, x))
    return g * np.abs(conj_a @ w_c) ** 2 / (g * np.abs(conj_a @ w_e) ** 2 + noise)


@pytest.mark.parametrize("seed", range(4))
def test_worst_case_finds_a_peak_narrower_than_any_grid(seed) -> None:
    """Two nulls of the masking planted halfway between the points of a 200,001-cosine grid: the
    ratio's peaks there are ~1e-9 wide, and their height is known by hand (g L / sigma^2 at the null)."""
    from uavma.model._warden_kernel import CERTIFY_TOL, worst_case

    rng = np.random.default_rng(seed)
    k, g, noise = 2 * np.pi / 0.125, 1.0, 1e-18
    x = np.sort(rng.uniform(0.0, 0.5, 5))
    lo = rng.uniform(0.1, 0.6)
    hi = lo + rng.uniform(0.05, 0.3)
    grid = np.linspace(lo, hi, 200_001)
    nulls = lo + (rng.choice(200_000, 2, replace=False) + 0.5) * (hi - lo) / 200_000
    # w_e orthogonal to a(c) at both nulls; w_c small and generic
    basis = np.exp(1j * k * np.outer(nulls, x)).T  # a(c) as columns
    v = rng.normal(size=5) + 1j * rng.normal(size=5)
    w_e = v - basis @ np.linalg.lstsq(basis, v, rcond=None)[0]
    w_e /= np.linalg.norm(w_e)
    w_c = 1e-3 * (rng.normal(size=5) + 1j * rng.normal(size=5))
    peaks = _ratio_on(nulls, g, noise, k, x, w_c, w_e)
    rho, cosine = worst_case(g, lo, hi, k, noise, x, w_c, w_e)
    assert rho == pytest.approx(peaks.max(), rel=1e-6)
    assert rho <= _ratio_on(np.array([cosine]), g, noise, k, x, w_c, w_e)[0] * (1 + 1e-9)  # attained
    assert abs(cosine - nulls[np.argmax(peaks)]) < 1e-6
    # the grid (a step ~1e-6) does not see the peaks: the search is no grid
    assert _ratio_on(grid, g, noise, k, x, w_c, w_e).max() < 1e-2 * rho
    # and nowhere is the ratio above the returned maximum by more than the certificate's factor
    dense = np.linspace(nulls[0] - 1e-6, nulls[0] + 1e-6, 20_001)
    assert _ratio_on(dense, g, noise, k, x, w_c, w_e).max() <= rho * (1 + CERTIFY_TOL)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), width=st.floats(1e-4, 1.0), antennas=st.integers(2, 9))
def test_worst_case_is_certified_against_a_fine_grid(seed, width, antennas) -> None:
    """Random beams and intervals: no point of a 100,001-cosine grid is above the certified maximum
    by more than its factor, and the maximum is attained at the returned cosine."""
    from uavma.model._warden_kernel import CERTIFY_TOL, worst_case

    rng = np.random.default_rng(seed)
    k, g, noise = 2 * np.pi / 0.125, 10 ** rng.uniform(-12, -8), 1e-13
    x = np.sort(rng.uniform(0.0, 0.6, antennas))
    lo = rng.uniform(-1.0, 1.0 - width)
    w_c, w_e = rng.normal(size=(2, antennas)) + 1j * rng.normal(size=(2, antennas))
    rho, cosine = worst_case(g, lo, lo + width, k, noise, x, w_c, w_e)
    assert lo <= cosine <= lo + width
    assert rho == pytest.approx(_ratio_on(np.array([cosine]), g, noise, k, x, w_c, w_e)[0], rel=1e-9)
    assert _ratio_on(np.linspace(lo, lo + width, 100_001), g, noise, k, x, w_c, w_e).max() <= rho * (1 + CERTIFY_TOL)


def test_a_null_at_the_nominal_warden_is_not_covert_for_a_disc() -> None:
    nominal = Config().with_overrides({"action.layer": "feasible"})
    robust = nominal.with_overrides({"scenario.warden_radius": 20.0})
    env = CovertWPTEnv(nominal)
    rng = np.random.default_rng(3)
    episode = run_episode(env, lambda obs: rng.uniform(-1, 1, 27))
    assert uavma.evaluate_plan(nominal, **episode.plan_arrays()).covert_violations == 0
    assert uavma.evaluate_plan(robust, **episode.plan_arrays()).covert_violations > 0


@pytest.mark.parametrize("radius", [5.0, 30.0])
def test_feasible_layer_is_covert_over_the_whole_disc(radius) -> None:
    config = Config().with_overrides({"action.layer": "feasible", "scenario.warden_radius": radius})
    env = CovertWPTEnv(config)
    rng = np.random.default_rng(int(radius))
    episode = run_episode(env, lambda obs: rng.uniform(-1, 1, 27), seed=0)
    assert episode.metrics["covert_violations"] == 0 and episode.plan.feasible
    for t in range(0, 40, 3):
        dense = dense_rho(
            config, episode.plan.position[t, :2], episode.antenna_x[t], episode.w_c[t], episode.w_e[t], rng, 20_000
        )
        assert dense.max() <= RHO_MAX


@settings(max_examples=25, deadline=None)
@given(y=arrays(np.float64, (27,), elements=st.floats(-1, 1, width=64)), x=st.floats(0, 300), yy=st.floats(0, 300))
def test_robust_covert_projection_is_identity_inside_and_idempotent(y, x, yy) -> None:
    config = Config().with_overrides({"action.layer": "feasible", "scenario.warden_radius": 20.0})
    system = SystemModel.from_config(config)
    q = np.array([x, yy])
    gain, cosine = geometry(system, q, xp=np)
    layer = FeasibleLayer.from_config(config, ("covert",))
    act = ActionProjection.from_config(config)(y)
    once, _ = layer(act, q, 39, gain, cosine, system=system)
    rho, _ = worst_warden(system, q, once.antenna_x, once.w_c, once.w_e, xp=np)
    assert rho <= RHO_MAX
    twice, moved = layer(once, q, 39, gain, cosine, system=system)
    np.testing.assert_array_equal(twice.w_c, once.w_c)
    assert moved.covert == 0.0
    # a precoder that sends nothing covertly is covert everywhere: left alone
    silent = PhysicalAction(act.velocity, np.zeros(5, complex), act.w_e, act.antenna_x)
    out, moved = layer(silent, q, 39, gain, cosine, system=system)
    np.testing.assert_array_equal(out.w_c, silent.w_c) and moved.covert == 0.0


def test_warden_radius_config_errors() -> None:
    with pytest.raises(uavma.ConfigError, match=r"scenario\.warden_radius: must be >= 0 m"):
        Config().with_overrides({"scenario.warden_radius": -1})


@pytest.mark.slow
def test_planner_plans_against_the_whole_disc() -> None:
    from uavma.planner import plan_local as plan

    # a short plan of the local method of a short mission: its beams are solved over the disc at every iteration, so
    # any plan must pass, and each iteration solves every slot over the disc
    config = Config().with_overrides({"scenario.warden_radius": 15.0, "scenario.slots": 12})
    result = plan(config, restarts=1, iterations=5, progress=False).mission
    metrics = result.plan
    rng = np.random.default_rng(9)
    checked = 0
    for t in range(12):
        dense = dense_rho(
            config, metrics.position[t, :2], result.antenna_x[t], result.w_c[t], result.w_e[t], rng, 5000
        )
        # every slot the model calls covert is covert at every position of the dense check
        if metrics.covert_ok[t]:
            assert dense.max() <= RHO_MAX * (1 + 1e-9)
            checked += 1
    assert checked > 0


@pytest.mark.parametrize("radius, steering", [(10.0, "paper"), (20.0, "ula"), (30.0, "paper")])
def test_solved_slots_are_covert_at_every_warden_position_of_the_disc(radius, steering) -> None:
    """solve_slot's and solve_beams' beams over the disc, checked as a Warden would check them: the
    physics' detection error of the optimal radiometer at 2,000 random positions of the disc per slot
    (each with its own exact geometry, nothing of the solvers' worst-case model) stays at or above
    1 - xi."""
    from uavma.model.physics import detection_error

    config = Config().with_overrides({"scenario.warden_radius": radius, "radio.steering": steering})
    rng = np.random.default_rng(int(radius))
    xy = np.asarray(config.scenario.warden) + rng.uniform(-90.0, 90.0, (4, 2))  # near the Warden, where it binds
    xy = np.clip(xy, 0.0, 300.0)
    antenna_x, w_c, w_e = uavma.solve_slot(config, xy)
    beams = uavma.solve_beams(config, xy, antenna_x)
    for k in range(len(xy)):
        for c, e in ((w_c[k], w_e[k]), (beams[0][k], beams[1][k])):
            rho = dense_rho(config, xy[k], antenna_x[k], c, e, rng, 2_000)
            assert detection_error(rho, xp=np).min() >= 1.0 - config.radio.covertness


def test_over_the_disc_a_position_does_not_depend_on_its_batch() -> None:
    config = Config().with_overrides({"scenario.warden_radius": 20.0})
    xy = np.random.default_rng(6).uniform(150.0, 300.0, (3, 2))
    together = uavma.solve_slot(config, xy)
    for k in range(len(xy)):
        alone = uavma.solve_slot(config, xy[k])
        for a, b in zip(alone, together, strict=True):
            np.testing.assert_array_equal(a, b[k])
    # and its beams are solve_beams' at its antennas, bit for bit
    w_c, w_e = uavma.solve_beams(config, xy, together[0])
    np.testing.assert_array_equal(w_c, together[1])
    np.testing.assert_array_equal(w_e, together[2])


# -- layouts with a Warden radius of their own (scenario.warden_radius_max) ------------------------------

DISC_LAYOUTS = Config().with_overrides({"scenario.randomize_layout": True, "scenario.warden_radius_max": 30.0,
                                        "action.layer": "path"})


def test_each_layout_draws_its_radius_after_the_same_positions() -> None:
    from uavma.model.layout import draw_layout, heldout_layouts, heldout_name

    known = DISC_LAYOUTS.with_overrides({"scenario.warden_radius_max": 0.0})
    radii = []
    for seed in range(200):
        with_radius = draw_layout(DISC_LAYOUTS, np.random.default_rng(seed))
        without = draw_layout(known, np.random.default_rng(seed))
        assert with_radius._replace(warden_radius=None) == without and without.warden_radius is None
        radii.append(with_radius.warden_radius)
    # uniform in [0, 30]: inside the range, mean 15 and standard deviation 30 / sqrt(12) (200 draws: 5 sigma)
    assert 0.0 <= min(radii) and max(radii) <= 30.0
    assert abs(np.mean(radii) - 15.0) <= 5 * (30.0 / np.sqrt(12)) / np.sqrt(200)
    held, held_known = heldout_layouts(DISC_LAYOUTS), heldout_layouts(known)
    assert [h._replace(warden_radius=None) for h in held] == held_known  # heldout-v1's positions
    assert len({h.warden_radius for h in held}) == len(held) and all(0 <= h.warden_radius <= 30 for h in held)
    assert held == heldout_layouts(DISC_LAYOUTS)  # a fixed set
    assert "U[0, 30]" in heldout_name(DISC_LAYOUTS) and heldout_name(known) == "heldout-v1"


def test_a_layouts_radius_is_the_episodes_and_the_observation_carries_it() -> None:
    from uavma.model.layout import heldout_layouts, layout_of, with_layout

    env = CovertWPTEnv(DISC_LAYOUTS)
    assert env.observation_space.shape == (18,)  # the path layer's 17 and the radius
    layout = heldout_layouts(DISC_LAYOUTS)[3]
    obs, info = env.reset(options={"layout": layout})
    assert env.system.warden_radius == layout.warden_radius == info["layout"].warden_radius
    assert with_layout(DISC_LAYOUTS, layout).scenario.warden_radius == layout.warden_radius
    assert obs[-1] == pytest.approx(layout.warden_radius / 30.0, rel=1e-6)
    t, q, seen = env.model.path_state(obs, env.system)
    assert t == 0 and seen.warden_radius == pytest.approx(layout.warden_radius, rel=1e-6)
    np.testing.assert_allclose(seen.as_array(), layout.as_array(), atol=1e-4)
    assert layout_of(env.episode_config) == info["layout"]
    # a fixed disc (no radius per layout) keeps the config's radius and the observation of before
    fixed = Config().with_overrides({"scenario.warden_radius": 20.0, "scenario.randomize_layout": True,
                                     "action.layer": "path"})
    env2 = CovertWPTEnv(fixed)
    env2.reset(options={"layout": layout._replace(warden_radius=None)})
    assert env2.system.warden_radius == 20.0 and env2.observation_space.shape == (17,)


def test_a_mission_is_covert_over_its_own_layouts_disc() -> None:
    """Every slot of a mission on a layout with radius R, checked as a Warden would: the physics'
    detection error at 1,000 random positions of that layout's disc (not the config's) per slot."""
    from uavma.model.layout import heldout_layouts, with_layout
    from uavma.model.physics import detection_error

    layout = max(heldout_layouts(DISC_LAYOUTS), key=lambda h: h.warden_radius)  # 27 m
    env = CovertWPTEnv(DISC_LAYOUTS)
    env.reset(options={"layout": layout})
    aim = np.asarray(layout.warden) - np.asarray(env.system.start)  # fly at the Warden: the constraint binds
    episode = run_episode(env, lambda obs: (aim / np.hypot(*aim)).astype(np.float32), options={"layout": layout})
    config = with_layout(DISC_LAYOUTS, layout)
    rng = np.random.default_rng(3)
    for t in range(len(episode.antenna_x)):
        rho = dense_rho(config, episode.trajectory[t, :2], episode.antenna_x[t], episode.w_c[t], episode.w_e[t],
                         rng, 1_000)
        assert detection_error(rho, xp=np).min() >= 1.0 - config.radio.covertness
    assert episode.metrics["covert_violations"] == 0


def test_radius_per_layout_errors_name_the_field() -> None:
    from uavma.env.vector import CovertWPTVectorEnv

    with pytest.raises(uavma.ConfigError, match="scenario.warden_radius_max: must be >= 0"):
        Config().with_overrides({"scenario.warden_radius_max": -1.0})
    with pytest.raises(uavma.ConfigError, match=r"scenario.warden_radius: must be <= scenario.warden_radius_max"):
        Config().with_overrides({"scenario.warden_radius_max": 10.0, "scenario.warden_radius": 20.0})
    with pytest.raises(uavma.ConfigError, match="scenario.warden_radius_max: layouts with a Warden radius"):
        CovertWPTVectorEnv(2, DISC_LAYOUTS)
