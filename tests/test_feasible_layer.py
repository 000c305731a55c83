"""The feasible action layer (SPEC §10, ``action.layer: feasible``): covert, interference and
arrival projections -- feasibility for any action, identity inside, closest point (vs scipy)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.linalg import null_space
from scipy.optimize import minimize

import uavma
from uavma import Config, ConfigError
from uavma.env import CovertWPTEnv
from uavma.env.rollout import run_episode
from uavma.layers.feasible import (
    FeasibleLayer,
    feasible_plan,
    project_onto_complement,
    project_onto_slab,
    project_velocity_reachable,
)
from uavma.layers.projection import ActionProjection, PhysicalAction
from uavma.model.physics import SystemModel, geometry, max_covert_ratio, slot_metrics

FEASIBLE = Config().with_overrides({"action.layer": "feasible"})
RHO_MAX = max_covert_ratio(0.1)
unit = st.floats(-1.0, 1.0, allow_nan=False, width=64)


def _slot(config: Config, q: np.ndarray, y: np.ndarray, slots_after: int, variant: str = "full"):
    system = SystemModel.from_config(config)
    gain, cosine = geometry(system, q, xp=np)
    act = ActionProjection.from_config(config, variant)(y, cosine=cosine)
    layered, moved = FeasibleLayer.from_config(config)(act, q, slots_after, gain, cosine)
    return system, act, layered, moved, slot_metrics(system, q, layered.antenna_x, layered.w_c, layered.w_e,
                                                     layered.velocity, geom=(gain, cosine))


# -- feasibility for any action ---------------------------------------------------------------


@settings(max_examples=300, deadline=None)
@given(
    y=arrays(np.float64, (27,), elements=unit),
    x=st.floats(0.0, 300.0),
    yy=st.floats(0.0, 300.0),
    frame=st.sampled_from(["raw", "channel"]),
    null=st.booleans(),
    steering=st.sampled_from(["paper", "ula"]),
)
def test_every_box_action_is_covert_after_the_layer(y, x, yy, frame, null, steering) -> None:
    config = FEASIBLE.with_overrides({"action.beam_frame": frame, "action.null_energy_at_user": null,
                                      "radio.steering": steering})
    *_, slot = _slot(config, np.array([x, yy]), y, slots_after=39)
    assert bool(slot.covert_ok)
    assert float(slot.warden_ratio) <= RHO_MAX


@settings(max_examples=40, deadline=None)
@given(st.data())
@pytest.mark.parametrize("variant", ["full", "fixed_antenna", "fixed_trajectory"])
def test_any_action_sequence_arrives_covertly_inside_the_area(variant, data) -> None:
    env = uavma.make_env(FEASIBLE, variant)
    actions = iter(data.draw(arrays(np.float64, (40, env.action_space.shape[0]), elements=unit)))
    episode = run_episode(env, lambda obs: next(actions))
    assert episode.metrics["reached"] == 1
    assert episode.metrics["covert_violations"] == 0
    assert episode.plan.feasible, episode.plan.violated_constraints()
    # the paper's penalties never fire under the layer
    env.reset(seed=0)
    actions = iter(data.draw(arrays(np.float64, (40, env.action_space.shape[0]), elements=unit)))
    for _ in range(40):
        *_, info = env.step(next(actions))
        assert info["reward_terms"]["penalty"] == 0.0
        assert info["in_bounds"] and info["covert_ok"]
    assert info["reached"]


def test_the_layer_holds_on_a_scenario_with_a_tight_horizon() -> None:
    # destination just reachable at full speed: the layer must fly straight at v_max from the start
    cfg = FEASIBLE.with_overrides({"scenario.destination": [280, 280], "scenario.slots": 12,
                                   "scenario.arrival_radius": 5.0})
    gap = math.dist((0, 0), (280, 280))
    assert gap <= 35 * 12 + 5 and gap > 35 * 11 + 5
    env = uavma.make_env(cfg)
    rng = np.random.default_rng(3)
    for seed in range(10):
        ep = run_episode(env, lambda obs: rng.uniform(-1, 1, 27), seed=seed)
        assert ep.plan.feasible, ep.plan.violated_constraints()


def test_feasible_plan_repairs_any_physical_plan() -> None:
    proj = ActionProjection.from_config(FEASIBLE)
    act = proj(np.random.default_rng(0).uniform(-1, 1, (40, 27)))
    assert not uavma.evaluate_plan(FEASIBLE, *act).feasible
    fixed, moved = feasible_plan(FEASIBLE, *act)
    assert uavma.evaluate_plan(FEASIBLE, *fixed).feasible
    assert moved.arrival.shape == (40,) and moved.arrival.max() > 0


# -- identity inside, idempotence --------------------------------------------------------------


def test_identity_on_an_action_inside_every_set() -> None:
    config = FEASIBLE
    system = SystemModel.from_config(config)
    q = np.array([100.0, 100.0])
    gain, cosine = geometry(system, q, xp=np)
    x = np.arange(5) * 0.0625
    h = np.sqrt(gain)[:, None] * np.exp(1j * 2 * np.pi / 0.125 * cosine[:, None] * x[None, :])
    rng = np.random.default_rng(1)
    w_e = project_onto_complement(0.3 * (rng.normal(size=5) + 1j * rng.normal(size=5)), h[system.covert_index])
    w_c = 1e-6 * (rng.normal(size=5) + 1j * rng.normal(size=5))  # far below the Warden's threshold
    v = np.array([10.0, 12.0])  # slow, towards the destination, far from the edges
    act = PhysicalAction(v, w_c, w_e, x)
    out, moved = FeasibleLayer.from_config(config)(act, q, 30, gain, cosine)
    np.testing.assert_array_equal(out.velocity, v)
    np.testing.assert_array_equal(out.w_c, w_c)
    np.testing.assert_allclose(out.w_e, w_e, rtol=0, atol=1e-15)  # already orthogonal to h_c: rounding only
    assert moved.covert == 0.0 and moved.arrival == 0.0 and moved.interference < 1e-15


@settings(max_examples=100, deadline=None)
@given(y=arrays(np.float64, (27,), elements=unit), x=st.floats(0.0, 300.0), yy=st.floats(0.0, 300.0),
       t=st.integers(0, 39))
def test_the_layer_is_idempotent(y, x, yy, t) -> None:
    config = FEASIBLE
    system = SystemModel.from_config(config)
    q = np.array([x, yy])
    if math.dist(q, (280, 280)) > 35 * (40 - t) + 10:
        return  # this position cannot happen at slot t under the layer
    gain, cosine = geometry(system, q, xp=np)
    layer = FeasibleLayer.from_config(config)
    once, _ = layer(ActionProjection.from_config(config)(y), q, 39 - t, gain, cosine)
    twice, moved = layer(once, q, 39 - t, gain, cosine)
    scale = np.sqrt(np.sum(np.abs(once.w_c) ** 2) + np.sum(np.abs(once.w_e) ** 2)) + 1e-300
    assert float(moved.covert) <= 1e-9 * scale and float(moved.interference) <= 1e-9 * scale
    assert float(moved.arrival) <= 1e-9 * 35


# -- closest point: against a numerical solver ---------------------------------------------------


def _complex(v: np.ndarray) -> np.ndarray:
    n = v.size // 2
    return v[:n] + 1j * v[n:]


def _real(w: np.ndarray) -> np.ndarray:
    return np.concatenate([w.real, w.imag])


def _solve(objective_target: np.ndarray, start: np.ndarray, constraints: list[dict], rounds: int = 2):
    """scipy's SLSQP on ``min ||z - target||^2`` over ``constraints`` (an O(1)-scaled problem),
    restarted once from its own result to polish the last digits."""
    res = None
    for _ in range(rounds):
        res = minimize(
            lambda z: np.sum((z - objective_target) ** 2), start, jac=lambda z: 2 * (z - objective_target),
            constraints=constraints, method="SLSQP", options={"ftol": 1e-15, "maxiter": 1000},
        )
        start = res.x
    return res


def _assert_closest(got: np.ndarray, target: np.ndarray, reference: np.ndarray, agree: float = 1e-9) -> None:
    """Equal to the reference point to ``agree`` (relative to the problem's scale), and not farther
    from the target than it (to 1e-9; the callers check that ``got`` meets the constraints).  With
    SLSQP as the reference, ``agree`` is 1e-7: scipy 1.17's SLSQP stops up to ~1.2e-8 from the exact
    point on some of these problems, whatever the restarts; the distance test, with the set's
    convexity, is what pins the projection down."""
    scale = max(1.0, float(np.linalg.norm(target)))
    np.testing.assert_allclose(got, reference, rtol=0, atol=agree * scale)
    assert np.linalg.norm(got - target) <= np.linalg.norm(reference - target) + 1e-9 * scale


@pytest.mark.parametrize("seed", range(30))
def test_slab_projection_is_the_closest_point(seed) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 7))
    a = rng.normal(size=n) + 1j * rng.normal(size=n)
    w = rng.normal(size=n) + 1j * rng.normal(size=n)
    bound = abs(np.vdot(a, w)) * rng.uniform(0.05, 0.9)
    got = project_onto_slab(w, a, np.float64(bound))

    def jac(z):  # of bound^2 - |a^H x|^2, with Re s = a_r.x_r + a_i.x_i, Im s = a_r.x_i - a_i.x_r
        s = np.vdot(a, _complex(z))
        return -2 * np.concatenate([s.real * a.real - s.imag * a.imag, s.real * a.imag + s.imag * a.real])

    res = _solve(_real(w), _real(w) * 0.5, [{"type": "ineq", "fun": lambda z: bound**2
                                             - abs(np.vdot(a, _complex(z))) ** 2, "jac": jac}])
    assert abs(np.vdot(a, _complex(res.x))) <= bound * (1 + 1e-8)
    _assert_closest(_real(got), _real(w), res.x, agree=1e-7)
    assert abs(np.vdot(a, got)) == pytest.approx(bound, rel=1e-12)
    # inside the slab: the identity
    inside = w * (0.99 * bound / abs(np.vdot(a, w)))
    np.testing.assert_array_equal(project_onto_slab(inside, a, np.float64(bound)), inside)


@pytest.mark.parametrize("seed", range(10))
def test_complement_projection_is_the_closest_point(seed) -> None:
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    a = rng.normal(size=n) + 1j * rng.normal(size=n)
    w = rng.normal(size=n) + 1j * rng.normal(size=n)
    got = project_onto_complement(w, a)
    # the subspace a^H z = 0 in real coordinates is the null space of a 2 x 2n matrix; the closest
    # point is the least-squares fit of w in an orthonormal basis of it (SVD, scipy.linalg)
    constraint = np.vstack([np.concatenate([a.real, a.imag]), np.concatenate([-a.imag, a.real])])
    basis = null_space(constraint)
    closest = basis @ np.linalg.lstsq(basis, _real(w), rcond=None)[0]
    _assert_closest(_real(got), _real(w), closest)
    assert abs(np.vdot(a, got)) < 1e-12


def _velocity_instance(rng: np.random.Generator):
    lo, hi = np.array([0.0, 0.0]), np.array([300.0, 300.0])
    q = rng.uniform(lo, hi)
    dest = rng.uniform(lo, hi)
    step = 35.0
    gap = np.linalg.norm(q - dest)
    # the next way-point must close in on the destination by up to one step (a non-empty set)
    reach = max(gap - rng.uniform(0.0, 1.0) * step, 1.0)
    v = rng.uniform(-60.0, 60.0, size=2)
    if rng.random() < 0.3:  # push towards an edge so the box is active too
        v = (rng.choice([lo, hi]) - q) / np.linalg.norm(rng.choice([lo, hi]) - q + 1e-9) * 60.0
    v = v * min(1.0, step / np.linalg.norm(v))  # the paper's projection already ran
    return q, dest, reach, v, lo, hi


@pytest.mark.parametrize("seed", range(40))
def test_velocity_projection_is_the_closest_point(seed) -> None:
    rng = np.random.default_rng(seed)
    q, dest, reach, v, lo, hi = _velocity_instance(rng)
    got = project_velocity_reachable(v, q, dest, np.float64(reach), 35.0, 1.0, lo, hi)
    # the solver works in units of one step (35 m), where every quantity is O(1)
    k = 35.0
    qs, ds, rs, vs, los, his = q / k, dest / k, reach / k, v / k, lo / k, hi / k
    cons = [{"type": "ineq", "fun": lambda u: 1.0 - u @ u, "jac": lambda u: -2 * u},
            {"type": "ineq", "fun": lambda u: rs**2 - np.sum((qs + u - ds) ** 2), "jac": lambda u: -2 * (qs + u - ds)},
            {"type": "ineq", "fun": lambda u: np.concatenate([qs + u - los, his - qs - u]),
             "jac": lambda u: np.vstack([np.eye(2), -np.eye(2)])},]
    best = None
    for start in (np.zeros(2), vs, (ds - qs) / max(1.0, np.linalg.norm(ds - qs))):
        res = _solve(vs, start, cons)
        if all(np.all(c["fun"](res.x) >= -1e-10) for c in cons) and (best is None or res.fun < best.fun):
            best = res
    assert best is not None
    _assert_closest(got / k, vs, best.x, agree=1e-7)
    # feasible
    assert np.linalg.norm(got) <= 35.0 * (1 + 1e-12)
    assert np.linalg.norm(q + got - dest) <= reach + 1e-7
    assert np.all(q + got >= lo) and np.all(q + got <= hi)


def test_velocity_projection_is_the_identity_inside() -> None:
    rng = np.random.default_rng(5)
    for _ in range(50):
        q = rng.uniform(50, 250, 2)
        v = rng.uniform(-20, 20, 2)
        dest = q + v + rng.uniform(-5, 5, 2)
        got = project_velocity_reachable(v, q, dest, np.float64(10.0), 35.0, 1.0, np.zeros(2), np.full(2, 300.0))
        np.testing.assert_array_equal(got, v)


# -- the beam frame, the penalty, the paper layer, torch ---------------------------------------------


def test_channel_frame_coordinate_is_a_matched_beam() -> None:
    # w_e = e_k in the channel frame is sqrt(p_max) a_k / sqrt(N): |h_k^H w_e|^2 = g_k N p_max
    config = Config().with_overrides({"action.beam_frame": "channel"})
    system = SystemModel.from_config(config)
    q = np.array([40.0, 70.0])
    gain, cosine = geometry(system, q, xp=np)
    proj = ActionProjection.from_config(config)
    for k, entity in enumerate([system.covert_index, 0, 1, 2, 3]):
        y = np.zeros(27)
        y[2 + 10 + k] = 1.0  # Re of coefficient k of w_e
        act = proj(y, cosine=cosine)
        h = np.sqrt(gain[entity]) * np.exp(1j * 2 * np.pi / 0.125 * cosine[entity] * act.antenna_x)
        assert abs(np.vdot(h, act.w_e)) ** 2 == pytest.approx(gain[entity] * 5 * 1.0, rel=1e-12)
        assert np.sum(np.abs(act.w_c)) == 0.0


def test_channel_frame_needs_the_cosines_and_pads_with_single_antennas() -> None:
    config = Config().with_overrides({"action.beam_frame": "channel", "scenario.iot_nodes": [[50, 150]]})
    proj = ActionProjection.from_config(config)
    with pytest.raises(ValueError, match="cosine"):
        proj(np.zeros(27))
    system = SystemModel.from_config(config)
    _, cosine = geometry(system, np.array([0.0, 0.0]), xp=np)
    frame = proj.channel_frame(np.arange(5) * 0.0625, cosine)
    assert frame.shape == (5, 5)
    np.testing.assert_allclose(np.abs(frame[:, 0]), 1 / np.sqrt(5))  # the covert user's direction
    np.testing.assert_array_equal(frame[:, 2:], np.eye(5)[:, 2:])  # then the unused antennas


def test_projection_penalty_is_the_normalized_distance() -> None:
    config = FEASIBLE.with_overrides({"action.projection_penalty": 0.5})
    env = uavma.make_env(config)
    env.reset(seed=0)
    y = np.full(27, 0.9)
    _, reward, _, _, info = env.step(y)
    moved = info["layer_moved"]
    assert moved["interference"] > 0 and moved["covert"] >= 0
    expected = 0.5 * (moved["arrival"] / 35.0 + (moved["covert"] + moved["interference"]) / 1.0)
    assert info["reward_terms"]["projection"] == pytest.approx(-expected, rel=1e-12)
    assert reward == pytest.approx(sum(info["reward_terms"].values()), rel=1e-12)
    # the moved distances are those of the executed action from the paper's projection
    raw = env.projection(y)
    assert moved["interference"] == pytest.approx(np.linalg.norm(info["w_e"] - raw.w_e), rel=1e-12)
    assert moved["covert"] == pytest.approx(np.linalg.norm(info["w_c"] - raw.w_c), rel=1e-12, abs=1e-15)


def test_paper_layer_executes_the_papers_projection_unchanged() -> None:
    assert Config().action.layer == "paper"
    env = uavma.make_env(Config())
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(40):
        y = rng.uniform(-1, 1, 27)
        *_, info = env.step(y)
        raw = env.projection(y)
        np.testing.assert_array_equal(info["w_c"], raw.w_c)
        np.testing.assert_array_equal(info["w_e"], raw.w_e)
        assert info["layer_moved"] == {"covert": 0.0, "interference": 0.0, "arrival": 0.0}
        assert info["reward_terms"]["projection"] == 0.0


def test_feasible_env_passes_the_gymnasium_checks() -> None:
    from gymnasium.utils.env_checker import check_env

    for frame in ("raw", "channel"):
        env = gym.make(uavma.ENV_ID, config=FEASIBLE.with_overrides({"action.beam_frame": frame}), variant="full")
        check_env(env.unwrapped, skip_render_check=True)


def test_layer_runs_on_torch_and_matches_numpy() -> None:
    config = FEASIBLE.with_overrides({"action.beam_frame": "channel"})
    system = SystemModel.from_config(config)
    rng = np.random.default_rng(2)
    q = rng.uniform(0, 300, (16, 2))
    y = rng.uniform(-1, 1, (16, 27))
    t_after = rng.integers(0, 40, 16).astype(np.float64)
    t_after = np.maximum(t_after, np.ceil((np.linalg.norm(q - [280, 280], axis=1) - 10) / 35))  # reachable positions
    proj, layer = ActionProjection.from_config(config), FeasibleLayer.from_config(config)

    def run(xp_q, xp_y, xp_t):
        gain, cosine = geometry(system, xp_q)
        return layer(proj(xp_y, cosine=cosine), xp_q, xp_t, gain, cosine)

    a_np, m_np = run(q, y, t_after)
    a_t, m_t = run(torch.tensor(q), torch.tensor(y), torch.tensor(t_after))
    for got, want in zip((*a_t, *m_t), (*a_np, *m_np), strict=True):
        np.testing.assert_allclose(got.numpy(), want, rtol=1e-10, atol=1e-12)
    # batched == one by one
    for i in (0, 7, 15):
        one, _ = run(q[i], y[i], t_after[i])
        np.testing.assert_allclose(one.velocity, a_np.velocity[i], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(one.w_c, a_np.w_c[i], rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("overrides, message", [({"action.layer": "safe"},
                                                 "action.layer: must be one of 'paper', 'feasible'"),
                                                ({"action.beam_frame": "polar"},
                                                 "action.beam_frame: must be one of 'raw', 'channel'"),
                                                ({"action.projection_penalty": -1},
                                                 "action.projection_penalty: must be >= 0"),
                                                ({"action.null_energy_at_user": "yes"},
                                                 "action.null_energy_at_user: expected true or false"),
                                                ({"action.layer": "feasible", "scenario.arrival_radius": 0},
                                                 "scenario.arrival_radius: must be > 0 m with action.layer: feasible"),
                                                ({"action.shield": 1}, "action.shield: unknown key"),],)
def test_action_config_errors_name_the_key(overrides, message) -> None:
    with pytest.raises(ConfigError, match=message.replace(".", r"\.").replace("(", r"\(")):
        Config().with_overrides(overrides)


def test_action_section_round_trips(tmp_path) -> None:
    config = Config().with_overrides({"action.layer": "feasible", "action.beam_frame": "channel",
                                      "action.projection_penalty": 0.25, "action.null_energy_at_user": False})
    config.save(tmp_path / "c.yaml")
    assert Config.from_file(tmp_path / "c.yaml") == config


def test_layer_steps_switch_projections_for_ablations() -> None:
    rng = np.random.default_rng(4)
    actions = rng.uniform(-1, 1, (40, 27))
    env = CovertWPTEnv(Config(), layer_steps=("covert",))  # the paper's config, covert projection only
    rows = iter(actions)
    episode = run_episode(env, lambda obs: next(rows))
    assert episode.metrics["covert_violations"] == 0
    assert not episode.plan.reached  # arrival is not projected
    # no interference null: the energy beam still reaches the covert user
    system = SystemModel.from_config(Config())
    gain, cosine = geometry(system, episode.plan.position[:-1, :2], xp=np)
    a_c = np.exp(1j * 2 * np.pi / 0.125 * cosine[:, system.covert_index, None] * episode.antenna_x)
    assert np.abs(np.sum(a_c.conj() * episode.w_e, axis=-1)).min() > 1e-6
    with pytest.raises(ValueError, match="steps: must be a subset"):
        FeasibleLayer.from_config(Config(), ("shield",))
    assert CovertWPTEnv(FEASIBLE, layer_steps=()).layer is None
