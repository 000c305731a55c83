"""Time to a good policy: the episode, and the wall minutes of training, at which a run's periodic
deterministic evaluation (its ``evaluations.csv``, every ``checkpoint_every`` episodes) first reaches
given fractions of the Planner's objective (docs/benchmarks.md).

Usage::

    python benchmarks/time_to_policy.py RUN_DIR [RUN_DIR ...] --planner-objective 35.48 [--fractions 0.8,0.9]

The wall minutes are the run's own clock (``wall_s`` of training, evaluations excluded), on the
machine and with the parallel jobs the run was made with.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path


def first_reaching(rows: list[dict[str, str]], target: float) -> tuple[int, float] | None:
    """(episode, wall minutes) of the first evaluation with objective >= target, or None."""
    for r in rows:
        if float(r["objective"]) >= target:
            return int(r["episode"]), float(r["wall_s"]) / 60.0
    return None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--planner-objective", type=float, required=True)
    parser.add_argument("--fractions", default="0.8,0.9")
    args = parser.parse_args(argv)
    fractions = [float(f) for f in args.fractions.split(",")]
    print("| run | last evaluation: episode, objective, fraction | "
          + " | ".join(f"first ≥ {f:g} × Planner: episode, wall min" for f in fractions) + " |")
    print("|---|---|" + "---|" * len(fractions))
    for run in args.runs:
        path = run / "evaluations.csv"
        if not path.exists():
            print(f"| {run} | no evaluations.csv |" + " |" * len(fractions))
            continue
        with path.open() as fh:
            rows = list(csv.DictReader(fh))
        last = rows[-1]
        cells = []
        for f in fractions:
            hit = first_reaching(rows, f * args.planner_objective)
            cells.append("not reached" if hit is None else f"{hit[0]}, {hit[1]:.1f}")
        frac = float(last["objective"]) / args.planner_objective
        print(f"| {run} | {last['episode']}, {float(last['objective']):.2f}, {frac:.3f} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
