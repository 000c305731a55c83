"""Seeing a mission: ground maps of the beams, a static figure of chosen slots and an animation.

The maps are the received power ``|h(p)^H w|^2`` of the energy and the covert beam at every point
``p`` of a ground grid, computed with the physics' own channel model (a probe
:class:`~uavma.model.physics.SystemModel` whose entities are the grid points), so the nulls that keep
the covert signal from the Warden and the energy signal from the covert user show as dark spots.

A *mission folder* is anything holding ``plan.npz`` (the arguments of ``evaluate_plan``) and a
config: a planner output (``uavma plan --out``), a run's ``eval/`` (with the run's
``config.yaml`` one level up), an evaluation of ``uavma generalize`` (with its layout in
``metrics.json``), or a training run folder (its ``eval/`` is used).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from uavma.errors import ConfigError
from uavma.model.config import Config

__all__ = ["Mission", "load_mission", "beam_maps", "plot_beam_map", "animate"]

#: Ground grid of the maps (points per side).
GRID = 72


class Mission(NamedTuple):
    config: Config  # with the mission's own layout
    velocity: np.ndarray
    w_c: np.ndarray
    w_e: np.ndarray
    antenna_x: np.ndarray
    name: str


def load_mission(path: str | Path) -> Mission:
    """The plan and scenario of a mission folder (see the module docstring)."""
    from uavma.model.layout import Layout, with_layout

    folder = Path(path)
    if (folder / "eval" / "plan.npz").exists() and not (folder / "plan.npz").exists():
        folder = folder / "eval"
    if not (folder / "plan.npz").exists():
        raise ConfigError(f"{str(path)!r}: no plan.npz (give a planner folder, a run folder with eval/, or an "
                          "evaluation folder)")
    config_file = next((p / "config.yaml" for p in (folder, folder.parent, *folder.parents)
                        if (p / "config.yaml").exists()), None)
    config = Config.from_file(config_file) if config_file is not None else Config()
    metrics = json.loads((folder / "metrics.json").read_text()) if (folder / "metrics.json").exists() else {}
    if "layout_positions" in metrics:
        shape = {"iot_nodes": lambda v: tuple(map(tuple, v)), "warden_radius": float}
        positions = metrics["layout_positions"]
        config = with_layout(config, Layout(**{k: shape.get(k, tuple)(v) for k, v in positions.items()}))
    with np.load(folder / "plan.npz") as data:
        arrays = {k: np.array(data[k]) for k in ("velocity", "w_c", "w_e", "antenna_x")}
    name = metrics.get("policy") or metrics.get("method") or folder.name
    return Mission(config=config, name=str(name), **arrays)


def _ground(config: Config, points: int = GRID) -> tuple[np.ndarray, np.ndarray, Any]:
    from uavma.model.physics import SystemModel

    x0, x1, y0, y1 = config.scenario.area
    xs, ys = np.linspace(x0, x1, points), np.linspace(y0, y1, points)
    gx, gy = np.meshgrid(xs, ys)
    system = SystemModel.from_config(config)
    exponent = float(config.radio.pathloss_exponent.iot)
    probe = dataclasses.replace(system, entity_xy=np.column_stack([gx.ravel(), gy.ravel()]),
                                exponent=np.full(gx.size, exponent))
    return xs, ys, probe


def beam_maps(mission: Mission, t: int, probe: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """Received power (W) of the energy and the covert beam of slot ``t`` on the ground grid (GRID, GRID)."""
    from uavma.model.physics import beam_gains, geometry, steering_phase

    if probe is None:
        _, _, probe = _ground(mission.config)
    xy = mission.config.scenario.start + np.vstack([np.zeros((1, 2)),
                                                    np.cumsum(mission.velocity * mission.config.scenario.slot_duration,
                                                              axis=0)])
    gain, cosine = geometry(probe, xy[t], xp=np)
    g_c, g_e = beam_gains(gain, steering_phase(mission.antenna_x[t], cosine, probe.wavelength), mission.w_c[t],
                          mission.w_e[t], xp=np)
    n = int(round(np.sqrt(g_e.size)))
    return g_e.reshape(n, n), g_c.reshape(n, n)


def _readouts(mission: Mission) -> Any:
    import uavma

    return uavma.evaluate_plan(mission.config, mission.velocity, mission.w_c, mission.w_e, mission.antenna_x)


def _entities(ax: Any, config: Config) -> None:
    s = config.scenario
    nodes = np.asarray(s.iot_nodes)
    ax.scatter(nodes[:, 0], nodes[:, 1], marker="^", s=20, color="#00C080", edgecolor="white", linewidth=0.5, zorder=5)
    ax.scatter(*s.covert_user, marker="*", s=60, color="#40A0FF", edgecolor="white", linewidth=0.5, zorder=5)
    ax.scatter(*s.warden, marker="X", s=40, color="#FF3030", edgecolor="white", linewidth=0.5, zorder=5)
    if s.warden_radius > 0:
        import matplotlib.pyplot as plt

        ax.add_patch(plt.Circle(s.warden, s.warden_radius, fill=False, color="#FF3030", linewidth=0.6, linestyle="--"))
    ax.scatter(*s.destination, marker="s", s=20, color="white", zorder=5)


def _frame(fig: Any, axes: Any, mission: Mission, metrics: Any, t: int, xs: np.ndarray, ys: np.ndarray,
           probe: Any) -> None:
    energy, covert = beam_maps(mission, t, probe)
    path = metrics.position[:, :2]
    extent = (xs[0], xs[-1], ys[0], ys[-1])
    for ax, power, title in ((axes[0], energy, "energy beam w_e"), (axes[1], covert, "covert beam w_c")):
        ax.clear()
        db = 10 * np.log10(np.maximum(power, 1e-30)) + 30  # dBm
        top = float(db.max())
        ax.imshow(db, origin="lower", extent=extent, cmap="magma", vmin=top - 60, vmax=top, aspect="equal")
        ax.plot(path[: t + 1, 0], path[: t + 1, 1], color="white", linewidth=1.0)
        ax.plot(path[t:, 0], path[t:, 1], color="white", linewidth=0.5, linestyle=":")
        ax.scatter(*path[t], marker="o", s=30, color="yellow", edgecolor="black", zorder=6)
        _entities(ax, mission.config)
        ax.set_title(f"{title}: received power, dBm (top 60 dB)", fontsize=7)
        ax.set_xticks([])
        ax.set_yticks([])
    ax = axes[2]
    ax.clear()
    length = mission.config.radio.array_length
    ax.scatter(mission.antenna_x[t], np.zeros(mission.antenna_x.shape[1]), s=30, color="black", zorder=3)
    ax.plot([0, length], [0, 0], color="grey", linewidth=0.8)
    ax.set_xlim(-0.05 * length, 1.05 * length)
    ax.set_ylim(-1.0, 1.0)
    ax.set_yticks([])
    ax.set_xlabel("antenna positions (m)", fontsize=7)
    v = metrics.position[t + 1, :2] - metrics.position[t, :2]
    text = (f"{mission.name}\nslot {t + 1}/{len(mission.velocity)}\n"
            f"covert rate {metrics.covert_rate[t]:.2f} bit/s/Hz\n"
            f"detection error ξ* {metrics.detection_error[t]:.4f} "
            f"({'covert' if metrics.covert_ok[t] else 'NOT covert'})\n"
            f"harvested {1e9 * metrics.harvested_energy[t].sum():.2f} nJ\n"
            f"speed {np.hypot(*v) / mission.config.scenario.slot_duration:.1f} m/s, propulsion "
            f"{metrics.propulsion_energy[t]:.0f} J\n"
            f"|w_c|² {np.sum(np.abs(mission.w_c[t]) ** 2):.3f} W, |w_e|² {np.sum(np.abs(mission.w_e[t]) ** 2):.3f} W")
    ax.text(0.0, 0.95, text, transform=ax.transAxes, va="top", fontsize=6.5, family="monospace")
    ax.set_title("array and readouts", fontsize=7)


def plot_beam_map(path: str | Path, slots: list[int], out_dir: str | Path) -> list[Path]:
    """A static figure of the beam maps at ``slots`` (0-based) of one mission: ``beam_map.{png,pdf}``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from uavma.reporting.plots import FIGURE_STYLE, save_figure

    mission = load_mission(path)
    metrics = _readouts(mission)
    bad = [t for t in slots if not 0 <= t < len(mission.velocity)]
    if bad:
        raise ConfigError(f"--beam-map-slots: slots must be in [0, {len(mission.velocity) - 1}], got {bad}")
    xs, ys, probe = _ground(mission.config)
    with plt.rc_context(FIGURE_STYLE):
        fig, axes = plt.subplots(len(slots), 3, figsize=(8.0, 2.7 * len(slots)), squeeze=False,
                                 gridspec_kw={"width_ratios": [1, 1, 0.9]})
        for row, t in zip(axes, slots, strict=False):
            _frame(fig, row, mission, metrics, t, xs, ys, probe)
        fig.tight_layout()
        return save_figure(fig, Path(out_dir), "beam_map")


def animate(path: str | Path, out_file: str | Path, fps: int = 4, progress: bool = True) -> Path:
    """A GIF of the mission, slot by slot (matplotlib's Pillow writer), written atomically."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter
    from tqdm.auto import tqdm

    from uavma._io import atomic_path

    mission = load_mission(path)
    metrics = _readouts(mission)
    xs, ys, probe = _ground(mission.config)
    frames = len(mission.velocity)
    fig, axes = plt.subplots(1, 3, figsize=(9.0, 3.2), gridspec_kw={"width_ratios": [1, 1, 0.9]})
    bar = tqdm(total=frames, desc="animate", unit="frame", disable=not progress)

    def draw(t: int) -> list:
        _frame(fig, axes, mission, metrics, t, xs, ys, probe)
        bar.update(1)
        return []

    fig.tight_layout()
    movie = FuncAnimation(fig, draw, frames=frames, blit=False)
    target = Path(out_file)
    try:
        with atomic_path(target, suffix=".gif") as tmp:
            movie.save(tmp, writer=PillowWriter(fps=fps), dpi=90)
    finally:
        bar.close()
        plt.close(fig)
    return target
