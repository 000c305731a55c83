"""The global Planner of each held-out layout, as ``uavma generalize`` plans them (the preset with the
layout written in, the global method on its default grid), into ``DIR/planner/layout<ii>`` where
``benchmarks/slot_model.py DIR`` reads them (docs/generalization.md).

Usage::

    python benchmarks/heldout_planner.py DIR [--first 0] [--last 20]

Finished layouts are kept; run two of these on disjoint ranges to use two cores.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import uavma
from uavma.model.layout import heldout_layouts, with_layout
from uavma.planner import plan, save_plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dir", type=Path)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--last", type=int, default=20, help="one past the last layout")
    args = parser.parse_args()
    config = uavma.Config().with_overrides({"action.layer": "path", "scenario.randomize_layout": True})
    for i, layout in enumerate(heldout_layouts(config)):
        where = args.dir / "planner" / f"layout{i:02d}"
        if args.first <= i < args.last and not (where / "metrics.json").exists():
            result = plan(with_layout(config, layout), restarts=4, progress=False, out_dir=where)
            save_plan(result, where)
            print(f"layout {i}: objective {result.mission.objective:.4f}, {result.wall_s:.1f} s", flush=True)


if __name__ == "__main__":
    main()
