"""Learning from the optimum (uavma.imitation): the training layouts, the expert against the dynamic
program, the dataset's cache, and behaviour cloning / DAgger's run folders."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from uavma import Config
from uavma.env import CovertWPTEnv
from uavma.env.rollout import run_episode
from uavma.env.vector import CovertWPTVectorEnv
from uavma.imitation import Expert, ImitationHP, expert_data, imitate, training_layout
from uavma.imitation.learner import rollout
from uavma.model.layout import heldout_layouts, with_layout
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner.dynamic import PositionGrid, solve_program
from uavma.training import load_policy

#: A small mission (as tests/test_global_planner.py's), on random layouts: 8 slots, 100 m, a 10 m grid.
SMALL = Config().with_overrides({
    "scenario.area": [0, 100, 0, 100], "scenario.start": [0, 0], "scenario.destination": [90, 90],
    "scenario.slots": 8, "scenario.max_speed": 25, "scenario.arrival_radius": 10,
    "scenario.iot_nodes": [[20, 60], [70, 30]], "scenario.covert_user": [40, 80], "scenario.warden": [80, 60],
    "scenario.min_separation": 10.0, "scenario.randomize_layout": True,
})


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return expert_data(SMALL, 3, tmp_path_factory.mktemp("data"), grid=10.0, progress=False)


def test_training_layout_k_is_what_the_vector_env_flies_when_seeded_with_k() -> None:
    env = CovertWPTVectorEnv(2, SMALL.with_overrides({"action.layer": "path"}))
    obs, _ = env.reset(seed=5)
    for i, k in enumerate((5, 6)):
        config = with_layout(SMALL, training_layout(SMALL, k))
        targets = env.model.targets(config)
        expected = ((targets - np.asarray(SMALL.scenario.start)) / 100.0).reshape(-1)
        np.testing.assert_allclose(obs[i, 3:], expected, rtol=0, atol=1e-6)
    held = [h.as_array() for h in heldout_layouts(SMALL)]
    assert not any(np.allclose(training_layout(SMALL, k).as_array(), h) for k in range(20) for h in held)


def test_the_expert_flies_the_dynamic_programs_optimal_plan(data) -> None:
    experts = [Expert(data.layout_config(k), data.g[k], data.grid) for k in range(3)]
    _, labels, flown = rollout(data, experts, 0, None)
    for k in range(3):
        config = data.layout_config(k)
        system = SystemModel.from_config(config)
        program = solve_program(system, RewardModel.from_system(system, config.reward),
                                PositionGrid.of(system, data.grid), data.g[k])
        # the expert's mission, scored by the environment, is the program's value (its plan, replayed)
        assert flown[k] == pytest.approx(program.value, rel=1e-9)
        np.testing.assert_allclose(labels[8 * k : 8 * (k + 1)] * 25.0, program.velocity, atol=1e-9)


def test_the_expert_off_the_grid_and_out_of_time(data) -> None:
    expert = Expert(data.layout_config(0), data.g[0], data.grid)
    rng = np.random.default_rng(0)
    for _ in range(50):
        q, t = rng.uniform(0, 100, 2), int(rng.integers(0, 8))
        y = expert.action(t, q)
        assert np.hypot(*y) <= 1 + 1e-12
    # in the last slot, far from the destination, no move arrives: straight at it, at full speed
    y = expert.action(7, np.array([5.0, 5.0]))
    np.testing.assert_allclose(y, np.array([1.0, 1.0]) / np.sqrt(2.0), atol=1e-12)


def test_the_dataset_is_reused_and_refuses_another_grid(data, tmp_path) -> None:
    folder = tmp_path / "d"
    first = expert_data(SMALL, 2, folder, grid=10.0, progress=False)
    stamp = (folder / "layout00001.npz").stat().st_mtime_ns
    again = expert_data(SMALL, 3, folder, grid=10.0, progress=False)
    assert (folder / "layout00001.npz").stat().st_mtime_ns == stamp
    np.testing.assert_array_equal(again.g[1], first.g[1])
    np.testing.assert_array_equal(again.g[2], data.g[2])  # as computed in another folder: a pure function
    assert json.loads((folder / "dataset.json").read_text())["layouts"] == 3
    fewer = expert_data(SMALL, 1, folder, grid=10.0, progress=False)  # the set's start, read back
    np.testing.assert_array_equal(fewer.g[0], first.g[0])
    assert json.loads((folder / "dataset.json").read_text())["layouts"] == 3  # still the record of the whole set
    with pytest.raises(ValueError, match="another config or grid"):
        expert_data(SMALL, 2, folder, grid=20.0, progress=False)


def test_bc_and_dagger_fit_the_expert_and_save_loadable_policies(data, tmp_path) -> None:
    torch.manual_seed(0)
    hp = ImitationHP(hidden=(32, 32), steps=300, rounds=1, envs=2)
    runs = imitate(data, tmp_path / "runs", hp, seed=0, progress=False)
    meta = json.loads((runs["dagger"] / "run.json").read_text())
    history = meta["imitation"]["history"]
    assert [h["samples"] for h in history] == [24, 48]  # 3 layouts x 8 slots per round
    obs, labels, _ = rollout(data, [Expert(data.layout_config(k), data.g[k], data.grid) for k in range(3)], 0, None)
    for name in ("bc", "dagger"):
        config, variant, policy = load_policy(runs[name])
        assert variant == "full" and config.action.layer == "path"
        fitted = float(np.mean(np.sum((policy(obs) - labels) ** 2, -1)))
        assert fitted < 0.5 * float(np.mean(np.sum(labels**2, -1)))  # far better than acting 0
        # the path layer's guarantees hold for the learned policy on a layout it never saw
        env = CovertWPTEnv(config.with_overrides({"scenario.randomize_layout": False}))
        episode = run_episode(env, policy, options={"layout": heldout_layouts(SMALL, 1)[0]})
        assert episode.metrics["covert_violations"] == 0 and episode.metrics["reached"] == 1
    stamp = (runs["dagger"] / "policy.pt").stat().st_mtime_ns
    imitate(data, tmp_path / "runs", hp, seed=0, progress=False)  # finished rounds are not redone
    assert json.loads((runs["dagger"] / "run.json").read_text())["imitation"]["history"] == history
    assert (runs["dagger"] / "policy.pt").stat().st_mtime_ns >= stamp


def test_the_imitate_command_runs_resumes_and_rejects_bad_input(tmp_path, capsys) -> None:
    import yaml

    from uavma.cli import main

    scenario = SMALL.to_dict()["scenario"]
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump({"scenario": scenario}))
    out = tmp_path / "im"
    args = ["imitate", "--config", str(path), "--layouts", "2", "--grid", "10", "--rounds", "1", "--steps", "50",
            "--slot-model-steps", "20", "--out", str(out)]
    assert main(args) == 0
    assert {p.name for p in (out / "expert_data").glob("layout*.npz")} == {"layout00000.npz", "layout00001.npz"}
    meta = json.loads((out / "runs" / "dagger" / "seed0" / "run.json").read_text())
    assert meta["trained_by"] == "dagger" and len(meta["imitation"]["history"]) == 2
    meta = json.loads((out / "runs" / "learned_g_dp" / "seed0" / "run.json").read_text())
    assert meta["trained_by"] == "slot_model" and meta["slot_model"]["history"][-1]["step"] == 20
    assert main(args) == 0  # everything reused
    assert main(["imitate", "--layouts", "0", "--out", str(out)]) == 2
    assert "--layouts" in capsys.readouterr().err


def test_daggers_checkpoint_is_read_weights_only(data, tmp_path) -> None:
    """DAgger resumes from a checkpoint of tensors only; a rounds.pt holding a pickled object (here a
    NumPy array, which unpickling rebuilds by calling NumPy) is refused in one line naming it."""
    from uavma.training import RunError

    hp = ImitationHP(hidden=(16,), steps=20, rounds=1, envs=3)
    runs = imitate(data, tmp_path / "runs", hp, seed=0, progress=False)
    state_path = runs["dagger"] / "checkpoints" / "rounds.pt"
    state = torch.load(state_path, weights_only=True)
    assert isinstance(state["obs"], torch.Tensor)
    torch.save({**state, "obs": state["obs"].numpy()}, state_path)
    with pytest.raises(RunError) as refused:
        imitate(data, tmp_path / "runs", hp, seed=0, progress=False)
    assert str(state_path) in str(refused.value) and len(str(refused.value).splitlines()) == 1


def test_the_dataset_in_worker_processes_is_the_one_made_in_one_process(data, tmp_path, monkeypatch) -> None:
    from uavma.imitation import dataset

    def here(*args, **kwargs):
        raise AssertionError("a layout's table was computed in the calling process")

    monkeypatch.setattr(dataset, "_layout_g", here)  # the workers import their own
    pooled = expert_data(SMALL, 3, tmp_path / "d", grid=10.0, workers=2, progress=False)
    for k in range(3):
        np.testing.assert_array_equal(pooled.g[k], data.g[k])


@pytest.mark.slow
def test_the_dataset_on_a_local_ray_instance_is_the_local_one_and_resumes(data, tmp_path, monkeypatch) -> None:
    import ray  # the [ray] extra is part of the test install (README, .ci/run): no skip

    from uavma.imitation import dataset

    folder = tmp_path / "d"
    expert_data(SMALL, 1, folder, grid=10.0, progress=False)  # a run that stopped after one layout
    stamp = (folder / "layout00000.npz").stat().st_mtime_ns

    def here(*args, **kwargs):
        raise AssertionError("a layout's table was computed outside Ray")

    monkeypatch.setattr(dataset, "_layout_g", here)  # Ray's workers import their own
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        on_ray = expert_data(SMALL, 3, folder, grid=10.0, workers=2, progress=False, backend="ray")
    finally:
        ray.shutdown()
    assert (folder / "layout00000.npz").stat().st_mtime_ns == stamp  # reused, not recomputed
    for k in range(3):
        np.testing.assert_array_equal(on_ray.g[k], data.g[k])  # the module's dataset, made in one local process
        with np.load(folder / f"layout{k:05d}.npz") as f:
            np.testing.assert_array_equal(f["layout"], training_layout(SMALL, k).as_array())
    assert json.loads((folder / "dataset.json").read_text())["backend"] == "ray"
