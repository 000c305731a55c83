"""The one off-policy training loop of every agent (SPEC §7), with checkpoints and resume.

Per environment step: act (uniform-random during the first ``learning_starts`` steps, then the
agent's exploratory policy), step the environment, store ``(s, a, r, s', terminated)`` in the
shared :class:`~uavma.agents.ReplayBuffer`, and, once the buffer holds ``learning_starts``
transitions, do one gradient step on a batch from it.  Only ``terminated`` stops bootstrapping;
a time-limit ``truncated`` (Pendulum's 200 steps) is bootstrapped.  CovertWPT episodes end with
``terminated=True`` (SPEC §6).

Every ``checkpoint_every`` episodes, and at the end, ``checkpoints/last.pt`` is written atomically
with the networks, optimizers, replay buffer, every random generator, the episode and step
counters and the CSV rows so far.  A run resumed from it continues exactly where the checkpoint
was taken: with the same thread count on the same machine, it produces the same rows as the
uninterrupted run (tested); the episodes after the checkpoint that an interruption cut off are
run again.  ``wall_s`` is the exception: it counts training time, not the lost time.

Every ``eval_every`` episodes (the checkpoint cadence by default) the deterministic policy plays
one episode, on an environment of its own reset with a fixed seed, with one torch thread (as the
final evaluation does); its metrics go to ``evaluations.csv`` (:data:`EVAL_COLUMNS`).  It draws
from none of the training's generators, so the training is the same with or without it.

Seeding: one ``seed`` fixes the networks, the agent's sampling, the buffer's sampling, the warm-up
actions and the environment (reset with a seed derived from ``(seed, episode)`` every episode, so
no environment RNG state has to be saved).
"""

from __future__ import annotations

import json
import platform
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import torch

import uavma
from uavma._io import folder_lock
from uavma._procs import torch_threads
from uavma.agents import ReplayBuffer, hp_class, make_agent
from uavma.agents.base import coerce_hp
from uavma.agents.random_agent import RandomPolicy
from uavma.model.config import Config
from uavma.training._malloc import keep_freed_memory
from uavma.training.args import DEFAULT_CHECKPOINT_EVERY, DEFAULT_EPISODES, TrainArgs
from uavma.training.logger import LOOP_COLUMNS, EpisodeLogger
from uavma.training.rundir import CHECKPOINT_FORMAT, POLICY_FORMAT, RunDir, RunError, run_status

__all__ = ["train", "make_training_env", "DEFAULT_EPISODES", "DEFAULT_CHECKPOINT_EVERY", "EVAL_COLUMNS", "EVAL_SEED"]

#: Columns of ``evaluations.csv``: training episodes done, training wall time, then the
#: deterministic policy's episode (``objective`` is :func:`uavma.model.metrics.plan_objective`).
EVAL_COLUMNS = ("episode", "wall_s", "objective", "reward", "harvested_energy_J", "covert_sum_rate",
                "propulsion_energy_J", "covert_violations", "reached")
#: The reset seed of every periodic evaluation episode (fixes its layout when layouts are random).
EVAL_SEED = 12345


def make_training_env(env_id: str = uavma.ENV_ID, config: Config | None = None, variant: str = "full") -> Any:
    """The environment a run trains on, with actions in ``[-1, 1]^D``.

    ``uavma/CovertWPT-v0`` is built raw (:func:`uavma.make_env`, fastest); any other Gymnasium id
    is ``gymnasium.make(env_id)`` with its Box actions rescaled to ``[-1, 1]``.
    """
    if env_id == uavma.ENV_ID:
        return uavma.make_env(config, variant)
    import gymnasium as gym

    if variant != "full":
        raise RunError(f"variant: {variant!r} applies to {uavma.ENV_ID} only; {env_id} has variant 'full'")
    try:
        env = gym.make(env_id)
    except gym.error.Error as exc:
        raise RunError(f"env_id: cannot make {env_id!r} ({exc})") from None
    space = env.action_space
    if not isinstance(space, gym.spaces.Box):
        raise RunError(f"env_id: {env_id} has a {type(space).__name__} action space; the agents need a Box")
    if not (np.all(space.low == -1.0) and np.all(space.high == 1.0)):
        ones = np.ones(space.shape, dtype=np.float32)
        env = gym.wrappers.RescaleAction(env, -ones, ones)
    return env


def _episode_seed(seed: int, episode: int) -> int:
    return int(np.random.SeedSequence([seed, 4, episode]).generate_state(1)[0])


def _json_state(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def train(
    algo: str,
    out_dir: str | Path,
    *,
    variant: str = "full",
    episodes: int = DEFAULT_EPISODES,
    seed: int = 0,
    config: Config | None = None,
    env_id: str = uavma.ENV_ID,
    resume: bool = False,
    threads: int | None = None,
    progress: bool = True,
    hp: Any | Mapping[str, Any] | None = None,
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY,
) -> Path:
    """Train agent ``algo`` for ``episodes`` episodes into ``out_dir``; returns the run directory.

    Args:
        algo: ``moe-sac``, ``sac``, ``td3``, ``ddpg`` or ``random``.
        out_dir: the run directory (layout: :mod:`uavma.training.rundir`).
        variant: CovertWPT variant (``full``, ``fixed_antenna``, ``fixed_trajectory``).
        episodes: total episodes of the run (on resume: may be raised to extend a run).
        seed: fixes every random draw (networks, agent, buffer, warm-up, environment).
        config: scenario (None: the paper preset; on resume: the stored one).
        env_id: a Gymnasium id; anything but ``uavma/CovertWPT-v0`` ignores ``config``.
        resume: continue the run in ``out_dir`` from its last checkpoint (a missing run is started,
            a finished run with ``episodes`` done is left alone).  ``algo``, ``variant``,
            ``env_id`` and ``seed`` must match the stored run; ``config``/``hp`` must match it or
            be None.
        threads: ``torch.set_num_threads`` for the run (None: 1); restored afterwards.
        progress: show the tqdm bar.
        hp: the agent's hyperparameters (None: SPEC §7 defaults; a mapping overrides fields).
        checkpoint_every: episodes between checkpoints.

    Raises:
        RunError (a ConfigError): an unusable run directory or arguments that contradict it.
    """
    args = TrainArgs(algo, variant, episodes, seed, env_id, 1 if threads is None else threads, checkpoint_every)
    hp_cls = hp_class(algo)
    # bad input is refused before the lock creates the folder
    hp = None if hp is None else coerce_hp(hp_cls, hp)
    config = None if config is None else Config.coerce(config)
    run = RunDir(out_dir)
    with folder_lock(run.path):  # one writer per run folder: a second train or resume is refused
        return _train_locked(run, args, hp_cls, config=config, resume=resume, progress=progress, hp=hp)


def _train_locked(run: RunDir, args: TrainArgs, hp_cls: Any, *, config: Config | None, resume: bool, progress: bool,
                  hp: Any) -> Path:
    status = run_status(run.path)
    if status != "missing":
        if not resume:
            raise RunError(f"{str(run.path)!r} already holds a {status} run; resume it (uavma train --resume DIR) or "
                           "choose another --out")
        meta = run.read_meta()
        if (differs := args.mismatch(meta)) is not None:
            key, stored, given = differs
            raise RunError(f"{key}: the run in {str(run.path)!r} has {stored!r}, got {given!r}")
        stored_config = Config.from_file(run.config)
        if config is not None and config != stored_config:
            raise RunError(f"config: differs from the run's own {run.config}; pass config=None to resume with it")
        config = stored_config
        stored_hp = coerce_hp(hp_cls, meta["hp"])
        if hp is not None and hp != stored_hp:
            raise RunError(f"hp: differs from the run's hyperparameters {meta['hp']}; pass hp=None to resume with them")
        hp = stored_hp
        if status == "finished" and meta["episodes_done"] >= args.episodes:
            return run.path  # nothing to do
    else:
        config = Config.coerce(config)
        hp = coerce_hp(hp_cls, hp)
        meta = None

    keep_freed_memory()
    with torch_threads(args.threads):
        return _run(run, args, meta, config=config, progress=progress, hp=hp)


class _Run:
    """One training run: its environment, agent, buffer, generators and counters, and the three
    things done with them -- restore from the last checkpoint, play an episode, save a checkpoint."""

    def __init__(self, run: RunDir, args: TrainArgs, *, config: Config, hp: Any) -> None:
        algo, variant, seed, env_id = args.algo, args.variant, args.seed, args.env_id
        self.algo, self.run, self.seed = algo, run, seed
        self.env = make_training_env(env_id, config, variant)
        obs_dim = int(np.prod(self.env.observation_space.shape))
        self.act_dim = int(np.prod(self.env.action_space.shape))
        self.agent = make_agent(algo, obs_dim, self.act_dim, hp, seed)
        hp = self.agent.hp
        self.buffer = ReplayBuffer(obs_dim, self.act_dim, hp.buffer_size, seed) if self.agent.learns else None
        self.learning_starts = hp.learning_starts if self.agent.learns else 0
        self.rng = np.random.default_rng(np.random.SeedSequence([seed, 3]))
        self.warmup = RandomPolicy(self.act_dim, rng=self.rng)  # uniform warm-up actions
        self.columns = (*LOOP_COLUMNS, *self.agent.pop_stats().keys())
        self.rows: list[list[Any]] = []  # the CSV rows so far (the logger appends to this list)
        self.episodes_done, self.steps, self.updates, self.wall_offset = 0, 0, 0, 0.0
        self.obs_dim = obs_dim
        # the periodic deterministic evaluation: CovertWPT runs of learning agents
        evaluates = env_id == uavma.ENV_ID and self.agent.learns
        self.eval_env = make_training_env(env_id, config, variant) if evaluates else None
        self.evaluations: list[list[Any]] = []

    def restore(self) -> None:
        """Continue from ``checkpoints/last.pt`` (networks, optimizers, buffer, generators, rows)."""
        ckpt = self.run.load(self.run.checkpoint, CHECKPOINT_FORMAT)
        if ckpt["algo"] != self.algo or tuple(ckpt["columns"]) != self.columns:
            raise RunError(f"{self.run.checkpoint}: written by a different agent or version (columns differ)")
        self.agent.load_state_dict(ckpt["agent"])
        if self.buffer is not None:
            self.buffer.load_state_dict(ckpt["buffer"])
        self.rng.bit_generator.state = json.loads(ckpt["rng"])
        self.rows = json.loads(ckpt["rows"])
        self.evaluations = json.loads(ckpt.get("evaluations", "[]"))  # absent in checkpoints of earlier versions
        self.episodes_done, self.steps = ckpt["episodes_done"], ckpt["steps"]
        self.updates, self.wall_offset = ckpt["updates"], ckpt["wall_s"]

    def save(self, wall: float, meta: dict[str, Any]) -> None:
        """Write the checkpoint atomically, then the run's metadata."""
        self.run.save(
            self.run.checkpoint,
            {
                "format": CHECKPOINT_FORMAT,
                "algo": self.algo,
                "columns": list(self.columns),
                "episodes_done": self.episodes_done,
                "steps": self.steps,
                "updates": self.updates,
                "wall_s": wall,
                "agent": self.agent.state_dict(),
                "buffer": self.buffer.state_dict() if self.buffer is not None else None,
                "rng": _json_state(self.rng),
                "rows": json.dumps(self.rows),
                "evaluations": json.dumps(self.evaluations),
            },
        )
        meta.update(episodes_done=self.episodes_done, steps=self.steps, wall_s=wall, updated=_now())
        self.run.write_meta(meta)

    def play_episode(self) -> dict[str, Any]:
        """One episode: act (uniform during the warm-up), step, store, one gradient step per
        environment step once the buffer holds ``learning_starts`` transitions.  Returns the row."""
        agent, buffer, env = self.agent, self.buffer, self.env
        obs, _ = env.reset(seed=_episode_seed(self.seed, self.episodes_done))
        episode_reward, episode_steps, done, info = 0.0, 0, False, {}
        while not done:
            action = self.warmup(obs) if self.steps < self.learning_starts else agent.act(obs)
            next_obs, reward, terminated, truncated, info = env.step(action)
            if buffer is not None:
                buffer.add(obs, action, reward, next_obs, terminated)
            obs = next_obs
            episode_reward += float(reward)
            self.steps += 1
            episode_steps += 1
            if buffer is not None and self.steps >= self.learning_starts:
                agent.update(buffer.sample(agent.hp.batch_size))
                self.updates += 1
            done = terminated or truncated
        row: dict[str, Any] = dict(info.get("episode_metrics", {"reward": episode_reward}))
        row.update(agent.pop_stats())
        row.update(episode=self.episodes_done, steps=self.steps, updates=self.updates, episode_steps=episode_steps)
        return row

    def evaluate(self, wall: float) -> None:
        """The deterministic policy's episode now, appended to ``evaluations.csv`` (rewritten atomically)."""
        from uavma._io import atomic_write_text
        from uavma.env.rollout import run_episode

        with torch_threads(1):
            episode = run_episode(self.eval_env, self.agent.policy(), seed=EVAL_SEED)
        m = episode.metrics
        self.evaluations.append([self.episodes_done, wall, episode.objective, *(float(m[k]) for k in EVAL_COLUMNS[3:])])
        lines = [",".join(EVAL_COLUMNS)] + [
            ",".join(repr(float(v)) if isinstance(v, float) else str(v) for v in row) for row in self.evaluations
        ]
        atomic_write_text(self.run.evaluations, "\n".join(lines) + "\n")

    def save_policy(self) -> None:
        actor = self.agent.actor_module()
        self.run.save(
            self.run.policy,
            {
                "format": POLICY_FORMAT,
                "algo": self.algo,
                "obs_dim": self.obs_dim,
                "act_dim": self.act_dim,
                "hp": self.agent.hp_dict(),
                "actor": actor.state_dict() if actor is not None else None,
            },
        )


def _run(run: RunDir, args: TrainArgs, meta: dict[str, Any] | None, *, config: Config, progress: bool, hp: Any,
         eval_every: int | None = None) -> Path:
    algo, variant, episodes, seed, env_id = args.algo, args.variant, args.episodes, args.seed, args.env_id
    checkpoint_every = args.checkpoint_every
    eval_every = eval_every or checkpoint_every
    state = _Run(run, args, config=config, hp=hp)
    if meta is not None and run.checkpoint.exists():
        state.restore()
    started = meta["started"] if meta else _now()
    run.path.mkdir(parents=True, exist_ok=True)
    config.save(run.config)
    meta = _run_meta(state, args, started)
    run.write_meta(meta)
    logger = EpisodeLogger(run.progress, state.columns, state.rows, episodes,
                           f"{algo} {variant if env_id == uavma.ENV_ID else env_id} seed {seed}", progress)
    t0 = time.perf_counter()
    try:
        while state.episodes_done < episodes:
            row = state.play_episode()
            wall = state.wall_offset + time.perf_counter() - t0
            row["wall_s"] = wall
            state.episodes_done += 1
            logger.log(row)
            last = state.episodes_done == episodes
            if state.eval_env is not None and (state.episodes_done % eval_every == 0 or last):
                state.evaluate(wall)
            if state.episodes_done % checkpoint_every == 0 or last:
                state.save(wall, meta)
    finally:
        logger.close()
        state.env.close()
        if state.eval_env is not None:
            state.eval_env.close()
    state.save_policy()
    meta.update(status="finished", updated=_now())
    run.write_meta(meta)
    return run.path


def _run_meta(state: _Run, args: TrainArgs, started: str) -> dict[str, Any]:
    """The run's ``run.json`` while it runs: its arguments, how far it got, with what versions."""
    return {
        "algo": args.algo, "variant": args.variant, "env_id": args.env_id, "seed": args.seed,
        "episodes": args.episodes, "episodes_done": state.episodes_done, "steps": state.steps, "status": "running",
        "wall_s": state.wall_offset, "threads": args.threads, "checkpoint_every": args.checkpoint_every,
        "obs_dim": state.obs_dim, "act_dim": state.act_dim, "hp": state.agent.hp_dict(), "started": started,
        "updated": _now(),
        "versions": {"uavma": uavma.__version__, "torch": torch.__version__, "numpy": np.__version__,
                     "python": platform.python_version()},
        "machine": platform.machine(),
    }
