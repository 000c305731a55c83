"""Tests of the model-based reference optimizer (uavma.planner, ``uavma plan``)."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
import torch
from _proctree import alive, descendants

import uavma
from uavma import Config, evaluate_plan
from uavma.agents.random_agent import RandomPolicy
from uavma.env import CovertWPTEnv
from uavma.env.rollout import METRIC_COLUMNS, run_episode
from uavma.layers.projection import VARIANTS, straight_line_velocity, ula_positions
from uavma.model.metrics import plan_objective
from uavma.model.physics import SystemModel, channels, max_covert_ratio
from uavma.planner import CheckpointMismatch, PlannerSettings, PlanProblem, replay_episode, save_plan
from uavma.planner import plan_local as plan  # the local method's tests
from uavma.planner.problem import planning_config


def small_config(**scenario) -> Config:
    """Three slots, destination reachable in them."""
    return Config().with_overrides({"scenario.slots": 3, "scenario.destination": [60.0, 60.0],
                                    **{f"scenario.{k}": v for k, v in scenario.items()}})


def hand_set_ft_plan(config: Config) -> dict[str, np.ndarray]:
    """Straight line at constant speed, lambda/2 ULA, w_e (90 % of p_max) matched to the nearest IoT
    node's channel, w_c matched to the covert user with at most 10 % of p_max and at most half the
    power the Warden's covertness limit allows."""
    s, r = config.scenario, config.radio
    system = SystemModel.from_config(config)
    t_slots, n = s.slots, r.antennas
    velocity = np.tile(straight_line_velocity(config), (t_slots, 1))
    xy = np.asarray(s.start) + np.vstack([np.zeros((1, 2)), np.cumsum(velocity * s.slot_duration, axis=0)])[:-1]
    antenna_x = np.tile(ula_positions(n, r.wavelength), (t_slots, 1))
    h = channels(system, xy, antenna_x, xp=np)  # (T, E, N)
    nearest = np.argmin(np.linalg.norm(xy[:, None] - np.asarray(s.iot_nodes)[None], axis=-1), axis=1)
    h_m = h[np.arange(t_slots), nearest]
    w_e = np.sqrt(0.9 * r.max_power_w) * h_m / np.linalg.norm(h_m, axis=1, keepdims=True)
    a_c = h[:, system.covert_index] / np.linalg.norm(h[:, system.covert_index], axis=1, keepdims=True)
    h_w = h[:, system.warden_index]

    def gain(h_i: np.ndarray, w: np.ndarray) -> np.ndarray:  # |h^H w|^2
        return np.abs(np.sum(h_i.conj() * w, axis=-1)) ** 2

    allowed = 0.5 * max_covert_ratio(r.covertness) * (gain(h_w, w_e) + system.noise_w) / gain(h_w, a_c)
    w_c = np.sqrt(np.minimum(0.1 * r.max_power_w, allowed))[:, None] * a_c
    return {"velocity": velocity, "w_c": w_c, "w_e": w_e, "antenna_x": antenna_x}


@pytest.fixture(scope="module")
def preset_result():
    """The planner on the preset with its default budget (about 2 minutes on one core)."""
    return plan(Config(), progress=False)


def test_planner_feasible_on_preset_and_beats_baselines(preset_result):
    config = Config()
    mission = preset_result.mission
    assert mission.plan.feasible, mission.plan.violated_constraints()
    # the reported metrics are evaluate_plan's of exactly the returned plan
    again = evaluate_plan(config, **mission.plan_arrays())
    assert again.feasible and again.covert_ok.all() and again.in_bounds.all() and again.reached
    assert mission.objective == pytest.approx(plan_objective(config, again), rel=1e-12)

    env = CovertWPTEnv(config)
    random_objectives = [run_episode(env, RandomPolicy(env.action_space, seed=k), seed=k).objective for k in range(5)]
    ft = hand_set_ft_plan(config)
    ft_metrics = evaluate_plan(config, **ft)
    assert ft_metrics.feasible, ft_metrics.violated_constraints()  # a valid baseline
    ft_objective = plan_objective(config, ft_metrics)
    assert mission.objective > max(random_objectives)
    assert mission.objective > ft_objective


def test_the_environment_executes_the_plan_the_optimizer_planned(preset_result):
    """The reported mission is the actions replayed in the environment; for a converged plan the
    environment changes nothing of what the optimizer planned (same energy, rate and propulsion as
    the optimizer's own map of the actions), and the reward is objective + shaping + arrival bonus
    (no penalties)."""
    result, config = preset_result, Config()
    mission = result.mission
    planned = evaluate_plan(config, **PlanProblem(config, "full").plan(result.actions)._asdict())
    assert mission.plan.total_harvested_energy == pytest.approx(planned.total_harvested_energy, rel=1e-9)
    assert mission.plan.sum_rate == pytest.approx(planned.sum_rate, rel=1e-9)
    assert mission.plan.total_propulsion_energy == pytest.approx(planned.total_propulsion_energy, rel=1e-9)
    assert mission.metrics["harvested_energy_J"] == pytest.approx(planned.total_harvested_energy, rel=1e-9)
    s, w = config.scenario, config.reward
    progress = np.hypot(*np.subtract(s.start, s.destination)) - np.hypot(
        *(mission.plan.position[-1, :2] - np.asarray(s.destination))
    )
    assert mission.metrics["reward"] == pytest.approx(mission.objective + w.w_shaping * progress + w.arrival_bonus,
                                                      rel=1e-9)


@pytest.mark.parametrize("variant", VARIANTS)
def test_planner_objective_is_the_environment_objective(variant):
    """The torch objective of any z equals plan_objective of its plan with the solved beams (NumPy
    path), every slot of which is covert; the actions are the solved layer's, in its box."""
    config = small_config()
    problem = PlanProblem(config, variant)
    z = torch.tensor(np.random.default_rng(1).normal(0.0, 0.7, (problem.slots, problem.dim)))
    terms = problem.terms(z)
    act = problem.plan(terms.actions.numpy())
    metrics = evaluate_plan(config, act.velocity, act.w_c, act.w_e, act.antenna_x)
    # the environment's solver (the plan's beams) searches to a duality gap of ~1e-8, the optimization's to ~1e-12
    assert float(terms.objective) == pytest.approx(plan_objective(config, metrics), rel=1e-7, abs=1e-12)
    assert (
        np.all(np.abs(terms.actions.numpy()) <= 1.0)
        and terms.actions.shape[-1]
        == CovertWPTEnv(config.with_overrides({"action.layer": "solved"}), variant).action_space.shape[0]
    )
    assert metrics.covert_ok.all() and metrics.power_ok.all()


@pytest.mark.parametrize("variant", VARIANTS)
def test_augmented_lagrangian_gradient_matches_finite_differences(variant):
    """The envelope-theorem gradient (beams solved inside, their multipliers) is the gradient of the
    Lagrangian of the slot-optimal values, to the precision of the solved multipliers."""
    config = small_config()
    problem = PlanProblem(config, variant)
    rng = np.random.default_rng(7)
    z0 = rng.normal(0.0, 0.7, (problem.slots, problem.dim))
    with torch.no_grad():
        g = problem.terms(torch.tensor(z0)).constraints
    # multipliers on every constraint, so that active and inactive penalty terms both appear
    multipliers = torch.tensor(rng.uniform(0.0, 2.0, g.shape))
    penalty = 10.0

    z = torch.tensor(z0, requires_grad=True)
    problem.lagrangian(z, multipliers, penalty).backward()
    analytic = z.grad.numpy()

    def value(x: np.ndarray) -> float:
        with torch.no_grad():
            return float(problem.lagrangian(torch.tensor(x), multipliers, penalty))

    h = 1e-6
    numeric = np.zeros_like(z0)
    for idx in np.ndindex(z0.shape):
        step = np.zeros_like(z0)
        step[idx] = h
        numeric[idx] = (value(z0 + step) - value(z0 - step)) / (2 * h)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-5 * np.abs(numeric).max())


def test_plans_are_covert_and_slot_optimal():
    """Warden standing on the covert user: no beam can hide w_c from the Warden, yet every plan is
    covert from the first iteration (the beams are solved), the covert user's SINR is at most the
    Warden's rho (the same channel), and re-solving the plan's beams gains nothing (SPEC §11)."""
    config = small_config(warden=[100.0, 230.0])
    first = plan(config, restarts=1, iterations=1, progress=False).mission
    assert first.plan.feasible and first.plan.covert_ok.all()
    mission = plan(config, restarts=1, iterations=100, progress=False).mission
    assert np.all(mission.plan.covert_rate <= np.log2(1 + max_covert_ratio(config.radio.covertness)) + 1e-9)
    xy = SystemModel.from_config(config).waypoints(mission.velocity, xp=np)[:-1]
    w_c, w_e = uavma.solve_beams(config, xy, mission.antenna_x)
    again = plan_objective(config, evaluate_plan(config, mission.velocity, w_c, w_e, mission.antenna_x))
    assert again <= mission.objective + 5e-3 * abs(mission.objective)


def test_an_infeasible_plan_is_scored_as_the_environment_executes_it(monkeypatch):
    """A start that leaves the area and never arrives, with no budget to repair it: the restart
    records its violation, and the result is what the environment makes of its actions (as for
    every policy): kept in the area, brought to the destination by the layer, and ranked by that."""
    config = small_config()
    original = PlanProblem.initial_point

    def away(self, restart, seed):
        z = original(self, restart, seed)
        z[:, 0:2] = -1.0  # fly towards (-x, -y): out of the area from the corner start
        return z

    monkeypatch.setattr(PlanProblem, "initial_point", away)
    result = plan(config, restarts=1, iterations=1, progress=False)
    planned = evaluate_plan(config, **PlanProblem(config, "full").plan(result.actions)._asdict())
    assert "area violated in 3 slot(s), first at t=1" in planned.violated_constraints()
    assert result.restarts[0].max_violation > 0.0
    replay = replay_episode(config, "full", result.actions)
    np.testing.assert_array_equal(result.mission.velocity, replay.velocity)
    assert result.mission.objective == replay.objective
    assert result.mission.plan.in_bounds.all() and result.mission.plan.reached


def test_restarts_are_saved_reused_and_checked(tmp_path):
    config = small_config()
    first = plan(config, restarts=1, iterations=50, progress=False, out_dir=tmp_path)
    assert (tmp_path / "restarts" / "restart_000.npz").exists()
    second = plan(config, restarts=2, iterations=50, progress=False, out_dir=tmp_path)
    assert second.restarts[0].reused and not second.restarts[1].reused
    np.testing.assert_array_equal(second.restarts[0].actions, first.restarts[0].actions)
    # recomputing restart 0 from scratch gives the same plan (restart k depends on (seed, k) only)
    fresh = plan(config, restarts=1, iterations=50, progress=False)
    np.testing.assert_allclose(fresh.restarts[0].actions, first.restarts[0].actions, rtol=0, atol=1e-12)
    with pytest.raises(CheckpointMismatch, match="settings"):
        plan(config, restarts=1, iterations=60, progress=False, out_dir=tmp_path)
    with pytest.raises(CheckpointMismatch, match="config"):
        plan(
            config.with_overrides({"radio.covertness": 0.2}),
            restarts=1,
            iterations=50,
            progress=False,
            out_dir=tmp_path,
        )


def test_workers_give_the_same_plan_and_resume(tmp_path):
    """Batches side by side in worker processes: the same batches as one process, so the same plan
    bit for bit; each finished restart is saved and reused."""
    config, settings = small_config(), PlannerSettings(iterations=40, batch=2)
    serial = plan(config, restarts=5, settings=settings, progress=False)
    parallel = plan(config, restarts=5, settings=settings, progress=False, workers=2, out_dir=tmp_path)
    assert parallel.workers == 2 and serial.workers == 1
    np.testing.assert_array_equal(parallel.actions, serial.actions)
    assert parallel.best_restart == serial.best_restart and parallel.mission.objective == serial.mission.objective
    assert [r.objective for r in parallel.restarts] == [r.objective for r in serial.restarts]
    assert len({r.objective for r in serial.restarts}) == 5  # the restarts do differ
    assert sorted(p.name for p in (tmp_path / "restarts").glob("restart_*.npz")) == [
        f"restart_{k:03d}.npz" for k in range(5)
    ]
    again = plan(config, restarts=6, settings=settings, progress=False, workers=2, out_dir=tmp_path)
    assert [r.reused for r in again.restarts] == [True] * 5 + [False]
    with pytest.raises(ValueError, match="workers"):
        plan(config, restarts=1, workers=0, progress=False)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_the_workers_at_once(tmp_path):
    """Ctrl-C sent to the command alone (not its process group): exit 130 without waiting for the
    batches (5 restarts: two batches, two workers), and no worker left running."""
    import os
    import signal
    import subprocess
    import time

    args = [
        sys.executable,
        "-m",
        "uavma",
        "plan",
        "--set",
        "scenario.slots=3",
        "--set",
        "scenario.destination=[60,60]",
        "--restarts",
        "5",
        "--iterations",
        "1000000",
        "--workers",
        "2",
        "--out",
        str(tmp_path / "plan"),
    ]
    proc = subprocess.Popen(
        args,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 60
        while len(descendants(proc.pid)) < 3 and time.monotonic() < deadline:  # the fork server and two workers
            time.sleep(0.2)
        workers = descendants(proc.pid)
        assert len(workers) >= 3
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=30) == 130  # a million iterations per restart would take hours
    finally:
        if proc.poll() is None:  # a failed test must not leave the plan running
            for pid in descendants(proc.pid):
                os.kill(pid, signal.SIGKILL)
            proc.kill()
            proc.wait()
    assert not alive(workers, within_s=1.0)  # as before: gone within a second


def test_save_plan_outputs(tmp_path):
    config = small_config()
    result = plan(config, variant="fixed_antenna", restarts=1, iterations=100, progress=False)
    save_plan(result, tmp_path)
    with np.load(tmp_path / "plan.npz") as data:
        assert sorted(data.files) == ["antenna_x", "velocity", "w_c", "w_e"]
        again = evaluate_plan(config, data["velocity"], data["w_c"], data["w_e"], data["antenna_x"])
        np.testing.assert_allclose(data["antenna_x"], np.tile(ula_positions(5, 0.125), (3, 1)), rtol=0, atol=1e-15)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    assert set(METRIC_COLUMNS) <= set(metrics)
    assert metrics["method"] == "Planner" and metrics["variant"] == "fixed_antenna"
    assert metrics["feasible"] is result.mission.plan.feasible
    assert metrics["violated_constraints"] == result.mission.plan.violated_constraints()
    assert metrics["objective"] == pytest.approx(plan_objective(config, again))
    assert metrics["wall_s"] > 0
    rows = (tmp_path / "trajectory.csv").read_text().strip().splitlines()
    assert rows[0] == "t,x_m,y_m,z_m" and len(rows) == config.scenario.slots + 2
    assert Config.from_file(tmp_path / "config.yaml") == planning_config(config)  # the config the plan replays under


def test_cli_plan_exit_codes(tmp_path, capsys, monkeypatch):
    from uavma.cli import main

    base = ["plan", "--method", "local", "--set", "scenario.slots=3", "--set", "scenario.destination=[60,60]",
            "--restarts", "1"]
    assert main([*base, "--iterations", "200", "--out", str(tmp_path / "ok")]) == 0
    assert json.loads((tmp_path / "ok" / "metrics.json").read_text())["feasible"] is True
    from uavma.planner import local as planner_run

    def hovering(config, variant, actions):  # a mission that never arrives (no layer to bring it there)
        env = CovertWPTEnv(config.with_overrides({"action.layer": "paper"}), variant)
        return run_episode(env, lambda obs: np.zeros(env.action_space.shape))

    with monkeypatch.context() as patch:
        patch.setattr(planner_run, "replay_episode", hovering)
        assert main([*base, "--iterations", "1", "--out", str(tmp_path / "bad")]) == 1
    assert "destination not reached" in capsys.readouterr().err
    metrics = json.loads((tmp_path / "bad" / "metrics.json").read_text())
    assert metrics["feasible"] is False and metrics["violated_constraints"] == ["destination not reached"]
    # another problem in the same folder: one-line user error, exit 2
    assert main([*base, "--iterations", "7", "--out", str(tmp_path / "ok")]) == 2
    assert "holds restarts of a different planning problem" in capsys.readouterr().err
    assert main([*base, "--workers", "0", "--out", str(tmp_path / "w")]) == 2
    assert "--workers" in capsys.readouterr().err and not (tmp_path / "w").exists()


def test_settings_are_validated():
    with pytest.raises(ValueError, match="iterations"):
        PlannerSettings(iterations=0)
    with pytest.raises(ValueError, match="restarts"):
        plan(small_config(), restarts=0, progress=False)
