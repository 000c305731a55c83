"""Where a plan's objective is lost: the flight or the beams (docs/beams.md, docs/action-layer.md).

For each run folder (its final deterministic policy's ``eval/plan.npz``, or a Planner folder's
``plan.npz``), the plan is evaluated as executed and again with the same trajectory and antenna
positions but the slot-optimal beams of :func:`uavma.solve_beams`.  The difference is what the
plan's own beamforming costs on its own path; what remains to the Planner's objective is the path's.

Usage::

    python benchmarks/beam_gap.py RUN_DIR [RUN_DIR ...] [--planner-objective 35.12]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--planner-objective", type=float, default=None)
    args = parser.parse_args(argv)

    import uavma
    from uavma.model.config import Config
    from uavma.model.metrics import evaluate_plan, plan_objective
    from uavma.model.system import SystemModel

    ref = args.planner_objective
    print("| run | objective | harvested energy (µJ) | covert sum rate | objective with solved beams | its energy (µJ) "
          "| its violations | arrived |" + (" fraction of the Planner's: as executed / solved beams |" if ref else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|" if ref else ""))
    for run in args.runs:
        config = Config.from_file(run / "config.yaml")
        plan_file = run / "eval" / "plan.npz" if (run / "eval" / "plan.npz").exists() else run / "plan.npz"
        with np.load(plan_file) as data:
            v, w_c, w_e, x = (np.array(data[k]) for k in ("velocity", "w_c", "w_e", "antenna_x"))
        own = evaluate_plan(config, v, w_c, w_e, x)
        xy = SystemModel.from_config(config).waypoints(v, xp=np)[:-1]
        solved = evaluate_plan(config, v, *uavma.solve_beams(config, xy, x), x)
        objective, better = plan_objective(config, own), plan_objective(config, solved)
        row = (f"| {run} | {objective:.2f} | {own.total_harvested_energy * 1e6:.3f} | {own.covert_sum_rate:.0f} | "
               f"{better:.2f} | {solved.total_harvested_energy * 1e6:.3f} | {solved.covert_violations} | "
               f"{int(solved.reached)} |")
        if ref:
            row += f" {objective / ref:.3f} / {better / ref:.3f} |"
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
