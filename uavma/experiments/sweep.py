"""``uavma sweep``: a grid over any config keys × methods × seeds, with plots of each metric
against the swept key and a Pareto plot of harvested energy vs sum rate vs propulsion.

Layout::

    DIR/sweep.json                          grid, methods, seeds, episodes
    DIR/points/<k>/point.json               the overrides of grid point k
    DIR/points/<k>/<method>/seed<s>/        one job (as in a reproduction)
    DIR/sweep.csv                           one row per grid point and method (mean, std over seeds)
    DIR/sweep_<key>.{png,pdf}, DIR/pareto.{png,pdf}
    DIR/tradeoff_warden_radius.{png,pdf}    with scenario.warden_radius in the grid: covert sum rate
                                            and objective vs the radius, a line per other key value

Finished grid points are reused: re-running the same command only runs what is missing.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np

from uavma._io import atomic_write_json, folder_lock
from uavma.errors import ConfigError
from uavma.experiments.jobs import Job, available_cores, execute, threads_per_job
from uavma.model.config import Config, split_assignment
from uavma.reporting.methods import method_by_name
from uavma.reporting.results import TABLE_METRICS, load_run, mean_std
from uavma.reporting.tables import write_csv

__all__ = ["parse_grid", "grid_points", "sweep_jobs", "sweep", "summarize_sweep"]


def parse_grid(items: list[str] | tuple[str, ...]) -> dict[str, list[Any]]:
    """``["radio.covertness=0.01,0.05", "radio.antennas=2..8"]`` -> ``{key: [values]}`` (values
    parsed as YAML; ``a..b`` is an integer range).  Keys joined by ``+`` move together, one value
    for all (``reward.covert_penalty+reward.boundary_penalty=0.5,2,8``) or one each, separated by
    ``:`` (``reward.w_energy+reward.w_rate=0.5:2,1:1,2:0.5``)."""
    import yaml

    grid: dict[str, list[Any]] = {}
    for item in items:
        key, text = split_assignment(item, "--grid", "KEY=V1,V2,...")
        keys = key.split("+")
        if ".." in text and "," not in text:
            lo, hi = text.split("..", 1)
            try:
                values: list[Any] = list(range(int(lo), int(hi) + 1))
            except ValueError:
                raise ConfigError(f"--grid {key}: a range must be two integers a..b, got {text!r}") from None
            if len(keys) > 1:
                values = [[v] * len(keys) for v in values]
        elif len(keys) > 1:  # split before YAML reads them: it takes 1:1 for a base-60 number
            values = [_joint(key, keys, v) for v in text.split(",")]
        else:
            values = [yaml.safe_load(v) for v in text.split(",")]
        if key in grid or any(k in _keys(grid) for k in keys):
            raise ConfigError(f"--grid: {key} given twice")
        grid[key] = values
    if not grid:
        raise ConfigError("--grid: give at least one KEY=V1,V2,...")
    return grid


def _joint(key: str, keys: list[str], text: str) -> list[Any]:
    """One value of keys that move together: the same for each, or one each (``a:b``)."""
    import yaml

    parts = [yaml.safe_load(v) for v in text.split(":")]
    if len(parts) == 1:
        return parts * len(keys)
    if len(parts) != len(keys):
        raise ConfigError(f"--grid {key}: {text!r} gives {len(parts)} values for {len(keys)} keys")
    return parts


def _keys(grid: dict[str, list[Any]]) -> list[str]:
    return [k for key in grid for k in key.split("+")]


def grid_points(base: Config, grid: dict[str, list[Any]]) -> list[dict[str, Any]]:
    """Every combination, each validated (a bad value fails before anything runs); keys that move
    together (``a+b``) become one entry each."""
    points = []
    for combo in itertools.product(*grid.values()):
        point: dict[str, Any] = {}
        for key, value in zip(grid, combo, strict=True):
            keys = key.split("+")
            point.update(zip(keys, value if len(keys) > 1 else [value], strict=True))
        points.append(point)
    for p in points:
        base.with_overrides(p)
    return points


def _lead(key: str) -> str:
    """The key a grid entry is plotted and tabled by (the first of keys that move together)."""
    return key.split("+")[0]


def sweep_jobs(
    out_dir: Path,
    base: Config,
    grid: dict[str, list[Any]],
    methods: tuple[str, ...],
    seeds: int,
    episodes: int,
    planner_restarts: int | None = None,
) -> list[Job]:
    jobs = []
    for k, point in enumerate(grid_points(base, grid)):
        point_dir = out_dir / "points" / f"{k:03d}"
        point_dir.mkdir(parents=True, exist_ok=True)
        if not (point_dir / "point.json").exists():
            atomic_write_json(point_dir / "point.json", point)
        config = base.with_overrides(point).to_dict()
        for name in methods:
            m = method_by_name(name)
            for seed in range(seeds):
                jobs.append(
                    Job(m.name, seed, episodes, str(point_dir / m.slug / f"seed{seed}"), config, planner_restarts)
                )
    return jobs


def summarize_sweep(out_dir: Path) -> list[dict[str, Any]]:
    """One row per grid point and method: the point's values and mean/std over seeds of every metric."""
    rows = []
    for point_dir in sorted((out_dir / "points").iterdir()):
        point = json.loads((point_dir / "point.json").read_text())
        for method_dir in sorted(p for p in point_dir.iterdir() if p.is_dir()):
            method = method_by_name(method_dir.name)
            records = [load_run(d, method, int(d.name[4:])) for d in sorted(method_dir.glob("seed*"))]
            records = [r for r in records if r.evaluation]
            if not records:
                continue
            row: dict[str, Any] = {"point": point_dir.name, **point, "method": method.name, "seeds": len(records)}
            for key, out, _, scale in TABLE_METRICS:
                m, s = mean_std(float(r.evaluation[key]) * scale for r in records if key in r.evaluation)
                row[f"{out}_mean"], row[f"{out}_std"] = m, s
            row["wall_s_mean"], _ = mean_std(r.wall_s for r in records)
            rows.append(row)
    return rows


def _plot_sweep(rows: list[dict[str, Any]], grid: dict[str, list[Any]], out_dir: Path) -> list[Path]:
    import matplotlib.pyplot as plt

    from uavma.reporting.plots import FIGURE_STYLE, save_figure

    written = []
    panels = [(out, title) for _, out, title, _ in TABLE_METRICS]
    methods = list(dict.fromkeys(r["method"] for r in rows))
    for entry in grid:
        key = _lead(entry)
        others = [_lead(k) for k in grid if k != entry]
        with plt.rc_context(FIGURE_STYLE):
            fig, axes = plt.subplots(2, 4, figsize=(8.0, 3.8))
            for ax, (out, title) in zip(axes.flat, panels, strict=False):
                for name in methods:
                    method = method_by_name(name)
                    combos = sorted({tuple(r[o] for o in others) for r in rows if r["method"] == name}, key=str)
                    for ci, combo in enumerate(combos):
                        sel = [r for r in rows if r["method"] == name and tuple(r[o] for o in others) == combo]
                        sel.sort(key=lambda r: r[key])
                        x = [r[key] for r in sel]
                        y = np.array([r[f"{out}_mean"] for r in sel])
                        e = np.array([r[f"{out}_std"] for r in sel])
                        label = name + (
                            ""
                            if not others
                            else " (" + ", ".join(f"{o}={v}" for o, v in zip(others, combo, strict=True)) + ")"
                        )
                        _errorbar(ax, x, y, e, method, ci, label)
                ax.set_title(title)
                ax.set_xlabel(entry)
            axes.flat[0].legend(loc="best", fontsize=5)
            fig.tight_layout()
            written += save_figure(fig, out_dir, f"sweep_{key.replace('.', '_')}")
    return written


def _pareto_mask(points: np.ndarray) -> np.ndarray:
    """Non-dominated rows of (energy, rate, -propulsion), all to be maximized."""
    keep = np.ones(len(points), dtype=bool)
    for i, p in enumerate(points):
        dominated = np.all(points >= p, axis=1) & np.any(points > p, axis=1)
        keep[i] = not dominated.any()
    return keep


def _plot_pareto(rows: list[dict[str, Any]], out_dir: Path) -> list[Path]:
    import matplotlib.pyplot as plt
    from matplotlib.colors import Normalize

    from uavma.reporting.plots import FIGURE_STYLE, save_figure

    ok = [
        r
        for r in rows
        if all(math.isfinite(r[k]) for k in ("harvested_energy_uJ_mean", "sum_rate_mean", "propulsion_energy_kJ_mean"))
    ]
    if not ok:
        return []
    pts = np.array([[r["harvested_energy_uJ_mean"], r["sum_rate_mean"], -r["propulsion_energy_kJ_mean"]] for r in ok])
    front = _pareto_mask(pts)
    # one colour scale for all methods (each scatter would otherwise scale to its own range)
    norm = Normalize(vmin=float(-pts[:, 2].max()), vmax=float(-pts[:, 2].min()))
    with plt.rc_context(FIGURE_STYLE):
        fig, ax = plt.subplots(figsize=(4.2, 3.2))
        sc = None
        for name in dict.fromkeys(r["method"] for r in ok):
            idx = [i for i, r in enumerate(ok) if r["method"] == name]
            method = method_by_name(name)
            sc = ax.scatter(
                pts[idx, 0],
                pts[idx, 1],
                c=-pts[idx, 2],
                cmap="viridis",
                norm=norm,
                marker=method.marker,
                s=28,
                label=name,
            )
        ax.scatter(
            pts[front, 0],
            pts[front, 1],
            s=110,
            facecolors="none",
            edgecolors="red",
            linewidths=0.9,
            label="Pareto-optimal",
        )
        if sc is not None:
            fig.colorbar(sc, ax=ax, label="propulsion energy (kJ)")
        ax.set_xlabel("total harvested energy (µJ)")
        ax.set_ylabel("sum rate (bit/s/Hz)")
        ax.set_title("Grid points; red rings: Pareto-optimal (max energy, max rate, min propulsion)", fontsize=6)
        ax.legend(loc="best")
        return save_figure(fig, out_dir, "pareto")


def _plot_tradeoff(rows: list[dict[str, Any]], grid: dict[str, list[Any]], out_dir: Path) -> list[Path]:
    """With ``scenario.warden_radius`` in the grid: covert sum rate against the radius, one line per
    method and value of the other swept keys (e.g. ``radio.covertness``): the price of not knowing
    where the Warden is."""
    import matplotlib.pyplot as plt

    from uavma.reporting.plots import FIGURE_STYLE, save_figure

    key = "scenario.warden_radius"
    if key not in grid:
        return []
    others = [_lead(k) for k in grid if k != key]
    with plt.rc_context(FIGURE_STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8))
        for ax, (metric, title) in zip(
            axes, (("covert_sum_rate", "covert sum rate (bit/s/Hz)"), ("objective", "episode objective")), strict=False
        ):
            for name in dict.fromkeys(r["method"] for r in rows):
                method = method_by_name(name)
                combos = sorted({tuple(r[o] for o in others) for r in rows if r["method"] == name}, key=str)
                for ci, combo in enumerate(combos):
                    sel = sorted(
                        (r for r in rows if r["method"] == name and tuple(r[o] for o in others) == combo),
                        key=lambda r: r[key],
                    )
                    label = name + (
                        ""
                        if not others
                        else " ("
                        + ", ".join(f"{o.split('.')[-1]}={v}" for o, v in zip(others, combo, strict=True))
                        + ")"
                    )
                    _errorbar(ax, [r[key] for r in sel], [r[f"{metric}_mean"] for r in sel],
                              [r[f"{metric}_std"] for r in sel], method, ci, label)
            ax.set_xlabel("Warden position uncertainty: radius (m)")
            ax.set_ylabel(title)
        axes[0].legend(loc="best", fontsize=5)
        fig.suptitle("Covertness for every Warden position within the radius (worst case)", fontsize=7)
        fig.tight_layout()
        return save_figure(fig, out_dir, "tradeoff_warden_radius")


def sweep(
    out_dir: str | Path,
    grid: dict[str, list[Any]],
    methods: tuple[str, ...] = ("MoE-SAC",),
    seeds: int = 1,
    episodes: int = 200,
    base: Config | None = None,
    jobs: int | None = None,
    backend: str = "local",
    address: str | None = None,
    planner_restarts: int | None = None,
    progress: bool = True,
) -> Path:
    """Run the grid (reusing finished points) and write ``sweep.csv`` and the plots."""
    out = Path(out_dir)
    base = base or Config()
    with folder_lock(out):  # one writer per experiment folder: a second command into it is refused
        spec = {"grid": grid, "methods": list(methods), "seeds": seeds, "episodes": episodes, "base": base.to_dict()}
        if (out / "sweep.json").exists():
            old = json.loads((out / "sweep.json").read_text())
            if {k: old.get(k) for k in ("grid", "episodes")} != {k: spec[k] for k in ("grid", "episodes")} or \
                    not base.same_as_stored(old.get("base")):
                raise ConfigError(
                    f"--out: {out} holds a sweep with another grid, base config or episode budget; use a new --out"
                )
        atomic_write_json(out / "sweep.json", spec)
        n_jobs = jobs or available_cores()
        threads = threads_per_job(n_jobs, backend)
        job_list = sweep_jobs(out, base, grid, methods, seeds, episodes, planner_restarts)
        t0 = time.perf_counter()
        execute(job_list, n_jobs, threads, backend=backend, address=address, progress=progress, desc="sweep")
        spec["wall_s"] = time.perf_counter() - t0
        spec["backend"] = backend
        atomic_write_json(out / "sweep.json", spec)
        rows = summarize_sweep(out)
        write_csv(out / "sweep.csv", rows)
        _plot_sweep(rows, grid, out)
        _plot_pareto(rows, out)
        _plot_tradeoff(rows, grid, out)
        return out


def _errorbar(ax: Any, x: Any, y: Any, err: Any, method: Any, combo: int, label: str) -> None:
    """One method's curve over the swept key, in the method's colour and marker; the line style
    tells the other keys' combinations apart."""
    ax.errorbar(x, y, yerr=err, color=method.color, marker=method.marker, markersize=3, capsize=2,
                linestyle=["-", "--", ":", "-."][combo % 4], label=label)
