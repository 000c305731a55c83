"""``uavma reproduce``: the paper's whole evaluation (SPEC §8, paper §VI) in one command.

Layout of the output folder::

    DIR/reproduce.json            budget, config, timings
    DIR/config.yaml               the scenario every run used
    DIR/runs/<layer>/<method>/seed<k>/  one training run each (see uavma.training) under action
                                        layer <layer> (paper, feasible, solved), with eval/ holding the final
                                        deterministic policy's episode (metrics, plan, trajectory)
    DIR/runs/planner/seed<k>/           the model-based planner's plan (plan.npz, metrics.json,
                                        trajectory.csv); it does not depend on the layer
    DIR/figures/{approaches,training,trajectory}_<layer>.{png,pdf}
    DIR/results.csv, results.md, optimality_gap.csv, optimality_gap.md, report.md

Finished runs are reused and interrupted ones resumed from their last checkpoint, so re-running
the same command after a crash or Ctrl-C loses no finished work.
"""

from __future__ import annotations

import platform
import sys
from pathlib import Path
from typing import Any

from uavma._io import folder_lock
from uavma._procs import check_backend
from uavma.errors import ConfigError
from uavma.experiments.jobs import Job, available_cores, run_experiment, threads_per_job
from uavma.model.config import ACTION_LAYERS, Config
from uavma.reporting.budget import Budget
from uavma.reporting.folders import ReproductionFolder
from uavma.reporting.methods import METHODS, method_by_name

__all__ = ["Budget", "QUICK", "FULL", "reproduction_jobs", "reproduce", "LAYERS", "DEFAULT_LAYERS"]

#: The action layers a reproduction can train and evaluate every DRL method (and Random) under.
LAYERS = ACTION_LAYERS
#: The default: the paper's design beside the best one (SPEC §12).
DEFAULT_LAYERS = ("paper", "path")


QUICK = Budget("quick", seeds=1, episodes=125, planner_restarts=2)
FULL = Budget("full", seeds=3, episodes=1000, planner_restarts=None)


def reproduction_jobs(out_dir: Path, budget: Budget, config: Config, methods: tuple[str, ...] | None = None,
                      layers: tuple[str, ...] = DEFAULT_LAYERS) -> list[Job]:
    """One job per method, layer and seed, in ``out_dir/runs/<layer>/<method>/seed<k>``; each
    variant's global Planner once, in ``out_dir/runs/<planner>/seed0`` (it has no random part).  FT
    has no action under ``path`` and is left out there."""
    names = methods or tuple(m.name for m in METHODS)
    folder = ReproductionFolder(out_dir)
    jobs = []
    for name in names:
        m = method_by_name(name)
        for layer in (None,) if m.algo == "planner" else layers:
            if layer == "path" and m.variant == "fixed_trajectory":
                continue
            run_config = config if layer is None else config.with_overrides({"action.layer": layer})
            for seed in range(1 if m.algo == "planner" else budget.seeds):
                jobs.append(Job(m.name, seed, budget.episodes, str(folder.run_dir(m, layer, seed)),
                                run_config.to_dict(), budget.planner_restarts, budget.planner_iterations, layer or "",
                                budget.planner_grid))
    return jobs


def _check_budget(out_dir: Path, old: dict[str, Any], record: dict[str, Any]) -> None:
    """Runs are reused only under the budget and config they were made with (more seeds are fine)."""
    if not old:
        return
    if old.get("episodes") != record["episodes"]:
        raise ConfigError(f"--episodes: {out_dir} holds runs of {old.get('episodes')} episodes; use --episodes "
                          f"{old.get('episodes')} or a new --out")
    if not Config.from_dict(record["config"]).same_as_stored(old.get("config")):
        raise ConfigError(f"--config: {out_dir} holds runs of another config; use the same config or a new --out")


def _checked_layers(layers: tuple[str, ...]) -> tuple[str, ...]:
    """``layers`` without repeats; an empty or unknown one is a ConfigError naming ``--layers``."""
    layers = tuple(dict.fromkeys(layers))
    if not layers or any(layer not in LAYERS for layer in layers):
        raise ConfigError(f"--layers: must be a non-empty subset of {', '.join(LAYERS)}, got "
                          f"{', '.join(layers) or 'nothing'}")
    return layers


def _record(budget: Budget, layers: tuple[str, ...], n_jobs: int, threads: int, config: Config,
            cores: int) -> dict[str, Any]:
    """reproduce.json's content before the sessions: the budget, the layers, the jobs, the config,
    the machine and the command line (when run as ``uavma``)."""
    machine = f"{platform.processor() or platform.machine()}, {cores} cores, Python {platform.python_version()}"
    command = "uavma " + " ".join(sys.argv[1:]) if Path(sys.argv[0]).name == "uavma" else None
    return {
        "mode": budget.mode,
        "seeds": budget.seeds,
        "episodes": budget.episodes,
        "planner_restarts": budget.planner_restarts,
        "layers": list(layers),
        "jobs": n_jobs,
        "threads_per_job": threads,
        "config": config.to_dict(),
        "machine": machine,
        "command": command,
    }


def reproduce(
    out_dir: str | Path,
    mode: str = "quick",
    seeds: int | None = None,
    episodes: int | None = None,
    jobs: int | None = None,
    config: Config | None = None,
    methods: tuple[str, ...] | None = None,
    planner_restarts: int | None = None,
    planner_iterations: int | None = None,
    progress: bool = True,
    layers: tuple[str, ...] = DEFAULT_LAYERS,
    planner_grid: float | None = None,
    backend: str = "local",
    address: str | None = None,
) -> Path:
    """Run (or resume) the whole evaluation into ``out_dir`` and write figures, tables and the report.

    ``seeds``, ``episodes``, ``planner_restarts``, ``planner_iterations``, ``planner_grid``: None keeps
    the mode's.
    ``layers``: the action layers every method (but the Planner) is trained and evaluated under.
    ``backend``/``address``: local processes, or Ray tasks on the cluster at ``address`` (a local
    Ray instance when None); every node must see ``out_dir``.
    """
    from uavma.reporting.report import write_outputs

    budget = {"quick": QUICK, "full": FULL}[mode].given(seeds=seeds, episodes=episodes,
                                                        planner_restarts=planner_restarts,
                                                        planner_iterations=planner_iterations,
                                                        planner_grid=planner_grid)
    layers = _checked_layers(layers)
    cores = available_cores()
    n_jobs = jobs or cores
    check_backend(backend)
    if n_jobs < 1:
        raise ConfigError(f"--jobs: must be >= 1, got {n_jobs}")
    threads = threads_per_job(n_jobs, backend)
    config = config or Config()
    out = Path(out_dir)
    with folder_lock(out):  # one writer per experiment folder: a second command into it is refused
        record = _record(budget, layers, n_jobs, threads, config, cores)

        def ready(previous: dict[str, Any]) -> None:
            _check_budget(out, previous, record)
            config.save(out / "config.yaml")

        run_experiment(out / "reproduce.json", record, ready, reproduction_jobs(out, budget, config, methods, layers),
                       n_jobs, threads, backend=backend, address=address, progress=progress,
                       desc=f"reproduce --{mode}")
        write_outputs(out, config, record)
        return out
