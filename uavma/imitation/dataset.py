"""The dataset of the imitation learners: each random training layout's slot-value table ``g`` on a
position grid (the costly part of the global Planner, :mod:`uavma.planner.table`), one file per
layout, so that a run resumes where it stopped and a larger dataset reuses a smaller one.  Each
layout's table is one piece of work for a local worker process or a Ray task (on a cluster); the
files are written by the calling process, in order, and are the same either way.

Training layout ``k`` is the one :class:`~uavma.env.vector.CovertWPTVectorEnv` draws for a
sub-environment seeded with ``k`` (``draw_layout`` with ``gymnasium``'s ``np_random(k)``), never a
held-out one (:func:`uavma.model.layout.draw_layout` excludes them).
"""

from __future__ import annotations

import dataclasses
import json
import time
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np
from gymnasium.utils import seeding

from uavma._io import atomic_path, atomic_write_json
from uavma.model.config import Config
from uavma.model.layout import Layout, draw_layout, with_layout
from uavma.planner.table import grid_table

__all__ = ["ExpertData", "expert_data", "training_layout", "DEFAULT_DATA_GRID"]

#: The dataset's grid, m: a quarter of the cells of the Planner's 2.5 m (docs/generalization.md).
DEFAULT_DATA_GRID = 5.0


def training_layout(config: Config, k: int) -> Layout:
    """Training layout ``k`` (module docstring)."""
    return draw_layout(config, seeding.np_random(int(k))[0])


@dataclass(frozen=True)
class ExpertData:
    """``g`` of every training layout ``0 .. len(layouts) - 1``."""

    config: Config  # the randomized config the layouts were drawn for
    grid: float  # m
    layouts: list[Layout]
    g: list[np.ndarray]  # (H, W) each, 0 where a cell is not allowed
    seconds: list[float]  # each layout's table time when it was computed

    def layout_config(self, k: int) -> Config:
        return with_layout(self.config, self.layouts[k])


def _fingerprint(config: Config, grid: float) -> dict[str, Any]:
    d = config.to_dict()
    d.pop("action", None)  # the table does not depend on the action layer
    return {"config": d, "grid_m": grid}


def _without_action(config: Config) -> Config:
    """``config`` with the preset's action section, as the fingerprint (which has none) is read back."""
    return dataclasses.replace(config, action=Config().action)


def _layout_g(config: Config, grid: float, workers: int) -> tuple[np.ndarray, float]:
    t0 = time.perf_counter()
    g = grid_table(config, "full", grid, None, workers, progress=False).g
    return g, time.perf_counter() - t0


def _layout_task(job: tuple[dict[str, Any], float]) -> tuple[np.ndarray, float]:
    """One layout's table in a worker (a Ray task or a local process, one CPU): ``(config, grid)``."""
    from uavma._procs import one_blas_thread

    one_blas_thread()  # a Ray task does not pass init_worker
    config, grid = job
    return _layout_g(Config().with_overrides(config), grid, 1)


def _tables(configs: list[Config], grid: float, workers: int, backend: str, address: str | None
            ) -> Iterator[tuple[np.ndarray, float]]:
    """The tables of ``configs``, in order: a layout per task, in ``workers`` local processes or as
    Ray tasks (one layout alone: its chunks in ``workers`` processes)."""
    if backend == "ray" and configs:
        from uavma._procs import ray_session

        with ray_session(workers, address) as ray:
            task = ray.remote(num_cpus=1)(_layout_task)
            refs = [task.remote((c.to_dict(), grid)) for c in configs]
            for ref in refs:
                yield ray.get(ref)
        return
    if workers > 1 and len(configs) > 1:  # one pool for the whole set: a pool per layout costs its start-up
        from uavma._procs import init_worker, process_context

        with process_context().Pool(min(workers, len(configs)), initializer=init_worker, initargs=(1,)) as pool:
            yield from pool.imap(_layout_task, [(c.to_dict(), grid) for c in configs])
        return
    for c in configs:
        yield _layout_g(c, grid, workers)


def expert_data(config: Config, layouts: int, out_dir: str | Path, grid: float = DEFAULT_DATA_GRID,
                workers: int = 1, progress: bool = True, backend: str = "local", address: str | None = None
                ) -> ExpertData:
    """The tables of training layouts ``0 .. layouts - 1`` in ``out_dir`` (``layout<k>.npz``),
    computing the missing ones with ``workers`` local processes or, with ``backend="ray"``, as Ray
    tasks (on the cluster at ``address``, or a local instance of ``workers`` CPUs); ``dataset.json``
    states the cost."""
    from tqdm.auto import tqdm

    from uavma._procs import check_backend

    check_backend(backend)
    if layouts < 1:
        raise ValueError(f"layouts: must be >= 1, got {layouts!r}")
    if not grid > 0:
        raise ValueError(f"grid: must be > 0 m, got {grid!r}")
    config = config.with_overrides({"scenario.randomize_layout": True})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fingerprint = _fingerprint(config, grid)
    meta_path = out / "dataset.json"
    old: dict[str, Any] = {}
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        stored = old.get("fingerprint") or {}
        if stored.get("grid_m") != grid or not _without_action(config).same_as_stored(stored.get("config")):
            raise ValueError(f"--out: {out} holds the dataset of another config or grid; use a new folder")
    found, g, seconds = [training_layout(config, k) for k in range(layouts)], [], []
    paths = [out / f"layout{k:05d}.npz" for k in range(layouts)]
    missing = [with_layout(config, found[k]) for k in range(layouts) if not paths[k].exists()]
    with closing(_tables(missing, grid, workers, backend, address)) as computed, \
            tqdm(total=layouts, desc="expert data", unit="layout", disable=not progress, dynamic_ncols=True) as bar:
        for k, layout in enumerate(found):
            if paths[k].exists():
                with np.load(paths[k]) as f:
                    table, s = f["g"], float(f["seconds"])
            else:
                table, s = next(computed)
                with atomic_path(paths[k], suffix=".npz") as tmp:
                    radius = {} if layout.warden_radius is None else {"warden_radius": layout.warden_radius}
                    np.savez(tmp, g=table, seconds=s, layout=layout.as_array(), **radius)
            g.append(table)
            seconds.append(s)
            bar.update(1)
            bar.set_postfix(s_per_layout=f"{np.mean(seconds):.1f}")
    if layouts >= old.get("layouts", 0):  # the record describes the largest set computed (a smaller one is its start)
        atomic_write_json(meta_path, {"fingerprint": fingerprint, "layouts": layouts, "workers": workers,
                                      "backend": backend, "table_s_mean": float(np.mean(seconds)),
                                      "table_s_total": float(np.sum(seconds))})
    return ExpertData(config, float(grid), found, g, seconds)
