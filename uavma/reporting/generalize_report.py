"""The generalization benchmark's tables, targets and report (:mod:`uavma.experiments.generalize`
runs it): per-layout rows summarized per policy, the targets checked, report.md written."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Collection

import numpy as np

from uavma._io import atomic_write_text
from uavma.model.config import Config
from uavma.model.layout import heldout_name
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
        per_slot = [r["decision_slot_ms"] for r in sel if math.isfinite(r.get("decision_slot_ms", math.nan))]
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
                "decision_slot_ms_mean": float(np.mean(per_slot)) if per_slot else math.nan,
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
    ("decision_slot_ms_mean", "online, per slot (ms)", ".3g"),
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


def _targets(summary: list[dict[str, Any]], layouts: int,
             learned_names: tuple[str, ...]) -> list[tuple[str, bool, str]]:
    """The targets of the best of the learned policies ``learned_names`` (the highest mean fraction
    of the Planner's)."""
    by = {r["policy"]: r for r in summary}
    learned = [r for r in summary if r["policy"] in learned_names and math.isfinite(r["fraction_of_planner_mean"])]
    if not learned:
        return []
    best = max(learned, key=lambda r: r["fraction_of_planner_mean"])
    name = best["policy"]
    checks = [
        (f"the best learned policy ({name}) averages ≥ 0.9 × the Planner's objective per layout",
         best["fraction_of_planner_mean"] >= 0.9, f"{best['fraction_of_planner_mean']:.3f}"),
        ("… and ≥ 0.75 × on its worst layout", best["fraction_of_planner_min"] >= 0.75,
         f"{best['fraction_of_planner_min']:.3f}"),
        ("… with 0 covert violations", best["covert_violations_total"] == 0, f"{best['covert_violations_total']:.0f}"),
        (f"… and {layouts}/{layouts} arrivals (per seed)", best["arrivals"] == best["missions"],
         f"{best['arrivals']}/{best['missions']}"),
    ]
    for other in ("Straight line", "FT", "MoE-SAC (preset)"):
        if other in by and other != name:
            checks.append((f"… and beats {other} on average", best["objective_mean"] > by[other]["objective_mean"],
                           f"{best['objective_mean']:.3g} vs {by[other]['objective_mean']:.3g}"))
    if math.isfinite(best.get("decision_slot_ms_mean", math.nan)):
        checks.append(("… deciding a slot (policy and solve) in ≤ 20 ms on one core, online",
                       best["decision_slot_ms_mean"] <= 20.0, f"{best['decision_slot_ms_mean']:.3g} ms"))
    return checks


_IMITATION_COLUMNS = [
    ("seed", "seed", ""),
    ("round", "round (0: BC)", ""),
    ("samples", "states labelled", ""),
    ("flown_objective_mean", "its policy's missions on the training layouts (mean objective)", ".4g"),
    ("loss", "squared error at the end", ".3g"),
    ("round_s", "round (s)", ".3g"),
]


_SLOT_MODEL_COLUMNS = [
    ("seed", "seed", ""),
    ("step", "step", ""),
    ("train_rmse", "RMSE of g, batch", ".3g"),
    ("validation_rmse", "RMSE of g, validation layouts", ".3g"),
    ("seconds", "fit time (s)", ".3g"),
]


def _read_numbers(path: Path, integers: tuple[str, ...]) -> list[dict[str, Any]]:
    """The rows of a CSV of numbers written by the driver (none if it is missing): the ``integers``
    columns as int, the others as float."""
    if not path.exists():
        return []
    import csv

    with path.open() as fh:
        return [{k: (int(float(v)) if k in integers else float(v)) for k, v in r.items()} for r in csv.DictReader(fh)]


def _slot_model_section(out: Path) -> list[str]:
    """The slot model's fit (``slot_model.csv``), checkpoint by checkpoint."""
    rows = _read_numbers(out / "slot_model.csv", ("seed", "step", "layouts", "validation_layouts", "samples"))
    if not rows:
        return []
    r = rows[0]
    return [f"**Learned g + DP**: a network fitted to the slot values g of {r['layouts'] - r['validation_layouts']} "
            f"training layouts ({r['samples']} cells; the last {r['validation_layouts']} layouts held back to "
            f"measure the fit; g's standard deviation {r['g_std']:.3g}), then the dynamic program over its "
            "prediction on each new layout (uavma.imitation.slot_model).", "",
            markdown_table(rows, _SLOT_MODEL_COLUMNS)]


def _imitation_section(out: Path) -> list[str]:
    """The learners from the optimum (``imitation.csv``): the dataset's cost and DAgger's rounds;
    round r's missions are flown by the policy fitted in round r - 1 (round 0: the experts)."""
    rows = _read_numbers(out / "imitation.csv", ("seed", "round", "samples", "layouts"))
    if not rows:
        return []
    return ["## Learning from the optimum", "",
            f"The experts' dataset: {rows[0]['layouts']} random training layouts, each one's slot table on a 5 m "
            f"grid in {rows[0]['table_s_per_layout']:.1f} s (mean, one process). Round 0 flies the experts "
            "(behaviour cloning's data, the BC policy); each later round flies the previous round's policy and "
            "labels its states with the experts (DAgger).", "",
            markdown_table(rows, _IMITATION_COLUMNS), *_slot_model_section(out)]


def _policies_text(budget: Budget, layer: str, random_episodes: int, names: Collection[str]) -> str:
    """The report's paragraph on what each row of ``names`` is and how its decision time is measured."""
    grid = f"a {budget.program_grid:g} m grid" if budget.program_grid else "its own grid"
    steps = budget.slot_model_steps or "the default"
    what = {
        "MoE-SAC": "**MoE-SAC** and **SAC** trained on a new random layout every episode, as the paper trains them",
        "MoE-SAC (preset)": "**MoE-SAC (preset)** trained on the config's own layout only",
        "BC": ("**BC** (behaviour cloning) and **DAgger** learned from the global Planner's value tables of "
               f"{budget.imitation_layouts} random training layouts (uavma.imitation, docs/generalization.md)"),
        "Learned g + DP": ("**Learned g + DP**: the dynamic program over a network's prediction of the slot values "
                           f"of a new layout on {grid}, the network fitted to the slot tables of "
                           f"{budget.imitation_layouts} random training layouts ({steps} gradient steps; its "
                           "planning on a layout's first slot is in its decision time)"),
        "Straight line": ("**Straight line**: the fixed straight line with `solve_slot` in every slot (FT's own "
                          "optimum)"),
        "FT": "**FT** (MoE-SAC on the fixed straight trajectory) on random layouts",
        "Random": f"**Random** (mean of {random_episodes} random missions per layout)",
    }
    parts = [text for name, text in what.items() if name in names]
    return ("Policies: " + "; ".join(parts) + ". Decision time per mission: the "
            "deterministic policy's decisions of one mission, one torch thread, with the solves of its slots "
            "(`solve_slot` under `path`, the beams under `solved`) in one batched call after the decisions (the "
            "observation does not depend on them); online, per slot: one decision and one solve per slot, the "
            "mission's time over its slots; the Planner's and the straight line's: their planning time.")


def write_outputs(out: Path, config: Config, budget: Budget, record: dict[str, Any],
                  rows: list[dict[str, Any]], *, layer: str, random_episodes: int,
                  styles: dict[str, tuple[str, str, str]], learned: tuple[str, ...]) -> None:
    """layouts.csv, summary.{csv,md}, the figures (``styles``: each policy's, ``Policy.style``) and
    report.md of a generalization folder."""
    from uavma.reporting.plots import plot_generalization

    write_csv(out / "layouts.csv", rows)
    summary = summarize(rows)
    write_csv(out / "summary.csv", summary)
    atomic_write_text(out / "summary.md", markdown_table(summary, _SUMMARY_COLUMNS))
    plot_generalization(out, rows, config, budget.layouts, layer=layer, styles=styles)
    checks = _targets(summary, budget.layouts, learned)
    lines = [
        "# Generalization report",
        "",
        f"Mode `--{budget.mode}`: {budget.seeds} seed(s) × {budget.episodes} training episodes per policy under "
        f"the `{layer}` action layer; "
        f"{budget.layouts} held-out layouts (`{heldout_name(config)}`, never drawn in training); on each the global "
        f"Planner (`uavma plan`, a {budget.planner_grid or DEFAULT_GRID:g} m grid; SPEC §12). All SAC variants "
        "with the SPEC §7 defaults.",
        f"Machine: {record.get('machine', '?')}; measured wall time {sessions_wall_time(record)}.",
        "",
        _policies_text(budget, layer, random_episodes, {r["policy"] for r in rows}),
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
        *_imitation_section(out),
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
