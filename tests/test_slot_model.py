"""The slot model and its program (uavma.imitation.slot_model): the observation's inverse, the
features' invariances, the fit and its resume, and the policy against the program it stands for."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from test_imitation import SMALL  # the small random-layout mission of the imitation tests

from uavma.env import CovertWPTEnv
from uavma.env.mission import MissionModel
from uavma.env.rollout import run_episode
from uavma.imitation import SlotModel, SlotModelHP, expert_data, fit_slot_model, load_slot_policy
from uavma.imitation.slot_model import ProgramPolicy, slot_features
from uavma.model.layout import Layout, heldout_layouts, with_layout
from uavma.model.physics import geometry
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner.dynamic import PositionGrid, solve_program

HP = SlotModelHP(hidden=(32, 32), steps=400, checkpoint_every=100, validation=1 / 3, grid=10.0)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return expert_data(SMALL, 3, tmp_path_factory.mktemp("data"), grid=10.0, progress=False)


@settings(max_examples=40, deadline=None)
@given(t=st.integers(0, 7), x=st.floats(0, 100), y=st.floats(0, 100),
       points=st.lists(st.floats(0, 100), min_size=8, max_size=8))
def test_path_state_inverts_the_path_observation(t, x, y, points) -> None:
    config = SMALL.with_overrides({"action.layer": "path", "scenario.randomize_layout": False})
    mission = MissionModel.from_config(config)
    system = mission.system
    q = np.array([x, y])
    layout = Layout.from_array(np.reshape(points, (4, 2)))  # 2 nodes, the covert user, the Warden
    targets = mission.targets(with_layout(config, layout))
    obs = mission.observe(t, q, mission.initial_antennas, geometry(system, q, xp=np), targets, system)
    t_back, q_back, layout_back = mission.path_state(obs, system)
    assert t_back == t
    np.testing.assert_allclose(q_back, q, atol=1e-4)  # float32 of a 100 m area: ~1e-5 m
    np.testing.assert_allclose(layout_back.as_array(), layout.as_array(), atol=2e-4)


def test_path_state_refuses_another_layer() -> None:
    mission = MissionModel.from_config(SMALL.with_overrides({"action.layer": "solved"}))
    with pytest.raises(ValueError, match="action.layer: path"):
        mission.path_state(np.zeros(mission.observation_dim), mission.system)


def test_slot_features_by_hand_and_their_invariances() -> None:
    # nodes at distances 5 and 13 from the UAV (3-4-5 and 5-12-13), the covert user and the Warden
    layout = np.array([[15.0, 22.0], [13.0, 14.0], [10.0, 40.0], [40.0, 10.0]])
    q = np.array([[10.0, 10.0]])
    f = slot_features(layout, q, side=100.0)[0]
    offsets, r, logr = f[:8].reshape(4, 2), f[8:12], f[12:16]
    np.testing.assert_allclose(offsets[0], [0.03, 0.04], rtol=1e-6)  # the nearest node first
    np.testing.assert_allclose(r * 100, [5, 13, 30, 30], rtol=1e-6)
    np.testing.assert_allclose(logr, np.log1p([5, 13, 30, 30]) / 5, rtol=1e-6)
    # the nodes' order does not matter, nor where the whole picture lies
    swapped = layout[[1, 0, 2, 3]]
    np.testing.assert_array_equal(slot_features(swapped, q, 100.0), slot_features(layout, q, 100.0))
    np.testing.assert_allclose(slot_features(layout + 7.0, q + 7.0, 100.0), slot_features(layout, q, 100.0),
                               atol=1e-6)
    # a Warden radius of the layout's own: the same 16 first, then the radius and the distance to the
    # disc's nearest point (30 - 12 = 18 m) and its log; a disc over the UAV is at distance 0
    disc = slot_features(layout, q, 100.0, warden_radius=12.0)[0]
    np.testing.assert_array_equal(disc[:16], f)
    np.testing.assert_allclose(disc[16:], [0.12, 0.18, np.log1p(18.0) / 5], rtol=1e-6)
    np.testing.assert_allclose(slot_features(layout, q, 100.0, warden_radius=45.0)[0, 17:], [0.0, 0.0])


def test_the_fit_learns_g_and_resumes_bit_for_bit(data, tmp_path, monkeypatch) -> None:
    torch.set_num_threads(1)
    whole = fit_slot_model(data, tmp_path / "whole", HP, seed=3, progress=False)
    fit = json.loads((whole / "run.json").read_text())["slot_model"]
    assert fit["validation_layouts"] == 1 and fit["layouts"] == 3
    assert [h["step"] for h in fit["history"]] == [100, 200, 300, 400]
    assert fit["history"][-1]["train_rmse"] < 0.5 * fit["g_std"]  # far better than predicting g's mean

    calls = {"n": 0}
    real_step = torch.optim.Adam.step

    def interrupted(self, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 250:
            raise KeyboardInterrupt
        return real_step(self, *args, **kwargs)

    monkeypatch.setattr(torch.optim.Adam, "step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        fit_slot_model(data, tmp_path / "resumed", HP, seed=3, progress=False)
    assert not (tmp_path / "resumed" / "policy.pt").exists()  # nothing half-written, the checkpoint at 200 kept
    monkeypatch.setattr(torch.optim.Adam, "step", real_step)
    resumed = fit_slot_model(data, tmp_path / "resumed", HP, seed=3, progress=False)
    a, b = torch.load(whole / "policy.pt"), torch.load(resumed / "policy.pt")
    for key, value in a["net"].items():
        assert torch.equal(value, b["net"][key])


class _TrueSlotModel(SlotModel):
    """A 'perfect' model of training layout 0: its g, read off the dataset."""

    def __init__(self, data) -> None:
        super().__init__(data.config, torch.nn.Sequential(), HP)
        self.data = data

    def predict(self, layout, uav_xy):
        system = SystemModel.from_config(self.data.layout_config(0))
        cells = PositionGrid.of(system, self.data.grid)
        ij = np.rint((uav_xy - np.asarray(cells.start)) / cells.spacing).astype(int) - [cells.i0, cells.j0]
        return self.data.g[0][ij[..., 0], ij[..., 1]]


def test_with_a_perfect_model_the_policy_flies_the_programs_optimum(data) -> None:
    config = data.layout_config(0).with_overrides({"action.layer": "path"})
    system = SystemModel.from_config(config)
    policy = ProgramPolicy(_TrueSlotModel(data))
    episode = run_episode(CovertWPTEnv(config), policy)
    program = solve_program(system, RewardModel.from_system(system, config.reward),
                            PositionGrid.of(system, data.grid), data.g[0])
    # the observation's layout (nodes, user, Warden) was decoded in the model's order, once
    assert len(policy._experts) == 1 and policy.last_planning_ms > 0
    assert episode.objective == pytest.approx(program.value, rel=1e-6, abs=1e-6)
    policy.reset()
    assert not policy._experts


def test_the_fitted_policy_plans_each_new_layout_once_and_keeps_the_guarantees(data, tmp_path) -> None:
    run = fit_slot_model(data, tmp_path / "run", HP, seed=0, progress=False)
    config, variant, policy = load_slot_policy(run)
    assert variant == "full" and config.action.layer == "path" and config.scenario.randomize_layout
    env = CovertWPTEnv(config)
    for k, layout in enumerate(heldout_layouts(SMALL, 2)):  # layouts it never saw
        actions: list[np.ndarray] = []
        episode = run_episode(env, lambda obs: (actions.append(policy(obs)), actions[-1])[1],
                              options={"layout": layout})
        assert episode.metrics["covert_violations"] == 0 and episode.metrics["reached"] == 1
        assert len(policy._experts) == k + 1
        # each action is the program's over the predicted g of the very layout the observation shows
        expert = policy.model.expert(layout)
        for t, q in enumerate(episode.trajectory[:-1, :2]):
            np.testing.assert_allclose(actions[t], expert.action(t, q), atol=1e-4)


def test_bad_settings_and_a_missing_model_name_the_field(tmp_path) -> None:
    with pytest.raises(ValueError, match="validation"):
        SlotModelHP(validation=1.0)
    with pytest.raises(ValueError, match="steps"):
        SlotModelHP(steps=0)
    from uavma.errors import RunError

    with pytest.raises(RunError, match="not fitted"):
        load_slot_policy(tmp_path)
