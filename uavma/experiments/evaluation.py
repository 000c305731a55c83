"""Final-policy evaluation of every method through the one evaluation path (``run_episode``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from uavma._procs import torch_threads
from uavma.agents.random_agent import RandomPolicy
from uavma.env import CovertWPTEnv
from uavma.env.rollout import METRIC_COLUMNS, Episode, run_episode, save_episode
from uavma.model.config import Config

__all__ = ["evaluate_run", "evaluate_random", "random_episodes", "run_policy", "replay_mission", "RANDOM_EVAL_EPISODES"]

#: Random has no deterministic policy: its "final policy" metrics are the mean over this many episodes.
RANDOM_EVAL_EPISODES = 20


def run_policy(run_dir: str | Path, program_grid: float | None = None) -> tuple[Config, str, Any]:
    """``(config, variant, policy)`` of any run folder: a trained agent's (:func:`uavma.training.load_policy`)
    or a slot model's program (:func:`uavma.imitation.load_slot_policy`, on ``program_grid`` m if given)."""
    from uavma.imitation.slot_model import SLOT_MODEL_ALGO, load_slot_policy
    from uavma.training import RunDir, load_policy

    if RunDir(run_dir).read_meta().get("algo") == SLOT_MODEL_ALGO:
        return load_slot_policy(run_dir, program_grid)
    return load_policy(run_dir)


def evaluate_run(run_dir: str | Path, out_dir: str | Path | None = None,
                 extra: dict[str, Any] | None = None) -> Episode:
    """Run a trained run's deterministic policy for one episode; save to ``out_dir`` (default RUN_DIR/eval).

    The policy acts with one torch thread, whatever the caller's count (restored afterwards): its
    actions, hence the metrics, would otherwise differ in the last bits between ``uavma evaluate``
    on a many-core machine and a reproduction's one-thread jobs.
    """
    config, variant, policy = run_policy(run_dir)
    env = CovertWPTEnv(config=config, variant=variant)
    with torch_threads(1):
        episode = run_episode(env, policy)
    save_episode(episode, out_dir if out_dir is not None else Path(run_dir) / "eval",
                 {"variant": variant, **(extra or {})})
    return episode


def replay_mission(mission_dir: str | Path, config: Config, variant: str, out_dir: str | Path | None = None) -> Episode:
    """A saved deterministic mission (``plan.npz`` and ``metrics.json`` of a final-policy evaluation)
    flown again and scored with today's solvers: its actions rebuilt from the saved velocities (and,
    under ``action.layer: solved``, antennas; :meth:`~uavma.layers.projection.ActionProjection.antenna_action`)
    and run open-loop in the environment of ``config`` and ``variant``.

    Under ``path`` and ``solved`` a policy's observation does not depend on the beams (nor, under
    ``path``, on the antennas), so the flight is the policy's own: this is the policy re-evaluated,
    without it (run folders keep no policies once exported).  The replay must fly the saved way-points
    (else a ValueError: another layer or scenario).  The reward is the saved one moved by the change of
    the objective and of the covert penalty (its other terms, the raw action's projection penalty
    among them, do not depend on the solvers); the saved metrics' other fields are kept.  Saved to
    ``out_dir`` (default ``mission_dir``)."""
    import json

    from uavma.layers.projection import ActionProjection
    from uavma.model.system import SystemModel

    layer = config.action.layer
    if layer not in ("path", "solved"):
        raise ValueError(f"action.layer: a saved mission replays under path or solved, not {layer!r} (its actions "
                         "hold precoders that no solver re-chooses)")
    folder = Path(mission_dir)
    with np.load(folder / "plan.npz") as saved:
        velocity, antenna_x = saved["velocity"], saved["antenna_x"]
    system = SystemModel.from_config(config)
    projection = ActionProjection.from_system(system, variant, precoders=False, antennas=layer == "solved")
    parts = [velocity / system.max_speed] if projection.has_velocity else []
    if projection.has_antennas:
        parts.append(projection.antenna_action(antenna_x))
    actions = iter(np.concatenate(parts, axis=-1))
    episode = run_episode(CovertWPTEnv(config=config, variant=variant), lambda obs: next(actions))
    flown = system.waypoints(velocity, xp=np)
    if not np.allclose(episode.trajectory[:, :2], flown, rtol=0.0, atol=1e-6):
        raise ValueError(f"{folder}: the replay does not fly the saved mission (another layer or scenario?)")
    old = json.loads((folder / "metrics.json").read_text())
    fresh = {**episode.summary(), **episode.plan.summary()}
    # the reward's terms other than the objective and the covert penalty (the boundary penalty, the
    # shaping, the arrival bonus, and the projection penalty of the policy's raw action, which the
    # saved velocity no longer holds) do not depend on the solvers: kept from the saved reward
    violations = fresh["covert_violations"] - old["covert_violations"]
    reward = old["reward"] + (fresh["objective"] - old["objective"]) - config.reward.covert_penalty * violations
    episode.metrics["reward"] = reward
    save_episode(episode, out_dir if out_dir is not None else folder, {k: v for k, v in old.items() if k not in fresh})
    return episode


def evaluate_random(
    config: Config, seed: int, out_dir: str | Path, episodes: int = RANDOM_EVAL_EPISODES
) -> dict[str, Any]:
    """Mean metrics of ``episodes`` uniform-random episodes (seeded); the first episode's plan and
    trajectory are saved."""
    env = CovertWPTEnv(config=config, variant="full")
    runs, mean = random_episodes(env, 10_000 + seed, episodes, seed=seed)
    mean["feasible_fraction"] = float(np.mean([r.plan.feasible for r in runs]))
    # METRIC_COLUMNS and objective are the means; plan.npz, trajectory.csv and the plan totals
    # (total_harvested_energy, ...) describe the first of the episodes
    save_episode(runs[0], out_dir, {"policy": "random", "seed": seed, "averaged_over_episodes": episodes, **mean})
    return mean


def random_episodes(env: CovertWPTEnv, policy_seed: int, episodes: int, seed: int | None = None,
                    options: dict[str, Any] | None = None) -> tuple[list[Episode], dict[str, Any]]:
    """``episodes`` uniform-random episodes of ``env`` (one seeded policy; ``seed`` and ``options``
    go to each reset) and their mean metrics (SPEC §8 columns and the objective)."""
    policy = RandomPolicy(env.action_space, seed=policy_seed)
    runs = [run_episode(env, policy, seed=seed, options=options) for _ in range(episodes)]
    mean: dict[str, Any] = {k: float(np.mean([r.metrics[k] for r in runs])) for k in METRIC_COLUMNS}
    mean["objective"] = float(np.mean([r.objective for r in runs]))
    return runs, mean
