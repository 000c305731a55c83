"""The three figures of SPEC §8, drawn from saved runs (PNG and PDF, sized for a paper).

- ``approaches``: total harvested energy and sum rate of MoE-SAC vs FAP vs FT vs Random (and the
  Planner when present), bars with error bars over seeds (paper Fig. performance comparison).
- ``training``: six panels vs episode (paper Fig. training performance comparison).
- ``trajectory``: the area with every entity and each method's deterministic path.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from uavma._io import atomic_path  # noqa: E402
from uavma.model.config import Config  # noqa: E402
from uavma.reporting.methods import DRL_ALGORITHMS, SYSTEM_BASELINES, method_by_name  # noqa: E402
from uavma.reporting.results import RunRecord, mean_std  # noqa: E402

__all__ = ["plot_all", "plot_approaches", "plot_training", "plot_trajectory", "smooth", "FIGURES"]

FIGURES = ("approaches", "training", "trajectory")

FIGURE_STYLE = {
    "font.size": 8,
    "axes.titlesize": 8,
    "axes.labelsize": 8,
    "legend.fontsize": 7,
    "xtick.labelsize": 7,
    "ytick.labelsize": 7,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.2,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "savefig.bbox": "tight",
    "savefig.dpi": 200,
    "pdf.fonttype": 42,
}


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (NaN-aware) over ``window`` episodes; same length as ``y``."""
    y = np.asarray(y, dtype=float)
    if window <= 1 or y.size == 0:
        return y
    ok = ~np.isnan(y)
    csum = np.concatenate([[0.0], np.cumsum(np.where(ok, y, 0.0))])
    ccount = np.concatenate([[0], np.cumsum(ok)])
    idx = np.arange(1, y.size + 1)
    lo = np.maximum(0, idx - window)
    count = ccount[idx] - ccount[lo]
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, (csum[idx] - csum[lo]) / count, np.nan)


def save_figure(fig: plt.Figure, out_dir: Path, name: str) -> list[Path]:
    paths = []
    for ext in ("png", "pdf"):
        target = out_dir / f"{name}.{ext}"
        with atomic_path(target) as tmp:
            fig.savefig(tmp, format=ext)
        paths.append(target)
    plt.close(fig)
    return paths


def _tagged(name: str, tag: str | None) -> str:
    return f"{name}_{tag}" if tag else name


def _layer_title(tag: str | None) -> str:
    return f" — action layer: {tag}" if tag and tag != "none" else ""


def plot_approaches(groups: dict[str, list[RunRecord]], out_dir: Path, tag: str | None = None) -> list[Path]:
    names = [n for n in (*SYSTEM_BASELINES, "Planner") if n in groups]
    panels = (("harvested_energy_J", 1e6, "total harvested energy (µJ)", "(a) harvested energy"),
              ("sum_rate", 1.0, "sum rate (bit/s/Hz)", "(b) sum achievable rate"))
    with plt.rc_context(FIGURE_STYLE):
        fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.5))
        for ax, (key, scale, label, title) in zip(axes, panels, strict=False):
            stats = [mean_std(float(r.evaluation[key]) * scale for r in groups[n] if key in r.evaluation)
                     for n in names]
            means = [m for m, _ in stats]
            stds = [s for _, s in stats]
            colors = [method_by_name(n).color for n in names]
            bars = ax.bar(names, means, yerr=stds, color=colors, capsize=3, edgecolor="black", linewidth=0.5,
                          error_kw={"linewidth": 0.8})
            for bar, m in zip(bars, means, strict=True):
                if math.isfinite(m):
                    ax.annotate(f"{m:.3g}", (bar.get_x() + bar.get_width() / 2, bar.get_height()), ha="center",
                                va="bottom", fontsize=6, xytext=(0, 2), textcoords="offset points")
            ax.set_ylabel(label)
            ax.set_title(title)
            ax.grid(axis="x", visible=False)
        seeds = max((len(groups[n]) for n in names), default=0)
        fig.suptitle(f"Final deterministic policies; bars: mean, error bars: std over {seeds} "
                     f"seed(s){_layer_title(tag)}", fontsize=7, y=1.02)
        return save_figure(fig, out_dir, _tagged("approaches", tag))


_TRAINING_PANELS = (
    ("reward", 1.0, "episode reward", "(a) episode reward"),
    ("harvested_energy_J", 1e6, "harvested energy (µJ)", "(b) total harvested energy"),
    ("sum_rate", 1.0, "sum rate (bit/s/Hz)", "(c) sum achievable rate"),
    ("propulsion_energy_J", 1e-3, "propulsion energy (kJ)", "(d) propulsion energy"),
    ("covert_violations", 1.0, "violations per episode", "(e) covert constraint violations"),
    ("arrival_ratio", 1.0, "ratio of arrivals", "(f) arrival ratio during training"),
)


def _curve(record: RunRecord, key: str) -> np.ndarray:
    p = record.progress
    if key == "arrival_ratio":
        reached = np.nan_to_num(p.get("reached", np.array([])))
        return np.cumsum(reached) / np.arange(1, reached.size + 1) if reached.size else reached
    return p.get(key, np.array([]))


def plot_training(groups: dict[str, list[RunRecord]], out_dir: Path, window: int | None = None,
                  tag: str | None = None) -> list[Path]:
    names = [n for n in DRL_ALGORITHMS if n in groups and any(r.progress for r in groups[n])]
    lengths = [len(_curve(r, "reward")) for n in names for r in groups[n]]
    episodes = min(lengths) if lengths else 0
    if window is None:
        window = max(1, episodes // 40)
    with plt.rc_context(FIGURE_STYLE):
        fig, axes = plt.subplots(2, 3, figsize=(7.2, 4.2), sharex=True)
        for ax, (key, scale, label, title) in zip(axes.flat, _TRAINING_PANELS, strict=False):
            for name in names:
                method = method_by_name(name)
                curves = np.array([(smooth(_curve(r, key)[:episodes], window if key != "arrival_ratio" else 1)) * scale
                                   for r in groups[name]])
                if curves.size == 0:
                    continue
                x = np.arange(1, episodes + 1)
                mean = np.nanmean(curves, axis=0)
                ax.plot(x, mean, color=method.color, label=name)
                if len(curves) > 1:
                    lo, hi = np.nanmin(curves, axis=0), np.nanmax(curves, axis=0)
                    ax.fill_between(x, lo, hi, color=method.color, alpha=0.2, linewidth=0)
            ax.set_title(title)
            ax.set_ylabel(label)
        for ax in axes[1]:
            ax.set_xlabel("episode")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        seeds = max((len(groups[n]) for n in names), default=0)
        fig.legend(handles, labels, loc="upper center", ncol=len(labels), frameon=False, bbox_to_anchor=(0.5, 1.04))
        fig.text(0.5, -0.01,
                 f"lines: mean over {seeds} seed(s), moving average over {window} episode(s); bands: min–max over "
                 f"seeds{_layer_title(tag)}", ha="center", fontsize=6)
        fig.tight_layout()
        return save_figure(fig, out_dir, _tagged("training", tag))


def plot_trajectory(groups: dict[str, list[RunRecord]], out_dir: Path, config: Config,
                    tag: str | None = None) -> list[Path]:
    s = config.scenario
    with plt.rc_context(FIGURE_STYLE):
        fig, ax = plt.subplots(figsize=(3.6, 3.6))
        x0, x1, y0, y1 = s.area
        ax.set_xlim(x0 - 0.03 * (x1 - x0), x1 + 0.03 * (x1 - x0))
        ax.set_ylim(y0 - 0.03 * (y1 - y0), y1 + 0.03 * (y1 - y0))
        ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, linewidth=0.6, linestyle="--", color="grey"))
        nodes = np.asarray(s.iot_nodes)
        ax.scatter(nodes[:, 0], nodes[:, 1], marker="^", s=28, color="#009E73", edgecolor="black", linewidth=0.4,
                   zorder=5, label="IoT nodes")
        ax.scatter(*s.covert_user, marker="*", s=70, color="#0072B2", edgecolor="black", linewidth=0.4, zorder=5,
                   label="covert user")
        ax.scatter(*s.warden, marker="X", s=50, color="#D00000", edgecolor="black", linewidth=0.4, zorder=5,
                   label="Warden")
        ax.scatter(*s.start, marker="o", s=30, color="white", edgecolor="black", zorder=5, label="start")
        ax.scatter(*s.destination, marker="s", s=30, color="black", zorder=5, label="destination")
        ax.add_patch(plt.Circle(s.destination, s.arrival_radius, fill=False, linewidth=0.5, color="black"))
        for name, records in groups.items():
            rec = min(records, key=lambda r: r.seed)
            if rec.trajectory is None:
                continue
            method = method_by_name(name)
            xy = rec.trajectory[:, :2]
            style: dict[str, Any] = {"color": method.color, "linewidth": 0.7 if name == "Random" else 1.1,
                                     "alpha": 0.6 if name == "Random" else 0.95}
            ax.plot(xy[:, 0], xy[:, 1], label=f"{name} (seed {rec.seed})", **style)
            idx = np.arange(len(xy) // 16, len(xy) - 1, max(1, len(xy) // 8))  # a few arrows along the path
            d = xy[idx + 1] - xy[idx]
            ax.quiver(xy[idx, 0], xy[idx, 1], d[:, 0], d[:, 1], color=method.color, angles="xy", scale_units="xy",
                      scale=1, width=0.006, headwidth=4, headlength=5, alpha=style["alpha"], zorder=4)
        ax.set_aspect("equal")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False)
        ax.set_title(f"UAV trajectories at {s.altitude:g} m altitude{_layer_title(tag)}")
        return save_figure(fig, out_dir, _tagged("trajectory", tag))


def plot_all(groups: dict[str, list[RunRecord]], out_dir: str | Path, config: Config,
             tag: str | None = None) -> list[Path]:
    """Draw every figure into ``out_dir`` (named ``<figure>_<tag>`` when ``tag``, e.g. the action
    layer, is given); returns the written files."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return [*plot_approaches(groups, out, tag), *plot_training(groups, out, tag=tag),
            *plot_trajectory(groups, out, config, tag)]


#: Colours of the generalization policies (the methods' own where they are one).


def _draw_layout(ax: Any, config: Config, layout: Any) -> None:
    """Area, IoT nodes, covert user, Warden (with its uncertainty disc), start and destination."""
    s = config.scenario
    x0, x1, y0, y1 = s.area
    ax.add_patch(plt.Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, linewidth=0.6, linestyle="--", color="grey"))
    nodes = np.asarray(layout.iot_nodes)
    ax.scatter(nodes[:, 0], nodes[:, 1], marker="^", s=22, color="#009E73", edgecolor="black", linewidth=0.4, zorder=5,
               label="IoT nodes")
    ax.scatter(*layout.covert_user, marker="*", s=60, color="#0072B2", edgecolor="black", linewidth=0.4, zorder=5,
               label="covert user")
    ax.scatter(*layout.warden, marker="X", s=40, color="#D00000", edgecolor="black", linewidth=0.4, zorder=5,
               label="Warden")
    radius = s.warden_radius if getattr(layout, "warden_radius", None) is None else layout.warden_radius
    if radius > 0:
        ax.add_patch(plt.Circle(layout.warden, radius, fill=True, alpha=0.15, color="#D00000", linewidth=0))
    ax.scatter(*s.start, marker="o", s=24, color="white", edgecolor="black", zorder=5, label="start")
    ax.scatter(*s.destination, marker="s", s=24, color="black", zorder=5, label="destination")
    ax.add_patch(plt.Circle(s.destination, s.arrival_radius, fill=False, linewidth=0.5, color="black"))
    ax.set_xlim(x0 - 0.03 * (x1 - x0), x1 + 0.03 * (x1 - x0))
    ax.set_ylim(y0 - 0.03 * (y1 - y0), y1 + 0.03 * (y1 - y0))
    ax.set_aspect("equal")


def plot_generalization(out_dir: Path, rows: list[dict[str, Any]], config: Config, layouts: int, *, layer: str,
                        styles: dict[str, tuple[str, str, str]]) -> list[Path]:
    """``objective_vs_planner`` (each policy's objective against the Planner's, per held-out layout)
    and ``trajectories`` (four held-out layouts with every policy's path) into ``out_dir/figures``;
    ``styles``: each policy's colour, marker and line style (``Policy.style``)."""
    from uavma.model.layout import heldout_layouts
    from uavma.reporting.folders import GeneralizationFolder

    planner = method_by_name("Planner")
    styles = styles | {"Planner": (planner.color, planner.marker, "-")}
    figures = Path(out_dir) / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    written = []
    with plt.rc_context(FIGURE_STYLE):
        fig, ax = plt.subplots(figsize=(3.8, 3.4))
        ref = [r["planner_objective"] for r in rows]
        lo, hi = min(ref + [r["objective"] for r in rows]), max(ref)
        line = np.linspace(min(0.0, lo), hi, 2)
        ax.plot(line, line, "--", color="black", linewidth=0.7, label="= Planner")
        ax.plot(line, 0.8 * line, ":", color="black", linewidth=0.7, label="0.8 × Planner")
        for name in dict.fromkeys(r["policy"] for r in rows):
            if name == "Planner":
                continue
            color, marker, _ = styles.get(name, ("#333333", ".", "-"))
            sel = [r for r in rows if r["policy"] == name]
            ax.scatter([r["planner_objective"] for r in sel], [r["objective"] for r in sel], color=color, marker=marker,
                       s=16, label=name, alpha=0.85)
        ax.set_xlabel("Planner's objective on the layout")
        ax.set_ylabel("policy's objective")
        ax.set_title(f"{layouts} held-out layouts ({layer} layer)")
        ax.legend(loc="best", fontsize=6)
        written += save_figure(fig, figures, "objective_vs_planner")

        shown = heldout_layouts(config.with_overrides({"scenario.randomize_layout": True}), layouts)[:4]
        fig, axes = plt.subplots(2, 2, figsize=(6.4, 6.0))
        for i, (ax, layout) in enumerate(zip(axes.flat, shown, strict=False)):
            _draw_layout(ax, config, layout)
            for name, (color, _, linestyle) in styles.items():
                path = GeneralizationFolder(out_dir).mission_dir(name, 0, i) / "trajectory.csv"
                if not path.exists():
                    continue
                xy = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)[:, 1:3]
                ax.plot(xy[:, 0], xy[:, 1], color=color, linestyle=linestyle,
                        linewidth=1.0 if name != "Random" else 0.6, alpha=0.9, label=name)
            ax.set_title(f"held-out layout {i}")
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=6, frameon=False, fontsize=6, bbox_to_anchor=(0.5, -0.02))
        fig.tight_layout(rect=(0, 0.04, 1, 1))
        written += save_figure(fig, figures, "trajectories")
    return written
