"""Learned g + DP's settings against the global Planner on the held-out layouts: the program's grid
(for a fitted model) and the number of training layouts (a model fitted on the first K layouts of
a dataset, with the default settings otherwise) (docs/generalization.md).

Usage::

    python benchmarks/slot_model.py GEN_DIR [--grids 10,5,2.5] [--layouts 25,50,100] --out DIR

``GEN_DIR`` is a ``uavma generalize`` folder under ``path`` with its experts' dataset
(``expert_data/``), its fitted model (``runs/learned_g_dp/seed0``) and its Planner missions (or,
with ``--planner-csv``, a committed ``layouts.csv`` for the Planner's objectives). The fits for
``--layouts`` go to ``DIR/layouts<K>/`` (reused when run again); the dataset's first K layouts are
read, not recomputed (``expert_data`` keeps the record of the whole set). One torch thread; the table
goes to ``DIR/slot_model_settings.csv`` and stdout.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from uavma.env import CovertWPTEnv
from uavma.env.rollout import run_episode
from uavma.imitation import SlotModel, expert_data, fit_slot_model, load_slot_policy
from uavma.model.config import Config
from uavma.model.layout import heldout_layouts


def planner_objectives(gen: Path, planner_csv: Path | None, count: int) -> list[float]:
    if planner_csv is not None:
        with planner_csv.open() as fh:
            rows = [r for r in csv.DictReader(fh) if r["policy"] == "Planner"]
        return [float(r["objective"]) for r in sorted(rows, key=lambda r: int(r["layout"]))][:count]
    return [json.loads((gen / "planner" / f"layout{i:02d}" / "metrics.json").read_text())["objective"]
            for i in range(count)]


def score(policy, config: Config, planner: list[float]) -> dict[str, float]:
    """Mean and worst fraction of the Planner over the held-out layouts, and the planning time."""
    env = CovertWPTEnv(config)
    fractions, planning = [], []
    for i, layout in enumerate(heldout_layouts(config, len(planner))):
        episode = run_episode(env, policy, options={"layout": layout})
        assert episode.metrics["covert_violations"] == 0 and episode.metrics["reached"] == 1
        fractions.append(episode.objective / planner[i])
        planning.append(policy.last_planning_ms)
    return {"mean_fraction": float(np.mean(fractions)), "worst_fraction": float(np.min(fractions)),
            "planning_ms": float(np.mean(planning))}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("gen", type=Path)
    parser.add_argument("--grids", default="10,5,2.5", help="Program grids (m) for the folder's fitted model.")
    parser.add_argument("--layouts", default="", help="Training layouts K of the extra fits, e.g. 25,50,100.")
    parser.add_argument("--planner-csv", type=Path, default=None)
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    config, _, policy = load_slot_policy(args.gen / "runs" / "learned_g_dp" / "seed0")
    planner = planner_objectives(args.gen, args.planner_csv, 20)
    fitted = json.loads((args.gen / "runs" / "learned_g_dp" / "seed0" / "run.json").read_text())["slot_model"]
    rows = []
    m = policy.model
    for grid in [float(x) for x in args.grids.split(",") if x]:
        model = SlotModel(m.config, m.net, dataclasses.replace(m.hp, grid=grid), m.g_mean, m.g_std)
        rows.append({"layouts": fitted["layouts"], "grid_m": grid, **score(model.policy(), config, planner)})
        print(rows[-1], flush=True)
    for k in [int(x) for x in args.layouts.split(",") if x]:
        t0 = time.perf_counter()
        data = expert_data(config, k, args.gen / "expert_data", progress=False)  # the dataset's first k layouts
        run = fit_slot_model(data, args.out / f"layouts{k}", progress=False)
        fit_s = time.perf_counter() - t0
        _, _, policy = load_slot_policy(run)
        rows.append({"layouts": k, "grid_m": policy.model.hp.grid, **score(policy, config, planner), "fit_s": fit_s})
        print(rows[-1], flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    keys = ["layouts", "grid_m", "mean_fraction", "worst_fraction", "planning_ms", "fit_s"]
    with (args.out / "slot_model_settings.csv").open("w", newline="") as fh:
        writer = csv.DictWriter(fh, keys)
        writer.writeheader()
        writer.writerows({k: r.get(k, "") for k in keys} for r in rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
