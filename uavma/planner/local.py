"""The local Planner (``uavma plan --method local``): the whole mission optimized by gradients, run and checked.

Several restarts (restart 0: the straight line; then random via-point detours; zero-forcing
precoders as the starting beams) run in batches, each one batched problem
(:mod:`uavma.planner.optimizer`), one batch after the other or side by side in ``workers``
processes (the same batches either way, so the same plan bit for bit); each finished restart is
saved in the output folder and reused when the same command runs again.  Every restart's actions
are replayed in the environment and checked with :func:`uavma.evaluate_plan`, exactly as every
policy is scored; the best of those missions is the result, reported feasible only if every
constraint holds there.  See docs/planner.md.
"""

from __future__ import annotations

import json
import time
from contextlib import nullcontext
from dataclasses import asdict
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from uavma._io import folder_lock
from uavma._procs import torch_threads
from uavma.env.rollout import Episode
from uavma.model.config import Config
from uavma.planner.optimizer import RestartResult, optimize_restarts
from uavma.planner.problem import PlannerSettings, PlanProblem, planning_config
from uavma.planner.result import CheckpointMismatch, PlanResult, replay_episode

__all__ = ["plan_local"]

def _rank(mission: Episode, restart: RestartResult) -> tuple:
    """Feasible first, then by objective; among infeasible missions the fewest failed constraints,
    then the restart's smallest violation (larger is better)."""
    if mission.plan.feasible:
        return (True, mission.objective, mission.objective)
    return (False, -len(mission.plan.violated_constraints()), -restart.max_violation)


def _finish(problem: PlanProblem, results: list[RestartResult], seed: int, threads: int, workers: int,
            optimize_s: float, t_check: float) -> PlanResult:
    """Every restart's actions replayed in the environment (how every policy is scored); the best
    mission is the result."""
    missions = [replay_episode(problem.config, problem.variant, r.actions) for r in results]
    best = max(range(len(results)), key=lambda k: _rank(missions[k], results[k]))
    return PlanResult(
        config=problem.config,
        variant=problem.variant,
        actions=results[best].actions,
        mission=missions[best],
        wall_s=optimize_s + (time.perf_counter() - t_check),
        threads=threads,
        workers=workers,
        seed=seed,
        settings=problem.settings,
        restarts=results,
        best_restart=results[best].restart,
    )


# ---------------------------------------------------------------------------------------------
# checkpoints of finished restarts

_RESTART_DIR = "restarts"


def _fingerprint(config: Config, variant: str, seed: int, settings: PlannerSettings) -> dict[str, Any]:
    return {"config": config.to_dict(), "variant": variant, "seed": seed, "settings": asdict(settings)}


def _load_restart(path: Path, restart: int) -> RestartResult | None:
    file = path / f"restart_{restart:03d}.npz"
    if not file.exists():
        return None
    with np.load(file) as data:
        return RestartResult(
            restart=restart,
            actions=np.array(data["actions"]),
            objective=float(data["objective"]),
            max_violation=float(data["max_violation"]),
            evaluations=int(data["evaluations"]),
            wall_s=float(data["wall_s"]),
            reused=True,
        )


def _save_restart(path: Path, r: RestartResult) -> None:
    from uavma._io import atomic_path

    with atomic_path(path / f"restart_{r.restart:03d}.npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, actions=r.actions, objective=r.objective, max_violation=r.max_violation,
                     evaluations=r.evaluations, wall_s=r.wall_s)


def _checkpoint_dir(out_dir: Path, fingerprint: dict[str, Any]) -> Path:
    from uavma._io import atomic_write_json

    path = Path(out_dir) / _RESTART_DIR
    settings_file = path / "settings.json"
    if settings_file.exists():
        stored = json.loads(settings_file.read_text(encoding="utf-8"))
        if stored != json.loads(json.dumps(fingerprint)):
            differ = sorted(k for k in fingerprint if json.loads(json.dumps(fingerprint[k])) != stored.get(k))
            raise CheckpointMismatch(
                f"out_dir: {str(out_dir)!r} holds restarts of a different planning problem "
                f"(differs in: {', '.join(differ)}); use another folder or delete {str(path)!r}"
            )
    else:
        path.mkdir(parents=True, exist_ok=True)
        atomic_write_json(settings_file, fingerprint)
    return path


# ---------------------------------------------------------------------------------------------
# public API


def plan_local(
    config: Config | None = None,
    variant: str = "full",
    restarts: int = 8,
    iterations: int | None = None,
    seed: int = 0,
    threads: int = 1,
    progress: bool = True,
    out_dir: str | Path | None = None,
    settings: PlannerSettings | None = None,
    workers: int = 1,
    start: np.ndarray | None = None,
) -> PlanResult:
    """Optimize the whole plan of ``config`` (the paper preset by default) for ``variant``: the local
    method (``uavma plan --method local``).

    The ``action`` section of ``config`` is ignored (:func:`planning_config`).

    Args:
        restarts: number of restarts (restart 0 is the straight-line warm start, or ``start``).
        iterations: objective+gradient evaluations per restart (overrides ``settings.iterations``).
        seed: seeds the random restarts; restart k depends only on ``(seed, k)``.
        threads: ``torch.set_num_threads`` during the optimization (restored afterwards), in each
            worker process when ``workers > 1``.
        progress: show a tqdm bar (restart, iteration, objective, max constraint violation).
        out_dir: if given, every finished restart is saved in ``out_dir/restarts/`` and reused by
            a later call with the same config, variant, seed and settings (interrupt and resume).
        workers: processes that optimize the batches of ``settings.batch`` restarts side by side
            (the same batches as one process would, so the plan is the same bit for bit; only
            faster, on ``workers * threads`` cores, when there are several batches).
        start: the normalized actions (T, D) of ``action.layer: solved`` that restart 0 starts from
            instead of the straight line (the global method starts it from its program's plan).

    Returns:
        The best restart's mission as the environment executes it (``PlanResult.mission``), checked
        with :func:`uavma.evaluate_plan`: ``mission.plan.feasible`` tells whether every constraint
        holds, ``mission.plan.violated_constraints()`` which fail otherwise.
    """

    config, settings = _checked(config, settings, iterations, restarts=restarts, threads=threads, workers=workers)
    problem = PlanProblem(config, variant, settings, start)
    with folder_lock(out_dir) if out_dir is not None else nullcontext(), torch_threads(threads):  # one writer
        fingerprint = _fingerprint(config, variant, seed, settings)
        if start is not None:
            fingerprint["start"] = np.asarray(start, dtype=np.float64).tolist()
        ckpt = None if out_dir is None else _checkpoint_dir(Path(out_dir), fingerprint)
        results: list[RestartResult | None] = [ckpt and _load_restart(ckpt, k) for k in range(restarts)]
        reused = sum(r is not None for r in results)
        missing = [k for k in range(restarts) if results[k] is None]

        def keep(r: RestartResult) -> None:
            if ckpt is not None:
                _save_restart(ckpt, r)
            results[r.restart] = r

        t_optimize = time.perf_counter()
        _optimize_missing(problem, missing, keep, seed, threads, workers, progress, total=restarts, reused=reused)
        t_check = time.perf_counter()
        optimize_s = (t_check - t_optimize) + sum(r.wall_s for r in results if r is not None and r.reused)
        return _finish(problem, [r for r in results if r is not None], seed, threads, workers, optimize_s, t_check)


def _checked(config: Config | None, settings: PlannerSettings | None, iterations: int | None,
             **counts: int) -> tuple[Config, PlannerSettings]:
    """The planning config and the settings with ``iterations`` in them; every count must be >= 1."""
    for name, value in counts.items():
        if value < 1:
            raise ValueError(f"{name}: must be >= 1, got {value!r}")
    settings = settings or PlannerSettings()
    if iterations is not None:
        settings = PlannerSettings(**{**asdict(settings), "iterations": int(iterations)})
    return planning_config(Config.coerce(config)), settings


def _optimize_missing(problem: PlanProblem, missing: list[int], keep: Any, seed: int, threads: int, workers: int,
                      progress: bool, *, total: int, reused: int) -> None:
    """The ``missing`` restarts in batches of ``settings.batch``, each batch one batched problem (in
    worker processes when ``workers > 1``); ``keep`` takes each finished restart."""
    from tqdm.auto import tqdm

    settings = problem.settings
    with tqdm(total=total * settings.iterations, initial=reused * settings.iterations, desc="plan", unit="it",
              disable=not progress, dynamic_ncols=True) as bar:
        batches = [missing[first : first + settings.batch] for first in range(0, len(missing), settings.batch)]
        if workers == 1 or len(batches) <= 1:
            for batch in batches:
                for r in optimize_restarts(problem, batch, seed, bar):
                    keep(r)
        else:
            for r in _optimize_in_workers(problem, batches, seed, threads, workers, bar):
                keep(r)


# ---------------------------------------------------------------------------------------------
# batches of restarts in worker processes

_ITERATIONS_DONE: Any = None  # a worker's handle on the parent's shared iteration counter


class _CountingBar:
    """What :func:`optimize_restarts` needs of a progress bar, counting into the parent's counter."""

    def update(self, n: int) -> None:
        with _ITERATIONS_DONE.get_lock():
            _ITERATIONS_DONE.value += int(n)

    def set_postfix(self, *args: Any, **kwargs: Any) -> None:
        pass


def _init_planner_worker(threads: int, counter: Any) -> None:
    from uavma._procs import init_worker

    global _ITERATIONS_DONE
    init_worker(threads)  # Ctrl-C is the parent's: it terminates the pool
    _ITERATIONS_DONE = counter


def _optimize_batch(problem: PlanProblem, restarts: list[int], seed: int) -> list[RestartResult]:
    return optimize_restarts(problem, restarts, seed, _CountingBar())


def _optimize_in_workers(problem: PlanProblem, batches: list[list[int]], seed: int, threads: int, workers: int,
                         bar: Any) -> Iterator[RestartResult]:
    """Every batch optimized in one of ``workers`` processes, exactly as the serial loop would
    (same batches, same threads, hence the same iterates), yielded as each batch finishes.  Leaving
    early (an error, Ctrl-C) terminates the workers at once."""
    from uavma._procs import process_context

    ctx = process_context()
    counter = ctx.Value("q", 0)
    start = bar.n
    with ctx.Pool(min(workers, len(batches)), initializer=_init_planner_worker, initargs=(threads, counter)) as pool:
        pending = [pool.apply_async(_optimize_batch, (problem, batch, seed)) for batch in batches]
        while pending:
            pending[0].wait(0.5)
            bar.n = start + counter.value
            bar.refresh()
            for job in [j for j in pending if j.ready()]:
                pending.remove(job)
                yield from job.get()  # re-raises a worker's error here
