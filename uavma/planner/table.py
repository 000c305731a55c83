"""The table of each grid cell's solved slot for the global Planner (:mod:`uavma.planner.dynamic`):
computed in chunks of positions, side by side in local worker processes or as Ray tasks (on a
cluster), and kept in the output folder.

A chunk is one batched :class:`~uavma.solvers.slot.SlotSolver` call (FAP: the beams at the λ/2 ULA)
and one file, written by the calling process as it finishes, so that an interrupted table resumes
where it stopped.  A position's slot does not depend on its chunk, so every backend and worker
count gives the same table bit for bit.
The store is keyed by the cells' exact coordinates: a finer grid of half the spacing has the
coarser grid's cells among its own and reuses them.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path
from typing import Any, Iterator, NamedTuple

import numpy as np

from uavma.layers.projection import ula_positions
from uavma.model.config import Config
from uavma.model.physics import slot_metrics
from uavma.model.reward import RewardModel
from uavma.model.system import SystemModel
from uavma.planner.dynamic import PositionGrid
from uavma.solvers.beams import BeamSolver
from uavma.solvers.slot import SlotSearch, SlotSolver

__all__ = ["SlotTable", "GridTable", "slot_table", "grid_table", "solve_cells", "TableMismatch"]

#: Positions per chunk: one batched solve, one file.
CHUNK = 512


class TableMismatch(ValueError):
    """The output folder holds a table of a different problem."""


class SlotTable(NamedTuple):
    """Each cell's solved slot (leading shape: the cells')."""

    antenna_x: np.ndarray  # (..., N) m
    w_c: np.ndarray  # (..., N) complex
    w_e: np.ndarray
    value: np.ndarray  # (...,) the slot's objective (energy and rate terms), by the physics
    computed: int  # cells solved by this call
    reused: int  # cells read from the store
    seconds: float  # wall time of this call's solves


def solve_cells(config: Config, variant: str, positions: np.ndarray, search: SlotSearch | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The solved slots at ``positions`` (K, 2): ``solve_slot``'s (FAP: the beams at the ULA) and
    each one's objective as :func:`uavma.evaluate_plan` scores it (the physics, not the solver's own units)."""
    system = SystemModel.from_config(config)
    q = np.asarray(positions, dtype=np.float64)
    if variant == "fixed_antenna":
        x = np.broadcast_to(ula_positions(system.num_antennas, system.wavelength), (len(q), system.num_antennas))
        sol = BeamSolver.from_system(system, config.reward)(system, q, x)
        x, w_c, w_e = np.array(x), sol.w_c, sol.w_e
    else:
        sol = SlotSolver.from_system(system, config.reward, search)(system, q)
        x, w_c, w_e = sol.antenna_x, sol.w_c, sol.w_e
    slot = slot_metrics(system, q, x, w_c, w_e, np.zeros_like(q), xp=np)
    value = RewardModel.from_system(system, config.reward).objective(slot.harvested_energy.sum(-1), slot.covert_rate,
                                                                     0.0)
    return x, w_c, w_e, np.asarray(value)


def slot_table(config: Config, variant: str, positions: np.ndarray, out_dir: str | Path | None = None,
               workers: int = 1, progress: bool = True, search: SlotSearch | None = None, backend: str = "local",
               address: str | None = None) -> SlotTable:
    """The solved slots at ``positions`` (..., 2), reusing and extending the store in
    ``out_dir/slot_table/<variant>`` (none without ``out_dir``); the missing chunks in ``workers``
    local processes (``backend="local"``) or as Ray tasks (``"ray"``: on the cluster at ``address``,
    or on a local Ray instance of ``workers`` CPUs)."""
    from uavma._procs import check_backend

    check_backend(backend)
    shape = positions.shape[:-1]
    q = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 2)
    folder = None if out_dir is None else Path(out_dir) / "slot_table" / variant
    store = _Store.open(folder, config, variant, search) if folder is not None else None
    found = store.lookup(q) if store else np.full(len(q), -1)
    missing = np.flatnonzero(found < 0)
    n = config.radio.antennas
    out_x, out_c = np.zeros((len(q), n)), np.zeros((len(q), n), complex)
    out_e, out_v = np.zeros((len(q), n), complex), np.zeros(len(q))
    if store is not None and (found >= 0).any():
        have = np.flatnonzero(found >= 0)
        for name, out in zip(("antenna_x", "w_c", "w_e", "value"), (out_x, out_c, out_e, out_v), strict=True):
            out[have] = store.rows(name, found[have])
    t0 = time.perf_counter()
    chunks = [missing[k : k + CHUNK] for k in range(0, len(missing), CHUNK)]
    from tqdm.auto import tqdm

    with tqdm(total=len(q), initial=len(q) - len(missing), desc=f"slot table ({variant})", unit="cell",
              disable=not progress, dynamic_ncols=True) as bar:
        for rows, result in _solved_chunks(config, variant, [q[c] for c in chunks], chunks, workers, search,
                                           backend, address):
            for out, part in zip((out_x, out_c, out_e, out_v), result, strict=True):
                out[rows] = part
            if store is not None:
                store.add(q[rows], *result)
            bar.update(len(rows))
    seconds = time.perf_counter() - t0
    return SlotTable(out_x.reshape(*shape, n), out_c.reshape(*shape, n), out_e.reshape(*shape, n),
                     out_v.reshape(shape), len(missing), len(q) - len(missing), seconds)


class GridTable(NamedTuple):
    """The solved slots of a position grid's cells, and the slot values ``g`` the program takes."""

    cells: PositionGrid
    wanted: np.ndarray  # (H, W) bool: the cells solved (those a way-point may take, and the start)
    table: SlotTable  # of the wanted cells, in row-major order
    g: np.ndarray  # (H, W): each wanted cell's slot value, 0 elsewhere


def grid_table(config: Config, variant: str, spacing: float, out_dir: str | Path | None = None, workers: int = 1,
               progress: bool = True, backend: str = "local", address: str | None = None) -> GridTable:
    """:func:`slot_table` of every cell of the ``spacing`` m grid that a plan may visit."""
    system = SystemModel.from_config(config)
    cells = PositionGrid.of(system, spacing)
    wanted = cells.visited(system)
    table = slot_table(config, variant, cells.positions()[wanted], out_dir, workers, progress, backend=backend,
                       address=address)
    g = np.zeros(cells.shape)
    g[wanted] = table.value
    return GridTable(cells, wanted, table, g)


def _solved_chunks(config: Config, variant: str, parts: list[np.ndarray], rows: list[np.ndarray], workers: int,
                   search: SlotSearch | None, backend: str = "local", address: str | None = None
                   ) -> Iterator[tuple[np.ndarray, tuple[np.ndarray, ...]]]:
    """Each chunk's solved slots, in order: here, in ``workers`` processes, or as Ray tasks."""
    jobs = [(config.to_dict(), variant, p, search) for p in parts]
    if backend == "ray" and parts:
        from uavma._procs import ray_session

        with ray_session(workers, address) as ray:
            task = ray.remote(num_cpus=1)(_solve_job)
            refs = [task.remote(job) for job in jobs]  # all queued at once: the cluster takes what it can
            for r, ref in zip(rows, refs, strict=True):
                yield r, ray.get(ref)
        return
    if workers <= 1 or len(parts) <= 1:
        for r, p in zip(rows, parts, strict=True):
            yield r, solve_cells(config, variant, p, search)
        return
    from uavma._procs import init_worker, process_context

    with process_context().Pool(min(workers, len(parts)), initializer=init_worker, initargs=(1,)) as pool:
        for r, result in zip(rows, pool.imap(_solve_job, jobs), strict=True):
            yield r, result


def _solve_job(job: tuple[dict[str, Any], str, np.ndarray, SlotSearch | None]) -> tuple[np.ndarray, ...]:
    config, variant, positions, search = job
    from uavma._procs import one_blas_thread

    one_blas_thread()  # a Ray task does not pass init_worker
    return solve_cells(Config().with_overrides(config) if config else Config(), variant, positions, search)


class _Store:
    """The chunk files of one folder: ``settings.json`` (what they solve) and ``chunk_NNNNN.npz``,
    each one chunk's positions and solved slots, held here as one array per field."""

    FIELDS = ("positions", "antenna_x", "w_c", "w_e", "value")

    def __init__(self, path: Path, data: dict[str, np.ndarray], files: int) -> None:
        self.path, self.data, self.files = path, data, files
        self.index = {row.tobytes(): r for r, row in enumerate(data["positions"])}

    @classmethod
    def open(cls, path: Path, config: Config, variant: str, search: SlotSearch | None) -> "_Store":
        from uavma._io import atomic_write_json

        fingerprint = json.loads(json.dumps({"config": config.to_dict(), "variant": variant,
                                             "search": asdict(search or SlotSearch())}))
        settings = path / "settings.json"
        if settings.exists():
            stored = json.loads(settings.read_text(encoding="utf-8"))
            if stored != fingerprint:
                differ = sorted(k for k in fingerprint if fingerprint[k] != stored.get(k))
                raise TableMismatch(f"out_dir: {str(path)!r} holds a slot table of a different problem (differs in: "
                                    f"{', '.join(differ)}); use another folder or delete it")
        else:
            path.mkdir(parents=True, exist_ok=True)
            atomic_write_json(settings, fingerprint)
        chunks = []
        for file in sorted(path.glob("chunk_*.npz")):
            with np.load(file) as data:
                chunks.append({k: np.array(data[k]) for k in cls.FIELDS})
        n = config.radio.antennas
        empty = {"positions": np.zeros((0, 2)), "antenna_x": np.zeros((0, n)), "w_c": np.zeros((0, n), complex),
                 "w_e": np.zeros((0, n), complex), "value": np.zeros(0)}
        data = {k: np.concatenate([c[k] for c in chunks]) if chunks else empty[k] for k in cls.FIELDS}
        return cls(path, data, len(chunks))

    def lookup(self, q: np.ndarray) -> np.ndarray:
        """The store's row of each position (K, 2), -1 where it has none."""
        return np.array([self.index.get(row.tobytes(), -1) for row in q], dtype=np.int64)

    def rows(self, name: str, rows: np.ndarray) -> np.ndarray:
        return self.data[name][rows]

    def add(self, positions: np.ndarray, *solved: np.ndarray) -> None:
        """Keep one more chunk, in its own file (written atomically)."""
        from uavma._io import atomic_path

        chunk = dict(zip(self.FIELDS, (positions, *solved), strict=True))
        with atomic_path(self.path / f"chunk_{self.files:05d}.npz") as tmp:
            with open(tmp, "wb") as fh:
                np.savez(fh, **chunk)
        self.files += 1
        first = len(self.data["positions"])
        self.data = {k: np.concatenate([self.data[k], chunk[k]]) for k in self.FIELDS}
        self.index.update({row.tobytes(): first + r for r, row in enumerate(positions)})
