"""The global Planner's grid convergence beside the local Planner (docs/planner.md).

For each scenario: the global method on grids of 10, 5, 2.5 and 1.25 m, in that order and in one
folder (each grid's table reuses the cells of the grid before it), and the local method with 8
restarts; 2 worker processes, one torch thread each.  Writes a Markdown table.

    python benchmarks/global_planner.py --out /tmp/global-planner     # about 15 min on 2 cores
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import uavma  # noqa: E402
from uavma.planner import plan  # noqa: E402

SCENARIOS = {
    "preset": {},
    "ula, 6 antennas, L = 1.25 m": {"radio.steering": "ula", "radio.antennas": 6, "radio.array_length": 1.25},
    "5 nodes, Warden in the middle, 4 antennas": {
        "scenario.iot_nodes": [[60, 60], [240, 80], [120, 200], [250, 250], [40, 260]],
        "scenario.warden": [150, 150], "scenario.covert_user": [200, 200], "radio.antennas": 4},
}
GRIDS = (10.0, 5.0, 2.5, 1.25)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, required=True, help="a folder for the runs (the tables are kept there)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--grids", default=",".join(f"{g:g}" for g in GRIDS))
    args = parser.parse_args()
    grids = [float(g) for g in args.grids.split(",")]
    lines = ["| scenario | method | grid (m) | program's value | objective (feasible) | cells solved | wall time (s) |",
             "|---|---|---|---|---|---|---|"]
    for k, (name, overrides) in enumerate(SCENARIOS.items()):
        config = uavma.Config().with_overrides(overrides)
        folder = args.out / f"scenario{k}"
        for grid in grids:
            t0 = time.perf_counter()
            r = plan(config, grid=grid, workers=args.workers, out_dir=folder / "global", progress=False)
            p = r.program
            lines.append(f"| {name} | global, then local from its plan ({p['chosen']} kept) | {grid:g} | "
                         f"{p['value']:.2f} | {r.mission.objective:.2f} ({r.mission.plan.feasible}) | "
                         f"{p['table_computed']} of {p['cells']} | {time.perf_counter() - t0:.0f} |")
            print(lines[-1], flush=True)
        t0 = time.perf_counter()
        r = plan(config, method="local", restarts=8, workers=args.workers, out_dir=folder / "local", progress=False)
        lines.append(f"| {name} | local, 8 restarts | – | – | {r.mission.objective:.2f} ({r.mission.plan.feasible}) | "
                     f"– | {time.perf_counter() - t0:.0f} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines) + "\n"
    (args.out / "table.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
