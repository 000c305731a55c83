"""``uavma export``: the small artefacts of an experiment folder, fit to commit or share.

An experiment folder (``uavma reproduce``, ``sweep``, ``generalize``) mixes what a reader wants —
tables, report, figures, each run's learning curve (``progress.csv``) and final evaluation — with
what only resuming needs: checkpoints and replay buffers of hundreds of MB.  :func:`export_results`
copies the first kind and of runs only the finished ones, so that

* ``uavma plot EXPORT`` redraws every figure, table and report without retraining, and
* copying the export back and re-running the same command reuses every exported run (a job is
  finished when its evaluation is there, :func:`uavma.experiments.jobs.job_status`) and trains only
  the rest — how a run of many hours continues on a machine that does not keep its disk.

Left out: checkpoints, policies, the global Planner's table of solved slots and anything else not in
:data:`SUFFIXES`; PDF copies of the
figures (their PNGs are kept); and every unfinished job, i.e. a training run (``run.json``) without
``eval/metrics.json`` or a plan with saved restarts but no ``metrics.json`` — without its checkpoint
it could not resume anyway.  (Of a ``generalize`` folder this keeps the tables, figures and
per-layout evaluations, but not the training runs, which it evaluates from their policies.)
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from uavma._io import atomic_path, folder_lock
from uavma.experiments.jobs import folder_finished

__all__ = ["SUFFIXES", "SKIPPED_DIRS", "export_results", "unfinished"]

#: File types that are exported: tables, text, configs, figures and the small plan arrays.
SUFFIXES = frozenset({".csv", ".md", ".json", ".yaml", ".png", ".gif", ".npz"})
#: Folders of resume state only (training checkpoints; the Planner's finished restarts; the global
#: Planner's table of solved slots and the imitation learners' dataset of them, megabytes that a
#: rerun reuses).
SKIPPED_DIRS = frozenset({"checkpoints", "restarts", "slot_table", "expert_data"})


def unfinished(folder: Path) -> bool:
    """True for the folder of a job that has not finished (:func:`uavma.experiments.jobs.folder_finished`):
    a training run (``run.json``) without its final evaluation, or a planning with saved restarts
    but no plan yet."""
    if (folder / "run.json").exists():
        return not folder_finished(folder, trains=True)
    return (folder / "restarts").is_dir() and not folder_finished(folder, trains=False)


def export_results(src: str | os.PathLike[str], dest: str | os.PathLike[str]) -> list[Path]:
    """Copy the small artefacts of ``src`` into ``dest`` (module docstring) and return the files
    written, relative to ``dest``.  Each file is written atomically, so an interrupted export leaves
    no half-written file; files already in ``dest`` and not in ``src`` are kept."""
    src, dest = Path(src), Path(dest)
    if not src.is_dir():
        raise FileNotFoundError(f"{src}: not a folder")
    if dest.resolve().is_relative_to(src.resolve()):
        raise ValueError(f"dest: {dest} lies inside {src}; export to a folder outside it")
    with folder_lock(dest):  # one writer per folder: a second export into dest is refused
        return _copy(src, dest)


def _copy(src: Path, dest: Path) -> list[Path]:
    written: list[Path] = []
    for root, dirs, files in os.walk(src):
        here = Path(root)
        dirs[:] = sorted(d for d in dirs if d not in SKIPPED_DIRS and not unfinished(here / d))
        for name in sorted(files):
            path = here / name
            if path.suffix not in SUFFIXES or name.startswith("."):
                continue
            rel = path.relative_to(src)
            with atomic_path(dest / rel) as tmp:
                shutil.copyfile(path, tmp)
            written.append(rel)
    return written
