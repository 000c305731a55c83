"""The generalization benchmark's tables, targets and report (:mod:`uavma.experiments.generalize`
runs it): per-layout rows summarized per policy, the targets checked, report.md written."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from uavma._io import atomic_write_text
from uavma.model.config import Config
from uavma.model.layout import HELDOUT_NAME
from uavma.planner.dynamic import DEFAULT_GRID
from uavma.reporting.budget import Budget, sessions_wall_time
from uavma.reporting.tables import markdown_table, write_csv

__all__ = ["summarize", "write_outputs"]


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per policy, over layouts (and seeds): mean objective and fraction of the Planner's, total
    violations, arrivals, mean decision time."""
    out = []
    for name in dict.fromkeys(r["policy"] for r in rows):
        sel = [r for r in rows if r["policy"] == name]
        frac = [r["fraction_of_planner"] for r in sel if math.isfinite(r["fraction_of_planner"])]
        decision = [r["decision_ms"] for r in sel if math.isfinite(r["decision_ms"])]
        out.append(
            {
                "policy": name,
                "missions": len(sel),
                "objective_mean": float(np.mean([r["objective"] for r in sel])),
                "fraction_of_planner_mean": float(np.mean(frac)) if frac else math.nan,
                "fraction_of_planner_min": float(np.min(frac)) if frac else math.nan,
                "covert_violations_total": float(np.sum([r["covert_violations"] for r in sel])),
                "arrivals": int(sum(r["reached"] >= 1.0 for r in sel)),
                "covert_sum_rate_mean": float(np.mean([r["covert_sum_rate"] for r in sel])),
                "harvested_energy_uJ_mean": float(np.mean([r["harvested_energy_uJ"] for r in sel])),
                "propulsion_energy_kJ_mean": float(np.mean([r["propulsion_energy_kJ"] for r in sel])),
                "decision_ms_mean": float(np.mean(decision)) if decision else math.nan,
            }
        )
    return out


_SUMMARY_COLUMNS = [
    ("policy", "policy", ""),
    ("missions", "missions", ""),
    ("objective_mean", "objective (mean)", ".3g"),
    ("fraction_of_planner_mean", "fraction of Planner's (mean over layouts)", ".3f"),
    ("fraction_of_planner_min", "(worst layout)", ".3f"),
    ("covert_violations_total", "covert violations (total)", ".0f"),
    ("arrivals", "arrivals", ""),
    ("covert_sum_rate_mean", "covert sum rate", ".4g"),
    ("harvested_energy_uJ_mean", "harvested energy (µJ)", ".3g"),
    ("propulsion_energy_kJ_mean", "propulsion (kJ)", ".3g"),
    ("decision_ms_mean", "decision time per mission (ms)", ".3g"),
]
_LAYOUT_COLUMNS = [
    ("layout", "layout", ""),
    ("policy", "policy", ""),
    ("seed", "seed", ""),
    ("objective", "objective", ".3g"),
    ("planner_objective", "Planner's", ".3g"),
    ("fraction_of_planner", "fraction", ".3f"),
    ("covert_violations", "violations", ".0f"),
    ("reached", "arrived", ".0f"),
    ("decision_ms", "decision (ms)", ".3g"),
]


def _targets(summary: list[dict[str, Any]], layouts: int) -> list[tuple[str, bool, str]]:
    by = {r["policy"]: r for r in summary}
    moe = by.get("MoE-SAC")
    if moe is None:
        return []
    checks = [
        (
            "MoE-SAC (random layouts) averages ≥ 0.9 × the Planner's objective per layout",
            moe["fraction_of_planner_mean"] >= 0.9,
            f"{moe['fraction_of_planner_mean']:.3f}",
        ),
        (
            "… and ≥ 0.7 × on its worst layout",
            moe["fraction_of_planner_min"] >= 0.7,
            f"{moe['fraction_of_planner_min']:.3f}",
        ),
        ("… with 0 covert violations", moe["covert_violations_total"] == 0, f"{moe['covert_violations_total']:.0f}"),
        (
            f"… and {layouts}/{layouts} arrivals (per seed)",
            moe["arrivals"] == moe["missions"],
            f"{moe['arrivals']}/{moe['missions']}",
        ),
    ]
    for other in ("MoE-SAC (preset)", "FT"):
        if other in by:
            checks.append(
                (
                    f"… and beats {other} on average",
                    moe["objective_mean"] > by[other]["objective_mean"],
                    f"{moe['objective_mean']:.3g} vs {by[other]['objective_mean']:.3g}",
                )
            )
    if "Planner" in by:
        speedup = by["Planner"]["decision_ms_mean"] / moe["decision_ms_mean"]
        checks.append(
            (
                "Decision time for a whole mission ≤ 20 ms on one core (beam solves included)",
                moe["decision_ms_mean"] <= 20.0,
                f"{moe['decision_ms_mean']:.3g} ms",
            )
        )
        checks.append(("… ≥ 10⁴ × faster than the Planner", speedup >= 1e4, f"{speedup:.3g} ×"))
    return checks


def write_outputs(out: Path, config: Config, budget: Budget, record: dict[str, Any],
                  rows: list[dict[str, Any]], *, layer: str, random_episodes: int,
                  styles: dict[str, tuple[str, str, str]]) -> None:
    """layouts.csv, summary.{csv,md}, the figures (``styles``: each policy's, ``Policy.style``) and
    report.md of a generalization folder."""
    from uavma.reporting.plots import plot_generalization

    write_csv(out / "layouts.csv", rows)
    summary = summarize(rows)
    write_csv(out / "summary.csv", summary)
    atomic_write_text(out / "summary.md", markdown_table(summary, _SUMMARY_COLUMNS))
    plot_generalization(out, rows, config, budget.layouts, layer=layer, styles=styles)
    checks = _targets(summary, budget.layouts)
    lines = [
        "# Generalization report",
        "",
        f"Mode `--{budget.mode}`: {budget.seeds} seed(s) × {budget.episodes} training episodes per policy under "
        f"the `{layer}` action layer; "
        f"{budget.layouts} held-out layouts (`{HELDOUT_NAME}`, never drawn in training); on each the global "
        f"Planner (`uavma plan`, a {budget.planner_grid or DEFAULT_GRID:g} m grid; SPEC §12). All SAC variants "
        "with the SPEC §7 defaults.",
        f"Machine: {record.get('machine', '?')}; measured wall time {sessions_wall_time(record)}.",
        "",
        "Policies: **MoE-SAC**, **SAC** and **FT** (MoE-SAC on the fixed straight trajectory) trained on a new "
        "random layout every episode; "
        "**MoE-SAC (preset)** trained on the config's own layout only; **Random** (mean of "
        f"{random_episodes} random missions per layout). Decision time: the deterministic policy's 40 decisions "
        "of one mission, one torch thread, with the beams of its 40 slots under `solved` in one batched solve "
        "after the decisions (the observation does not depend on the beams; `decision_per_slot_ms` in each "
        "mission's metrics.json is the same with one solve per slot); the Planner's: its optimization time.",
        "",
        "## Summary",
        "",
        markdown_table(summary, _SUMMARY_COLUMNS),
        "## Targets",
        "",
        "| target | met | measured |",
        "|---|---|---|",
        *[f"| {text} | {'yes' if ok else '**no**'} | {value} |" for text, ok, value in checks],
        "",
        "## Figures",
        "",
        "![objective vs Planner](figures/objective_vs_planner.png)",
        "",
        "*Each policy's objective against the Planner's on every held-out layout (dashed: equal, dotted: 0.8 ×).*",
        "",
        "![trajectories](figures/trajectories.png)",
        "",
        "*Trajectories on four held-out layouts.*",
        "",
        "## Per layout",
        "",
        markdown_table(rows, _LAYOUT_COLUMNS),
    ]
    atomic_write_text(out / "report.md", "\n".join(lines))
