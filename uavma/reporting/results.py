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

from uavma.reporting.folders import ReproductionFolder
from uavma.reporting.methods import METHODS, Method, method_by_name, method_for_run

__all__ = [
    "RunRecord",
    "load_progress",
    "load_run",
    "collect",
    "collect_layers",
    "layer_groups",
    "summarize",
    "summarize_layers",
    "TABLE_METRICS",
    "mean_std",
    "LAYER_ORDER",
    "PLANNER_LAYER",
]

#: ``layer`` of the Planner's rows: it optimizes the physical plan itself, through no action layer.
PLANNER_LAYER = "none"
#: Order of the layers in tables and figures.
LAYER_ORDER = ("paper", "feasible", "solved", "path", PLANNER_LAYER)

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
    layer: str = "paper"  # action.layer of the run's config (PLANNER_LAYER for the Planner)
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
    layer = PLANNER_LAYER if method.algo == "planner" else _run_layer(path)
    if "wall_s" in evaluation and not progress:
        wall = float(evaluation["wall_s"])
    elif progress.get("wall_s") is not None and len(progress["wall_s"]):
        wall = float(progress["wall_s"][-1])
    else:
        wall = float(info.get("wall_s", math.nan))
    return RunRecord(method, path, seed, layer, progress, evaluation, _load_trajectory(eval_dir / "trajectory.csv"),
                     wall)


def _run_layer(path: Path) -> str:
    """``action.layer`` of a run's own ``config.yaml`` (``paper`` when it has none)."""
    import yaml

    file = path / "config.yaml"
    if not file.exists():
        return "paper"
    data = yaml.safe_load(file.read_text()) or {}
    return str((data.get("action") or {}).get("layer", "paper"))


def collect_layers(paths: Iterable[str | Path]) -> dict[str, dict[str, list[RunRecord]]]:
    """Records grouped by layer (in :data:`LAYER_ORDER`), then by method (in the order of :data:`METHODS`).

    Each path is a reproduction folder (``runs/<layer>/<method>/seed<k>/`` and
    ``runs/planner/seed<k>/``; also the one-layer layout ``runs/<method>/seed<k>/``) or a single
    run folder.
    """
    records: list[RunRecord] = []
    for p in map(Path, paths):
        folder = ReproductionFolder(p)
        if folder.runs.is_dir():
            records.extend(load_run(seed_dir, method, seed) for method, seed, seed_dir in folder.seed_dirs())
        else:
            records.append(load_run(p))
    order = {m.name: i for i, m in enumerate(METHODS)}
    layers: dict[str, dict[str, list[RunRecord]]] = {}
    for rec in sorted(records, key=lambda r: (_layer_rank(r.layer), order.get(r.method.name, len(order)))):
        layers.setdefault(rec.layer, {}).setdefault(rec.method.name, []).append(rec)
    return layers


def _layer_rank(layer: str) -> int:
    return LAYER_ORDER.index(layer) if layer in LAYER_ORDER else len(LAYER_ORDER)


def layer_groups(layers: dict[str, dict[str, list[RunRecord]]], layer: str) -> dict[str, list[RunRecord]]:
    """The methods of one layer, with the Planner (layer-independent) as their reference."""
    groups = dict(layers.get(layer, {}))
    groups.update(layers.get(PLANNER_LAYER, {}))
    return groups


def collect(paths: Iterable[str | Path]) -> dict[str, list[RunRecord]]:
    """Records grouped by method name, in the order of :data:`METHODS`, over every layer.

    For folders with more than one layer use :func:`collect_layers`; a method found under two
    layers is listed here as ``"<method> (<layer>)"`` for the second.
    """
    groups: dict[str, list[RunRecord]] = {}
    for layer, methods in collect_layers(paths).items():
        for name, records in methods.items():
            key = name if name not in groups else f"{name} ({layer})"
            groups[key] = records
    return groups


def mean_std(values: Iterable[float]) -> tuple[float, float]:
    """Mean and sample standard deviation (0 for a single value) over seeds, ignoring NaN."""
    arr = np.array([v for v in values if v is not None and not math.isnan(float(v))], dtype=float)
    if arr.size == 0:
        return math.nan, math.nan
    return float(arr.mean()), float(arr.std(ddof=1)) if arr.size > 1 else 0.0


def summarize_layers(layers: dict[str, dict[str, list[RunRecord]]]) -> list[dict[str, Any]]:
    """One row per layer and method (the Planner once, layer ``none``), with a ``layer`` column."""
    return [row for layer, groups in layers.items() for row in summarize(groups, layer)]


def summarize(groups: dict[str, list[RunRecord]], layer: str | None = None) -> list[dict[str, Any]]:
    """One row per method: mean and std over seeds of every :data:`TABLE_METRICS` entry and wall
    time; with ``layer``, a ``layer`` column after ``method``."""
    rows = []
    for name, records in groups.items():
        row: dict[str, Any] = {"method": name} if layer is None else {"method": name, "layer": layer}
        row["seeds"] = len(records)
        for key, out, _, scale in TABLE_METRICS:
            m, s = mean_std(float(r.evaluation[key]) * scale for r in records if key in r.evaluation)
            row[f"{out}_mean"], row[f"{out}_std"] = m, s
        row["wall_s_mean"], row["wall_s_std"] = mean_std(r.wall_s for r in records)
        rows.append(row)
    return rows
