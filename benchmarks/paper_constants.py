"""The paper layer's open reward constants: the report of their sweep (docs/paper-constants.md).

Usage::

    python benchmarks/paper_constants.py SWEEP_DIR... --default docs/results/full --out docs/results/paper-constants

Each ``SWEEP_DIR`` is a ``uavma sweep`` folder under ``action.layer: paper`` (one axis each; a point
that two folders hold, with the same full config, is one point, its runs merged by method and seed); the
default point (the SPEC's constants) is read from a reproduction's ``runs/paper`` and its Planner.
For every point and method: the arrival ratio of the final policy and of the last 10 % of training
episodes, the covert violations (final policy and last 10 %), the objective and its fraction of the
global Planner at the same objective weights (the Planner's objective does not depend on the
penalties, the shaping or the bonus; a point that changes the weights has its own Planner run), and
which of the paper's claims that these methods can check hold (``reporting.report.check_claims``,
the reproduction's own checks).  Writes ``points.csv``, ``claims.md``, ``training_<axis>.png``
and each point's config (``configs/<axis>_<point>.yaml``) into ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from uavma.model.config import Config
from uavma.reporting.methods import method_by_name
from uavma.reporting.report import _last_fraction, check_claims
from uavma.reporting.results import RunRecord, load_run, mean_std, summarize
from uavma.reporting.tables import write_csv

DRL = ("MoE-SAC", "SAC", "TD3", "DDPG")


def _point_groups(folder: Path, names: tuple[str, ...]) -> dict[str, list[RunRecord]]:
    groups = {}
    for name in names:
        m = method_by_name(name)
        runs = [load_run(d, m, int(d.name[4:])) for d in sorted((folder / m.slug).glob("seed*"))]
        runs = [r for r in runs if r.evaluation]
        if runs:
            groups[name] = runs
    return groups


def _row(axis: str, label: str, name: str, runs: list[RunRecord], planner: float) -> dict[str, Any]:
    def final(key: str) -> tuple[float, float]:
        return mean_std(float(r.evaluation[key]) for r in runs)

    objective = final("objective")
    return {
        "axis": axis, "point": label, "method": name,
        "seeds": len(runs),
        "arrival_final": final("reached")[0],
        "arrival_last10": _last_fraction(runs, "reached"),
        "violations_final": final("covert_violations")[0],
        "violations_last10": _last_fraction(runs, "covert_violations"),
        "reward_final": final("reward")[0], "reward_last10": _last_fraction(runs, "reward"),
        "objective_mean": objective[0], "objective_std": objective[1],
        "planner_objective": planner,
        "fraction_of_planner": objective[0] / planner if planner > 0 else math.nan,
    }


def _points(sweep_dir: Path) -> list[tuple[str, dict[str, Any], Path]]:
    out = []
    for point_dir in sorted((sweep_dir / "points").iterdir()):
        values = json.loads((point_dir / "point.json").read_text())
        label = ", ".join(f"{k.split('.')[-1]}={v}" for k, v in values.items())
        out.append((label, values, point_dir))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("sweeps", nargs="+", type=Path)
    parser.add_argument("--default", type=Path, required=True, help="a reproduction folder (runs/paper, runs/planner)")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "configs").mkdir(exist_ok=True)
    default_planner = float(load_run(args.default / "runs" / "planner" / "seed0").evaluation["objective"])
    rows: list[dict[str, Any]] = []
    claims_md = ["# The paper's claims at each point (final policy; training: last 10 % of episodes)", ""]
    curves: dict[str, dict[str, dict[str, list[RunRecord]]]] = {}

    def add(axis: str, label: str, values: dict[str, Any], groups: dict[str, list[RunRecord]], planner: float,
            config: Config) -> None:
        slug = label.replace(", ", "_").replace("=", "-").replace(" ", "-")
        config.save(args.out / "configs" / f"{axis}_{slug}.yaml")
        for name, runs in groups.items():
            rows.append(_row(axis, label, name, runs, planner))
        curves.setdefault(axis, {})[label] = groups
        claims = check_claims(summarize(groups), groups)
        seeds = ", ".join(f"{n} {len(r)}" for n, r in groups.items())
        claims_md.extend([f"## {axis}: {label} (seeds: {seeds})", ""])
        if claims:
            claims_md.extend(["| claim | verdict | measured |", "|---|---|---|",
                              *[f"| {c.text} | {c.verdict} | {c.evidence} |" for c in claims], ""])
        else:
            claims_md.extend(["Not checkable yet: the claims compare MoE-SAC with the other methods, and only "
                              f"{seeds} has finished here.", ""])

    default_config = Config.from_file(args.default / "config.yaml").with_overrides({"action.layer": "paper"})
    add("default", "SPEC constants", {}, _point_groups(args.default / "runs" / "paper", DRL), default_planner,
        default_config)
    # a point swept in two folders (e.g. more seeds and methods at the point that matters, in a folder
    # of its own) is one point: its runs merged by method and seed, under the first folder's axis
    merged: dict[str, dict[str, Any]] = {}
    for sweep_dir in args.sweeps:
        spec = json.loads((sweep_dir / "sweep.json").read_text())
        base = Config.from_dict(spec["base"])
        for label, values, point_dir in _points(sweep_dir):
            config = base.with_overrides(values)
            key = json.dumps(config.to_dict(), sort_keys=True)
            entry = merged.setdefault(key, {"axis": sweep_dir.name, "label": label, "values": values,
                                            "config": config, "runs": {}, "planner": None})
            for name, runs in _point_groups(point_dir, DRL).items():
                for r in runs:
                    entry["runs"].setdefault(name, {}).setdefault(r.seed, r)
            planner_dir = point_dir / method_by_name("Planner").slug / "seed0"
            if (planner_dir / "plan.npz").exists():
                entry["planner"] = float(load_run(planner_dir).evaluation["objective"])
    for e in merged.values():
        groups = {name: [by_seed[k] for k in sorted(by_seed)] for name, by_seed in e["runs"].items()}
        if groups:
            planner = default_planner if e["planner"] is None else e["planner"]
            add(e["axis"], e["label"], e["values"], groups, planner, e["config"])
    write_csv(args.out / "points.csv", rows)
    (args.out / "points.md").write_text(_table(rows), encoding="utf-8")
    (args.out / "claims.md").write_text("\n".join(claims_md), encoding="utf-8")
    _plot(curves, args.out)
    for r in rows:
        print(f"{r['axis']:9s} {r['point']:38s} {r['method']:8s} seeds {r['seeds']} arrival {r['arrival_final']:.2f}"
              f" / {r['arrival_last10']:.2f}  violations {r['violations_final']:5.1f} / {r['violations_last10']:5.1f}"
              f"  objective {r['objective_mean']:7.2f} ({r['fraction_of_planner']:.3f} x Planner)")


def _table(rows: list[dict[str, Any]]) -> str:
    lines = ["| axis | point | method | seeds | arrival: final / last 10 % | covert violations: final / last 10 % | "
             "objective (Planner) |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['axis']} | {r['point']} | {r['method']} | {r['seeds']} | {r['arrival_final']:.2f} / "
                     f"{r['arrival_last10']:.2f} | {r['violations_final']:.1f} / {r['violations_last10']:.1f} | "
                     f"{r['objective_mean']:.2f} ± {r['objective_std']:.2f} ({r['planner_objective']:.2f}) |")
    return "\n".join(lines) + "\n"


def _smooth(y: np.ndarray, k: int = 50) -> np.ndarray:
    return np.convolve(y, np.ones(k) / k, mode="valid") if len(y) >= k else y


def _plot(curves: dict[str, dict[str, dict[str, list[RunRecord]]]], out: Path) -> None:
    """Per axis: the training arrival ratio and reward (50-episode mean, mean over seeds), a panel each;
    the default point in the first colour.  Rewards of points with other constants are on other scales."""
    import matplotlib.pyplot as plt

    from uavma.reporting.plots import FIGURE_STYLE, save_figure

    default = curves.get("default", {})
    for axis, points in curves.items():
        if axis == "default":
            continue
        with plt.rc_context(FIGURE_STYLE):
            fig, axes = plt.subplots(1, 2, figsize=(7.0, 2.8))
            shown = {n for groups in points.values() for n in groups}  # the default's other methods: not swept
            for ci, (label, groups) in enumerate({**default, **points}.items()):
                for name, runs in ((n, r) for n, r in groups.items() if n in shown):
                    m = method_by_name(name)
                    for ax, key in zip(axes, ("reached", "reward"), strict=True):
                        cols = [r.progress[key] for r in runs if key in r.progress]
                        n = min(len(c) for c in cols)
                        y = _smooth(np.mean([c[:n] for c in cols], axis=0))
                        ax.plot(np.arange(len(y)) + 50, y, color=f"C{ci}", ls="-" if name == "MoE-SAC" else "--",
                                lw=0.9, label=f"{name}, {label}", marker=None if name in ("MoE-SAC", "SAC")
                                else m.marker, markevery=100)
            axes[0].set_ylabel("arrival ratio (50 episodes)")
            axes[1].set_ylabel("episode reward (50 episodes)")
            for ax in axes:
                ax.set_xlabel("episode")
            axes[0].legend(loc="best", fontsize=5)
            fig.suptitle(f"action.layer: paper, training under {axis}", fontsize=7)
            fig.tight_layout()
            for path in save_figure(fig, out, f"training_{axis}"):
                if path.suffix == ".pdf":  # the docs show the PNG
                    path.unlink()


if __name__ == "__main__":
    main()
