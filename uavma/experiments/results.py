"""Collect saved runs (CSV, JSON) into per-method records and summarize them over seeds.

Nothing here trains or simulates: figures and tables are drawn from what the runs saved, so
``uavma plot`` can redraw them at any time.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from uavma.experiments.methods import METHODS, Method, method_by_name, method_for_run

__all__ = ["RunRecord", "load_progress", "load_run", "collect", "summarize", "TABLE_METRICS", "mean_std"]

#: (key in the evaluation metrics, key in the table, column title, scale) of the results table.
TABLE_METRICS: tuple[tuple[str, str, str, float], ...] = (
    ("reward", "reward", "episode reward", 1.0),
    ("harvested_energy_J", "harvested_energy_uJ", "harvested energy (µJ)", 1e6),
    ("sum_rate", "sum_rate", "sum rate (bit/s/Hz)", 1.0),
    ("covert_sum_rate", "covert_sum_rate", "covert sum rate (bit/s/Hz)", 1.0),
    ("propulsion_energy_J", "propulsion_energy_kJ", "propulsion energy (kJ)", 1e-3),
    ("covert_violations", "covert_violations", "covert violations", 1.0),
    ("reached", "arrival", "arrival", 1.0),
    ("objective", "objective", "objective", 1.0),
)


@dataclass
class RunRecord:
    """One seed of one method, as saved on disk."""

    method: Method
    path: Path
    seed: int
    progress: dict[str, np.ndarray] = field(default_factory=dict)  # per-episode training columns
    evaluation: dict[str, Any] = field(default_factory=dict)  # final-policy episode metrics
    trajectory: np.ndarray | None = None  # (T+1, 3) of the evaluated episode
    wall_s: float = math.nan  # training (or planning) wall time


def load_progress(run_dir: str | Path) -> dict[str, np.ndarray]:
    """``progress.csv`` as float columns (empty cells -> NaN)."""
    path = Path(run_dir) / "progress.csv"
    if not path.exists():
        return {}
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        return {}

    def num(text: str | None) -> float:
        try:
            return float(text) if text not in (None, "") else math.nan
        except ValueError:
            return math.nan

    return {key: np.array([num(r.get(key)) for r in rows]) for key in rows[0]}


def _load_trajectory(path: Path) -> np.ndarray | None:
    if not path.exists():
        return None
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return data[:, 1:4]


def load_run(run_dir: str | Path, method: Method | None = None, seed: int | None = None) -> RunRecord:
    """Read a training run (``run.json``, ``progress.csv``, ``eval/``) or a planner output folder."""
    path = Path(run_dir)
    info: dict[str, Any] = {}
    if (path / "run.json").exists():
        info = json.loads((path / "run.json").read_text())
    if method is None:
        if info:
            method = method_for_run(info.get("algo", "?"), info.get("variant", "full"))
        elif (path / "plan.npz").exists():
            method = method_by_name("Planner")
        else:
            raise FileNotFoundError(f"{path}: not a run folder (no run.json or plan.npz)")
    if seed is None:
        seed = int(info.get("seed", 0))
    eval_dir = path / "eval" if (path / "eval" / "metrics.json").exists() else path
    evaluation = json.loads((eval_dir / "metrics.json").read_text()) if (eval_dir / "metrics.json").exists() else {}
    progress = load_progress(path)
    if "wall_s" in evaluation and not progress:
        wall = float(evaluation["wall_s"])
    elif progress.get("wall_s") is not None and len(progress["wall_s"]):
        wall = float(progress["wall_s"][-1])
    else:
        wall = float(info.get("wall_s", math.nan))
    return RunRecord(method, path, seed, progress, evaluation, _load_trajectory(eval_dir / "trajectory.csv"), wall)


def collect(paths: Iterable[str | Path]) -> dict[str, list[RunRecord]]:
    """Records grouped by method name, in the order of :data:`METHODS`.

    Each path is a reproduction folder (with ``runs/<method>/seed<k>/``) or a single run folder.
    """
    groups: dict[str, list[RunRecord]] = {}
    for p in map(Path, paths):
        if (p / "runs").is_dir():
            for method_dir in sorted((p / "runs").iterdir()):
                try:
                    method = method_by_name(method_dir.name)
                except KeyError:
                    continue
                for seed_dir in sorted(method_dir.glob("seed*")):
                    rec = load_run(seed_dir, method, int(seed_dir.name[4:]))
                    groups.setdefault(method.name, []).append(rec)
        else:
            rec = load_run(p)
            groups.setdefault(rec.method.name, []).append(rec)
    order = {m.name: i for i, m in enumerate(METHODS)}
    return dict(sorted(groups.items(), key=lambda kv: order.get(kv[0], len(order))))


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for a single value) over seeds, ignoring NaN."""
    arr = np.array([v for v in values if v is not None and not math.isnan(float(v))], dtype=float)
    if arr.size == 0:
        return math.nan, math.nan
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0


def summarize(groups: dict[str, list[RunRecord]]) -> list[dict[str, Any]]:
    """One row per method: mean and std over seeds of every :data:`TABLE_METRICS` entry and wall time."""
    rows = []
    for name, records in groups.items():
        row: dict[str, Any] = {"method": name, "seeds": len(records)}
        for key, out, _, scale in TABLE_METRICS:
            m, s = mean_std(float(r.evaluation[key]) * scale for r in records if key in r.evaluation)
            row[f"{out}_mean"], row[f"{out}_std"] = m, s
        row["wall_s_mean"], row["wall_s_std"] = mean_std(r.wall_s for r in records)
        rows.append(row)
    return rows
