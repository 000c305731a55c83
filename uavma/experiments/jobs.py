"""Jobs of an experiment (train-and-evaluate one method with one seed on one config) and how to run
many of them: in local processes or on a Ray cluster, reusing finished jobs and resuming
interrupted ones.

A job is finished when its folder holds the final policy's evaluation (``eval/metrics.json``; for
the Planner ``metrics.json``).  A per-folder lock (:func:`uavma._io.folder_lock`) guarantees one
writer per run folder.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

from uavma._procs import init_worker, process_context
from uavma.model.config import Config
from uavma.reporting.methods import method_by_name

__all__ = ["Job", "job_status", "folder_finished", "episodes_done", "checkpointed_episodes", "run_job", "execute",
           "available_cores", "threads_per_job", "SessionClock", "run_experiment"]


@dataclass(frozen=True)
class Job:
    method: str  # a name of uavma.reporting.methods.METHODS
    seed: int
    episodes: int
    run_dir: str
    # overrides of the preset (Config.to_dict())
    config: dict[str, Any] = field(default_factory=dict, hash=False, compare=False)
    planner_restarts: int | None = None  # None: the planner's defaults
    planner_iterations: int | None = None
    tag: str = ""  # what tells this job from others of its method (a reproduction: the action layer)
    planner_grid: float | None = None  # m, the global Planner's grid (None: its default)

    @property
    def label(self) -> str:
        return f"{self.group} s{self.seed}"

    @property
    def group(self) -> str:
        """The method, with its tag when it has one (progress display)."""
        return f"{self.method}/{self.tag}" if self.tag else self.method

    @property
    def trains(self) -> bool:
        return method_by_name(self.method).algo != "planner"


def available_cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def threads_per_job(n_jobs: int, backend: str) -> int:
    """Torch threads of each job: this machine's cores split between ``n_jobs`` local jobs; one per
    Ray task (each asks for one CPU)."""
    return max(1, available_cores() // n_jobs) if backend == "local" else 1


def episodes_done(run_dir: str | Path) -> int:
    """Rows in the run's ``progress.csv`` (0 when it has none yet)."""
    path = Path(run_dir) / "progress.csv"
    if not path.exists():
        return 0
    with path.open("rb") as fh:
        return max(0, sum(1 for _ in fh) - 1)


def checkpointed_episodes(run_dir: str | Path) -> int:
    """The episodes of the run's last checkpoint (``run.json``), where a resumed run starts again
    (its ``progress.csv`` may hold a few more rows, which the resume drops)."""
    try:
        return int(json.loads((Path(run_dir) / "run.json").read_text()).get("episodes_done", 0))
    except (OSError, ValueError):
        return 0


def folder_finished(run_dir: str | Path, trains: bool) -> bool:
    """Whether a job's folder holds its result: a training job's final evaluation
    (``eval/metrics.json``), the Planner's plan (``metrics.json``)."""
    return (Path(run_dir) / ("eval/metrics.json" if trains else "metrics.json")).exists()


def job_status(job: Job) -> str:
    """``finished`` (trained and evaluated), ``interrupted`` (some work saved) or ``pending``."""
    if folder_finished(job.run_dir, job.trains):
        return "finished"
    return "interrupted" if job.trains and (Path(job.run_dir) / "run.json").exists() else "pending"


def run_job(job: Job, threads: int = 1) -> dict[str, Any]:
    """Train (or plan) one job and evaluate its final policy; calling it again resumes or reuses it.
    The job holds its folder's lock (:func:`uavma._io.folder_lock`): a folder another process writes
    is refused, not written twice."""
    import torch

    from uavma._io import folder_lock
    from uavma._procs import one_blas_thread

    torch.set_num_threads(threads)
    one_blas_thread()  # a Ray task does not pass init_worker
    config = Config.from_dict(job.config)
    method = method_by_name(job.method)
    run_dir = Path(job.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    with folder_lock(run_dir):  # one writer per run folder, even across experiments
        if job_status(job) == "finished":
            return {"job": asdict(job), "reused": True}
        if method.algo == "planner":
            from uavma.planner import plan, save_plan

            # out_dir keeps each finished restart, so an interrupted planning resumes
            kwargs: dict[str, Any] = {"seed": job.seed, "threads": threads, "progress": False, "out_dir": run_dir,
                                      "iterations": job.planner_iterations}
            if job.planner_restarts is not None:
                kwargs["restarts"] = job.planner_restarts
            if job.planner_grid is not None:
                kwargs["grid"] = job.planner_grid
            save_plan(plan(config, variant=method.variant, **kwargs), run_dir)
        else:
            from uavma.experiments.evaluation import evaluate_random, evaluate_run
            from uavma.training import train

            train(method.algo, run_dir, variant=method.variant, episodes=job.episodes, seed=job.seed, config=config,
                  resume=True, threads=threads, progress=False)
            if method.algo == "random":
                evaluate_random(config, job.seed, run_dir / "eval")
            else:
                evaluate_run(run_dir, extra={"method": method.name, "seed": job.seed})
    return {"job": asdict(job), "reused": False, "wall_s": time.perf_counter() - t0}


#: Rough training cost per episode relative to MoE-SAC (measured steps/s, docs/benchmarks.md).
_RELATIVE_COST = {"moe-sac": 1.0, "sac": 0.6, "td3": 0.45, "ddpg": 0.4, "random": 0.02}


def _cost(job: Job) -> float:
    """Estimated run time in MoE-SAC episodes (the Planner: about 150 of them)."""
    algo = method_by_name(job.method).algo
    return 150.0 if algo == "planner" else job.episodes * _RELATIVE_COST.get(algo, 1.0)


def _status_line(jobs: list[Job], finished: set[str], started: set[str], counts: dict[str, int]) -> str:
    """Every run's state, grouped by method: ``+`` finished, ``NN%`` running (``~`` planning), ``.`` waiting."""
    groups: dict[str, list[str]] = {}
    for j in jobs:
        if j.run_dir in finished:
            mark = "+"
        elif j.run_dir in started:
            mark = f"{100 * counts[j.run_dir] // j.episodes}%" if j.trains else "~"
        else:
            mark = "."
        groups.setdefault(j.group, []).append(mark)
    return f"{len(finished)}/{len(jobs)} done | " + " ".join(f"{m}[{' '.join(marks)}]" for m, marks in groups.items())


def execute(
    jobs: Iterable[Job],
    n_jobs: int,
    threads: int,
    backend: str = "local",
    address: str | None = None,
    progress: bool = True,
    desc: str = "runs",
    on_refresh: Callable[[], None] | None = None,
) -> None:
    """Run every unfinished job, ``n_jobs`` at a time, with a progress bar over all episodes.

    ``backend="local"``: worker processes on this machine.  ``backend="ray"``: Ray tasks on the
    cluster at ``address`` (``None`` starts a local Ray instance with ``n_jobs`` CPUs).
    ``on_refresh`` is called with every progress update (about every 2 s).
    Ctrl-C stops the workers; their checkpoints stay, so running again resumes.
    """
    from tqdm import tqdm

    job_list = list(jobs)
    finished = {j.run_dir for j in job_list if job_status(j) == "finished"}
    # longest first, so that the last minutes are not one long job alone
    todo = sorted((j for j in job_list if j.run_dir not in finished), key=lambda j: -_cost(j))
    total = sum(j.episodes for j in job_list if j.trains)

    def episode_counts() -> dict[str, int]:
        # a finished run holds all its episodes; only the others need their CSV read
        return {j.run_dir: j.episodes if j.run_dir in finished else min(episodes_done(j.run_dir), j.episodes)
                for j in job_list if j.trains}

    # `initial`: the rate and ETA count only the episodes trained by this call, not those reused or
    # resumed (from the checkpoint's count: the rows after it are trained again)
    initial = sum(j.episodes if j.run_dir in finished else min(checkpointed_episodes(j.run_dir), j.episodes)
                  for j in job_list if j.trains)
    bar = tqdm(total=total, initial=initial, unit="ep", desc=desc, disable=not progress, dynamic_ncols=True)

    started: set[str] = set()

    def refresh() -> None:
        counts = episode_counts()
        bar.n = sum(counts.values())
        started.update(j.run_dir for j in todo if (Path(j.run_dir) / ".lock").exists())
        bar.set_postfix_str(_status_line(job_list, finished, started, counts), refresh=False)
        bar.refresh()
        if on_refresh is not None:
            on_refresh()

    try:
        if backend == "local":
            _execute_local(todo, n_jobs, threads, finished, refresh)
        elif backend == "ray":
            _execute_ray(todo, n_jobs, threads, address, finished, refresh)
        else:
            raise ValueError(f"backend: must be 'local' or 'ray', got {backend!r}")
        refresh()
    finally:
        bar.close()


def _execute_local(todo: list[Job], n_jobs: int, threads: int, finished: set[str], refresh: Any) -> None:
    # leaving the block early (Ctrl-C, a worker's error) terminates the workers at once; their
    # checkpoints stay.  (concurrent.futures would first run every queued job to its end.)
    with process_context().Pool(n_jobs, initializer=init_worker, initargs=(threads,)) as pool:
        pending = [(pool.apply_async(run_job, (j, threads)), j) for j in todo]
        while pending:
            pending[0][0].wait(2.0)
            for result, job in [p for p in pending if p[0].ready()]:
                result.get()  # re-raise a worker's error here
                finished.add(job.run_dir)
                pending.remove((result, job))
            refresh()


def _execute_ray(todo: list[Job], n_jobs: int, threads: int, address: str | None, finished: set[str],
                 refresh: Any) -> None:
    from uavma._procs import ray_session

    with ray_session(n_jobs * threads, address) as ray:
        task = ray.remote(num_cpus=threads)(run_job)
        refs = {task.remote(j, threads): j for j in todo}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1, timeout=2.0)
            for ref in done:
                ray.get(ref)
                finished.add(refs[ref].run_dir)
            refresh()


class SessionClock:
    """The wall time of this session of a resumable command, kept in ``record["sessions"]`` and
    written to ``path`` (atomically) at least once a minute, so that a session killed with -9
    still counts to its last minute.  ``record`` holds the earlier sessions, if any."""

    def __init__(self, record: dict[str, Any], path: Path) -> None:
        from uavma._io import atomic_write_json

        self._write = lambda: atomic_write_json(path, record)
        self.record = record
        record.setdefault("sessions", []).append({"started": time.strftime("%Y-%m-%dT%H:%M:%S")})
        self._t0 = self._saved = time.perf_counter()
        self._write()

    def refresh(self, final: bool = False) -> None:
        now = time.perf_counter()
        if final or now - self._saved >= 60.0:
            self.record["sessions"][-1]["wall_s"] = now - self._t0
            self._write()
            self._saved = now


def run_experiment(path: Path, record: dict[str, Any], ready: Callable[[dict[str, Any]], None], jobs: Iterable[Job],
                   n_jobs: int, threads: int, *, backend: str, address: str | None, progress: bool, desc: str,
                   then: Callable[[], Any] = lambda: None) -> Any:
    """What every experiment command (reproduce, generalize) does with its folder, whose lock the
    caller holds: ``ready(previous)`` checks the record stored at ``path`` (``{}`` if none) against
    this one and raises on a mismatch; the earlier sessions carry over; the unfinished jobs run
    under a clock of this session's wall time, and ``then()`` too; its result is returned."""
    previous = json.loads(path.read_text()) if path.exists() else {}
    ready(previous)
    record["sessions"] = previous.get("sessions", [])
    clock = SessionClock(record, path)
    try:
        execute(jobs, n_jobs, threads, backend=backend, address=address, progress=progress, desc=desc,
                on_refresh=clock.refresh)
        return then()
    finally:
        clock.refresh(final=True)
