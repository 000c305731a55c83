"""Where a trained policy's objective is lost: the flight or the beams (docs/action-layer.md).

For each run folder (its final deterministic policy's ``eval/plan.npz``), the plan is evaluated as
executed and again with the same trajectory and antenna positions but textbook zero-forcing beams
(:func:`uavma.planner.zero_forcing_precoders`: the covert beam along the covert user's channel with
the Warden's component removed, the energy beam along the nodes' strongest eigenvector orthogonal to
the covert user; the best of four covert power shares).  The difference is what the policy's own
beamforming costs on its own path; what remains to the Planner's objective is the path's.

Usage::

    python benchmarks/beam_gap.py RUN_DIR [RUN_DIR ...] [--planner-objective 24.37]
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

    from uavma.model.config import Config
    from uavma.model.metrics import evaluate_plan, plan_objective
    from uavma.model.system import SystemModel
    from uavma.planner import zero_forcing_precoders

    ref = args.planner_objective
    print("| run | objective | harvested energy (µJ) | covert sum rate | propulsion (kJ) | objective with zero-forcing beams | its energy (µJ) | its violations |"
          + (" fraction of Planner's: policy / zero-forcing beams |" if ref else ""))
    print("|---|---|---|---|---|---|---|---|" + ("---|" if ref else ""))
    for run in args.runs:
        config = Config.from_file(run / "config.yaml")
        system = SystemModel.from_config(config)
        with np.load(run / "eval" / "plan.npz") as data:
            v, w_c, w_e, x = (np.array(data[k]) for k in ("velocity", "w_c", "w_e", "antenna_x"))
        own = evaluate_plan(config, v, w_c, w_e, x)
        xy = system.waypoints(v, xp=np)[:-1]
        best = max(
            ((plan_objective(config, pm), pm) for share in (0.01, 0.05, 0.1, 0.2) for pm in [evaluate_plan(config, v, *zero_forcing_precoders(system, xy, x, share), x)]),
            key=lambda item: item[0],
        )
        objective = plan_objective(config, own)
        row = (f"| {run.name} | {objective:.2f} | {own.total_harvested_energy * 1e6:.3f} | {own.covert_sum_rate:.0f} | {own.total_propulsion_energy / 1e3:.3f} | "
               f"{best[0]:.2f} | {best[1].total_harvested_energy * 1e6:.3f} | {best[1].covert_violations} |")
        if ref:
            row += f" {objective / ref:.3f} / {best[0] / ref:.3f} |"
        print(row)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
