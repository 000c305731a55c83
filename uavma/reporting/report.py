"""Tables (``results.csv``/``.md``, ``optimality_gap.csv``/``.md``), figures and ``report.md`` of a reproduction.

The paper's qualitative claims are checked one by one against the measured numbers and marked
*held* or *not held*; nothing here is tuned or filtered.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from uavma._io import atomic_write_text
from uavma.model.config import Config
from uavma.reporting.budget import sessions_wall_time
from uavma.reporting.methods import VARIANT_OPTIMA
from uavma.reporting.plots import plot_all
from uavma.reporting.results import (
    PLANNER_LAYER,
    TABLE_METRICS,
    RunRecord,
    collect_layers,
    layer_groups,
    mean_std,
    summarize,
    summarize_layers,
)
from uavma.reporting.tables import write_csv

__all__ = ["write_outputs", "results_markdown", "check_claims", "Claim", "optimality_gap", "optimality_gap_layers"]


def _fmt(m: float, s: float) -> str:
    if not math.isfinite(m):
        return "–"
    return f"{m:.4g} ± {s:.2g}" if math.isfinite(s) else f"{m:.4g}"


def results_markdown(rows: list[dict[str, Any]]) -> str:
    layered = bool(rows) and "layer" in rows[0]
    head = ["method", *(["layer"] if layered else []), "seeds", *(title for _, _, title, _ in TABLE_METRICS),
            "wall time (s)"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = [r["method"], *([r["layer"]] if layered else []), str(r["seeds"])]
        cells += [_fmt(r[f"{out}_mean"], r[f"{out}_std"]) for _, out, _, _ in TABLE_METRICS]
        cells.append(_fmt(r["wall_s_mean"], r["wall_s_std"]))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def optimality_gap(groups: dict[str, list[RunRecord]], layer: str | None = None) -> list[dict[str, Any]]:
    """Each method's episode reward and objective (reward without shaping, penalties, bonus) against
    the Planner's objective, and against its own variant's optimum (FAP: the FAP Planner's; FT: the
    FT Planner's; where it was run).  With ``layer``, rows get a ``layer`` column and the Planners'
    own rows are left out (see :func:`optimality_gap_layers`)."""
    if "Planner" not in groups:
        return []
    ref, _ = mean_std(r.evaluation.get("objective", math.nan) for r in groups["Planner"])
    optima = {variant: mean_std(r.evaluation.get("objective", math.nan) for r in groups[name])[0]
              for variant, name in VARIANT_OPTIMA.items() if name in groups}
    rows = []
    for name, records in groups.items():
        if layer is not None and records[0].method.algo == "planner":
            continue
        own = optima.get(records[0].method.variant, math.nan)
        m, s = mean_std(r.evaluation.get("objective", math.nan) for r in records)
        rm, rs = mean_std(r.evaluation.get("reward", math.nan) for r in records)
        w, ws = mean_std(r.wall_s for r in records)
        row: dict[str, Any] = {"method": name} if layer is None else {"method": name, "layer": layer}
        row.update(
            {
                "reward_mean": rm,
                "reward_std": rs,
                "objective_mean": m,
                "objective_std": s,
                "fraction_of_planner": m / ref if ref > 0 else math.nan,
                "gap_to_planner": ref - m,
                "fraction_of_own_optimum": m / own if own > 0 else math.nan,
                "compute_s_mean": w,
                "compute_s_std": ws,
            }
        )
        rows.append(row)
    return rows


def optimality_gap_layers(layers: dict[str, dict[str, list[RunRecord]]]) -> list[dict[str, Any]]:
    """One row per layer and method, then the Planner's once (layer ``none``)."""
    planner = layers.get(PLANNER_LAYER, {})
    if "Planner" not in planner:
        return []
    rows = [
        row for layer in layers if layer != PLANNER_LAYER for row in optimality_gap(layer_groups(layers, layer), layer)
    ]
    rows += [{**row, "layer": PLANNER_LAYER} for row in optimality_gap(planner)]
    return [
        {"method": r["method"], "layer": r["layer"], **{k: v for k, v in r.items() if k not in ("method", "layer")}}
        for r in rows
    ]


def _gap_markdown(rows: list[dict[str, Any]]) -> str:
    layered = bool(rows) and "layer" in rows[0]
    lines = [
        "| method |"
        + (" layer |" if layered else "")
        + " episode reward | episode objective | fraction of Planner's | gap to Planner | fraction of own variant's"
        " optimum | compute time (s) |",
        "|---|" + ("---|" if layered else "") + "---|---|---|---|---|---|",
    ]
    for r in rows:
        frac = (
            f"{r['fraction_of_planner']:.3f}"
            if math.isfinite(r["fraction_of_planner"])
            else "n/a (Planner's objective ≤ 0)"
        )
        own = r.get("fraction_of_own_optimum", math.nan)
        layer = f" {r['layer']} |" if layered else ""
        lines.append(
            f"| {r['method']} |{layer} {_fmt(r['reward_mean'], r['reward_std'])} | "
            f"{_fmt(r['objective_mean'], r['objective_std'])} | {frac} | "
            f"{r['gap_to_planner']:.4g} | {f'{own:.3f}' if math.isfinite(own) else '–'} | "
            f"{_fmt(r['compute_s_mean'], r['compute_s_std'])} |"
        )
    return "\n".join(lines) + "\n"


@dataclass
class Claim:
    text: str
    held: bool | None  # None: could not be checked (a method is missing)
    evidence: str

    @property
    def verdict(self) -> str:
        return "held" if self.held else ("not checked" if self.held is None else "**not held**")


def _last_fraction(records: list[RunRecord], key: str, fraction: float = 0.1) -> float:
    values = []
    for r in records:
        col = r.progress.get(key)
        if col is None or not len(col):
            continue
        k = max(1, int(round(len(col) * fraction)))
        values.append(float(np.nanmean(col[-k:])))
    return float(np.mean(values)) if values else math.nan


def check_claims(rows: list[dict[str, Any]], groups: dict[str, list[RunRecord]]) -> list[Claim]:
    by = {r["method"]: r for r in rows}
    drl = [n for n in ("MoE-SAC", "SAC", "TD3", "DDPG") if n in by]
    claims: list[Claim] = []

    def val(name: str, key: str) -> float:
        return by[name][f"{key}_mean"] if name in by else math.nan

    def listing(names: list[str], key: str, digits: str = ".4g") -> str:
        return ", ".join(f"{n} {val(n, key):{digits}}" for n in names)

    def strictly(best_is_high: bool, values: dict[str, float]) -> tuple[bool, str]:
        """MoE-SAC strictly best (a tie is not held); the evidence lists every value."""
        others = [v for n, v in values.items() if n != "MoE-SAC"]
        mine = values["MoE-SAC"]
        ok = all(mine > v for v in others) if best_is_high else all(mine < v for v in others)
        tie = any(mine == v for v in others)
        text = ", ".join(f"{n} {v:.4g}" for n, v in values.items())
        return ok, text + (" (tie)" if tie else "")

    if "MoE-SAC" in by and len(drl) > 1:
        for text, high, values in (
            ("MoE-SAC attains the highest episode reward of the DRL algorithms (final deterministic policy)", True,
             {n: val(n, "reward") for n in drl}),
            ("MoE-SAC attains the highest training reward of the DRL algorithms (mean over the last 10% of "
             "episodes)", True, {n: _last_fraction(groups[n], "reward") for n in drl}),
            ("MoE-SAC has the fewest covert violations of the DRL algorithms (final policy)", False,
             {n: val(n, "covert_violations") for n in drl}),
            ("MoE-SAC has the fewest covert violations during training (mean over the last 10% of episodes)", False,
             {n: _last_fraction(groups[n], "covert_violations") for n in drl}),
        ):
            ok, evidence = strictly(high, values)
            claims.append(Claim(text, ok, evidence))
        arrival_last = _last_fraction(groups["MoE-SAC"], "reached")
        final_arrival = val("MoE-SAC", "arrival")
        claims.append(Claim("MoE-SAC reaches the destination almost always (final policy on every seed, and ≥ 95% of "
                            "the last 10% of training episodes)", bool(final_arrival == 1.0 and arrival_last >= 0.95),
                            f"final policy arrival {final_arrival:.3g}; training arrival ratio (last 10%) "
                            f"{arrival_last:.3g}"))
    for key, what in (("harvested_energy_uJ", "total harvested energy"), ("sum_rate", "sum rate")):
        names = [n for n in ("MoE-SAC", "FAP", "FT") if n in by]
        if {"MoE-SAC", "FAP", "FT"} <= set(names):
            ok = val("MoE-SAC", key) > max(val("FAP", key), val("FT", key))
            claims.append(Claim(f"MoE-SAC beats FT and FAP on {what}", ok, listing(names, key)))
    if "Random" in by and len(by) > 1:
        others = [n for n in by if n != "Random"]
        worst = min(by, key=lambda n: val(n, "reward"))
        claims.append(Claim("Random is the worst method in episode reward", worst == "Random",
                            listing(["Random", *others], "reward")))
    if "Random" in by and "FAP" in by:
        claims.append(Claim("Random achieves a (slightly) higher sum rate than FAP, as the paper observes",
                            val("Random", "sum_rate") > val("FAP", "sum_rate"), listing(["Random", "FAP"], "sum_rate")))
    return claims


#: What each action layer means, for the report.
_LAYER_TEXT = {
    "paper": "the paper's action projection and penalties (SPEC §6)",
    "feasible": "the feasible action layer after the paper's projection: covert, interference and arrival "
    "projections (SPEC §10, docs/action-layer.md)",
    "solved": "the agent chooses the velocity and the antennas (arrival projection of `feasible`); each "
    "slot's precoders are solved, `uavma.solve_beams` (SPEC §11, docs/beams.md)",
    "path": "the agent chooses the velocity (arrival projection of `feasible`); each slot's antennas and "
    "precoders are solved for the UAV's position, `uavma.solve_slot` (SPEC §12, docs/slot.md; FAP: the beams at "
    "the λ/2 ULA; FT has no action and is not run)",
}


def write_outputs(out_dir: str | Path, config: Config, record: dict[str, Any] | None = None) -> dict[str, Path]:
    """Tables, figures and report of the reproduction in ``out_dir`` (redrawn from saved files).

    ``record``: the budget and timings; ``None`` reads them from ``out_dir/reproduce.json``.
    Tables have one row per method and action layer (the Planner once); figures and the paper's
    claims are drawn and checked per layer (``figures/<figure>_<layer>.png``).
    """
    out = Path(out_dir)
    if record is None and (out / "reproduce.json").exists():
        record = json.loads((out / "reproduce.json").read_text())
    layers = collect_layers([out])
    rows = summarize_layers(layers)
    write_csv(out / "results.csv", rows)
    atomic_write_text(out / "results.md", results_markdown(rows))
    gap = optimality_gap_layers(layers)
    if gap:
        write_csv(out / "optimality_gap.csv", gap)
        atomic_write_text(out / "optimality_gap.md", _gap_markdown(gap))
    figures: list[Path] = []
    claims: dict[str, list[Claim]] = {}
    for layer in [name for name in layers if name != PLANNER_LAYER] or [PLANNER_LAYER]:
        groups = layer_groups(layers, layer)
        figures += plot_all(groups, out / "figures", config, tag=layer)
        if layer != PLANNER_LAYER:
            claims[layer] = check_claims(summarize(groups), groups)
    atomic_write_text(out / "report.md", _report(config, record or {}, rows, gap, claims))
    return {"results": out / "results.csv", "report": out / "report.md", **{p.name: p for p in figures}}


def _figure_lines(layer: str) -> list[str]:
    """The report's three figures of one layer, with their captions."""
    title = f" (`{layer}` layer)" if layer != PLANNER_LAYER else ""
    return [f"![approaches](figures/approaches_{layer}.png)", "",
            f"*Total harvested energy and sum rate of MoE-SAC vs FAP vs FT vs Random{title} (paper Fig. "
            "performance comparison).*", "",
            f"![training](figures/training_{layer}.png)", "",
            f"*Training curves{title} (paper Fig. training performance comparison).*", "",
            f"![trajectory](figures/trajectory_{layer}.png)", "",
            f"*Deterministic trajectories{title} (paper Fig. trajectory).*", ""]


def _report(config: Config, record: dict[str, Any], rows: list[dict[str, Any]], gap: list[dict[str, Any]],
            claims: dict[str, list[Claim]]) -> str:
    layers = list(claims) or [PLANNER_LAYER]
    lines = [
        "# Reproduction report",
        "",
        f"Mode `--{record.get('mode', '?')}`: {record.get('seeds', '?')} seed(s), {record.get('episodes', '?')} "
        "training episodes per run "
        f"({record.get('episodes', 0) * config.scenario.slots:,} environment steps), all SAC variants with the "
        "same hyperparameters (SPEC §7 defaults).",
        f"Machine: {record.get('machine', '?')}; {record.get('jobs', '?')} parallel job(s) with "
        f"{record.get('threads_per_job', '?')} torch thread(s) each. "
        f"Measured wall time: {sessions_wall_time(record)}.",
        "Scenario: `config.yaml` in this folder "
        f"({'the paper preset' if config == Config() else 'modified from the paper preset'}).",
        "",
        "Action layers (`action.layer`), each method trained and evaluated under each:",
        "",
        *[f"- `{layer}`: {_LAYER_TEXT.get(layer, layer)}." for layer in claims],
        f"- `{PLANNER_LAYER}`: the global Planner (`uavma plan`, SPEC §12): the mission as a shortest path over "
        "positions, solved by dynamic programming on a position grid with each slot's antennas and beams solved, "
        "then the local gradient method started from its plan; the same for every layer. `Planner (FAP)` and "
        "`Planner (FT)` are the same for the FAP and FT variants (the λ/2 ULA; the straight line): each variant's "
        "own optimum.",
        "",
        "Metrics of the table and the bar chart are those of each run's **final deterministic policy** "
        "(one episode; Random: the mean of 20 random episodes), mean ± std over seeds. Training curves are per "
        "training episode.",
        "",
        "## Results",
        "",
        results_markdown(rows),
    ]
    if gap:
        lines += [
            "## Optimality gap",
            "",
            "Episode objective = the reward without shaping, penalties and arrival bonus "
            "(`uavma.model.metrics.plan_objective`), "
            "the same physical quantity under every layer; the Planner is the global Planner (`uavma plan`). "
            "The fraction of the own variant's optimum reads FAP against `Planner (FAP)` and FT against "
            "`Planner (FT)` (the other methods against the Planner). "
            "Compute time: training (or planning) wall time.",
            "",
            _gap_markdown(gap),
        ]
    lines += ["## The paper's claims, checked", ""]
    for layer, checked in claims.items():
        held = sum(c.held is True for c in checked)
        lines += [f"### Under the `{layer}` layer", "", f"{held} of {len(checked)} held.", "",
                  "| claim | verdict | measured |", "|---|---|---|",
                  *[f"| {c.text} | {c.verdict} | {c.evidence} |" for c in checked], ""]
    lines += ["## Figures", ""]
    for layer in layers:
        lines += _figure_lines(layer)
    return "\n".join(lines)
